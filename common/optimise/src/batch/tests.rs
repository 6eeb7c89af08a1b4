use super::*;
use crate::loss::{CarLoss, SquaredEuclidean};
use crate::settings::AdamSettings;
use aura_model::{rng, DoubleIntegrator, KinematicCar};
use rand::Rng;

pub(crate) fn car() -> KinematicCar {
    KinematicCar {
        wheelbase: 0.2965,
        speed: [-0.2, 0.95],
        steering: [-0.3, 0.3],
        position_weight: 1.0,
        angle_weight: 0.5,
    }
}

pub(crate) fn di() -> DoubleIntegrator {
    DoubleIntegrator { velocity: [-0.5, 0.5], acceleration: [-0.2, 0.2], position_weight: 1.0, velocity_weight: 1.0 }
}

pub(crate) fn settings(samples: usize, sigma: Vec<f64>, iterations: usize) -> OptimiserSettings {
    OptimiserSettings { samples, sigma, iterations, adam: AdamSettings::default(), control_duration: 1.0 }
}

/// A random car task: a start, a nominal control and the child it reaches.
fn car_task(r: &mut rng::Rng) -> (State<3>, Child<3, 2>) {
    let c = car();
    let x = c.sample_state(r, &[-2.0, -2.0, 0.0], &[2.0, 2.0, 0.0]);
    let u = Control::<2>::new(r.random_range(0.2..0.9), r.random_range(-0.25..0.25));
    (x, Child { state: c.propagate(&x, &u, 1.0), control: u })
}

#[test]
fn row_gradient_matches_finite_differences_of_the_loss() {
    let (c, d) = (car(), di());
    let mut r = rng::stream(11, 0);
    for _ in 0..200 {
        let (x, ch) = car_task(&mut r);
        let start = x + State::<3>::new(0.03, -0.02, 0.1);
        let u = c.sample_control(&mut r);
        let (l, g) = row_gradient(&c, &CarLoss::default(), &start, &u, &ch.state, 1.0);
        let f = |u: Control<2>| CarLoss::default().value(&c.propagate(&start, &u, 1.0), &ch.state);
        assert!((l - f(u)).abs() < 1e-14);
        let h = 1e-6;
        for k in 0..2 {
            let (mut up, mut um) = (u, u);
            up[k] += h;
            um[k] -= h;
            let num = (f(up) - f(um)) / (2.0 * h);
            assert!((g[k] - num).abs() < 1e-5 * (1.0 + num.abs()), "component {k}: {} vs {num}", g[k]);
        }

        let x6 = d.sample_state(&mut r, &[-2.0; 3], &[2.0; 3]);
        let t6 = d.sample_state(&mut r, &[-2.0; 3], &[2.0; 3]);
        let u3 = d.sample_control(&mut r);
        let (_, g) = row_gradient(&d, &SquaredEuclidean, &x6, &u3, &t6, 1.0);
        let f = |u: Control<3>| SquaredEuclidean.value(&d.propagate(&x6, &u, 1.0), &t6);
        for k in 0..3 {
            let (mut up, mut um) = (u3, u3);
            up[k] += h;
            um[k] -= h;
            let num = (f(up) - f(um)) / (2.0 * h);
            assert!((g[k] - num).abs() < 1e-6 * (1.0 + num.abs()));
        }
    }
}

#[test]
fn adam_steps_reduce_the_loss_on_random_rows() {
    let mut r = rng::stream(12, 0);
    let mut improved = 0;
    let trials = 40;
    // A step size on the scale of the corrections needed (lr 0.05 overshoots them at first).
    let mut s = settings(50, vec![0.01, 0.01, 0.05], 15);
    s.adam.learning_rate = 0.005;
    let opt = RecoveryOptimiser::new(car(), CarLoss::default(), s.clone()).unwrap();
    let none = RecoveryOptimiser::new(car(), CarLoss::default(), OptimiserSettings { iterations: 0, ..s }).unwrap();
    for t in 0..trials {
        let (x, ch) = car_task(&mut r);
        let a = opt.optimise(&x, &[ch], t, None).unwrap();
        let b = none.optimise(&x, &[ch], t, None).unwrap();
        assert_eq!(a.samples, b.samples);
        assert_eq!((a.iterations, b.iterations), (15, 0));
        for (ea, eb) in a.errors.iter().zip(&b.errors) {
            assert!(ea <= eb, "the best iterate is never worse than the start");
            if *eb == 0.0 {
                continue;
            }
            if *ea < 0.5 * eb {
                improved += 1;
            }
        }
        // Row 0 starts on the prediction, from which the nominal control is exact.
        assert!(b.errors[0] < 1e-20);
    }
    assert!(improved > trials * 49 * 9 / 10, "only {improved} rows improved");
}

