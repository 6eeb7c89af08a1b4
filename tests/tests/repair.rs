//! A cycle whose controls all collide from the observed state repairs from there instead of
//! holding the robot for a restart plan. The test builds that cycle on the test-sized car
//! scenario with the bridge fixture (the scene's model, noise-free, so lockstep runs repeat
//! exactly): a first run shows the path; a second shoves the robot, at the start of an edge
//! that passes close to an obstacle, sideways towards it, a little further than the edge's
//! clearance. The plan's control then collides, and so do the optimiser's candidates
//! (descended from around the unshoved state, they are variations of it); the next control
//! must be a repair (source 3), collision-free, landing near the plan's next state.
use aura_bus::{FALLBACK_RESTART_PLAN, SOURCE_REPAIR};
use aura_model::{Control, KinematicCar, Scene, State, System, SystemSpec};
use aura_tests::*;
use std::path::Path;
use std::time::Duration;

/// How much further than the edge's own clearance the shove goes, so that controls near the
/// plan's collide too.
const MARGIN: f64 = 0.03;

/// How far the robot at `x` is from touching an obstacle or a bound.
fn spare(car: &KinematicCar, scene: &Scene, x: &State<3>) -> f64 {
    let p = car.position(x);
    scene.world.box_spare(&p, &p)
}

/// The least spare (distance to an obstacle or a bound, less the radius) along the edge of
/// `u` from `x`, at the points the planner checks.
fn clearance(car: &KinematicCar, scene: &Scene, x: &State<3>, u: &Control<2>) -> f64 {
    let (dt, n) = (scene.control_duration, (scene.control_duration / scene.collision_step).ceil() as usize);
    (1..=n).map(|i| spare(car, scene, &car.propagate(x, u, dt * i as f64 / n as f64))).fold(f64::INFINITY, f64::min)
}

fn state(v: &[f64]) -> State<3> {
    State::<3>::from_column_slice(v)
}

fn control(v: &[f64]) -> Control<2> {
    Control::<2>::from_column_slice(v)
}

/// Whether the edge of `u` from `x` is collision-free, as the planner checks it.
fn valid(car: &KinematicCar, scene: &Scene, x: &State<3>, u: &Control<2>) -> bool {
    aura_optimise::edge_valid(car, &scene.world, x, u, scene.control_duration, scene.collision_step)
}

/// A shove for the edge of `u` from `x` to `next`: the robot moved sideways from `x` (either
/// side of its heading) just past where the edge collides, and MARGIN further; itself clear
/// of every obstacle, and with some control (on a grid over the bounds) from there that lands
/// within `reach` of `next` collision-free, so that a repair exists. The smaller side's.
fn shove(
    car: &KinematicCar,
    scene: &Scene,
    x: &State<3>,
    u: &Control<2>,
    next: &State<3>,
    reach: f64,
) -> Option<State<3>> {
    let grid = |r: [f64; 2]| (0..=20).map(move |i| r[0] + (r[1] - r[0]) * i as f64 / 20.0);
    let controls: Vec<Control<2>> =
        grid(car.speed).flat_map(|v| grid(car.steering).map(move |d| Control::<2>::new(v, d))).collect();
    let repairable = |s: &State<3>| {
        controls.iter().any(|c| {
            valid(car, scene, s, c) && car.distance(&car.propagate(s, c, scene.control_duration), next) <= reach
        })
    };
    [1.0, -1.0]
        .into_iter()
        .filter_map(|side| {
            let normal = state(&[-side * x[2].sin(), side * x[2].cos(), 0.0]);
            let d = (1..=20).map(|cm| cm as f64 * 0.01).find(|d| clearance(car, scene, &(x + normal * *d), u) < 0.0)?;
            Some((d, x + normal * (d + MARGIN)))
        })
        .filter(|(_, s)| spare(car, scene, s) > 0.0 && repairable(s))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, s)| s)
}

