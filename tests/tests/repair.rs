//! A cycle whose controls all collide from the observed state repairs from there instead of
//! holding the robot for a restart plan. Seed 1 of the test-sized car scenario meets it in
//! the gap (lockstep: the same every run); without the repair that run made two restart
//! plans. If a change elsewhere means seed 1 no longer needs one, find a seed that does with
//! `cargo run --release -p aura-runtime --example fallbacks -- tests/scenarios/car_two_routes.toml SEED`.
use aura_model::{Scene, State, System, SystemVisitor};
use aura_tests::*;
use std::time::Duration;

/// Whether the control `u` from `from` is collision-free for Δt (checked as the planner
/// checks edges), and how far its nominal end lands from `nominal`.
struct Edge(Vec<f64>, Vec<f64>, Vec<f64>);
impl SystemVisitor for Edge {
    type Output = (bool, f64);
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, scene: &Scene) -> (bool, f64) {
        let from = State::<NX>::from_column_slice(&self.0);
        let u = aura_model::Control::<NU>::from_column_slice(&self.1);
        let dt = scene.control_duration;
        let valid = aura_optimise::edge_valid(s, &scene.world, &from, &u, dt, scene.collision_step);
        let end = s.propagate(&from, &u, dt);
        (valid, s.distance(&end, &State::<NX>::from_column_slice(&self.2)))
    }
}

#[test]
fn a_cycle_whose_controls_all_collide_repairs_from_the_observed_state() {
    let tmp = Scratch::new("repair");
    let path = scenario("car_two_routes.toml", &[], &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    assert_eq!(run.wait(Duration::from_secs(180)).code(), Some(0), "{}", run.stderr());
    let summary = run.file("summary.json");
    assert!(summary.contains("\"reached_goal\": true"), "{summary}");
    let r = trajectory_rows(&run.file("trajectory.csv"));
    let repaired: Vec<usize> = (1..r.len()).filter(|&k| r[k].source == aura_bus::SOURCE_REPAIR).collect();
    assert!(!repaired.is_empty(), "seed 1 repairs at least once (see the file's comment)");
    assert!(summary.contains(&format!("\"repairs\": {}", repaired.len())), "{summary}");
    let scene = Scene::load(repo().join("config/scenes/car_two_routes.toml")).unwrap();
    let threshold = 0.3; // tests/scenarios/car_two_routes.toml, replan.restart_threshold
    for k in repaired {
        // Row k's control ran from the state observed at the end of cycle k − 1.
        let (valid, miss) = scene.visit(Edge(r[k - 1].observed.clone(), r[k].control.clone(), r[k].nominal.clone()));
        assert!(valid, "cycle {k}: the repair collides");
        assert!(miss <= threshold, "cycle {k}: the repair lands {miss} from the plan's next state");
    }
    let log = run.file("logs/synchroniser.log");
    assert!(log.contains("repair:"), "the synchroniser says so");
}
