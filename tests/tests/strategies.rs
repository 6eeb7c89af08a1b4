//! The strategies a scenario line chooses: AURA, its two ablations, open loop and the
//! restart baseline. Each reaches the goal on an easy (noise-free) scenario and does only
//! what it is: open loop and restart never replan per cycle, the ablations leave out their
//! module; the restart baseline plans afresh when, and only when, a cycle's tracking error
//! crosses its threshold.
use aura_model::{Scene, State, System, SystemVisitor};
use aura_tests::*;
use std::time::Duration;

/// The cycles in which `module` did work (cycles.csv), with the work done (iterations,
/// steps: 0 for the optimiser's empty answer to a target that is not for it).
fn work(cycles_csv: &str, module: &str) -> Vec<(u64, u64)> {
    let (header, rows) = csv_table(cycles_csv);
    let col = |n: &str| column_index(&header, n);
    let (c, m, w, d) = (col("cycle"), col("module"), col("what"), col("done"));
    let mut out: Vec<(u64, u64)> = rows
        .iter()
        .filter(|f| f[m] == module && f[w] == "work")
        .map(|f| (f[c].parse().unwrap(), f[d].parse().unwrap()))
        .collect();
    out.dedup();
    out
}

fn work_cycles(cycles_csv: &str, module: &str) -> Vec<u64> {
    work(cycles_csv, module).into_iter().map(|w| w.0).collect()
}

/// No Adam step was taken in the whole run.
fn optimiser_idle(cycles_csv: &str) -> bool {
    work(cycles_csv, "optimiser").iter().all(|w| w.1 == 0)
}

fn launch(tag: &str, edits: &[(&str, &str)]) -> Run {
    let tmp = Scratch::new(tag);
    let path = scenario("car_two_routes.toml", edits, &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(180));
    assert_eq!(status.code(), Some(0), "{tag}: {}", run.stderr());
    std::mem::forget(tmp); // the run's files are read below; the OS cleans /tmp
    run
}

const NOISE_FREE: (&str, &str) = ("noise_scale =", "noise_scale = 0.0");

#[test]
fn open_loop_executes_the_first_plan_and_never_replans() {
    let run = launch("open-loop", &[NOISE_FREE, ("planner =", "planner = \"sst\"\nstrategy = \"open-loop\"")]);
    let t = run.file("trajectory.csv");
    assert!(trajectory_rows(&t).iter().all(|r| r.source == aura_bus::SOURCE_PLANNER), "only the plan's controls");
    assert!(run.file("summary.json").contains("\"strategy\": \"open-loop\""), "the summary names the strategy");
    let c = run.file("cycles.csv");
    assert_eq!(work_cycles(&c, "replanner"), vec![0], "the offline plan only");
    assert!(optimiser_idle(&c));
}

#[test]
fn replan_only_replans_every_cycle_without_recovery_controls() {
    let run = launch("replan-only", &[NOISE_FREE, ("planner =", "planner = \"sst\"\nstrategy = \"replan-only\"")]);
    let t = run.file("trajectory.csv");
    let n = trajectory_rows(&t).len() as u64;
    let recovery = [aura_bus::SOURCE_OPTIMISED, aura_bus::SOURCE_REPAIR, aura_bus::SOURCE_APPROACH];
    assert!(trajectory_rows(&t).iter().all(|r| !recovery.contains(&r.source)), "no recovery control");
    let c = run.file("cycles.csv");
    assert_eq!(work_cycles(&c, "replanner"), (0..=n).collect::<Vec<_>>(), "a plan set every cycle");
    assert!(optimiser_idle(&c));
}

/// Under plant noise, where AURA would approach the goal or repair, the ablation asks for
/// a restart plan: over several seeds of both systems, every executed control is the
/// planner's or a hold (seed 4 of the car once executed a final approach as "optimised").
#[test]
fn replan_only_under_noise_executes_only_the_planners_controls_and_holds() {
    let allowed = [aura_bus::SOURCE_PLANNER, aura_bus::SOURCE_HOLD];
    let mut cycles = 0;
    for (scene, seeds) in [("car_two_routes.toml", 1..=6), ("di_boxes.toml", 1..=3)] {
        for seed in seeds {
            let tmp = Scratch::new(&format!("replan-only-noise-{seed}"));
            let (seed_line, strategy) = (format!("seed = {seed}"), "planner = \"sst\"\nstrategy = \"replan-only\"");
            let path = scenario(scene, &[("seed =", &seed_line), ("planner =", strategy)], &tmp.0);
            let mut run = Run::start(&path, &tmp.0.join("run"));
            let status = run.wait(Duration::from_secs(180));
            assert!(matches!(status.code(), Some(0 | 3)), "{scene} seed {seed}: {status} {}", run.stderr());
            let rows = trajectory_rows(&run.file("trajectory.csv"));
            let other: Vec<(usize, u32)> = rows
                .iter()
                .enumerate()
                .filter(|(_, r)| !allowed.contains(&r.source))
                .map(|(k, r)| (k + 1, r.source))
                .collect();
            assert!(other.is_empty(), "{scene} seed {seed}: (cycle, source) not the planner's or a hold: {other:?}");
            cycles += rows.len();
        }
    }
    assert!(cycles > 200, "the runs executed {cycles} cycles");
}

#[test]
fn optimise_only_steers_along_the_first_plan_without_replanning() {
    let run = launch("optimise-only", &[NOISE_FREE, ("planner =", "planner = \"sst\"\nstrategy = \"optimise-only\"")]);
    let c = run.file("cycles.csv");
    assert_eq!(work_cycles(&c, "replanner"), vec![0], "the offline plan only");
    assert!(!optimiser_idle(&c), "the optimiser works");
}

/// The scene metric between two rows' states.
struct Metric(Vec<f64>, Vec<f64>);
impl SystemVisitor for Metric {
    type Output = f64;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, _: &Scene) -> f64 {
        s.distance(&State::<NX>::from_column_slice(&self.0), &State::<NX>::from_column_slice(&self.1))
    }
}

#[test]
fn restart_plans_afresh_when_and_only_when_the_tracking_error_crosses_the_threshold() {
    let threshold = 0.02;
    let run = launch(
        "restart",
        &[("planner =", &format!("planner = \"sst\"\nstrategy = \"restart\"\ntracking_threshold = {threshold}"))],
    );
    let scene = Scene::load(repo().join("config/scenes/car_two_routes.toml")).unwrap();
    let r = trajectory_rows(&run.file("trajectory.csv"));
    let mut crossings = 0;
    for k in 0..r.len() - 1 {
        if r[k].source == aura_bus::SOURCE_HOLD {
            continue; // a blocking plan's own cycle: its error is not a step's
        }
        let error = scene.visit(Metric(r[k].observed.clone(), r[k].nominal.clone()));
        let next_is_a_plan = r[k + 1].source == aura_bus::SOURCE_HOLD;
        assert_eq!(next_is_a_plan, error > threshold, "cycle {}: tracking error {error}", k + 1);
        crossings += (error > threshold) as u32;
    }
    assert!(crossings > 0, "plant noise crossed the threshold at least once");
    assert!(optimiser_idle(&run.file("cycles.csv")));
}

#[test]
fn the_restart_strategy_without_a_threshold_is_refused() {
    let tmp = Scratch::new("restart-no-threshold");
    let path = scenario("car_two_routes.toml", &[("planner =", "planner = \"sst\"\nstrategy = \"restart\"")], &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(2));
    assert!(run.stderr().contains("tracking_threshold"), "{}", run.stderr());
}
