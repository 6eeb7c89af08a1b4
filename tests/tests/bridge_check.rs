//! The bridge SDKs as a user meets them in docs/bridges.md, and `aura bridge check`:
//! 1. the guide's Python bridge (services/bridge-sdk/python/examples/my_car.py, printed in
//!    full in the guide, as is the Rust example) is written only against `aura_bridge` and,
//!    as the scenario's `bridge = [VENV_PYTHON, FILE]`, reaches the goal of the test-sized
//!    car scenario;
//! 2. `aura bridge check -- PROGRAM` passes the built-in bridge, the Rust SDK's example plant,
//!    the guide's Python bridge and the MuJoCo car and pushing bridges (every rule, the
//!    parent's death included); it fails, naming the rule, a bridge that never heartbeats,
//!    answers late, sends the wrong dimension, NaN or the wrong cycle, ignores the stop order,
//!    exits early or outlives its parent;
//! 3. `aura bench bridge` times round trips of the built-in bridge and of the Python SDK's
//!    instant plant (rows and summary written; no figure is asserted) and stops, naming the
//!    rule, on a bridge that breaks one.
//!
//! The Python bridges need .venv with iceoryx2 (and mujoco for the MuJoCo ones:
//! deploy/python-env.sh): without it those tests skip with the reason, or fail where CI=true.
use aura_tests::*;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

/// The venv's python with iceoryx2, or skip (fail on CI).
fn python() -> Option<PathBuf> {
    venv_python("iceoryx2")
}

/// The venv's python with iceoryx2 and mujoco, or skip (fail on CI).
fn mujoco_python() -> Option<PathBuf> {
    venv_python("iceoryx2, mujoco")
}

fn venv_python(modules: &str) -> Option<PathBuf> {
    let py = repo().join(".venv/bin/python");
    let import = format!("import {modules}");
    let ok = Command::new(&py).args(["-c", &import]).output().is_ok_and(|o| o.status.success());
    if ok {
        return Some(py);
    }
    let why = format!("{} with {modules} is missing: run deploy/python-env.sh", py.display());
    assert!(std::env::var("CI").as_deref() != Ok("true"), "{why}");
    eprintln!("skipped: {why}");
    None
}

/// `aura bridge check -- program…` from the repository root (the default scene is there),
/// with the SDK of this checkout on PYTHONPATH: (exit code, stdout).
fn check(program: &[&str]) -> (Option<i32>, String) {
    check_with(&["--join-timeout-s", "10"], program)
}

fn check_with(flags: &[&str], program: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(aura_tool())
        .args(["bridge", "check"])
        .args(flags)
        .arg("--")
        .args(program)
        .env("PYTHONPATH", repo().join("services/bridge-sdk/python"))
        .current_dir(repo())
        .output()
        .expect("aura runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), text)
}

fn passes(program: &[&str]) {
    passes_with(&["--join-timeout-s", "10"], program);
}

fn passes_with(flags: &[&str], program: &[&str]) {
    let (code, out) = check_with(flags, program);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("bridge check: every rule holds") && !out.contains("FAIL"), "{out}");
    for rule in [
        "exits 0 on the stop order",
        "never answers a safe hold",
        "leaves no /dev/shm file behind",
        "stops when its parent dies",
    ] {
        assert!(out.contains(&format!("ok    {rule}")), "{rule}: {out}");
    }
}

fn fails(program: &[&str], rule: &str, evidence: &str) {
    let (code, out) = check(program);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains(&format!("bridge check: broken rule: {rule}")), "want the rule `{rule}`: {out}");
    assert!(out.contains(evidence), "want `{evidence}`: {out}");
}

fn fixture(mode: &str) -> Option<Vec<String>> {
    let py = python()?;
    let script = repo().join("tests/fixtures/check_bridges.py");
    Some(vec![py.display().to_string(), script.display().to_string(), mode.to_string()])
}

