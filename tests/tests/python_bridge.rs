//! The MuJoCo car bridge (services/mujoco/car_bridge.py), a Python process on the bus:
//! 1. the message layouts, service settings and constants of the Python bridge SDK
//!    (services/bridge-sdk/python/aura_bridge/bus.py, which the MuJoCo bridges use) are the
//!    Rust ones, field by field;
//! 2. a lockstep car run on it reaches the goal, twice with the same trajectory, and the
//!    trajectory is the MuJoCo plant's: it misses the kinematic arc by centimetres, where the
//!    built-in plant of the same scenario lands within its millimetres of noise;
//! 3. SIGKILL of the Python bridge mid-run ends the run as the built-in bridge's death does
//!    (tests/tests/fault_table.rs): a clean stop, exit 4, naming the bridge;
//! 4. a lockstep pushing run on the MuJoCo pushing bridge (services/mujoco/push_bridge.py,
//!    tests/scenarios/push_mujoco.toml) reaches the goal, twice with the same trajectory, and
//!    the plant is MuJoCo's box: each push misses the learned model's prediction by its fit
//!    error (millimetres, milliradians), not by the built-in plant's Gaussian noise.
//!
//! Needs .venv (deploy/python-env.sh): without it these tests skip with the reason, or fail
//! where CI=true.
use aura_bus::iceoryx2::prelude::ZeroCopySend;
use aura_bus::*;
use aura_model::{Control, KinematicCar, Scene, State, System, SystemSpec};
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::{json, Value};
use std::io::Write;
use std::mem::{align_of, offset_of, size_of};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The venv's python, if it has the bridge's packages; otherwise skip (or fail on CI).
fn python() -> Option<PathBuf> {
    let py = repo().join(".venv/bin/python");
    let ok = Command::new(&py).args(["-c", "import iceoryx2, mujoco"]).output().is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    let why = format!("{} with iceoryx2 and mujoco is missing: run deploy/python-env.sh", py.display());
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{why}");
    eprintln!("skipped: {why}");
    None
}

fn mujoco_dir() -> PathBuf {
    repo().join("services/mujoco")
}

/// Short supervision times, so that a hang fails within seconds (as in fault_table.rs).
const SUPERVISION: &str =
    "\n[supervision]\nmax_restarts = 1\nbackoff_ms = 50\nhealth_timeout_s = 10.0\nstop_timeout_s = 1.0\n";

/// The test-sized lockstep car scenario, with the Python bridge (absolute paths) if `py`.
fn car_scenario(py: Option<&Path>, dir: &Path) -> PathBuf {
    let bridge = match py {
        Some(py) => format!("bridge = [\"{}\", \"{}\"]", py.display(), mujoco_dir().join("car_bridge.py").display()),
        None => "bridge = \"builtin\"".to_string(),
    };
    std::fs::create_dir_all(dir).expect("scenario dir");
    let path = scenario("car_two_routes.toml", &[("bridge =", &bridge)], dir);
    let mut f = std::fs::OpenOptions::new().append(true).open(&path).expect("scenario");
    f.write_all(SUPERVISION.as_bytes()).expect("append");
    path
}

/// (size, align, {field: offset}) of a Rust type, for the fields named.
macro_rules! layout {
    ($t:ty { $($f:ident),* }) => {
        (stringify!($t), json!({
            "size": size_of::<$t>(),
            "align": align_of::<$t>(),
            "fields": { $(stringify!($f): offset_of!($t, $f)),* },
        }))
    };
}

fn spec(s: &names::ServiceSpec) -> (&'static str, Value) {
    let v = json!({"buffer": s.buffer, "history": s.history,
        "max_publishers": s.max_publishers, "max_subscribers": s.max_subscribers});
    (s.name, v)
}

