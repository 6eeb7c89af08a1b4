//! Lockstep runs of each scenario reach the goal, and two runs with the same seed write
//! byte-identical trajectories.
use aura_tests::*;
use std::time::Duration;

fn run_twice(base: &str) {
    let tmp = Scratch::new("lockstep");
    let scenario = scenario(base, &[], &tmp.0);
    let mut trajectories = Vec::new();
    for i in 0..2 {
        let mut run = Run::start(&scenario, &tmp.0.join(format!("run{i}")));
        let status = run.wait(Duration::from_secs(120));
        assert_eq!(status.code(), Some(0), "{base} run {i}: {}", run.stderr());
        let summary = run.file("summary.json");
        assert!(summary.contains("\"reached_goal\": true"), "{summary}");
        let t = run.file("trajectory.csv");
        let cycles = cycles_of(&t);
        assert!(!cycles.is_empty());
        assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "every cycle recorded once");
        for f in ["cycles.csv", "picture.svg", "scenario.toml", "scene.json"] {
            assert!(run.out.join(f).exists(), "{f} written");
        }
        trajectories.push(t);
    }
    assert!(trajectories[0] == trajectories[1], "{base}: the same seed gave different trajectories");
}

#[test]
fn car_two_routes_reaches_the_goal_and_repeats_byte_for_byte() {
    run_twice("car_two_routes.toml");
}

#[test]
fn di_boxes_reaches_the_goal_and_repeats_byte_for_byte() {
    run_twice("di_boxes.toml");
}