#[test]
fn a_perturbed_car_recovers_where_the_nominal_control_does_not() {
    let c = car();
    let x = State::<3>::new(0.5, -1.0, 0.4);
    let u = Control::<2>::new(0.6, 0.1);
    let ch = Child { state: c.propagate(&x, &u, 1.0), control: u };
    // Set back 0.05 s along its own arc: reachable exactly by driving 5% faster.
    let start = c.propagate(&x, &u, -0.05);
    let opt = RecoveryOptimiser::new(c.clone(), CarLoss::default(), settings(1, vec![0.0; 3], 60)).unwrap();
    let res = opt.optimise_samples(vec![start], &[ch], None).unwrap();
    let loss = CarLoss::default();
    let nominal = loss.distance(&c.propagate(&start, &u, 1.0), &ch.state);
    let recovered = loss.distance(&c.propagate(&start, &res.controls[0], 1.0), &ch.state);
    assert!(nominal > 0.03, "{nominal}");
    assert!(recovered < 0.003, "recovered to {recovered}, nominal {nominal}");
    assert!((res.errors[0].sqrt() - recovered).abs() < 1e-12);
}

#[test]
fn a_perturbed_double_integrator_recovers_where_the_nominal_control_does_not() {
    let d = di();
    let x = State::<6>::from_column_slice(&[0.0, 1.0, 0.5, 0.1, -0.2, 0.0]);
    let u = Control::<3>::new(0.1, 0.05, -0.1);
    let ch = Child { state: d.propagate(&x, &u, 1.0), control: u };
    // A velocity error w with position error −w/2 is exactly recoverable by a −w change.
    let w = nalgebra::Vector3::new(0.02, -0.03, 0.01);
    let mut start = x;
    for i in 0..3 {
        start[i] -= 0.5 * w[i];
        start[i + 3] += w[i];
    }
    let opt = RecoveryOptimiser::new(d.clone(), SquaredEuclidean, settings(1, vec![0.0; 6], 60)).unwrap();
    let res = opt.optimise_samples(vec![start], &[ch], None).unwrap();
    let nominal = (d.propagate(&start, &u, 1.0) - ch.state).norm();
    let recovered = (d.propagate(&start, &res.controls[0], 1.0) - ch.state).norm();
    assert!(nominal > 0.03, "{nominal}");
    assert!(recovered < 0.003, "recovered to {recovered}, nominal {nominal}");
}

