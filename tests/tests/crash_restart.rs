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
