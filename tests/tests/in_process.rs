//! The same modules composed in one process (aura_runtime::inprocess) give, for the same
//! seed, the very trajectory the multi-process system writes.
use aura_runtime::inprocess::run_lockstep;
use aura_runtime::supervisor::outputs::trajectory_csv;
use aura_runtime::Scenario;
use aura_tests::*;
use std::time::Duration;

fn same_as_multi_process(base: &str) {
    let tmp = Scratch::new("inprocess");
    let path = scenario(base, &[], &tmp.0);
    let scenario = Scenario::load(&path).unwrap();
    let local = run_lockstep(&scenario).unwrap();
    let summary = local.summary.expect("the run ended");
    assert_eq!(summary.outcome, aura_bus::OUTCOME_GOAL);
    let nu = local.records.values().next().unwrap().control.dim as usize;
    let local_csv = trajectory_csv(&local.records, scenario.scene.start.len(), nu);

    let mut run = Run::start(&path, &tmp.0.join("run"));
    assert_eq!(run.wait(Duration::from_secs(120)).code(), Some(0), "{}", run.stderr());
    assert!(run.file("trajectory.csv") == local_csv, "{base}: in-process and multi-process trajectories differ");
}

#[test]
fn car_in_process_equals_multi_process() {
    same_as_multi_process("car_two_routes.toml");
}

#[test]
fn di_in_process_equals_multi_process() {
    same_as_multi_process("di_boxes.toml");
}
