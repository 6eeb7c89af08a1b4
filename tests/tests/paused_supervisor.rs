//! A supervisor that stops running for a while (SIGSTOP, a starved CPU) loses no record:
//! in lockstep the group waits for it (back-pressure), in realtime the group runs on and
//! every record reaches the disk once the supervisor is back; its absence is reported.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::time::Duration;

/// Starts a several-lap car run, freezes the supervisor for `pause` once a few cycles are
/// on disk, and returns the finished run (and its scratch directory, kept while it lives).
fn run_with_a_paused_supervisor(tag: &str, edits: &[(&str, &str)], pause: Duration) -> (Scratch, Run) {
    let tmp = Scratch::new(tag);
    let path = scenario("car_two_routes.toml", edits, &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let pid = Pid::from_raw(run.pid() as i32);
    let trajectory = run.out.join("trajectory.csv");
    let some_rows = || std::fs::read_to_string(&trajectory).unwrap_or_default().lines().count() > 3;
    assert!(poll_until(Duration::from_secs(120), some_rows), "no cycles on disk: {}", run.stderr());
    kill(pid, Signal::SIGSTOP).expect("SIGSTOP");
    assert!(poll_until(Duration::from_secs(5), || stopped(run.pid())), "the supervisor did not stop");
    std::thread::sleep(pause);
    kill(pid, Signal::SIGCONT).expect("SIGCONT");
    run.wait(Duration::from_secs(300));
    (tmp, run)
}

/// Every record the synchroniser sent is on disk once, in cycle order, none missing.
fn assert_every_record_on_disk(run: &Run) -> serde_json::Value {
    let summary: serde_json::Value = serde_json::from_str(&run.file("summary.json")).expect("summary.json");
    let rows = trajectory_rows(&run.file("trajectory.csv"));
    let records = &summary["records"];
    assert_eq!(records["missing"].as_u64(), Some(0), "{summary}");
    assert_eq!(records["sent"].as_u64(), Some(rows.len() as u64), "{summary}");
    assert_eq!(summary["cycles"].as_u64(), Some(rows.len() as u64), "{summary}");
    let cycles = cycles_of(&run.file("trajectory.csv"));
    assert!(cycles.windows(2).all(|w| w[0] < w[1]), "cycle order, one row each: {cycles:?}");
    assert!(summary["supervisor_paused_s"].as_f64().is_some_and(|s| s >= 2.0), "the pause is reported: {summary}");
    summary
}

#[test]
fn a_lockstep_group_waits_for_a_paused_supervisor_and_loses_no_record() {
    build_services();
    // Eight laps of ≈ 25 cycles: far more cycles than the records' window in the pause.
    let (_tmp, run) = run_with_a_paused_supervisor(
        "paused-lockstep",
        &[("max_cycles", "max_cycles = 600\nlaps = 8")],
        Duration::from_secs(6),
    );
    assert_eq!(run.status.and_then(|s| s.code()), Some(0), "{}", run.stderr());
    let summary = assert_every_record_on_disk(&run);
    assert!(summary["cycles"].as_u64().unwrap() > 2 * aura_runtime::records::WINDOW as u64, "{summary}");
    let log = run.file("logs/synchroniser.log");
    assert!(log.contains("the supervisor is behind on the records: waiting"), "no back-pressure: {log}");
    assert!(log.contains("the records are taken: going on"), "{log}");
    assert!(run.stderr().contains("the supervisor did not run for"), "{}", run.stderr());
}

#[test]
fn a_realtime_group_runs_on_past_a_paused_supervisor_and_every_record_arrives() {
    build_services();
    let (_tmp, run) = run_with_a_paused_supervisor(
        "paused-realtime",
        &[("clock", "clock = \"realtime\""), ("max_cycles", "max_cycles = 600\nlaps = 3")],
        Duration::from_secs(4),
    );
    assert!(matches!(run.status.and_then(|s| s.code()), Some(0) | Some(3)), "{}", run.stderr());
    assert_every_record_on_disk(&run);
    let log = run.file("logs/synchroniser.log");
    assert!(!log.contains("the supervisor is behind"), "realtime never waits for the supervisor: {log}");
}
