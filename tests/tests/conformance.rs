//! The conformance test of every registered system (common/model/src/registry.rs): on a
//! lockstep scenario of its own in tests/scenarios, each planner solves its scene, the
//! recovery optimiser brings a perturbed state closer to a planned child than the planned
//! control does while keeping to the system's bounds and trust region, and a lockstep
//! launch reaches the goal executing recovery controls, byte for byte the same twice. A
//! system registered without such a scenario fails here.
use aura_model::{Scene, State, System, SystemInfo, SystemVisitor, SYSTEMS};
use aura_optimise::{AdamSettings, Child, OptimiserSettings, RecoveryOptimiser, SystemLoss, TerminalLoss};
use aura_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The first lockstep scenario in tests/scenarios on the built-in bridge whose scene is of
/// `system`, with its scene.
fn lockstep_scenario(system: &SystemInfo) -> (String, Scene) {
    let dir = repo().join("tests/scenarios");
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(&dir).expect("tests/scenarios").map(|e| e.unwrap().path()).collect();
    files.sort();
    for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "toml")) {
        let t: toml::Table =
            std::fs::read_to_string(f).unwrap().parse().unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let str_of = |k: &str| t.get(k).and_then(|v| v.as_str()).unwrap_or("");
        if str_of("clock") != "lockstep" || str_of("bridge") != "builtin" {
            continue;
        }
        let scene = Scene::load(dir.join(str_of("scene"))).unwrap_or_else(|e| panic!("{e}"));
        if scene.system.name() == system.name {
            return (f.file_name().unwrap().to_string_lossy().into_owned(), scene);
        }
    }
    panic!("no lockstep scenario on the built-in bridge in tests/scenarios for the registered system `{}`", system.name)
}

/// Each planner solves the scene through `aura plan` within a fixed budget and seed.
fn check_plans(scene: &Scene, tmp: &Path) {
    for planner in ["sst", "ao-rrt", "ao-est"] {
        let out = Command::new(aura_tool())
            .args(["plan", "--planner", planner, "--iterations", "300000", "--seed", "1", "--scene"])
            .arg(&scene.source)
            .arg("--out")
            .arg(tmp.join(planner))
            .output()
            .expect("aura plan runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success() && text.contains("solved"), "{planner} on {}: {text}", scene.source.display());
    }
}

/// From a state off the planned one, the optimised control ends closer to the child than
/// the planned control, is within the control bounds, and moves no component further than
/// the system's trust region allows (a discrete component not at all).
struct CheckOptimiser;

impl SystemVisitor for CheckOptimiser {
    type Output = ();
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, scene: &Scene) {
        let planned = scene.start_state::<NX>();
        let mut rng = aura_model::rng::stream(3, 0);
        let loss = SystemLoss::for_system(s);
        let sigma = scene.noise_sigma_state::<NX>();
        let offset = if sigma.iter().all(|v| *v == 0.0) { State::<NX>::repeat(0.01) } else { sigma * 3.0 };
        let predicted = s.normalize(planned + offset);
        let settings = OptimiserSettings {
            samples: 16,
            sigma: scene.noise_sigma.clone(),
            iterations: 25,
            adam: AdamSettings::default(),
            control_duration: scene.control_duration,
        };
        let opt = RecoveryOptimiser::new(s.clone(), loss, settings).expect("valid settings");
        let mut improved = 0;
        for _ in 0..10 {
            let u = s.sample_control(&mut rng);
            let child = Child { state: s.propagate(&planned, &u, scene.control_duration), control: u };
            let c = opt.optimise(&predicted, &[child], 1, None).expect("optimises");
            let r = c.controls[c.row(0, 0)];
            assert_eq!(s.clamp_control(&r), r, "{}: the recovery control leaves the bounds", s.name());
            if let Some(region) = s.control_trust_region() {
                for i in 0..NU {
                    assert!((r[i] - u[i]).abs() <= region[i] + 1e-12, "{}: component {i} moved {r} from {u}", s.name());
                }
            }
            let open_loop = loss.value(&s.propagate(&predicted, &u, scene.control_duration), &child.state);
            let recovered = loss.value(&s.propagate(&predicted, &r, scene.control_duration), &child.state);
            assert!(
                recovered <= open_loop + 1e-12,
                "{}: recovery {recovered} worse than open loop {open_loop}",
                s.name()
            );
            improved += usize::from(recovered < 0.9 * open_loop);
        }
        assert!(improved >= 5, "{}: the optimiser improved only {improved} of 10 controls by 10%", s.name());
    }
}

