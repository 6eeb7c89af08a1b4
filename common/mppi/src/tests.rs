//! The controller's tests: improvement over iterations, determinism across thread counts,
//! closed loops that reach the goal without colliding, settings validation.
use super::*;
use aura_model::{Control, DoubleIntegrator, KinematicCar, Pushing, Scene, State, System, SystemSpec};
use std::path::PathBuf;

pub(crate) fn shipped(name: &str) -> Scene {
    Scene::load(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenes/{name}.toml"))).unwrap()
}

/// `car_two_routes` started above the walls, facing east: the goal (0, 5, π/2) needs a
/// left turn of more than 90° with the wall 1.3 m below and a ball obstacle to the west.
pub(crate) fn car_scene() -> Scene {
    let mut s = shipped("car_two_routes");
    s.start = vec![2.0, 1.5, 0.0];
    s
}

/// `di_boxes` started at (2, −2, 0.5) at rest: the goal (2, 2, 2.5) at rest lies 4.5 m
/// away along the clear side of the boxes (0.8 m from the nearest).
pub(crate) fn di_scene() -> Scene {
    let mut s = shipped("di_boxes");
    s.start = vec![2.0, -2.0, 0.5, 0.0, 0.0, 0.0];
    s
}

fn car_of(s: &Scene) -> KinematicCar {
    let SystemSpec::KinematicCar(c) = &s.system else { panic!("not a car") };
    c.clone()
}

fn di_of(s: &Scene) -> DoubleIntegrator {
    let SystemSpec::DoubleIntegrator(d) = &s.system else { panic!("not a double integrator") };
    d.clone()
}

fn push_of(s: &Scene) -> Pushing {
    let SystemSpec::Pushing(p) = &s.system else { panic!("not a pushing scene") };
    p.clone()
}

/// How a closed loop went.
#[derive(Debug)]
struct Run<const NX: usize, const NU: usize> {
    /// The step after which the state was first in the goal region.
    reached: Option<usize>,
    states: Vec<State<NX>>,
    controls: Vec<Control<NU>>,
    /// The first executed edge the scene refuses.
    collided: Option<usize>,
}

/// Runs MPPI in closed loop on the noise-free nominal plant for at most `steps` cycles.
fn closed_loop<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    scene: &Scene,
    settings: MppiSettings,
    steps: usize,
) -> Run<NX, NU> {
    let mut mppi = Mppi::new(system.clone(), scene, settings).unwrap();
    let dt = mppi.settings().dt;
    let mut x = scene.start_state::<NX>();
    assert!(scene.state_valid(system, &x), "the test scene's start is not valid");
    let mut run = Run { reached: None, states: vec![x], controls: Vec::new(), collided: None };
    for i in 0..steps {
        let step = mppi.control(&x, i as u64, None);
        let end = system.propagate(&x, &step.control, dt);
        if run.collided.is_none() && !mppi.cost().edge_valid(system, &x, &step.control, dt, &end) {
            run.collided = Some(i);
        }
        for k in 0..NU {
            assert!(step.control[k] >= system.control_lower()[k] && step.control[k] <= system.control_upper()[k]);
        }
        x = end;
        run.states.push(x);
        run.controls.push(step.control);
        if mppi.cost().reached(system, &x) {
            run.reached = Some(i + 1);
            break;
        }
    }
    run
}

