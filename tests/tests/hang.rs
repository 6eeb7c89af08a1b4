//! A hung synchroniser (SIGSTOP) in a realtime run: the executor holds the plant when no
//! command comes by its deadline, the supervisor declares the silent module hung, kills it
//! and, as the synchroniser may not be restarted, ends the run with exit code 4 and no
//! process or shared memory left.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::Write;
use std::time::Duration;

#[test]
fn a_hung_synchroniser_makes_the_executor_hold_and_the_supervisor_end_the_run() {
    let tmp = Scratch::new("hang");
    let scenario = scenario("car_realtime_bench.toml", &[("max_cycles =", "max_cycles = 100000")], &tmp.0);
    let mut f = std::fs::OpenOptions::new().append(true).open(&scenario).unwrap();
    writeln!(f, "\n[supervision]\nmax_restarts = 3\nbackoff_ms = 100\nhealth_timeout_s = 2.0\nstop_timeout_s = 1.0")
        .unwrap();
    drop(f);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "cycle=3 ", Duration::from_secs(60));
    let sync = run.pid_of("synchroniser").expect("started");
    kill(Pid::from_raw(sync as i32), Signal::SIGSTOP).unwrap();
    run.wait_for_log("executor", "safe hold: no command by the deadline", Duration::from_secs(30));
    let status = run.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(4), "{}", run.stderr());
    let err = run.stderr();
    assert!(err.contains("no heartbeat") && err.contains("synchroniser"), "{err}");
    for (module, pid, _, _) in run.processes() {
        assert!(!alive(pid), "{module} ({pid}) still running");
    }
    assert!(shm_files(&run.prefix().unwrap()).is_empty());
    let summary = run.file("summary.json");
    let holds: u64 = summary
        .split("\"safe_hold\": ")
        .nth(1)
        .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .expect("safe_hold in summary.json");
    assert!(holds >= 1, "{summary}");
}