/// The test-sized car scenario on the bridge fixture in `mode` from cycle `at`, run to its end.
fn run_fixture(tmp: &Path, name: &str, mode: &str, at: u64) -> Run {
    let bridge = format!("bridge = [\"{}\", \"{mode}\", \"{at}\"]", env!("CARGO_BIN_EXE_aura-test-bridge"));
    let dir = tmp.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = scenario("car_two_routes.toml", &[("bridge =", &bridge)], &dir);
    let mut run = Run::start(&path, &dir.join("run"));
    assert_eq!(run.wait(Duration::from_secs(180)).code(), Some(0), "{name}: {}", run.stderr());
    run
}

#[test]
fn a_cycle_whose_controls_all_collide_repairs_from_the_observed_state() {
    let tmp = Scratch::new("repair");
    let scene = Scene::load(repo().join("config/scenes/car_two_routes.toml")).unwrap();
    let SystemSpec::KinematicCar(car) = &scene.system else { panic!("a car scene") };
    let scenario: toml::Table =
        std::fs::read_to_string(repo().join("tests/scenarios/car_two_routes.toml")).unwrap().parse().unwrap();
    let threshold = scenario["replan"]["restart_threshold"].as_float().unwrap();

    // The undisturbed run (a mode the fixture does not know is no misbehaviour).
    let plain = trajectory_rows(&run_fixture(&tmp.0, "plain", "none", 0).file("trajectory.csv"));
    // Row i's control ran from row i − 1's state. The edges by how close they pass to an
    // obstacle; the first where a shove makes it collide and a repair is still possible.
    let edge = |i: usize| (state(&plain[i - 1].observed), control(&plain[i].control), state(&plain[i].observed));
    let mut edges: Vec<usize> = (1..plain.len()).collect();
    edges.sort_by(|&a, &b| {
        let (ea, eb) = (edge(a), edge(b));
        clearance(car, &scene, &ea.0, &ea.1).total_cmp(&clearance(car, &scene, &eb.0, &eb.1))
    });
    let (i, shoved) = edges
        .into_iter()
        .find_map(|i| {
            let (x, u, next) = edge(i);
            Some((i, shove(car, &scene, &x, &u, &next, threshold / 2.0)?))
        })
        .expect("an edge near an obstacle");
    let (x, u, _) = edge(i);
    println!("edge {i} (clearance {:.3}): from {x:?} shoved to {shoved:?}", clearance(car, &scene, &x, &u));
    assert!(car.distance(&shoved, &x) < threshold, "the shove keeps the robot near the plan");
    assert!(!valid(car, &scene, &shoved, &u), "the plan's control collides from there");

    // The same run with the shove at the end of cycle i (row i − 1): the same until then.
    let shove = format!("shove={}", shoved.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","));
    let run = run_fixture(&tmp.0, "shoved", &shove, i as u64);
    let r = trajectory_rows(&run.file("trajectory.csv"));
    assert_eq!(r[..i - 1], plain[..i - 1], "the runs differ before the shove");
    assert_eq!(state(&r[i - 1].observed), shoved, "the shove was observed");

    // The next control is a repair from the shoved state: collision-free, landing within
    // the restart threshold of the plan's next state, and no restart plan asked for.
    assert_eq!(r[i].source, SOURCE_REPAIR, "cycle {}: {:?}", i + 1, r[i]);
    assert_eq!(r[i].fallbacks & FALLBACK_RESTART_PLAN, 0, "cycle {}: a restart plan", i + 1);
    let repair = control(&r[i].control);
    assert!(valid(car, &scene, &shoved, &repair), "the repair collides");
    let miss = car.distance(&car.propagate(&shoved, &repair, scene.control_duration), &state(&r[i].nominal));
    assert!(miss <= threshold, "the repair lands {miss} from the plan's next state");

    // Every repair counted and logged, and the run goes on to the goal.
    let summary = run.file("summary.json");
    assert!(summary.contains("\"reached_goal\": true"), "{summary}");
    let repairs = r.iter().filter(|row| row.source == SOURCE_REPAIR).count();
    assert!(summary.contains(&format!("\"repairs\": {repairs},")), "{repairs} repairs in trajectory.csv: {summary}");
    assert!(run.file("logs/synchroniser.log").contains("repair:"), "the synchroniser says so");
}