#[test]
fn the_nominal_cost_decreases_over_iterations_from_one_state() {
    // The double integrator in di_boxes without its boxes: a fixed problem, no shifting.
    let mut scene = shipped("di_boxes");
    scene.world.obstacles.clear();
    let di = di_of(&scene);
    let mut mppi = Mppi::new(di, &scene, MppiSettings::double_integrator(1.0)).unwrap();
    let x0 = scene.start_state::<6>();
    let first = mppi.nominal_cost(&x0);
    let mut costs = vec![first];
    let mut weighted = Vec::new();
    for i in 0..12 {
        let st = mppi.iterate(&x0, seed_of(3, 0, i));
        assert_eq!(st.nominal_cost_before, *costs.last().unwrap());
        assert!(st.effective_samples >= 1.0 - 1e-9 && st.effective_samples <= 512.0 + 1e-9);
        assert!(st.min_cost <= st.weighted_cost + 1e-9);
        costs.push(st.nominal_cost);
        weighted.push(st.weighted_cost);
    }
    eprintln!("nominal costs {costs:?}\nweighted costs {weighted:?}");
    // The update is an average, not a descent step, so single iterations may give back a
    // little; the trend over blocks of four iterations must go down, and no single rise
    // may exceed 1%.
    let block = |v: &[f64], b: usize| v[b * 4..b * 4 + 4].iter().sum::<f64>() / 4.0;
    for b in 0..2 {
        assert!(block(&costs[1..], b + 1) < block(&costs[1..], b), "nominal cost trend: {costs:?}");
        assert!(block(&weighted, b + 1) < block(&weighted, b), "weighted cost trend: {weighted:?}");
    }
    for w in costs.windows(2) {
        assert!(w[1] <= w[0] * 1.01, "the nominal cost rose by more than 1%: {costs:?}");
    }
    assert!(costs[12] < 0.8 * costs[0], "{costs:?}");
}

#[test]
fn same_seed_same_controls_on_one_and_two_threads() {
    let scene = car_scene();
    let car = car_of(&scene);
    let mut settings = MppiSettings::car(1.0);
    settings.iterations = 2;
    settings.seed = 17;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| closed_loop(&car, &scene, settings.clone(), 6).controls)
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.len(), 6);
    assert_eq!(one, two, "controls differ between 1 and 2 threads");
    settings.seed = 18;
    let other = closed_loop(&car, &scene, settings, 6).controls;
    assert_ne!(one, other, "the seed changes nothing");
}

#[test]
fn the_car_reaches_the_goal_without_colliding() {
    let scene = car_scene();
    let run = closed_loop(&car_of(&scene), &scene, MppiSettings::car(scene.control_duration), 40);
    eprintln!("car: reached the goal after {:?} steps", run.reached);
    assert_eq!(run.collided, None, "collided at step {:?}", run.collided);
    assert!(run.reached.is_some(), "not at the goal after 40 steps: {:?}", run.states.last());
}

#[test]
fn the_car_threads_the_gap_between_the_walls_without_colliding() {
    // Started under the 1 m gap of car_two_routes (x ∈ [2.6, 3.6]), facing north: the
    // rollouts pass within a few centimetres of the wall ends (0.03–0.27 m over seeds
    // 0–5 in release runs).
    let mut scene = shipped("car_two_routes");
    scene.start = vec![3.1, -1.5, std::f64::consts::FRAC_PI_2];
    let run = closed_loop(&car_of(&scene), &scene, MppiSettings::car(scene.control_duration), 40);
    assert_eq!(run.collided, None, "collided at step {:?}", run.collided);
    assert!(run.reached.is_some(), "not at the goal after 40 steps: {:?}", run.states.last());
    assert!(run.states.iter().any(|x| x[1] > 0.2) && run.states[0][1] < -0.2, "did not cross the walls");
}

#[test]
fn the_double_integrator_reaches_the_goal_without_colliding() {
    let scene = di_scene();
    let run = closed_loop(&di_of(&scene), &scene, MppiSettings::double_integrator(scene.control_duration), 40);
    eprintln!("double integrator: reached the goal after {:?} steps", run.reached);
    assert_eq!(run.collided, None, "collided at step {:?}", run.collided);
    assert!(run.reached.is_some(), "not at the goal after 40 steps: {:?}", run.states.last());
}

