//! SIGKILL the replanner, or the optimiser, mid-run: the supervisor restarts it, the run
//! still reaches the goal and no cycle is missing from trajectory.csv.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::time::Duration;

fn kill_mid_run(module: &str) {
    let tmp = Scratch::new(module);
    // Slower cycles (more replanning per cycle), so that "mid-run" lasts.
    let scenario = scenario("car_two_routes.toml", &[("iterations = 300", "iterations = 3000")], &tmp.0);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    run.wait_for_log("replanner", "cycle=6}", Duration::from_secs(60));
    let pid = run.pid_of(module).expect("started");
    kill(Pid::from_raw(pid as i32), Signal::SIGKILL).expect("kill");
    let status = run.wait(Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "{}", run.stderr());
    let summary = run.file("summary.json");
    assert!(summary.contains("\"reached_goal\": true"), "{summary}");
    assert!(summary.contains(&format!("\"{module}\": 1")), "one restart of the {module}: {summary}");
    let restarted = run.processes().iter().filter(|p| p.0 == module).count();
    assert_eq!(restarted, 2, "started twice");
    let cycles = cycles_of(&run.file("trajectory.csv"));
    assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "no cycle missing");
    assert!(cycles.len() > 6);
}

#[test]
fn a_killed_replanner_is_restarted_and_the_run_reaches_the_goal() {
    kill_mid_run("replanner");
}

#[test]
fn a_killed_optimiser_is_restarted_and_the_run_reaches_the_goal() {
    kill_mid_run("optimiser");
}

#[test]
fn a_service_that_keeps_crashing_ends_the_run_once_its_restarts_are_spent() {
    let tmp = Scratch::new("limit");
    // An offline phase that outlasts the test (ten minutes of realtime planning): the
    // synchroniser waits for the replanner the whole time, so the run cannot end any other
    // way. (An iteration budget that long is refused: its tree could not fit in memory.)
    let scenario = scenario(
        "car_two_routes.toml",
        &[
            ("clock =", "clock = \"realtime\""),
            ("time_scale =", "time_scale = 1.0"),
            ("seconds = 5.0", "seconds = 600.0"),
            ("max_wall_s", "max_wall_s = 3000.0"),
        ],
        &tmp.0,
    );
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new().append(true).open(&scenario).unwrap();
        writeln!(
            f,
            "\n[supervision]\nmax_restarts = 1\nbackoff_ms = 50\nhealth_timeout_s = 600.0\nstop_timeout_s = 1.0"
        )
        .unwrap();
    }
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "offline phase", Duration::from_secs(60));
    let first = run.pid_of("replanner").unwrap();
    kill(Pid::from_raw(first as i32), Signal::SIGKILL).unwrap();
    // The successor is started after the back-off; kill it too.
    let until = std::time::Instant::now() + Duration::from_secs(30);
    let second = loop {
        match run.pid_of("replanner") {
            Some(p) if p != first => break p,
            _ => {
                assert!(std::time::Instant::now() < until, "no restart: {}", run.stderr());
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    };
    kill(Pid::from_raw(second as i32), Signal::SIGKILL).unwrap();
    let status = run.wait(Duration::from_secs(60));
    assert_eq!(status.code(), Some(4), "{}", run.stderr());
    assert!(run.stderr().contains("replanner exited"), "{}", run.stderr());
    for (module, pid, _, _) in run.processes() {
        assert!(!alive(pid), "{module} ({pid}) still running");
    }
    assert!(shm_files(&run.prefix().unwrap()).is_empty());
}