#[test]
fn python_layouts_and_settings_are_the_rust_ones() {
    let Some(py) = python() else { return };
    // The bridge SDK's wire layer (services/bridge-sdk/python/aura_bridge/bus.py), which the
    // MuJoCo bridges and every user's Python bridge speak through.
    let dump = "from aura_bridge import bus; import json; print(json.dumps({'layouts': bus.layouts(), \
                'services': bus.services(), 'constants': bus.constants()}))";
    let out = Command::new(&py)
        .env("PYTHONPATH", repo().join("services/bridge-sdk/python"))
        .args(["-c", dump])
        .output()
        .expect("python runs");
    assert!(out.status.success(), "aura_bridge.bus: {}", String::from_utf8_lossy(&out.stderr));
    let py_side: Value = serde_json::from_slice(&out.stdout).expect("JSON from aura_bridge.bus");

    let rust: serde_json::Map<String, Value> = [
        layout!(Header { version, sender, run_id, cycle, stamp_ns }),
        layout!(Vector { dim, _pad, v }),
        layout!(Actuation { header, mode, _pad, control, duration_s, end_ns }),
        layout!(PlantState { header, state }),
        layout!(Heartbeat { header, pid, _pad }),
        layout!(RunControl { header, kind, _pad }),
        layout!(Report {
            header,
            unit,
            what,
            start_ns,
            end_ns,
            budget,
            done,
            flags,
            replan,
            reroot_ns,
            search_ns,
            tree_nodes
        }),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    // One type at a time, so that a mismatch names it.
    for (name, want) in &rust {
        assert_eq!(&py_side["layouts"][name], want, "layout of {name}: Python (left) vs Rust (right)");
    }
    assert_eq!(py_side["layouts"].as_object().map(|o| o.len()), Some(rust.len()), "the same set of types");

    let services: serde_json::Map<String, Value> =
        [&names::ACTUATION, &names::PLANT_STATE, &names::REPORT, &names::HEARTBEAT, &names::RUN_CONTROL]
            .into_iter()
            .map(|s| {
                let (k, v) = spec(s);
                (k.to_string(), v)
            })
            .collect();
    assert_eq!(py_side["services"], Value::Object(services), "service settings: Python vs names.rs");

    let want = json!({
        "BUS_VERSION": BUS_VERSION, "MAX_DIM": MAX_DIM,
        "BRIDGE": Module::Bridge as u32, "EXECUTOR": Module::Executor as u32, "SUPERVISOR": Module::Supervisor as u32,
        "MODE_APPLY": MODE_APPLY, "MODE_HOLD": MODE_HOLD, "MODE_SAFE_HOLD": MODE_SAFE_HOLD,
        "CONTROL_STOP": CONTROL_STOP, "UNIT_NANOSECONDS": UNIT_NANOSECONDS,
        "WHAT_WORK": WHAT_WORK, "HOP_ACTUATION": HOP_ACTUATION, "WHAT_REFUSED": WHAT_REFUSED,
        "EVENT_SENT": aura_bus::ports::EVENT_SENT, "EVENT_PEER_DIED": aura_bus::ports::EVENT_PEER_DIED,
        "type_names": type_names(),
    });
    assert_eq!(py_side["constants"], want, "constants: Python vs Rust");
}

/// The #[type_name] of each payload type a bridge mirrors (what iceoryx2 matches across languages).
#[allow(unsafe_code)]
fn type_names() -> Value {
    // SAFETY: type_name only returns the string given in #[type_name].
    unsafe {
        json!({
            "Actuation": Actuation::type_name(),
            "PlantState": PlantState::type_name(),
            "Heartbeat": Heartbeat::type_name(),
            "RunControl": RunControl::type_name(),
            "Report": Report::type_name(),
        })
    }
}

/// The largest distance, over the cycles of a run, between the observed position and the
/// kinematic car's arc from the previous observed state under the executed control.
fn worst_arc_miss(run: &Run) -> f64 {
    let scene: Value = serde_json::from_str(&run.file("scene.json")).expect("scene.json");
    let num = |v: &Value| v.as_f64().expect("a number");
    let start: Vec<f64> = scene["start"].as_array().expect("start").iter().map(num).collect();
    // Γ (propagate) needs only the wheelbase; the bounds and weights are not used.
    let car = KinematicCar {
        wheelbase: num(&scene["dynamics"]["wheelbase"]),
        speed: [-1.0, 1.0],
        steering: [-0.5, 0.5],
        position_weight: 1.0,
        angle_weight: 1.0,
    };
    // The scenario's Δt is 1 s.
    let mut x = State::<3>::from_column_slice(&start);
    let mut worst: f64 = 0.0;
    for r in trajectory_rows(&run.file("trajectory.csv")) {
        let (o, u) = (&r.observed, &r.control);
        let arc = car.propagate(&x, &Control::<2>::new(u[0], u[1]), 1.0);
        worst = worst.max(((o[0] - arc[0]).powi(2) + (o[1] - arc[1]).powi(2)).sqrt());
        x = State::<3>::new(o[0], o[1], o[2]);
    }
    worst
}

/// A number field of summary.json.
fn number(summary: &str, key: &str) -> f64 {
    let v: Value = serde_json::from_str(summary).expect("summary.json is JSON");
    v[key].as_f64().unwrap_or_else(|| panic!("no number `{key}` in {summary}"))
}

#[test]
fn a_lockstep_car_run_on_mujoco_reaches_the_goal_repeatably() {
    let Some(py) = python() else { return };
    let tmp = Scratch::new("python-bridge");
    let path = car_scenario(Some(&py), &tmp.0.join("mujoco"));
    let mut trajectories = Vec::new();
    let mut errors = Vec::new();
    let mut mujoco_miss = 0.0;
    for i in 0..2 {
        let mut run = Run::start(&path, &tmp.0.join(format!("run{i}")));
        let status = run.wait(Duration::from_secs(120));
        assert_eq!(status.code(), Some(0), "run {i}: {}", run.stderr());
        let summary = run.file("summary.json");
        assert!(summary.contains("\"reached_goal\": true"), "{summary}");
        assert_eq!(number(&summary, "refused_messages"), 0.0, "nobody refused a message: {summary}");
        // The plant is the Python process, and it said so.
        let bridge = run.processes().into_iter().find(|p| p.0 == "bridge").expect("a bridge in processes.csv");
        assert_eq!(Path::new(&bridge.2), py.as_path(), "{bridge:?}");
        assert!(bridge.3.contains("car_bridge.py"), "{bridge:?}");
        let log = run.file("logs/bridge.log");
        assert!(log.contains("mujoco car bridge: MuJoCo 3.") && log.contains("exit=stopped"), "{log}");
        errors.push(number(&summary, "mean_tracking_error"));
        mujoco_miss = worst_arc_miss(&run);
        for (m, pid, _, _) in run.processes() {
            assert!(!alive(pid), "{m} ({pid}) still running");
        }
        assert!(shm_files(&run.prefix().expect("prefix")).is_empty(), "shared memory left");
        trajectories.push(run.file("trajectory.csv"));
    }
    assert_eq!(trajectories[0], trajectories[1], "lockstep on MuJoCo is repeatable");

    // The plant is not the nominal model: the built-in bridge lands every cycle within
    // millimetres (its noise, σ = 2.5 mm) of the kinematic arc Γ(x_k-1, u_k); the MuJoCo car
    // misses it by centimetres where the speed changes (drive lag, slip). The built-in run of
    // the same scenario checks the yardstick.
    let builtin = car_scenario(None, &tmp.0.join("builtin"));
    let mut run = Run::start(&builtin, &tmp.0.join("run-builtin"));
    assert_eq!(run.wait(Duration::from_secs(120)).code(), Some(0), "built-in: {}", run.stderr());
    let builtin_miss = worst_arc_miss(&run);
    assert!(builtin_miss < 0.02, "the built-in plant is Γ + noise: {builtin_miss} m");
    assert!(mujoco_miss > 0.03, "the MuJoCo plant misses the kinematic arc by {mujoco_miss} m only");
    let builtin_error = number(&run.file("summary.json"), "mean_tracking_error");
    eprintln!(
        "worst miss of the kinematic arc: MuJoCo {mujoco_miss:.4} m, built-in {builtin_miss:.4} m; \
         mean tracking error: MuJoCo {:.4}, built-in {builtin_error:.4}",
        errors[0]
    );
}

#[test]
fn the_python_bridge_killed_mid_run_stops_the_run_like_the_builtin() {
    let Some(py) = python() else { return };
    let tmp = Scratch::new("python-bridge-kill");
    let path = car_scenario(Some(&py), &tmp.0);
    let out = tmp.0.join("run");
    let mut run = Run::start(&path, &out);
    let rows = || std::fs::read_to_string(out.join("trajectory.csv")).map(|t| cycles_of(&t).len()).unwrap_or(0);
    let until = Instant::now() + Duration::from_secs(60);
    while rows() < 3 {
        assert!(alive(run.pid()), "the run ended before cycle 3: {}", run.stderr());
        assert!(Instant::now() < until, "no 3 cycles on disk within 60 s: {}", run.stderr());
        std::thread::sleep(Duration::from_millis(1));
    }
    let bridge = run.pid_of("bridge").expect("the bridge in processes.csv");
    kill(Pid::from_raw(bridge as i32), Signal::SIGKILL).expect("kill the bridge");
    let status = run.wait(Duration::from_secs(60));
    let err = run.stderr();
    assert_eq!(status.code(), Some(4), "a service failed: {err}");
    let why = "a service failed: bridge exited (signal: 9 (SIGKILL)) and may not be restarted";
    assert!(err.contains(why), "{err}");
    let summary = run.file("summary.json");
    assert!(summary.contains("\"exit_code\": 4") && summary.contains(why), "{summary}");
    assert!(summary.contains("\"reached_goal\": false"), "{summary}");
    let cycles = cycles_of(&run.file("trajectory.csv"));
    assert!(cycles.len() >= 3, "nothing up to the kill is lost: {cycles:?}");
    assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "contiguous from cycle 1");
    assert!(summary.contains(&format!("\"cycles\": {},", cycles.len())), "{summary}");
    let procs = run.processes();
    assert_eq!(procs.len(), 5, "nothing restarted: {procs:?}");
    for (m, pid, _, _) in &procs {
        assert!(!alive(*pid), "{m} ({pid}) still running");
    }
    assert!(shm_files(&run.prefix().expect("prefix")).is_empty(), "shared memory left");
}