#[test]
fn the_double_integrator_gets_over_the_central_box_from_the_shipped_start() {
    // di_boxes as shipped: the straight line to the goal runs through the 1.8 m box.
    let scene = shipped("di_boxes");
    let run = closed_loop(&di_of(&scene), &scene, MppiSettings::double_integrator(scene.control_duration), 40);
    assert_eq!(run.collided, None, "collided at step {:?}", run.collided);
    assert!(run.reached.is_some(), "not at the goal after 40 steps: {:?}", run.states.last());
}

#[test]
fn a_deadline_stops_between_iterations_but_one_always_runs() {
    let scene = di_scene();
    let mut settings = MppiSettings::double_integrator(1.0);
    settings.iterations = 300;
    let mut mppi = Mppi::new(di_of(&scene), &scene, settings).unwrap();
    let x0 = scene.start_state::<6>();
    let past = std::time::Instant::now();
    let step = mppi.control(&x0, 0, Some(past));
    assert_eq!((step.iterations, step.deadline_hit), (1, true));
    // 300 iterations take about a second; a 30 ms deadline must stop them (the bound after it
    // is loose: the machine is shared).
    let soon = std::time::Instant::now() + std::time::Duration::from_millis(30);
    let step = mppi.control(&x0, 1, Some(soon));
    assert!(step.deadline_hit && step.iterations >= 1 && step.iterations < 300, "{step:?}");
    assert!(std::time::Instant::now() < soon + std::time::Duration::from_millis(200), "overran the deadline");
    let step = mppi.control(&x0, 2, Some(std::time::Instant::now() + std::time::Duration::from_secs(60)));
    assert_eq!((step.iterations, step.deadline_hit), (300, false));
}

#[test]
fn a_stop_request_ends_a_long_call_after_the_iteration_in_flight() {
    let scene = di_scene();
    let mut settings = MppiSettings::double_integrator(1.0);
    settings.iterations = MAX_ITERATIONS;
    let mut mppi = Mppi::new(di_of(&scene), &scene, settings).unwrap();
    let x0 = scene.start_state::<6>();
    let stop = std::sync::atomic::AtomicBool::new(true);
    let step = mppi.control_until(&x0, 0, None, &stop);
    assert_eq!((step.iterations, step.stopped, step.deadline_hit), (1, true, false));
    stop.store(false, std::sync::atomic::Ordering::Relaxed);
    let step = std::thread::scope(|s| {
        let h = s.spawn(|| mppi.control_until(&x0, 1, None, &stop));
        std::thread::sleep(std::time::Duration::from_millis(50));
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        h.join().unwrap()
    });
    assert!(step.stopped && step.iterations < MAX_ITERATIONS, "{step:?}");
}

#[test]
fn iteration_counts_that_cannot_fit_a_call_are_refused() {
    let mut settings = MppiSettings::double_integrator(1.0);
    settings.iterations = 1_000_000_000_000;
    let e = settings.validate().unwrap_err();
    assert_eq!(e.field, "iterations");
    settings.iterations = MAX_ITERATIONS;
    settings.samples = MAX_SAMPLES;
    settings.horizon = 16;
    let e = settings.validate().unwrap_err();
    assert!(e.field == "iterations" && e.reason.contains("rollout steps per call"), "{e:?}");
}

#[test]
fn a_non_finite_state_leaves_the_sequence_and_gives_a_bounded_control() {
    let scene = car_scene();
    let car = car_of(&scene);
    let mut mppi = Mppi::new(car.clone(), &scene, MppiSettings::car(1.0)).unwrap();
    let x0 = scene.start_state::<3>();
    mppi.control(&x0, 0, None);
    let before = mppi.nominal().to_vec();
    let st = mppi.iterate(&State::<3>::new(f64::NAN, 0.0, 0.0), 1);
    assert!(st.weighted_cost.is_nan() && st.effective_samples == 0.0);
    assert_eq!(mppi.nominal(), &before[..]);
    let step = mppi.control(&State::<3>::new(0.0, f64::INFINITY, 0.0), 2, None);
    assert!(step.control.iter().all(|v| v.is_finite()));
    assert_eq!(step.control, car.clamp_control(&before[0]));
}