/// Every replanner cycle has a work row with its kind, iterations and time split.
fn check_replanner_split(cycles_csv: &str, cycles: usize) {
    let (header, rows) = csv_table(cycles_csv);
    let col = |name: &str| column_index(&header, name);
    let (m, w, c, done) = (col("module"), col("what"), col("cycle"), col("done"));
    let (kind, reroot, search, nodes) = (col("replan"), col("reroot_ns"), col("search_ns"), col("tree_nodes"));
    let mut seen = Vec::new();
    for f in &rows {
        let line = f.join(",");
        if f[m] != "replanner" || f[w] != "work" {
            assert!(f[kind].is_empty() && f[search].is_empty(), "only replanner work is split: {line}");
            continue;
        }
        let n = |i: usize| f[i].parse::<u64>().unwrap_or_else(|_| panic!("column {} in {line}", header[i]));
        // A restart held (no plan found yet) is asked again from the same root and continues
        // that search. A target after a final approach (a control straight into the goal
        // from just outside it) has its root off the tree: planned afresh; the noise may
        // leave the robot outside the goal again, so that can happen before the last cycle.
        let expected: &[&str] = match f[c].parse::<usize>() {
            Ok(0) => &["restart", "continue"],
            _ => &["reroot", "restart", "continue", "fresh"],
        };
        assert!(expected.contains(&f[kind].as_str()), "cycle {}: replan `{}`", f[c], f[kind]);
        assert!(n(done) > 0 && n(search) > 0 && n(nodes) > 0, "{line}");
        let _ = n(reroot);
        seen.push(n(c));
    }
    seen.dedup();
    assert_eq!(seen, (0..=cycles as u64).collect::<Vec<_>>(), "one replanner cycle per target");
}

/// The optimiser's recovery controls are executed, not only computed: with plant noise on,
/// the source column shows them on a good share of the cycles (about 9 in 10 on the shipped
/// scenarios; a quarter is the bar).
fn check_recovery_controls_executed(trajectory_csv: &str) {
    let sources: Vec<u32> = csv_column(trajectory_csv, "source")
        .iter()
        .map(|v| v.parse().unwrap_or_else(|_| panic!("source `{v}`")))
        .collect();
    let optimised = sources.iter().filter(|s| **s == aura_bus::SOURCE_OPTIMISED).count();
    assert!(
        optimised * 4 >= sources.len(),
        "{optimised} of {} cycles executed an optimised control: {sources:?}",
        sources.len()
    );
}

fn run_twice(base: &str) {
    let tmp = Scratch::new(&format!("lockstep-{}", base.trim_end_matches(".toml")));
    let scenario = scenario(base, &[], &tmp.0);
    let mut trajectories = Vec::new();
    for i in 0..2 {
        let mut run = Run::start(&scenario, &tmp.0.join(format!("run{i}")));
        let status = run.wait(Duration::from_secs(120));
        assert_eq!(status.code(), Some(0), "{base} run {i}: {}", run.stderr());
        let summary = run.file("summary.json");
        assert!(summary.contains("\"reached_goal\": true"), "{summary}");
        assert!(
            summary.contains("\"first_plan_cost\": ") && !summary.contains("\"first_plan_cost\": null"),
            "{summary}"
        );
        assert!(run.stderr().contains("executed cost") && run.stderr().contains("(first plan "), "the plain summary");
        let t = run.file("trajectory.csv");
        let cycles = cycles_of(&t);
        assert!(!cycles.is_empty());
        assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "every cycle recorded once");
        for f in ["cycles.csv", "picture.svg", "scenario.toml", "scene.json"] {
            assert!(run.out.join(f).exists(), "{f} written");
        }
        check_replanner_split(&run.file("cycles.csv"), cycles.len());
        check_recovery_controls_executed(&t);
        trajectories.push(t);
    }
    assert!(trajectories[0] == trajectories[1], "{base}: the same seed gave different trajectories");
}

/// One thread per registered system (a panic names its thread, the system).
#[test]
fn every_registered_system_plans_optimises_and_runs_in_lockstep() {
    build_services();
    std::thread::scope(|scope| {
        for system in SYSTEMS {
            std::thread::Builder::new()
                .name(system.name.to_string())
                .spawn_scoped(scope, move || {
                    let (scenario, scene) = lockstep_scenario(system);
                    let tmp = Scratch::new(&format!("conformance-{}", system.option));
                    check_plans(&scene, &tmp.0);
                    scene.visit(CheckOptimiser);
                    run_twice(&scenario);
                })
                .expect("a thread");
        }
    });
}
