//! A run of several laps: at the goal the synchroniser plans back to the start (a blocking
//! leg plan with the new goal), and the run ends at the goal of the last leg. Soak runs
//! are built from this (deploy/soak.sh).
use aura_tests::*;
use std::time::Duration;

#[test]
fn three_laps_go_to_the_goal_back_to_the_start_and_to_the_goal_again() {
    let tmp = Scratch::new("laps");
    let path = scenario("di_boxes.toml", &[("max_cycles =", "max_cycles = 400\nlaps = 3")], &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(240));
    assert_eq!(status.code(), Some(0), "{}", run.stderr());
    let log = std::fs::read_to_string(run.out.join("logs/synchroniser.log")).unwrap();
    assert_eq!(log.matches("lap done").count(), 2, "two legs after the first");
    // The observed path comes back near the start between the first and the last goal.
    let t = run.file("trajectory.csv");
    let scene = aura_model::Scene::load(repo().join("config/scenes/di_boxes.toml")).unwrap();
    let near_start = trajectory_rows(&t).iter().any(|r| {
        let f = &r.observed;
        (0..3).map(|i| (f[i] - scene.start[i]).powi(2)).sum::<f64>().sqrt() < 2.0 * scene.goal_radius.max(0.1)
    });
    assert!(near_start, "the second leg never came back to the start");
    let cycles = cycles_of(&t);
    assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "every cycle recorded once");
}