fn words(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn the_builtin_bridge_passes() {
    build_services();
    passes(&[bin_dir().join("aura-sim-bridge").to_str().expect("UTF-8 path")]);
}

#[test]
fn the_rust_sdk_example_passes() {
    let status = Command::new(env!("CARGO"))
        .args(["build", "-p", "aura-bridge", "--example", "my_plant"])
        .current_dir(repo())
        .status()
        .expect("cargo runs");
    assert!(status.success(), "building the example");
    passes(&[bin_dir().join("examples/my_plant").to_str().expect("UTF-8 path")]);
}

#[test]
fn the_guides_python_bridge_passes() {
    let Some(py) = python() else { return };
    let guide = repo().join("services/bridge-sdk/python/examples/my_car.py");
    passes(&[py.to_str().expect("UTF-8"), guide.to_str().expect("UTF-8")]);
}

#[test]
fn the_mujoco_car_bridge_passes() {
    let Some(py) = mujoco_python() else { return };
    let car = repo().join("services/mujoco/car_bridge.py");
    // MuJoCo loads before the first heartbeat: more than the others' 10 s on a busy machine.
    passes_with(&["--join-timeout-s", "60"], &[py.to_str().expect("UTF-8"), car.to_str().expect("UTF-8")]);
}

#[test]
fn the_mujoco_pushing_bridge_passes() {
    if mujoco_python().is_none() {
        return;
    }
    // The script itself as the program: it re-runs itself with the repository's .venv python.
    let push = repo().join("services/mujoco/push_bridge.py");
    let flags = ["--join-timeout-s", "60", "--scene", "config/scenes/push_table.toml"];
    passes_with(&flags, &[push.to_str().expect("UTF-8")]);
}

#[test]
fn a_bridge_that_never_heartbeats_fails() {
    let Some(p) = fixture("silent") else { return };
    fails(&words(&p), "joins the group and heartbeats within the timeout", "no heartbeat within 10.0 s");
}

#[test]
fn a_late_bridge_fails() {
    let Some(p) = fixture("late") else { return };
    fails(&words(&p), "answers every actuation within its deadline", "the actuation of cycle 1: no answer");
}

#[test]
fn a_wrong_dimension_fails() {
    let bridge = bin_dir().join("aura-test-bridge");
    fails(&[bridge.to_str().expect("UTF-8"), "wrong-dim", "1"], "answers with the state's dimension", "dimension 2");
}

#[test]
fn a_nan_state_fails() {
    let bridge = bin_dir().join("aura-test-bridge");
    fails(&[bridge.to_str().expect("UTF-8"), "nan", "1"], "answers with finite numbers", "component 1 is NaN");
}

#[test]
fn a_wrong_cycle_fails() {
    let Some(p) = fixture("wrong-cycle") else { return };
    fails(&words(&p), "answers with the actuation's cycle", "cycle 1 was answered with cycle 8");
}

#[test]
fn a_bridge_that_ignores_stop_fails() {
    let Some(p) = fixture("ignores-stop") else { return };
    fails(&words(&p), "exits 0 on the stop order", "still running 2.0 s after the stop order");
}

#[test]
fn a_bridge_that_exits_early_fails() {
    let Some(p) = fixture("exits-early") else { return };
    fails(&words(&p), "keeps running until the stop order", "exited (exit status: 0) before the stop order");
}

#[test]
fn a_bridge_that_outlives_its_parent_fails() {
    let Some(p) = fixture("ignores-parent") else { return };
    let (code, out) = check(&words(&p));
    assert_eq!(code, Some(1), "{out}");
    // Every rule of the script holds; only the stand-in parent's death shows the fault.
    assert!(
        out.contains("ok    exits 0 on the stop order") && out.contains("ok    leaves no /dev/shm file behind"),
        "{out}"
    );
    assert!(out.contains("bridge check: broken rule: stops when its parent dies"), "{out}");
    assert!(out.contains("still running 2.0 s after its parent was killed"), "{out}");
}

/// `aura bench bridge` with `args` into a scratch directory: (exit code, stdout + stderr,
/// the directory).
fn bench(args: &[&str]) -> (Option<i32>, String, Scratch) {
    let tmp = Scratch::new("bench-bridge");
    let out = Command::new(aura_tool())
        .args(["bench", "bridge", "--out"])
        .arg(&tmp.0)
        .args(args)
        .env("PYTHONPATH", repo().join("services/bridge-sdk/python"))
        .current_dir(repo())
        .output()
        .expect("aura runs");
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), text, tmp)
}