/// The test-sized lockstep pushing scenario: on the MuJoCo pushing bridge (the script itself as
/// the program, absolute, so its first line picks the .venv python) or on the built-in plant.
fn push_scenario(mujoco: bool, dir: &Path) -> PathBuf {
    let bridge = if mujoco {
        format!("bridge = [\"{}\"]", mujoco_dir().join("push_bridge.py").display())
    } else {
        "bridge = \"builtin\"".to_string()
    };
    std::fs::create_dir_all(dir).expect("scenario dir");
    let path = scenario("push_mujoco.toml", &[("bridge =", &bridge)], dir);
    let mut f = std::fs::OpenOptions::new().append(true).open(&path).expect("scenario");
    f.write_all(SUPERVISION.as_bytes()).expect("append");
    path
}

/// (mean position miss, mean |angle miss|) over the cycles of a pushing run between the
/// observed pose and Γ(x_k-1, u_k), the learned model's push from the previous observed pose.
fn push_misses(run: &Run) -> (f64, f64) {
    let scene = Scene::load(repo().join("config/scenes/push_table.toml")).expect("push_table scene");
    let SystemSpec::Pushing(model) = &scene.system else { panic!("push_table is a pushing scene") };
    let mut x = State::<3>::from_column_slice(&scene.start);
    let (mut pos, mut ang, mut n) = (0.0, 0.0, 0.0);
    for r in trajectory_rows(&run.file("trajectory.csv")) {
        let (o, u) = (&r.observed, &r.control);
        let want = model.propagate(&x, &Control::<3>::new(u[0], u[1], u[2]), scene.control_duration);
        pos += ((o[0] - want[0]).powi(2) + (o[1] - want[1]).powi(2)).sqrt();
        ang += aura_model::angle::wrap(o[2] - want[2]).abs();
        n += 1.0;
        x = State::<3>::new(o[0], o[1], o[2]);
    }
    assert!(n > 0.0, "no cycles in trajectory.csv");
    (pos / n, ang / n)
}