#[test]
fn rows_pair_every_sample_with_every_child() {
    let c = car();
    let x = State::<3>::new(0.0, 0.0, 0.0);
    let kids: Vec<Child<3, 2>> =
        [Control::<2>::new(0.5, 0.2), Control::<2>::new(0.8, -0.2), Control::<2>::new(-0.1, 0.0)]
            .iter()
            .map(|u| Child { state: c.propagate(&x, u, 1.0), control: *u })
            .collect();
    let opt = RecoveryOptimiser::new(c, CarLoss::default(), settings(7, vec![0.01, 0.01, 0.02], 5)).unwrap();
    let res = opt.optimise(&x, &kids, 3, None).unwrap();
    assert_eq!((res.samples.len(), res.controls.len(), res.errors.len()), (7, 21, 21));
    assert_eq!(res.row(2, 1), 7);
    assert_eq!(res.for_child(1).map(|(r, _)| r).collect::<Vec<_>>(), vec![1, 4, 7, 10, 13, 16, 19]);
    // Row 0 of each child starts on the prediction with that child's own control: exact.
    for j in 0..3 {
        assert!(res.errors[res.row(0, j)] < 1e-20);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let mut r = rng::stream(13, 0);
    let (x, ch) = car_task(&mut r);
    let (_, ch2) = car_task(&mut r);
    let opt =
        RecoveryOptimiser::new(car(), CarLoss::default(), settings(1500, vec![0.0025, 0.0025, 0.025], 8)).unwrap();
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        pool.install(|| opt.optimise(&x, &[ch, ch2], 42, None).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

#[test]
fn a_passed_deadline_stops_after_one_step_and_still_scores_rows() {
    let mut r = rng::stream(14, 0);
    let (x, ch) = car_task(&mut r);
    let opt = RecoveryOptimiser::new(car(), CarLoss::default(), settings(300, vec![0.01, 0.01, 0.05], 1000)).unwrap();
    let res = opt.optimise(&x, &[ch], 1, Some(Instant::now())).unwrap();
    assert_eq!(res.iterations, 1);
    assert!(res.errors.iter().all(|e| e.is_finite()));
}

#[test]
fn bad_settings_and_inputs_are_refused_with_a_reason() {
    let s = |f: &dyn Fn(&mut OptimiserSettings)| {
        let mut s = settings(10, vec![0.1, 0.1, 0.1], 5);
        f(&mut s);
        RecoveryOptimiser::new(car(), CarLoss::default(), s).map(|_| ()).unwrap_err()
    };
    assert_eq!(s(&|s| s.samples = 0), OptimiseError::NoSamples);
    assert_eq!(s(&|s| s.sigma[1] = -0.1), OptimiseError::BadSigma { index: 1, value: -0.1 });
    assert_eq!(s(&|s| s.sigma = vec![0.1; 6]), OptimiseError::SigmaDimension { expected: 3, got: 6 });
    assert_eq!(s(&|s| s.adam.learning_rate = 0.0), OptimiseError::BadLearningRate(0.0));
    assert!(matches!(s(&|s| s.adam.learning_rate = f64::NAN), OptimiseError::BadLearningRate(_)));
    assert!(matches!(s(&|s| s.adam.beta2 = 1.0), OptimiseError::BadBeta { name: "beta2", .. }));
    assert!(matches!(s(&|s| s.control_duration = -1.0), OptimiseError::BadDuration(_)));
    let msg = s(&|s| s.sigma[2] = f64::NAN).to_string();
    assert!(msg.contains("sigma[2]") && msg.contains(">= 0"), "{msg}");
    assert!(s(&|s| s.samples = 0).to_string().contains("at least 1"));

    let opt = RecoveryOptimiser::new(car(), CarLoss::default(), settings(10, vec![0.1; 3], 5)).unwrap();
    let ch = Child { state: State::<3>::zeros(), control: Control::<2>::new(0.5, 0.0) };
    let nan = State::<3>::new(0.0, f64::NAN, 0.0);
    let e = opt.optimise(&nan, &[ch], 0, None).unwrap_err();
    assert_eq!(e.to_string(), "the predicted state has a non-finite component 1 = NaN");
    assert_eq!(opt.optimise(&State::<3>::zeros(), &[], 0, None).unwrap_err(), OptimiseError::NoChildren);
    let bad_child = Child { state: nan, ..ch };
    assert!(opt.optimise(&State::<3>::zeros(), &[bad_child], 0, None).unwrap_err().to_string().contains("child 0"));
}

/// The learned pushing model (config/models/pushing/mlp.json): descent moves only the
/// side and the distance, within the reference's ±0.08 and ±0.01 m, and lands closer.
#[test]
fn pushing_descent_keeps_the_face_and_stays_in_its_trust_region() {
    use aura_model::Pushing;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models/pushing/mlp.json");
    let p = Pushing::new(std::sync::Arc::new(aura_learned::Mlp::load(&path).unwrap()), 1.0);
    let x = State::<3>::new(-0.2, -0.6, 0.3);
    // The child a push reaches from x; the optimiser starts from a perturbed guess.
    let target = Control::<3>::new(0.25, 0.15, 0.09);
    let child = Child { state: p.propagate(&x, &target, 1.0), control: Control::<3>::new(0.25, 0.05, 0.1) };
    let o = RecoveryOptimiser::new(p.clone(), CarLoss::default(), settings(1, vec![0.0; 3], 100)).unwrap();
    let c = o.optimise_samples(vec![x], &[child], None).unwrap();
    let u = c.controls[0];
    assert_eq!(u[0], 0.25, "the face is held");
    assert!((u[1] - 0.05).abs() <= 0.08 + 1e-12 && (u[2] - 0.1).abs() <= 0.01 + 1e-12, "{u}");
    let before = CarLoss::default().value(&p.propagate(&x, &child.control, 1.0), &child.state);
    assert!(c.errors[0] < 0.5 * before, "loss {before} → {}", c.errors[0]);
}