#[test]
fn the_sequence_shifts_and_can_be_set() {
    let scene = car_scene();
    let car = car_of(&scene);
    let mut settings = MppiSettings::car(1.0);
    settings.horizon = 3;
    let mut mppi = Mppi::new(car, &scene, settings).unwrap();
    assert_eq!(mppi.nominal(), &[Control::<2>::zeros(); 3]);
    let (a, b) = (Control::<2>::new(0.5, 0.1), Control::<2>::new(2.0, -0.1));
    mppi.set_nominal(&[a, b]);
    let b_clamped = Control::<2>::new(0.95, -0.1);
    assert_eq!(mppi.nominal(), &[a, b_clamped, b_clamped]);
    mppi.shift();
    assert_eq!(mppi.nominal(), &[b_clamped, b_clamped, b_clamped]);
    mppi.reset();
    assert_eq!(mppi.nominal_trajectory(&scene.start_state::<3>()).len(), 4);
}

#[test]
fn reference_settings_are_the_papers() {
    let c = MppiSettings::car(1.0);
    assert_eq!(
        (c.horizon, c.samples, c.lambda, c.sigma.clone(), c.dt, c.iterations),
        (15, 512, 2.0, vec![0.23, 0.12], 1.0, 1)
    );
    let d = MppiSettings::double_integrator(1.0);
    assert_eq!((d.horizon, d.samples, d.lambda, d.sigma.clone()), (5, 512, 2.0, vec![0.18; 3]));
    assert_eq!(MppiSettings::for_system("kinematic_car", 1.0), Some(c.clone()));
    let p = MppiSettings::pushing(1.0);
    assert_eq!((p.horizon, p.samples, p.lambda, p.sigma.len()), (2, 2048, 0.5, 3));
    assert_eq!(MppiSettings::for_system("pushing", 1.0), Some(p.clone()));
    assert_eq!(MppiSettings::for_system("unicycle", 1.0), None);
    assert_eq!(p.validate(), Ok(()));
    assert_eq!(c.validate(), Ok(()));
    assert_eq!(d.validate(), Ok(()));
}

#[test]
fn bad_settings_are_refused_with_the_field_and_the_reason() {
    let field = |edit: fn(&mut MppiSettings)| {
        let mut s = MppiSettings::car(1.0);
        edit(&mut s);
        s.validate().unwrap_err()
    };
    assert_eq!(field(|s| s.horizon = 0).field, "horizon");
    assert_eq!(field(|s| s.horizon = MAX_HORIZON + 1).field, "horizon");
    assert_eq!(field(|s| s.samples = 1).field, "samples");
    assert_eq!(field(|s| s.samples = MAX_SAMPLES + 1).field, "samples");
    let e = field(|s| {
        s.samples = 1 << 18;
        s.horizon = 100;
    });
    assert!(e.field == "samples" && e.reason.contains("perturbations per iteration"), "{e}");
    assert_eq!(field(|s| s.lambda = 0.0).field, "lambda");
    assert_eq!(field(|s| s.lambda = f64::NAN).field, "lambda");
    assert_eq!(field(|s| s.sigma.clear()).field, "sigma");
    assert_eq!(field(|s| s.sigma[1] = -0.1).field, "sigma[1]");
    assert_eq!(field(|s| s.dt = f64::INFINITY).field, "dt");
    assert_eq!(field(|s| s.iterations = 0).field, "iterations");
    assert_eq!(field(|s| s.discrete = vec![true]).field, "discrete");
    assert_eq!(field(|s| s.control_cost = -1.0).field, "control_cost");
    assert_eq!(field(|s| s.cost.bounds = f64::NAN).field, "cost.bounds");
    assert_eq!(field(|s| s.cost.clearance_softness = 0.0).field, "cost.clearance_softness");
    assert_eq!(
        field(|s| {
            s.cost.goal = 0.0;
            s.cost.terminal = 0.0
        })
        .field,
        "cost.terminal"
    );
    let e = field(|s| s.sigma[0] = 0.0);
    assert!(e.reason.contains("> 0"), "{e}");
    assert_eq!(e.to_string(), format!("MPPI setting `sigma[0]`: {}", e.reason));

    // Against the system and the scene.
    let scene = car_scene();
    let e = Mppi::new(car_of(&scene), &scene, MppiSettings::double_integrator(1.0)).unwrap_err();
    assert_eq!(e.field, "sigma");
    assert!(e.reason.contains("kinematic_car") && e.reason.contains("2 controls"), "{e}");
    let e = Mppi::new(di_of(&di_scene()), &scene, MppiSettings::double_integrator(1.0)).unwrap_err();
    assert_eq!(e.field, "scene.goal");
}

