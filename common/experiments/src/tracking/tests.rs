use super::*;
use aura_model::SystemSpec;
use aura_optimise::CarLoss;
use std::path::Path;

fn scene(name: &str) -> Scene {
    Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenes").join(name)).unwrap()
}

fn small(scene: Scene, out: PathBuf) -> TrackingConfig {
    TrackingConfig { trials: 3, steps: 4, samples: 40, iterations: 5, ..TrackingConfig::paper(scene, 3, 7, out) }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aura-tracking-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn same_seed_gives_byte_identical_files_whatever_the_thread_count() {
    for file in ["car_two_routes.toml", "di_boxes.toml"] {
        let (a, b) = (tmp(&format!("{file}-a")), tmp(&format!("{file}-b")));
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let sa = one.install(|| run(&small(scene(file), a.clone()), &|| ())).unwrap();
        let sb = two.install(|| run(&small(scene(file), b.clone()), &|| ())).unwrap();
        assert_eq!(sa, sb);
        // The harness's row schema, one row per method, with the same means.
        let methods: Vec<&str> = sa.rows.iter().map(|r| r.strategy.as_str()).collect();
        assert_eq!(methods, ["aura", "open-loop"]);
        assert_eq!(sa.rows[0].mean_tracking_error, Some(sa.aura_mean_error));
        assert_eq!(sa.rows[1].mean_tracking_error, Some(sa.open_loop_mean_error));
        assert_eq!(sa.rows[0].system, sa.system);
        for f in ["steps.csv", "trials.csv", "summary.json", "summary.md", "error_per_step.svg"] {
            let (x, y) = (std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap());
            assert!(x == y, "{file}: {f} differs between runs");
        }
        let csv = std::fs::read_to_string(a.join("steps.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 3 * 4);
        // A different seed gives a different experiment.
        let c = tmp(&format!("{file}-c"));
        let cfg = TrackingConfig { seed: 8, ..small(scene(file), c.clone()) };
        run(&cfg, &|| ()).unwrap();
        assert_ne!(std::fs::read(c.join("steps.csv")).unwrap(), csv.as_bytes());
        for d in [a, b, c] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[test]
fn references_are_valid_and_errors_start_from_an_exact_first_step() {
    let dir = tmp("valid");
    let sc = scene("car_two_routes.toml");
    let SystemSpec::KinematicCar(car) = &sc.system else { panic!() };
    let cfg = small(sc.clone(), dir.clone());
    let opt = RecoveryOptimiser::new(
        car.clone(),
        CarLoss::default(),
        OptimiserSettings::paper(sc.noise_sigma.clone(), sc.control_duration),
    )
    .unwrap();
    let t = trial::run_trial(&opt, &opt, &sc, &Environment::Gaussian, cfg.steps, cfg.seed, 0).unwrap();
    assert_eq!((t.reference.len(), t.nominal.len(), t.aura.len()), (5, 4, 4));
    for k in 0..4 {
        assert!(aura_optimise::edge_valid(car, &sc.world, &t.reference[k], &t.nominal[k], 1.0, sc.collision_step));
        let next = car.propagate(&t.reference[k], &t.nominal[k], 1.0);
        assert!((next - t.reference[k + 1]).norm() < 1e-12);
    }
    // Step 1 is the nominal control for both methods, so both see the same first error.
    assert_eq!(t.aura_error[0], t.open_loop_error[0]);
    assert_eq!(t.aura_controls[0], t.nominal[0]);
}

#[test]
fn aura_reduces_the_tracking_error_of_every_system() {
    for file in ["car_two_routes.toml", "di_boxes.toml", "push_table.toml"] {
        let dir = tmp(&format!("{file}-reduce"));
        let mut cfg = TrackingConfig {
            trials: 12,
            steps: 6,
            samples: 100,
            iterations: 25,
            ..TrackingConfig::paper(scene(file), 12, 3, dir.clone())
        };
        cfg.adam.learning_rate = 0.005;
        let s = run(&cfg, &|| ()).unwrap();
        assert!(s.reduction_percent > 20.0, "{file}: reduction {}%", s.reduction_percent);
        assert!(s.optimised_fraction > 0.5, "{file}: {}", s.optimised_fraction);
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[test]
fn bad_settings_are_refused() {
    let dir = tmp("bad");
    let e = run(&TrackingConfig { samples: 0, ..small(scene("di_boxes.toml"), dir.clone()) }, &|| ()).unwrap_err();
    assert!(e.to_string().contains("samples (b) must be at least 1"), "{e}");
    let e = run(&TrackingConfig { steps: 1, ..small(scene("di_boxes.toml"), dir.clone()) }, &|| ()).unwrap_err();
    assert!(e.to_string().contains("two steps"), "{e}");
    let mut cfg = small(scene("car_two_routes.toml"), dir);
    cfg.adam.learning_rate = -1.0;
    assert!(run(&cfg, &|| ()).unwrap_err().to_string().contains("learning rate = -1"));
}