/// The bench's files for `label`: one row per measured round trip, and its summary row.
fn bench_wrote(dir: &std::path::Path, label: &str, cycles: usize, warmup: usize) {
    let rows = std::fs::read_to_string(dir.join(format!("{label}.csv"))).expect("LABEL.csv");
    let lines: Vec<&str> = rows.lines().collect();
    assert_eq!(lines[0], "cycle,round_trip_us", "{rows}");
    assert_eq!(lines.len(), cycles + 1, "{rows}");
    for (i, l) in lines[1..].iter().enumerate() {
        let (cycle, us) = l.split_once(',').expect("two columns");
        assert_eq!(cycle, (warmup + 1 + i).to_string(), "{rows}");
        assert!(us.parse::<f64>().is_ok_and(|v| v > 0.0), "{l}");
    }
    let summary = std::fs::read_to_string(dir.join("summary.csv")).expect("summary.csv");
    let row = summary.lines().find(|l| l.starts_with(&format!("{label},"))).expect("the label's row");
    assert_eq!(row.split(',').nth(2), Some(cycles.to_string().as_str()), "{summary}");
}

#[test]
fn the_round_trip_bench_times_the_builtin_bridge() {
    build_services();
    let (code, out, tmp) = bench(&["--cycles", "40", "--warmup", "5"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("bridge round trip, builtin") && out.contains("p99"), "{out}");
    bench_wrote(&tmp.0, "builtin", 40, 5);
}

#[test]
fn the_round_trip_bench_times_the_python_sdk() {
    let Some(py) = python() else { return };
    let plant = repo().join("services/bridge-sdk/python/examples/instant_plant.py");
    let args = ["--cycles", "40", "--warmup", "5", "--", py.to_str().expect("UTF-8"), plant.to_str().expect("UTF-8")];
    let (code, out, tmp) = bench(&args);
    assert_eq!(code, Some(0), "{out}");
    bench_wrote(&tmp.0, "instant_plant", 40, 5);
}

#[test]
fn the_round_trip_bench_stops_on_a_broken_rule() {
    let bridge = bin_dir().join("aura-test-bridge");
    let (code, out, _tmp) = bench(&["--cycles", "10", "--", bridge.to_str().expect("UTF-8"), "wrong-dim", "3"]);
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("breaks the rule `answers with the state's dimension`: cycle 3"), "{out}");
}

#[test]
fn the_guides_python_bridge_reaches_the_goal() {
    let Some(py) = python() else { return };
    let tmp = Scratch::new("guide-bridge");
    let guide = repo().join("services/bridge-sdk/python/examples/my_car.py");
    let bridge = format!("bridge = [\"{}\", \"{}\"]", py.display(), guide.display());
    let path = scenario("car_two_routes.toml", &[("bridge =", &bridge)], &tmp.0);
    // The bridge inherits the supervisor's environment: the SDK of this checkout, as
    // `pip install services/bridge-sdk/python` would provide it (nextest runs each test in
    // its own process, so this environment is this test's alone).
    std::env::set_var("PYTHONPATH", repo().join("services/bridge-sdk/python"));
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(180));
    assert_eq!(status.code(), Some(0), "{}", run.stderr());
    let summary = run.file("summary.json");
    assert!(summary.contains("\"reached_goal\": true"), "{summary}");
    let log = run.file("logs/bridge.log");
    assert!(log.contains("aura-bridge: Car on kinematic_car") && log.contains("exit=stopped"), "{log}");
    let bridge = run.processes().into_iter().find(|p| p.0 == "bridge").expect("a bridge in processes.csv");
    assert!(bridge.3.contains("my_car.py"), "{bridge:?}");
}

#[test]
fn the_guide_prints_the_examples_as_they_are() {
    let guide = std::fs::read_to_string(repo().join("docs/bridges.md")).expect("docs/bridges.md");
    for (file, lang) in [
        ("services/bridge-sdk/python/examples/my_car.py", "python"),
        ("services/bridge-sdk/rust/examples/my_plant.rs", "rust"),
    ] {
        let text = std::fs::read_to_string(repo().join(file)).expect("example");
        let block = format!("```{lang}\n{text}```");
        assert!(guide.contains(&block), "docs/bridges.md must print {file} in full, as a ```{lang} block");
    }
}