#[test]
fn a_lockstep_pushing_run_on_mujoco_reaches_the_goal_repeatably() {
    if python().is_none() {
        return;
    }
    let tmp = Scratch::new("python-push-bridge");
    let path = push_scenario(true, &tmp.0.join("mujoco"));
    let mut trajectories = Vec::new();
    let mut error = 0.0;
    let mut mujoco_miss = (0.0, 0.0);
    for i in 0..2 {
        let mut run = Run::start(&path, &tmp.0.join(format!("run{i}")));
        let status = run.wait(Duration::from_secs(180));
        assert_eq!(status.code(), Some(0), "run {i}: {}", run.stderr());
        let summary = run.file("summary.json");
        assert!(summary.contains("\"reached_goal\": true"), "{summary}");
        assert_eq!(number(&summary, "refused_messages"), 0.0, "nobody refused a message: {summary}");
        let bridge = run.processes().into_iter().find(|p| p.0 == "bridge").expect("a bridge in processes.csv");
        assert!(bridge.2.ends_with("services/mujoco/push_bridge.py"), "{bridge:?}");
        let log = run.file("logs/bridge.log");
        assert!(log.contains("mujoco push bridge: MuJoCo 3.") && log.contains("exit=stopped"), "{log}");
        error = number(&summary, "mean_tracking_error");
        mujoco_miss = push_misses(&run);
        for (m, pid, _, _) in run.processes() {
            assert!(!alive(pid), "{m} ({pid}) still running");
        }
        assert!(shm_files(&run.prefix().expect("prefix")).is_empty(), "shared memory left");
        trajectories.push(run.file("trajectory.csv"));
    }
    assert_eq!(trajectories[0], trajectories[1], "lockstep on MuJoCo is repeatable");

    // The plant is not the learned model + noise: the built-in plant misses Γ(x_k-1, u_k) by
    // its noise (σ 3 mm per axis, 0.05 rad), MuJoCo's box by the model's fit error only (held
    // out: 0.00085), which is not zero either (the box is not the network).
    let mut run = Run::start(&push_scenario(false, &tmp.0.join("builtin")), &tmp.0.join("run-builtin"));
    assert_eq!(run.wait(Duration::from_secs(180)).code(), Some(0), "built-in: {}", run.stderr());
    let builtin_miss = push_misses(&run);
    let builtin_error = number(&run.file("summary.json"), "mean_tracking_error");
    eprintln!(
        "mean miss of the learned push (position m, angle rad): MuJoCo {:.5}, {:.5}; built-in {:.5}, {:.5}; \
         mean tracking error: MuJoCo {error:.4}, built-in {builtin_error:.4}",
        mujoco_miss.0, mujoco_miss.1, builtin_miss.0, builtin_miss.1
    );
    assert!(builtin_miss.0 > 0.002 && builtin_miss.1 > 0.02, "the built-in plant is Γ + noise: {builtin_miss:?}");
    assert!(mujoco_miss.0 > 1e-5, "the MuJoCo box is not the learned model itself: {mujoco_miss:?}");
    assert!(
        mujoco_miss.0 < builtin_miss.0 / 2.0 && mujoco_miss.1 < builtin_miss.1 / 4.0,
        "the MuJoCo box misses the learned push by its fit error, not by noise: {mujoco_miss:?} vs {builtin_miss:?}"
    );
    assert!((error - builtin_error).abs() > 1e-3, "tracking errors: MuJoCo {error}, built-in {builtin_error}");
}