#[test]
fn settings_read_from_toml_like_data_with_defaults() {
    // serde: iterations, seed and control_cost may be left out; unknown fields are refused.
    let json = r#"{"horizon": 5, "samples": 64, "lambda": 2.0, "sigma": [0.18, 0.18, 0.18], "dt": 1.0,
        "cost": {"goal": 6.0, "terminal": 40.0, "collision": 1000.0, "bounds": 250.0, "clearance": 60.0,
                 "clearance_margin": 0.1, "clearance_softness": 0.08}}"#;
    let s: MppiSettings = serde_json::from_str(json).unwrap();
    assert_eq!((s.iterations, s.seed, s.control_cost), (1, 0, 1.0));
    assert_eq!(s.validate(), Ok(()));
    assert_eq!(s.cost.goal_shape, GoalShape::Distance);
    let squared: MppiSettings =
        serde_json::from_str(&json.replace("\"goal\":", "\"goal_shape\": \"squared\", \"goal\":")).unwrap();
    assert_eq!(squared.cost.goal_shape, GoalShape::Squared);
    let bad = json.replace("\"dt\"", "\"step\"");
    let e = serde_json::from_str::<MppiSettings>(&bad).unwrap_err().to_string();
    assert!(e.contains("unknown field `step`"), "{e}");
}

/// `push_table` as shipped: the box at (−0.6, −0.6, 0), the goal (0.45, −0.6, π/2) 1.05 m
/// away beyond the stand at (−0.05, −0.6), which lies on the straight line.
#[test]
fn mppi_pushes_the_box_towards_the_goal_and_changes_face() {
    let scene = shipped("push_table");
    let p = push_of(&scene);
    let settings = MppiSettings::pushing(scene.control_duration);
    let cost = SceneCost::<3>::new(&scene, settings.cost).unwrap();
    let steps = 6;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| closed_loop(&p, &scene, settings.clone(), steps))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.controls, two.controls, "controls differ between 1 and 2 threads");
    assert_eq!(one.collided, None, "collided at step {:?}", one.collided);
    let d: Vec<f64> = one.states.iter().map(|x| cost.goal_distance(&p, x)).collect();
    eprintln!("goal distances {d:?}\ncontrols {:?}", one.controls);
    assert_eq!(d.len(), steps + 1);
    // Released at rest (face 0 pushes towards −x, away from the goal), MPPI finds the
    // faces that push the box towards the goal and turn it: at least a third of the way
    // in six pushes (1.84 → 0.90 in release runs), never moving away by more than a
    // little on one push.
    assert!(d[steps] < 0.67 * d[0], "{d:?}");
    for w in d.windows(2) {
        assert!(w[1] < w[0] + 0.02, "{d:?}");
    }
    let mut faces: Vec<f64> = one.controls.iter().map(|u| u[0]).collect();
    assert!(faces.iter().all(|f| aura_model::pushing::FACES.contains(f)), "{faces:?}");
    faces.dedup();
    assert!(faces.len() >= 2, "the face never changed: {faces:?}");
}