/// `aura experiment tracking --environment mujoco`: the controls execute in MuJoCo (the
/// plant server), so open loop misses the reference by the model's mismatch with the
/// simulator, not by Gaussian noise; AURA's recovery controls cut that error; two runs give
/// the same files.
#[test]
fn the_tracking_experiment_runs_on_the_mujoco_car() {
    if python().is_none() {
        return;
    }
    let tmp = Scratch::new("tracking-mujoco");
    let run = |out: &Path| {
        let o = Command::new(aura_tool())
            .args(["experiment", "tracking", "--system", "car", "--environment", "mujoco", "--trials", "6"])
            .args(["--samples", "500", "--seed", "0", "--out"])
            .arg(out)
            .current_dir(repo())
            .output()
            .expect("aura runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        s
    };
    let s = run(&tmp.0.join("a"));
    assert_eq!(s["settings"]["environment"], "mujoco", "{s}");
    let (aura, open) = (s["aura_mean_error"].as_f64().unwrap(), s["open_loop_mean_error"].as_f64().unwrap());
    assert!(open > 0.005, "MuJoCo's car misses the kinematic reference by more than millimetres: {open}");
    assert!(aura < 0.8 * open, "recovery controls cut the mismatch: AURA {aura} vs open loop {open}");
    assert_eq!(s["paper"]["open_loop_mean_error"], 0.0894, "the paper's MuJoCo row");
    run(&tmp.0.join("b"));
    let trials = |d: &str| std::fs::read_to_string(tmp.0.join(d).join("trials.csv")).unwrap();
    assert_eq!(trials("a"), trials("b"), "MuJoCo and the optimiser are deterministic");
}
