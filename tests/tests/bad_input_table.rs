//! The bad-input table of the reliability issue: bad scenes, scenarios and command lines,
//! each with its stated outcome, run through the real `aura` binary (debug or release,
//! whichever profile runs the tests).
//!
//! Every row is one process (`aura plan ...` or `aura launch ...`) started under a data
//! limit of [`MEMORY_LIMIT`] (RLIMIT_DATA: private memory only, so iceoryx2's shared
//! segments are not counted against it) in its own process group, and reaped with `wait4`
//! for its exit status and peak RSS (`ru_maxrss`, which covers the children it reaped: a
//! launch's modules). For every row, whatever its outcome:
//! - no panic (exit 101 or "panicked" in its output or any module log), no signal (abort,
//!   segfault, OOM kill);
//! - it ended within its time budget (else its process group is killed and the row fails);
//! - its peak RSS stayed below 2 GiB.
//!
//! A row is either **refused** (this exit code, and the message names the file, the field
//! and the reason; a refused launch starts no process) or **handled** (it runs and ends with
//! one of the stated exit codes within its budget).
//!
//! Rows that need something this machine may lack say so and fail under `CI=true` instead
//! of being skipped. The unreadable-file rows drop to uid/gid 65534 when the tests run as
//! root (root reads a mode-000 file).
// wait4 (exit status and peak RSS of one child), setrlimit and setuid between fork and exec:
// std and nix's enabled features have no safe form of these.
#![allow(unsafe_code)]
use aura_tests::*;
use nix::libc;
use std::ffi::OsString;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Every row's process runs under this data limit, and its peak RSS must stay below it.
const MEMORY_LIMIT: u64 = 2 << 30;

/// Exit codes of `aura plan` (0 solved, 2 not solved, 1 bad input; clap's usage errors
/// are 2 as well) and of `aura launch` (the supervisor's).
const PLAN_BAD_INPUT: i32 = 1;
const USAGE: i32 = 2;
const LAUNCH_BAD_SCENARIO: i32 = 2;
/// A run directory that cannot be made: 1 (cannot prepare it) or 6 (run directory refused).
const LAUNCH_OUT_REFUSED: &[i32] = &[1, 6];

// ---------------------------------------------------------------------------------------
// Inputs

/// An edit of a TOML file.
#[derive(Clone, Debug)]
enum E {
    /// Set `key = value` in `[section]` ("" = top level); inserted if absent, the section
    /// appended if absent.
    Set(&'static str, &'static str, String),
    /// Remove `key` from `[section]`.
    Del(&'static str, &'static str),
    /// Replace the first occurrence of a text (which must occur).
    Sub(&'static str, String),
    /// Append text at the end.
    Add(String),
}

fn set(section: &'static str, key: &'static str, value: impl ToString) -> E {
    E::Set(section, key, value.to_string())
}

fn sub(from: &'static str, to: impl ToString) -> E {
    E::Sub(from, to.to_string())
}

fn edit_toml(text: &str, edits: &[E]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for e in edits {
        let (section, key, value) = match e {
            E::Set(section, key, v) => (*section, *key, Some(v.clone())),
            E::Del(section, key) => (*section, *key, None),
            E::Sub(from, to) => {
                let joined = lines.join("\n");
                assert!(joined.contains(from), "`{from}` does not occur");
                lines = joined.replacen(from, to, 1).lines().map(str::to_string).collect();
                continue;
            }
            E::Add(text) => {
                lines.extend(text.lines().map(str::to_string));
                continue;
            }
        };
        let start = if section.is_empty() {
            Some(0)
        } else {
            lines.iter().position(|l| l.trim_start().starts_with(&format!("[{section}]"))).map(|i| i + 1)
        };
        let Some(start) = start else {
            let v = value.unwrap_or_else(|| panic!("no section [{section}]"));
            lines.push(format!("[{section}]"));
            lines.push(format!("{key} = {v}"));
            continue;
        };
        let end =
            lines[start..].iter().position(|l| l.trim_start().starts_with('[')).map_or(lines.len(), |i| i + start);
        let at = (start..end).find(|&i| {
            let l = lines[i].trim_start();
            l.strip_prefix(key).is_some_and(|r| r.trim_start().starts_with('='))
        });
        match (at, value) {
            (Some(i), Some(v)) => lines[i] = format!("{key} = {v}"),
            (None, Some(v)) => lines.insert(start, format!("{key} = {v}")),
            (Some(i), None) => {
                lines.remove(i);
            }
            (None, None) => panic!("no key {key} in [{section}]"),
        }
    }
    lines.join("\n") + "\n"
}

/// What a row's file is.
#[derive(Clone, Debug)]
enum Input {
    /// config/scenes/NAME.toml with edits.
    Scene(&'static str, Vec<E>),
    /// config/scenes/neutral/NAME.json with text substitutions.
    Json(&'static str, Vec<(&'static str, String)>),
    /// A file with these bytes, under this name.
    Bytes(&'static str, Vec<u8>),
    /// A directory of this name.
    Dir(&'static str),
    /// A path that does not exist.
    Missing(&'static str),
    /// A copy of the car scene (or scenario) with mode 000.
    Unreadable(&'static str),
    /// A FIFO that nobody writes.
    Fifo(&'static str),
    /// A symbolic link of this name to this target.
    Link(&'static str, &'static str),
    /// tests/scenarios/NAME.toml with edits, naming `scene` (None: its own scene).
    Scenario(&'static str, Vec<E>, Option<Box<Input>>),
}

impl Input {
    /// Writes the input into `dir`; returns its path.
    fn materialise(&self, dir: &Path) -> PathBuf {
        match self {
            Input::Scene(name, edits) => {
                let text = std::fs::read_to_string(repo().join(format!("config/scenes/{name}.toml"))).unwrap();
                let p = dir.join(format!("{name}.toml"));
                std::fs::write(&p, edit_toml(&text, edits)).unwrap();
                p
            }
            Input::Json(name, subs) => {
                let mut text =
                    std::fs::read_to_string(repo().join(format!("config/scenes/neutral/{name}.json"))).unwrap();
                for (from, to) in subs {
                    assert!(text.contains(from), "`{from}` does not occur in {name}.json");
                    text = text.replacen(from, to, 1);
                }
                let p = dir.join(format!("{name}.json"));
                std::fs::write(&p, text).unwrap();
                p
            }
            Input::Bytes(name, bytes) => {
                let p = dir.join(name);
                std::fs::write(&p, bytes).unwrap();
                p
            }
            Input::Dir(name) => {
                let p = dir.join(name);
                std::fs::create_dir_all(&p).unwrap();
                p
            }
            Input::Missing(name) => dir.join(name),
            Input::Unreadable(name) => {
                let src = if name.contains("scenario") {
                    scenario_text("car_two_routes")
                } else {
                    std::fs::read_to_string(repo().join("config/scenes/car_two_routes.toml")).unwrap()
                };
                let p = dir.join(name);
                std::fs::write(&p, src).unwrap();
                std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o000)).unwrap();
                p
            }
            Input::Fifo(name) => {
                let p = dir.join(name);
                nix::unistd::mkfifo(&p, nix::sys::stat::Mode::from_bits_truncate(0o600)).expect("mkfifo");
                p
            }
            Input::Link(name, target) => {
                let p = dir.join(name);
                std::os::unix::fs::symlink(target, &p).unwrap();
                p
            }
            Input::Scenario(name, edits, scene) => {
                let mut text = scenario_text(name);
                if let Some(scene) = scene {
                    let sdir = dir.join("scene");
                    std::fs::create_dir_all(&sdir).unwrap();
                    let sp = scene.materialise(&sdir);
                    text = edit_toml(&text, &[set("", "scene", format!("{:?}", sp.display().to_string()))]);
                }
                let p = dir.join(format!("{name}.scenario.toml"));
                std::fs::write(&p, edit_toml(&text, edits)).unwrap();
                p
            }
        }
    }

    /// The path of the scene inside a scenario input (what its refusal must name).
    fn scene_path(&self, dir: &Path) -> Option<PathBuf> {
        match self {
            Input::Scenario(_, _, Some(scene)) => scene_file_name(scene).map(|n| dir.join("scene").join(n)),
            _ => None,
        }
    }
}

fn scene_file_name(i: &Input) -> Option<String> {
    Some(match i {
        Input::Scene(n, _) => format!("{n}.toml"),
        Input::Json(n, _) => format!("{n}.json"),
        Input::Bytes(n, _) | Input::Dir(n) | Input::Missing(n) | Input::Unreadable(n) | Input::Fifo(n) => n.to_string(),
        Input::Link(n, _) => n.to_string(),
        Input::Scenario(..) => return None,
    })
}

/// A test-sized scenario (tests/scenarios/, lockstep, tiny budgets: every row that gets to
/// run must end in seconds) with its scene path made absolute.
fn scenario_path(name: &str) -> PathBuf {
    repo().join(format!("tests/scenarios/{name}.toml"))
}

fn scenario_text(name: &str) -> String {
    let text = std::fs::read_to_string(scenario_path(name)).unwrap();
    text.replace("scene = \"../../config/scenes/", &format!("scene = \"{}/", repo().join("config/scenes").display()))
}

// ---------------------------------------------------------------------------------------
// Rows

/// Which path a refusal must name.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Names {
    /// The row's input file.
    Input,
    /// The scene inside a scenario row.
    Scene,
    /// Nothing (a command-line value).
    Nothing,
}

#[derive(Clone, Debug)]
enum Expect {
    /// Exit code; the path it names; the field (`field `F`` for files, the flag itself on the
    /// command line); a piece of the reason.
    Refused { codes: &'static [i32], names: Names, field: String, reason: &'static str },
    /// Runs; ends with one of these codes.
    Handled { codes: Vec<i32>, says: &'static str },
}

#[derive(Clone, Debug)]
enum Cmd {
    /// `aura plan --scene INPUT --out OUT ARGS...`.
    Plan(Input, Vec<String>),
    /// `aura launch INPUT --out OUT` (a scenario; a scene input is wrapped in the lockstep car
    /// scenario).
    Launch(Input),
    /// `aura ARGS...` with placeholders `{scene}` (the shipped car scene), `{scenario}` (the
    /// tiny car scenario), `{out}`, `{file}` (a plain file), `{dir}` (a directory),
    /// `{missing}`.
    Argv(Vec<&'static str>),
}

#[derive(Clone, Debug)]
struct Row {
    name: String,
    cmd: Cmd,
    expect: Expect,
    budget: Duration,
    /// Runs as uid/gid 65534 when the tests run as root.
    unprivileged: bool,
}

const REFUSAL_BUDGET: Duration = Duration::from_secs(10);

fn plan_args(extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = vec!["--quiet".into()];
    if !extra.iter().any(|x| x.starts_with("--time") || x.starts_with("--iterations")) {
        a.extend(["--iterations".into(), "200".into()]);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// A scene `aura plan` must refuse (exit 1, naming the scene file, the field and the reason).
fn scene_refused(name: &str, input: Input, field: &str, reason: &'static str) -> Row {
    Row {
        name: format!("plan: {name}"),
        cmd: Cmd::Plan(input, plan_args(&[])),
        expect: Expect::Refused { codes: &[PLAN_BAD_INPUT], names: Names::Input, field: file_field(field), reason },
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    }
}

/// The same scene, named by the tiny lockstep scenario: `aura launch` must refuse it (exit 2).
fn scene_refused_in_launch(name: &str, input: Input, field: &str, reason: &'static str) -> Row {
    // A scene that cannot be read is the scenario's field `scene`, with the scene's path.
    let field = if field == "(file)" { "scene" } else { field };
    Row {
        name: format!("launch: scene {name}"),
        cmd: Cmd::Launch(Input::Scenario("car_two_routes", tiny(), Some(Box::new(input)))),
        expect: Expect::Refused {
            codes: &[LAUNCH_BAD_SCENARIO],
            names: Names::Scene,
            field: file_field(field),
            reason,
        },
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    }
}

/// A scenario `aura launch` must refuse (exit 2, naming the scenario, the field, the reason).
fn scenario_refused(name: &str, base: &'static str, edits: Vec<E>, field: &str, reason: &'static str) -> Row {
    let mut all = tiny();
    all.extend(edits);
    Row {
        name: format!("launch: {name}"),
        cmd: Cmd::Launch(Input::Scenario(base, all, None)),
        expect: Expect::Refused {
            codes: &[LAUNCH_BAD_SCENARIO],
            names: Names::Input,
            field: file_field(field),
            reason,
        },
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    }
}

fn file_field(f: &str) -> String {
    format!("field `{f}`")
}

/// Budgets small enough that any scenario that gets to run ends in seconds.
fn tiny() -> Vec<E> {
    vec![
        set("", "max_cycles", 2),
        set("", "max_wall_s", 20.0),
        set("offline", "iterations", 20000),
        set("offline", "retries", 0),
        set("replan", "iterations", 50),
        set("replan", "restart_iterations", 500),
        set("optimise", "samples", 4),
        set("optimise", "steps", 2),
    ]
}

fn handled_plan(name: &str, input: Input, extra: &[&str], codes: &[i32], budget_s: f64) -> Row {
    Row {
        name: format!("plan: {name}"),
        cmd: Cmd::Plan(input, plan_args(extra)),
        expect: Expect::Handled { codes: codes.to_vec(), says: "" },
        budget: Duration::from_secs_f64(budget_s),
        unprivileged: false,
    }
}

fn cli(name: &str, argv: &[&'static str], expect: Expect) -> Row {
    Row {
        name: format!("cli: {name}"),
        cmd: Cmd::Argv(argv.to_vec()),
        expect,
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    }
}

fn flag_refused(codes: &'static [i32], flag: &str, reason: &'static str) -> Expect {
    Expect::Refused { codes, names: Names::Nothing, field: flag.to_string(), reason }
}

fn car(edits: Vec<E>) -> Input {
    Input::Scene("car_two_routes", edits)
}

fn di(edits: Vec<E>) -> Input {
    Input::Scene("di_boxes", edits)
}

fn carj(subs: &[(&'static str, &str)]) -> Input {
    Input::Json("car_two_routes", subs.iter().map(|(a, b)| (*a, b.to_string())).collect())
}

fn dij(subs: &[(&'static str, &str)]) -> Input {
    Input::Json("di_boxes", subs.iter().map(|(a, b)| (*a, b.to_string())).collect())
}

/// The car scene without its obstacles (the `[[obstacles]]` tables), so that `obstacles`
/// can be written as a top-level key of another type.
fn car_obstacles(value: &str) -> Input {
    let mut edits = Vec::new();
    for _ in 0..5 {
        edits.push(sub("[[obstacles]]\n", ""));
    }
    for o in [
        "box = { min = [-3.0, -0.2], max = [2.6, 0.2] }\n",
        "box = { min = [3.6, -0.2], max = [6.0, 0.2] }\n",
        "circle = { center = [-4.5, -2.5], radius = 0.6 }\n",
        "circle = { center = [-4.5, 2.5], radius = 0.6 }\n",
        "circle = { center = [1.0, -3.0], radius = 0.5 }\n",
    ] {
        edits.push(sub(o, ""));
    }
    edits.push(set("", "obstacles", value));
    car(edits)
}

/// Scene rows: each is run through `aura plan` and through `aura launch` (a scenario naming it).
fn scene_rows() -> Vec<(String, Input, String, &'static str)> {
    let mut r: Vec<(String, Input, String, &'static str)> = Vec::new();
    let mut add = |name: &str, input: Input, field: &str, reason: &'static str| {
        r.push((name.to_string(), input, field.to_string(), reason))
    };
    // Unknown and misspelt keys, at every level, TOML and JSON.
    add("toml: unknown top-level key", car(vec![set("", "colour", "\"red\"")]), "colour", "unknown field");
    add(
        "toml: `obstacle` for `obstacles`",
        car(vec![sub("[[obstacles]]", "[[obstacle]]")]),
        "obstacle",
        "unknown field",
    );
    add(
        "toml: `velocty_sigma` in noise",
        di(vec![sub("velocity_sigma", "velocty_sigma")]),
        "noise.velocty_sigma",
        "unknown field",
    );
    add("toml: `[noize]`", car(vec![sub("[noise]", "[noize]")]), "noize", "unknown field");
    add("toml: `wheelbse` in dynamics", car(vec![sub("wheelbase", "wheelbse")]), "dynamics.wheelbse", "unknown field");
    add(
        "toml: `mins` in bounds",
        car(vec![sub("min = [-6.0, -6.0]", "mins = [-6.0, -6.0]")]),
        "bounds.mins",
        "unknown field",
    );
    add(
        "toml: `angel_weight` in metric",
        car(vec![sub("angle_weight", "angel_weight")]),
        "metric.angel_weight",
        "unknown field",
    );
    add("toml: `goal_bais` in sst", car(vec![sub("goal_bias", "goal_bais")]), "sst.goal_bais", "unknown field");
    add("toml: `radious` in goal", car(vec![sub("radius = 0.2", "radious = 0.2")]), "goal.radious", "unknown field");
    add(
        "toml: `mn` in an obstacle box",
        car(vec![sub("box = { min", "box = { mn")]),
        "obstacles[0].box.mn",
        "unknown field `mn`",
    );
    add(
        "toml: `centre` in a circle",
        car(vec![sub("center = [-4.5, -2.5]", "centre = [-4.5, -2.5]")]),
        "obstacles[2].circle.centre",
        "unknown field `centre`",
    );
    add(
        "toml: obstacle kind `triangle`",
        car(vec![sub("box = { min = [3.6", "triangle = { min = [3.6")]),
        "obstacles[1].triangle",
        "unknown field `triangle`",
    );
    add(
        "toml: unknown system",
        car(vec![set("", "system", "\"kinematic_cart\"")]),
        "system",
        "unknown system `kinematic_cart`",
    );
    add(
        "toml: car scene with a double-integrator noise key",
        car(vec![set("noise", "velocity_sigma", 0.1)]),
        "noise.velocity_sigma",
        "kinematic_car",
    );
    add(
        "toml: double-integrator scene with a car noise key",
        di(vec![set("noise", "position_sigma", 0.1)]),
        "noise.position_sigma",
        "double_integrator",
    );
    add(
        "toml: car scene with a double-integrator dynamics key",
        car(vec![set("dynamics", "velocity", "[-0.5, 0.5]")]),
        "dynamics.velocity",
        "kinematic_car",
    );
    add(
        "toml: double-integrator scene with a wheelbase",
        di(vec![set("dynamics", "wheelbase", 0.3)]),
        "dynamics.wheelbase",
        "double_integrator",
    );
    add(
        "toml: double-integrator scene with an angle weight",
        di(vec![set("metric", "angle_weight", 0.5)]),
        "metric.angle_weight",
        "double_integrator",
    );
    add(
        "toml: a scenario's [limits] in a scene",
        di(vec![E::Add("[limits]\nmax_path = 10".into())]),
        "limits",
        "unknown field",
    );
    add("json: unknown top-level key", carj(&[("\"name\"", "\"colour\": 1, \"name\"")]), "colour", "unknown field");
    add(
        "json: `velocty_sigma` in noise",
        dij(&[("velocity_sigma", "velocty_sigma")]),
        "noise.velocty_sigma",
        "unknown field",
    );
    add("json: `obstacle` for `obstacles`", carj(&[("\"obstacles\"", "\"obstacle\"")]), "obstacle", "unknown field");
    add(
        "json: `selection_raduis` in sst",
        carj(&[("selection_radius", "selection_raduis")]),
        "sst.selection_raduis",
        "unknown field",
    );
    add(
        "json: unknown key in dynamics",
        dij(&[("\"acceleration\"", "\"acceleraton\"")]),
        "dynamics.acceleraton",
        "unknown field",
    );
    add(
        "json: unknown key in an obstacle",
        dij(&[("{ \"box\": { \"min\"", "{ \"box\": { \"mn\"")]),
        "obstacles[0].box.mn",
        "unknown field `mn`",
    );
    add("json: duplicate key", carj(&[("\"name\"", "\"name\": \"x\", \"name\"")]), "name", "duplicate field");
    // Wrong types and shapes.
    add("toml: robot_radius a string", car(vec![set("", "robot_radius", "\"big\"")]), "robot_radius", "invalid type");
    add("toml: start a number", car(vec![set("", "start", 5)]), "start", "invalid type");
    add(
        "toml: goal a number",
        car(vec![sub("[goal]\nstate = [0.0, 5.0, 1.5707963]\nradius = 0.2", ""), set("", "goal", 3)]),
        "goal",
        "invalid type",
    );
    add("toml: obstacles a table", car_obstacles("{}"), "obstacles", "invalid type");
    add("toml: obstacles a string", car_obstacles("\"none\""), "obstacles", "invalid type");
    add("toml: obstacles [{}]", car_obstacles("[{}]"), "obstacles[0]", "exactly one of `box` or `circle`");
    add(
        "toml: an obstacle both box and circle",
        car(vec![sub(
            "box = { min = [3.6, -0.2], max = [6.0, 0.2] }",
            "box = { min = [3.6, -0.2], max = [6.0, 0.2] }\ncircle = { center = [0.0, 0.0], radius = 0.1 }",
        )]),
        "obstacles[1]",
        "exactly one",
    );
    add("toml: obstacles [[1, 2]]", car_obstacles("[[1, 2]]"), "obstacles[0][0]", "invalid type");
    add(
        "toml: control_duration a boolean",
        car(vec![set("", "control_duration", true)]),
        "control_duration",
        "invalid type",
    );
    add("toml: speed of one number", car(vec![set("dynamics", "speed", "[0.1]")]), "dynamics.speed", "invalid length");
    add("toml: speed a string", car(vec![set("dynamics", "speed", "\"fast\"")]), "dynamics.speed", "invalid type");
    add(
        "toml: sst a number",
        car(vec![sub("[sst]\nselection_radius = 0.3\npruning_radius = 0.1\ngoal_bias = 0.05", ""), set("", "sst", 1)]),
        "sst",
        "invalid type",
    );
    add("toml: name a number", car(vec![set("", "name", 5)]), "name", "invalid type");
    add(
        "toml: noise sigma a string",
        car(vec![set("noise", "position_sigma", "\"x\"")]),
        "noise.position_sigma",
        "invalid type",
    );
    add(
        "toml: missing robot_radius",
        car(vec![E::Del("", "robot_radius")]),
        "(top level)",
        "missing field `robot_radius`",
    );
    add(
        "toml: missing [sst]",
        car(vec![sub("[sst]\nselection_radius = 0.3\npruning_radius = 0.1\ngoal_bias = 0.05", "")]),
        "(top level)",
        "missing field `sst`",
    );
    add("toml: missing wheelbase", car(vec![E::Del("dynamics", "wheelbase")]), "dynamics.wheelbase", "missing");
    add("toml: missing velocity limits", di(vec![E::Del("dynamics", "velocity")]), "dynamics.velocity", "missing");
    add(
        "json: obstacles an object",
        dij(&[("\"obstacles\": [", "\"obstacles\": {}, \"x\": [")]),
        "obstacles",
        "invalid type",
    );
    add(
        "json: start a string",
        carj(&[("\"start\": [0.0, -5.0, 1.5707963]", "\"start\": \"origin\"")]),
        "start",
        "invalid type",
    );
    // Dimensions.
    add(
        "toml: 2-D bounds on the double integrator",
        di(vec![set("bounds", "min", "[-3.0, -3.0]")]),
        "bounds.min",
        "expected 3 numbers",
    );
    add(
        "toml: 3-D bounds on the car",
        car(vec![set("bounds", "max", "[6.0, 6.0, 6.0]")]),
        "bounds.max",
        "expected 2 numbers",
    );
    add("toml: car start of 2 numbers", car(vec![set("", "start", "[0.0, -5.0]")]), "start", "3 components");
    add("toml: car start of 4 numbers", car(vec![set("", "start", "[0.0, -5.0, 1.57, 0.0]")]), "start", "3 components");
    add(
        "toml: double-integrator goal of 3 numbers",
        di(vec![set("goal", "state", "[2.0, 2.0, 2.5]")]),
        "goal.state",
        "6 components",
    );
    add("toml: empty start", car(vec![set("", "start", "[]")]), "start", "3 components");
    add(
        "toml: 3-D box on the car",
        car(vec![sub("box = { min = [-3.0, -0.2], max", "box = { min = [-3.0, -0.2, 0.0], max")]),
        "obstacles[0].box.min",
        "expected 2 numbers",
    );
    add(
        "toml: 2-D circle on the double integrator",
        di(vec![E::Add("[[obstacles]]\ncircle = { center = [0.0, 0.0], radius = 0.1 }".into())]),
        "obstacles[3].circle.center",
        "expected 3 numbers",
    );
    // Numbers: NaN, infinities, huge, tiny, negative, zero.
    for (v, why) in [("nan", "finite"), ("-0.1", "negative"), ("1e300", "beyond"), ("7.0", "start")] {
        let field = if v == "7.0" { "start" } else { "robot_radius" };
        add(&format!("toml: robot_radius = {v}"), car(vec![set("", "robot_radius", v)]), field, why);
    }
    for (v, why) in [
        ("0.0", "positive"),
        ("-1.0", "positive"),
        ("nan", "finite"),
        ("inf", "finite"),
        ("1e300", "outside"),
        ("1e-300", "outside"),
    ] {
        add(
            &format!("toml: control_duration = {v}"),
            car(vec![set("", "control_duration", v)]),
            "control_duration",
            why,
        );
    }
    for (v, why) in [
        ("0.0", "positive"),
        ("nan", "finite"),
        ("1e-9", "outside"),
        ("1e-5", "checks per edge"),
        ("2.0", "longer than control_duration"),
    ] {
        add(&format!("toml: collision_step = {v}"), car(vec![set("", "collision_step", v)]), "collision_step", why);
    }
    for (v, why) in [("0.0", "positive"), ("-0.3", "positive"), ("nan", "finite"), ("1e300", "outside")] {
        add(&format!("toml: wheelbase = {v}"), car(vec![set("dynamics", "wheelbase", v)]), "dynamics.wheelbase", why);
    }
    for (v, why) in [
        ("[nan, 1.0]", "finite"),
        ("[1.0, -1.0]", "above upper bound"),
        ("[-1e308, 1e308]", "beyond"),
        ("[-inf, 1.0]", "finite"),
    ] {
        add(&format!("toml: speed = {v}"), car(vec![set("dynamics", "speed", v)]), "dynamics.speed", why);
    }
    for (v, why) in [("[-2.0, 2.0]", "π/2"), ("[0.3, -0.3]", "above upper bound"), ("[nan, 0.0]", "finite")] {
        add(&format!("toml: steering = {v}"), car(vec![set("dynamics", "steering", v)]), "dynamics.steering", why);
    }
    for (key, v, field, why) in [
        ("min", "[6.0, 6.0]", "bounds", "below"),
        ("min", "[-6.0, 6.0]", "bounds", "below"),
        ("min", "[-1e9, -1e9]", "bounds.min[0]", "beyond"),
        ("max", "[1e9, 1e9]", "bounds.max[0]", "beyond"),
        ("min", "[-1e308, -6.0]", "bounds.min[0]", "beyond"),
        ("max", "[6.0, 1e308]", "bounds.max[1]", "beyond"),
        ("min", "[nan, -6.0]", "bounds.min[0]", "finite"),
        ("max", "[inf, 6.0]", "bounds.max[0]", "finite"),
    ] {
        add(&format!("toml: bounds.{key} = {v}"), car(vec![set("bounds", key, v)]), field, why);
    }
    add(
        "toml: box with min above max",
        car(vec![sub(
            "box = { min = [3.6, -0.2], max = [6.0, 0.2] }",
            "box = { min = [6.0, 0.2], max = [3.6, -0.2] }",
        )]),
        "obstacles[1].box",
        "above",
    );
    add(
        "toml: box with NaN",
        car(vec![sub("box = { min = [3.6, -0.2]", "box = { min = [nan, -0.2]")]),
        "obstacles[1].box.min[0]",
        "finite",
    );
    add(
        "toml: circle of radius 1e300",
        car(vec![sub("radius = 0.6 }", "radius = 1e300 }")]),
        "obstacles[2].circle.radius",
        "beyond",
    );
    add(
        "toml: circle of radius NaN",
        car(vec![sub("radius = 0.6 }", "radius = nan }")]),
        "obstacles[2].circle.radius",
        "finite",
    );
    add(
        "toml: circle of radius -1",
        car(vec![sub("radius = 0.6 }", "radius = -1.0 }")]),
        "obstacles[2].circle.radius",
        "negative",
    );
    add(
        "toml: circle centre at infinity",
        car(vec![sub("center = [-4.5, -2.5]", "center = [inf, -2.5]")]),
        "obstacles[2].circle.center[0]",
        "finite",
    );
    add("toml: circle covering the start", car(vec![sub("radius = 0.5 }", "radius = 3.0 }")]), "start", "collides");
    for (v, why) in [
        ("[nan, -5.0, 0.0]", "finite"),
        ("[0.0, -5.0, inf]", "finite"),
        ("[0.0, -9.0, 0.0]", "outside the bounds"),
        ("[0.0, 0.0, 0.0]", "collides"),
        ("[1e308, 0.0, 0.0]", "beyond"),
    ] {
        let field = match v {
            "[nan, -5.0, 0.0]" | "[1e308, 0.0, 0.0]" => "start[0]",
            "[0.0, -5.0, inf]" => "start[2]",
            _ => "start",
        };
        add(&format!("toml: start = {v}"), car(vec![set("", "start", v)]), field, why);
    }
    for (v, why) in
        [("[0.0, 9.0, 0.0]", "outside the bounds"), ("[5.0, 0.0, 0.0]", "collides"), ("[0.0, nan, 0.0]", "finite")]
    {
        add(
            &format!("toml: goal.state = {v}"),
            car(vec![set("goal", "state", v)]),
            if why == "finite" { "goal.state[1]" } else { "goal.state" },
            why,
        );
    }
    add(
        "toml: double-integrator start faster than its limit",
        di(vec![set("", "start", "[-2.0, -2.0, 0.5, 5.0, 0.0, 0.0]")]),
        "start",
        "state bounds",
    );
    for (v, why) in
        [("0.0", "positive"), ("-1.0", "positive"), ("nan", "finite"), ("1e300", "outside"), ("1e-300", "outside")]
    {
        add(&format!("toml: goal.radius = {v}"), car(vec![set("goal", "radius", v)]), "goal.radius", why);
    }
    for (v, why) in
        [("0.0", "positive"), ("-1.0", "positive"), ("nan", "finite"), ("1e7", "outside"), ("1e-300", "outside")]
    {
        add(
            &format!("toml: position_weight = {v}"),
            car(vec![set("metric", "position_weight", v)]),
            "metric.position_weight",
            why,
        );
    }
    add("toml: angle_weight = 0", car(vec![set("metric", "angle_weight", 0.0)]), "metric.angle_weight", "positive");
    add("toml: angle_weight = inf", car(vec![set("metric", "angle_weight", "inf")]), "metric.angle_weight", "finite");
    add(
        "toml: velocity_weight = -1",
        di(vec![set("metric", "velocity_weight", -1.0)]),
        "metric.velocity_weight",
        "positive",
    );
    for (k, v, why) in [
        ("selection_radius", "0.0", "positive"),
        ("selection_radius", "1e-300", "outside"),
        ("selection_radius", "1e300", "outside"),
        ("selection_radius", "nan", "finite"),
        ("pruning_radius", "1e-300", "outside"),
        ("pruning_radius", "-1.0", "positive"),
        ("pruning_radius", "1e300", "outside"),
        ("goal_bias", "-0.1", "negative"),
        ("goal_bias", "1.5", "probability"),
        ("goal_bias", "nan", "finite"),
    ] {
        add(&format!("toml: sst.{k} = {v}"), car(vec![set("sst", k, v)]), &format!("sst.{k}"), why);
    }
    for (k, v, why) in [
        ("position_sigma", "-1.0", "negative"),
        ("position_sigma", "nan", "finite"),
        ("position_sigma", "1e300", "beyond"),
        ("position_sigma", "100.0", "workspace"),
        ("angle_sigma", "inf", "finite"),
    ] {
        add(&format!("toml: noise.{k} = {v}"), car(vec![set("noise", k, v)]), &format!("noise.{k}"), why);
    }
    add(
        "toml: double-integrator velocity_sigma = 50",
        di(vec![set("noise", "velocity_sigma", 50.0)]),
        "noise.velocity_sigma",
        "workspace",
    );
    add(
        "toml: double-integrator velocity [1, -1]",
        di(vec![set("dynamics", "velocity", "[1.0, -1.0]")]),
        "dynamics.velocity",
        "above upper bound",
    );
    add(
        "toml: double-integrator velocity ±1e308",
        di(vec![set("dynamics", "velocity", "[-1e308, 1e308]")]),
        "dynamics.velocity",
        "beyond",
    );
    add(
        "toml: double-integrator acceleration NaN",
        di(vec![set("dynamics", "acceleration", "[nan, 0.2]")]),
        "dynamics.acceleration",
        "finite",
    );
    add("json: NaN literal", carj(&[("\"robot_radius\": 0.1", "\"robot_radius\": NaN")]), "robot_radius", "");
    add("json: 1e999", carj(&[("\"robot_radius\": 0.1", "\"robot_radius\": 1e999")]), "robot_radius", "out of range");
    add(
        "json: a byte-order mark",
        Input::Bytes("bom.json", {
            let mut v = "\u{feff}".as_bytes().to_vec();
            v.extend(std::fs::read(repo().join("config/scenes/neutral/car_two_routes.json")).unwrap());
            v
        }),
        "(top level)",
        "JSON object",
    );
    add("toml: an integer beyond i64", car(vec![set("", "robot_radius", "99999999999999999999")]), "(syntax)", "");
    add(
        "toml: a datetime for a number",
        car(vec![set("", "robot_radius", "1979-05-27T07:32:00Z")]),
        "robot_radius",
        "invalid type",
    );
    add("json: bounds ±1e9", carj(&[("\"min\": [-6.0, -6.0]", "\"min\": [-1e9, -1e9]")]), "bounds.min[0]", "beyond");
    add(
        "json: pruning radius 1e-300",
        carj(&[("\"pruning_radius\": 0.1", "\"pruning_radius\": 1e-300")]),
        "sst.pruning_radius",
        "outside",
    );
    add("json: negative goal radius", dij(&[("\"radius\": 0.2", "\"radius\": -0.2")]), "goal.radius", "positive");
    // Whole files.
    add("toml: empty file", Input::Bytes("empty.toml", vec![]), "(top level)", "empty");
    add("json: empty file", Input::Bytes("empty.json", vec![]), "(top level)", "empty");
    add(
        "toml: only whitespace and comments",
        Input::Bytes("blank.toml", b"  \n# nothing\n".to_vec()),
        "(top level)",
        "missing field",
    );
    add(
        "toml: binary garbage",
        Input::Bytes("garbage.toml", (0..4096u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect()),
        "(file)",
        "UTF-8",
    );
    add(
        "json: binary garbage",
        Input::Bytes("garbage.json", (0..4096u32).map(|i| (i.wrapping_mul(40503) >> 7) as u8).collect()),
        "(file)",
        "UTF-8",
    );
    add("toml: text garbage", Input::Bytes("words.toml", b"this is not a scene\n".to_vec()), "(syntax)", "");
    add("toml: duplicate key", car(vec![set("", "robot_radius", "0.1\nrobot_radius = 0.2")]), "(syntax)", "duplicate");
    add("toml: trailing garbage", car(vec![E::Add("}}} trailing".into())]), "(syntax)", "");
    add(
        "json: trailing garbage",
        carj(&[(
            "\"noise\": { \"position_sigma\": 0.0025, \"angle_sigma\": 0.025 }\n}",
            "\"noise\": { \"position_sigma\": 0.0025, \"angle_sigma\": 0.025 }\n} trailing",
        )]),
        "(syntax)",
        "trailing",
    );
    add(
        "json: a second value after the scene",
        dij(&[("\"noise\": { \"velocity_sigma\": 0.003 }\n}", "\"noise\": { \"velocity_sigma\": 0.003 }\n} {}")]),
        "(syntax)",
        "trailing",
    );
    add("json: a top-level array", Input::Bytes("array.json", b"[1, 2, 3]".to_vec()), "(top level)", "JSON object");
    add(
        "json: nested 100 000 deep",
        Input::Bytes("deep.json", format!("{{\"name\": {}", "[".repeat(100_000)).into_bytes()),
        "name",
        "invalid type",
    );
    add(
        "toml: nested 100 000 deep",
        Input::Bytes("deep.toml", format!("x = {}", "[".repeat(100_000)).into_bytes()),
        "(syntax)",
        "",
    );
    add(
        "toml: inline tables 50 000 deep",
        Input::Bytes("deep2.toml", format!("x = {}", "{a=".repeat(50_000)).into_bytes()),
        "(syntax)",
        "",
    );
    add("a directory", Input::Dir("dir.toml"), "(file)", "not a regular file");
    add("a missing file", Input::Missing("missing.toml"), "(file)", "No such file");
    add("a FIFO nobody writes", Input::Fifo("fifo.toml"), "(file)", "not a regular file");
    add("a link to /dev/zero", Input::Link("zero.toml", "/dev/zero"), "(file)", "not a regular file");
    add(
        "a 20 MB file",
        Input::Bytes("huge.toml", {
            let mut v = b"# ".to_vec();
            v.resize(20 << 20, b'x');
            v
        }),
        "(file)",
        "larger than",
    );
    add("an unknown extension", Input::Bytes("scene.yaml", b"name: x".to_vec()), "(file)", "unknown scene format");
    add("no extension", Input::Bytes("scene", b"name = 'x'".to_vec()), "(file)", "unknown scene format");
    add(
        "a scenario given as a scene",
        Input::Bytes("car.toml", scenario_text("car_two_routes").into_bytes()),
        "bridge",
        "unknown field",
    );
    add(
        "200 000 obstacles × 20 checks per edge",
        Input::Bytes("crowd.json", many_obstacles(200_000)),
        "obstacles",
        "per edge",
    );
    r
}

/// The car scene in JSON with `n` small boxes far from start and goal instead of its own.
fn many_obstacles(n: usize) -> Vec<u8> {
    let text = std::fs::read_to_string(repo().join("config/scenes/neutral/car_two_routes.json")).unwrap();
    let start = text.find("\"obstacles\": [").expect("obstacles") + "\"obstacles\": [".len();
    let end = start + text[start..].find("\n  ],").expect("end of obstacles");
    let mut boxes = Vec::with_capacity(n);
    let columns = 200;
    for i in 0..n {
        let x = 5.0 + 0.9 * (i % columns) as f64 / columns as f64;
        let y = -5.9 + 11.8 * (i / columns) as f64 / (n / columns + 1) as f64;
        boxes.push(format!("{{\"box\":{{\"min\":[{x:.5},{y:.5}],\"max\":[{:.5},{:.5}]}}}}", x + 0.001, y + 0.001));
    }
    format!("{}{}{}", &text[..start], boxes.join(","), &text[end..]).into_bytes()
}

fn rows() -> Vec<Row> {
    let mut rows = Vec::new();
    for (name, input, field, reason) in scene_rows() {
        rows.push(scene_refused(&name, input.clone(), &field, reason));
        rows.push(scene_refused_in_launch(&name, input, &field, reason));
    }
    // Unreadable: root reads a mode-000 file, so the row drops to uid 65534 when root.
    // The same file named by a scenario: the scenario's field `scene` with the reason.
    for (kind, mut r) in [
        (
            "plan",
            scene_refused(
                "an unreadable file (mode 000)",
                Input::Unreadable("unreadable.toml"),
                "(file)",
                "ermission denied",
            ),
        ),
        (
            "launch",
            scene_refused_in_launch(
                "an unreadable file (mode 000)",
                Input::Unreadable("unreadable.toml"),
                "(file)",
                "ermission denied",
            ),
        ),
    ] {
        r.unprivileged = true;
        r.name =
            format!("{kind}: {} (uid 65534 when the tests run as root)", r.name.split_once(": ").map_or("", |x| x.1));
        rows.push(r);
    }

    // Scenarios.
    let c = "car_two_routes";
    let d = "di_boxes";
    let s =
        |name: &str, edits: Vec<E>, field: &str, reason: &'static str| scenario_refused(name, c, edits, field, reason);
    let mut add = |r: Row| rows.push(r);
    add(s("unknown top-level key", vec![set("", "plannr", "\"sst\"")], "plannr", "unknown field"));
    add(s("unknown key in [offline]", vec![set("offline", "iteratons", 10)], "offline.iteratons", "unknown field"));
    add(s("unknown key in [replan]", vec![set("replan", "plan", 3)], "replan.plan", "unknown field"));
    add(s("unknown key in [optimise]", vec![set("optimise", "sample", 3)], "optimise.sample", "unknown field"));
    add(s("unknown key in [limits]", vec![set("limits", "max_pth", 3)], "limits.max_pth", "unknown field"));
    add(s(
        "unknown key in [supervision]",
        vec![set("supervision", "restarts", 3)],
        "supervision.restarts",
        "unknown field",
    ));
    add(s("unknown section", vec![E::Add("[optimize]\nsamples = 3".into())], "optimize", "unknown field"));
    add(s("missing planner", vec![E::Del("", "planner")], "(top level)", "missing field `planner`"));
    add(s("missing scene", vec![E::Del("", "scene")], "(top level)", "missing field `scene`"));
    add(s("unknown planner", vec![set("", "planner", "\"rrt-connect\"")], "planner", "unknown variant"));
    add(s("unknown clock", vec![set("", "clock", "\"fast\"")], "clock", "unknown variant"));
    add(s("clock capitalised", vec![set("", "clock", "\"Lockstep\"")], "clock", "unknown variant"));
    add(s("planner with an underscore", vec![set("", "planner", "\"ao_rrt\"")], "planner", "unknown"));
    add(s("planner capitalised", vec![set("", "planner", "\"SST\"")], "planner", "unknown"));
    add(s("seed a float", vec![set("", "seed", 1.5)], "seed", "invalid type"));
    add(s("dt a string", vec![set("", "dt", "\"1 s\"")], "dt", "invalid type"));
    add(s("max_cycles beyond u64 as a float", vec![set("", "max_cycles", "1e30")], "max_cycles", "invalid type"));
    add(s("seed negative", vec![set("", "seed", -1)], "seed", "invalid value"));
    add(s("seed a string", vec![set("", "seed", "\"x\"")], "seed", "invalid type"));
    add(s("max_cycles a string", vec![set("", "max_cycles", "\"many\"")], "max_cycles", "invalid type"));
    add(s("max_cycles beyond i64", vec![set("", "max_cycles", "18446744073709551615")], "(syntax)", ""));
    add(s("max_cycles = 0", vec![set("", "max_cycles", 0)], "max_cycles", "at least 1"));
    add(s("name empty", vec![set("", "name", "\"\"")], "name", "empty"));
    add(s("name with a path", vec![set("", "name", "\"../../escape\"")], "name", "/"));
    for (v, why) in [
        ("0.0", "positive"),
        ("-1.0", "positive"),
        ("nan", "positive"),
        ("inf", "positive"),
        ("1e300", "outside"),
        ("1e-9", "outside"),
        ("1000.0", "checks per edge"),
    ] {
        add(s(&format!("dt = {v}"), vec![set("", "dt", v)], "dt", why));
    }
    for (v, why) in [("0.0", "positive"), ("-0.1", "positive"), ("nan", "positive"), ("1e300", "outside")] {
        add(s(
            &format!("time_scale = {v}"),
            vec![set("", "time_scale", v), set("", "clock", "\"realtime\"")],
            "time_scale",
            why,
        ));
    }
    add(s(
        "time_scale making one cycle longer than max_wall_s",
        vec![set("", "time_scale", 100.0), set("", "clock", "\"realtime\"")],
        "time_scale",
        "max_wall_s",
    ));
    // now + offline.seconds × time_scale × 1e9 ns would wrap a u64 deadline.
    for (field, section, key) in
        [("offline.seconds", "offline", "seconds"), ("replan.restart_seconds", "replan", "restart_seconds")]
    {
        add(s(
            &format!("realtime {field} = 1e6 at time_scale 1e5 (a deadline past u64 ns)"),
            vec![
                set("", "clock", "\"realtime\""),
                set("", "time_scale", 1e5),
                set("", "max_wall_s", 1e6),
                set(section, key, 1e6),
            ],
            field,
            "a deadline may lie at most",
        ));
    }
    for (v, why) in [("-1.0", ">= 0"), ("nan", ">= 0"), ("inf", ">= 0"), ("1e6", "workspace"), ("1e300", "workspace")] {
        add(s(&format!("noise_scale = {v}"), vec![set("", "noise_scale", v)], "noise_scale", why));
    }
    add(scenario_refused(
        "double integrator noise_scale = 1e6",
        d,
        vec![set("", "noise_scale", "1e6")],
        "noise_scale",
        "workspace",
    ));
    for (v, why) in [("0.0", "positive"), ("nan", "positive"), ("1e300", "at most")] {
        add(s(&format!("max_wall_s = {v}"), vec![set("", "max_wall_s", v)], "max_wall_s", why));
    }
    add(s("bridge an unknown word", vec![set("", "bridge", "\"simulator\"")], "bridge", "expected \"builtin\""));
    add(s("bridge an empty command", vec![set("", "bridge", "[]")], "bridge", "empty"));
    add(s("bridge a number", vec![set("", "bridge", 5)], "bridge", ""));
    add(s("bridge capitalised", vec![set("", "bridge", "\"Builtin\"")], "bridge", "expected \"builtin\""));
    add(s("bridge [\"\"]", vec![set("", "bridge", "[\"\"]")], "bridge", "empty"));
    add(s(
        "bridge [\"builtin\"] (a program of that name)",
        vec![set("", "bridge", "[\"builtin\"]")],
        "bridge",
        "not found",
    ));
    add(s("bridge a list of numbers", vec![set("", "bridge", "[1, 2]")], "bridge", ""));
    add(s(
        "bridge command missing",
        vec![set("", "bridge", "[\"/nonexistent/aura-bridge\"]")],
        "bridge",
        "does not exist",
    ));
    add(s(
        "bridge command not on PATH",
        vec![set("", "bridge", "[\"aura-no-such-bridge-program\"]")],
        "bridge",
        "not found",
    ));
    add(s(
        "bridge command not executable",
        vec![set("", "bridge", format!("[{:?}]", repo().join("README.md").display().to_string()))],
        "bridge",
        "not executable",
    ));
    add(s("bridge command a directory", vec![set("", "bridge", "[\"/tmp\"]")], "bridge", "not executable"));
    for (section, key, v, why) in [
        ("offline", "iterations", "0", "at least 1"),
        ("offline", "iterations", "-1", "invalid value"),
        ("offline", "iterations", "1000000000000", "longer than the whole run"),
        ("offline", "seconds", "0.0", "positive"),
        ("offline", "seconds", "nan", "positive"),
        ("offline", "seconds", "1e300", "at most"),
        ("offline", "retries", "1000000000", "longer than the whole run"),
        ("offline", "retries", "-1", "invalid value"),
        ("replan", "iterations", "0", "at least 1"),
        ("replan", "iterations", "1000000000000", "longer than the whole run"),
        ("replan", "fraction", "0.0", "(0, 1]"),
        ("replan", "fraction", "1.5", "(0, 1]"),
        ("replan", "fraction", "nan", "(0, 1]"),
        ("replan", "plans", "0", "at least 1"),
        ("replan", "plans", "1000000000", "memory"),
        ("replan", "restart_threshold", "0.0", "positive"),
        ("replan", "restart_threshold", "nan", "positive"),
        ("replan", "restart_threshold", "1e300", "at most"),
        ("replan", "restart_iterations", "0", "at least 1"),
        ("replan", "restart_iterations", "1000000000000", "longer than the whole run"),
        ("replan", "restart_seconds", "0.0", "positive"),
        ("replan", "restart_seconds", "1e300", "at most"),
        ("replan", "max_nodes", "0", "at least 1"),
        ("replan", "max_nodes", "-1", "invalid value"),
        ("replan", "max_nodes", "1000000000000", "at most"),
        ("replan", "reserve_mib", "4096", "at most"),
        ("replan", "reserve_mib", "-1", "invalid value"),
        ("replan", "stop_margin", "-0.01", ">= 0"),
        ("replan", "stop_margin", "nan", ">= 0"),
        ("replan", "stop_margin", "1e300", "at most"),
        ("optimise", "samples", "0", "at least 1"),
        ("optimise", "samples", "1000000000", "memory"),
        ("optimise", "steps", "0", "at least 1"),
        ("optimise", "steps", "1000000000000", "per cycle"),
        ("optimise", "learning_rate", "0.0", "positive"),
        ("optimise", "learning_rate", "nan", "positive"),
        ("optimise", "learning_rate", "1e300", "at most"),
        ("optimise", "fraction", "2.0", "(0, 1]"),
        ("limits", "max_path", "0", "at least 1"),
        ("limits", "max_path", "1000000000000", "memory"),
        ("limits", "max_children", "0", "at least 1"),
        ("limits", "max_children", "1000000000", "memory"),
        ("limits", "max_tree_edges", "1000000000000", "memory"),
        ("limits", "max_tree_edges", "-5", "invalid value"),
        ("supervision", "health_timeout_s", "0.0", "at least"),
        ("supervision", "health_timeout_s", "-1.0", "at least"),
        ("supervision", "health_timeout_s", "nan", "at least"),
        ("supervision", "health_timeout_s", "1e300", "at most"),
        ("supervision", "stop_timeout_s", "0.0", "positive"),
        ("supervision", "stop_timeout_s", "1e300", "at most"),
        ("supervision", "backoff_ms", "18446744073709551615", "(syntax)"),
        ("supervision", "backoff_ms", "9000000000000000000", "back-off"),
        ("supervision", "max_restarts", "1000000", "back-off"),
    ] {
        let field = if why == "(syntax)" { "(syntax)".to_string() } else { format!("{section}.{key}") };
        let why = if why == "(syntax)" { "" } else { why };
        let mut edits = vec![set(section, key, v)];
        if section == "supervision" {
            // The section is optional: give it in full so only the one field is bad.
            edits = ["max_restarts = 3", "backoff_ms = 200", "health_timeout_s = 60.0", "stop_timeout_s = 2.0"]
                .iter()
                .map(|kv| {
                    let (k, val) = kv.split_once(" = ").unwrap();
                    let k: &'static str = Box::leak(k.to_string().into_boxed_str());
                    set("supervision", k, if k == key { v } else { val })
                })
                .collect();
        }
        add(s(&format!("{section}.{key} = {v}"), edits, &field, why));
    }
    add(s(
        "limits making the plan-set slice huge",
        vec![set("limits", "max_path", 2_000_000), set("replan", "plans", 64)],
        "limits.max_path",
        "memory",
    ));
    add(s(
        "iceoryx2_config missing",
        vec![set("", "iceoryx2_config", "\"/nonexistent/iceoryx2.toml\"")],
        "iceoryx2_config",
        "cannot read",
    ));
    add(s(
        "iceoryx2_config garbage",
        vec![set("", "iceoryx2_config", format!("{:?}", repo().join("README.md").display().to_string()))],
        "iceoryx2_config",
        "",
    ));
    // Scenario files themselves.
    let whole = |name: &str, input: Input, field: &str, reason: &'static str| Row {
        name: format!("launch: {name}"),
        cmd: Cmd::Launch(input),
        expect: Expect::Refused {
            codes: &[LAUNCH_BAD_SCENARIO],
            names: Names::Input,
            field: file_field(field),
            reason,
        },
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    };
    add(whole("an empty scenario file", Input::Bytes("empty.toml", vec![]), "(top level)", "empty"));
    add(whole(
        "a binary scenario file",
        Input::Bytes("bin.toml", vec![0xff, 0xfe, 0x00, 0x01, 0x80]),
        "(file)",
        "UTF-8",
    ));
    add(whole(
        "a scenario with trailing garbage",
        Input::Scenario(c, vec![E::Add("]] trailing".into())], None),
        "(syntax)",
        "",
    ));
    add(whole("a scenario that is a directory", Input::Dir("dir.toml"), "(file)", "not a regular file"));
    add(whole("a missing scenario", Input::Missing("missing.toml"), "(file)", "No such file"));
    add(whole("a scenario FIFO", Input::Fifo("fifo.toml"), "(file)", "not a regular file"));
    add(whole(
        "a scene given as the scenario",
        Input::Bytes("scene.toml", std::fs::read(repo().join("config/scenes/car_two_routes.toml")).unwrap()),
        "bounds",
        "unknown field",
    ));
    let mut unreadable = whole(
        "an unreadable scenario (mode 000)",
        Input::Unreadable("unreadable-scenario.toml"),
        "(file)",
        "ermission denied",
    );
    unreadable.unprivileged = true;
    add(unreadable);
    let scene_of = |name: &str, scene: Input, field: &str, reason: &'static str| Row {
        name: format!("launch: {name}"),
        cmd: Cmd::Launch(Input::Scenario(c, tiny(), Some(Box::new(scene)))),
        expect: Expect::Refused {
            codes: &[LAUNCH_BAD_SCENARIO],
            names: Names::Input,
            field: file_field(field),
            reason,
        },
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    };
    add(scene_of("scene path missing", Input::Missing("nope.toml"), "scene", "No such file"));
    add(scene_of("scene path a directory", Input::Dir("scenedir.toml"), "scene", "not a regular file"));
    add(scene_of("scene path a FIFO", Input::Fifo("scenefifo.toml"), "scene", "not a regular file"));
    add(s("scene path empty", vec![set("", "scene", "\"\"")], "scene", ""));
    add(Row {
        name: "launch: a scenario naming itself as its scene".into(),
        cmd: Cmd::Launch(Input::Scenario(
            c,
            {
                let mut t = tiny();
                t.push(set("", "scene", "\"car_two_routes.scenario.toml\""));
                t
            },
            None,
        )),
        expect: Expect::Refused {
            codes: &[LAUNCH_BAD_SCENARIO],
            names: Names::Input,
            field: file_field("bridge"),
            reason: "unknown field",
        },
        budget: REFUSAL_BUDGET,
        unprivileged: false,
    });
    // A scene at the cost cap (10⁶ obstacle tests per edge): lockstep budgets that no machine
    // could do within max_wall_s (20 s here) are refused.
    let heavy_scene = || {
        let text = String::from_utf8(many_obstacles(100)).unwrap();
        Box::new(Input::Bytes(
            "heaviest.json",
            text.replacen("\"collision_step\": 0.05", "\"collision_step\": 1e-4", 1).into_bytes(),
        ))
    };
    for (field, edits) in [
        ("offline.iterations", vec![set("offline", "iterations", 100_000)]),
        ("replan.iterations", vec![set("offline", "iterations", 1000), set("replan", "iterations", 300_000)]),
        (
            "replan.restart_iterations",
            vec![set("offline", "iterations", 1000), set("replan", "restart_iterations", 300_000)],
        ),
    ] {
        let mut all = tiny();
        all.extend(edits);
        add(Row {
            name: format!("launch: {field} beyond what max_wall_s allows on a scene at the cost cap"),
            cmd: Cmd::Launch(Input::Scenario(c, all, Some(heavy_scene()))),
            expect: Expect::Refused {
                codes: &[LAUNCH_BAD_SCENARIO],
                names: Names::Input,
                field: file_field(field),
                reason: "longer than the whole run",
            },
            budget: REFUSAL_BUDGET,
            unprivileged: false,
        });
    }
    add(s(
        "iceoryx2_config a directory",
        vec![set("", "iceoryx2_config", "\"/tmp\"")],
        "iceoryx2_config",
        "not a regular file",
    ));

    // aura plan: command-line values.
    let p = |name: &str, argv: &[&'static str], expect: Expect| cli(&format!("plan {name}"), argv, expect);
    let base = ["plan", "--scene", "{scene}", "--out", "{out}", "--quiet"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> { base.iter().chain(extra).copied().collect() };
    add(p("--time=-1", &with(&["--time=-1"]), flag_refused(&[PLAN_BAD_INPUT], "--time", "positive")));
    add(p("--time -1 (read as a flag)", &with(&["--time", "-1"]), flag_refused(&[USAGE], "-1", "unexpected argument")));
    add(p("--time 0", &with(&["--time", "0"]), flag_refused(&[PLAN_BAD_INPUT], "--time", "positive")));
    add(p("--time nan", &with(&["--time", "nan"]), flag_refused(&[PLAN_BAD_INPUT], "--time", "positive")));
    add(p("--time inf", &with(&["--time", "inf"]), flag_refused(&[PLAN_BAD_INPUT], "--time", "at most")));
    add(p("--time 1e300", &with(&["--time", "1e300"]), flag_refused(&[PLAN_BAD_INPUT], "--time", "at most")));
    add(p("--time abc", &with(&["--time", "abc"]), flag_refused(&[USAGE], "--time", "invalid")));
    add(p("--time ''", &with(&["--time", ""]), flag_refused(&[USAGE], "--time", "invalid")));
    add(p(
        "--iterations 0",
        &with(&["--iterations", "0"]),
        flag_refused(&[PLAN_BAD_INPUT], "--iterations", "at least 1"),
    ));
    add(p("--iterations=-5", &with(&["--iterations=-5"]), flag_refused(&[USAGE], "--iterations", "invalid")));
    add(p("--iterations 1e3", &with(&["--iterations", "1e3"]), flag_refused(&[USAGE], "--iterations", "invalid")));
    add(p(
        "--iterations 2^64",
        &with(&["--iterations", "18446744073709551616"]),
        flag_refused(&[USAGE], "--iterations", "invalid"),
    ));
    add(p(
        "--iterations 1e12",
        &with(&["--iterations", "1000000000000"]),
        flag_refused(&[PLAN_BAD_INPUT], "--iterations", "at most"),
    ));
    for (name, argv) in [
        ("--stop-margin=-0.1", ["--iterations", "10", "--stop-margin=-0.1", "--batch=1"]),
        ("--stop-margin nan", ["--iterations", "10", "--stop-margin", "nan"]),
        ("--stop-margin inf", ["--iterations", "10", "--stop-margin", "inf"]),
    ] {
        add(p(name, &with(&argv), flag_refused(&[PLAN_BAD_INPUT], "--stop-margin", "[0, 1e6]")));
    }
    add(p(
        "--batch 0",
        &with(&["--iterations", "10", "--batch", "0"]),
        flag_refused(&[PLAN_BAD_INPUT], "--batch", "between"),
    ));
    add(p(
        "--batch 1e9 --parallel",
        &with(&["--iterations", "10", "--batch", "1000000000", "--parallel"]),
        flag_refused(&[PLAN_BAD_INPUT], "--batch", "between"),
    ));
    add(p(
        "--batch 65536 --parallel with 10 000 checks per edge",
        &[
            "plan",
            "--scene",
            "{slow-scene}",
            "--out",
            "{out}",
            "--quiet",
            "--time",
            "1",
            "--parallel",
            "--batch",
            "65536",
        ],
        flag_refused(&[PLAN_BAD_INPUT], "--batch", "not interrupted by --time"),
    ));
    add(p(
        "--batch 65536 --parallel on the shipped car",
        &with(&["--time", "1", "--parallel", "--batch", "65536"]),
        flag_refused(&[PLAN_BAD_INPUT], "--batch", "--batch 14545 or less"),
    ));
    add(p("--batch -1", &with(&["--iterations", "10", "--batch=-1"]), flag_refused(&[USAGE], "--batch", "invalid")));
    add(p(
        "--planner rrt",
        &with(&["--iterations", "10", "--planner", "rrt"]),
        flag_refused(&[USAGE], "--planner", "rrt"),
    ));
    add(p("--planner ''", &with(&["--iterations", "10", "--planner", ""]), flag_refused(&[USAGE], "--planner", "")));
    add(p("--seed=-1", &with(&["--iterations", "10", "--seed=-1"]), flag_refused(&[USAGE], "--seed", "invalid")));
    add(p("--seed abc", &with(&["--iterations", "10", "--seed", "abc"]), flag_refused(&[USAGE], "--seed", "invalid")));
    add(p(
        "--seed 2^64",
        &with(&["--iterations", "10", "--seed", "18446744073709551616"]),
        flag_refused(&[USAGE], "--seed", "invalid"),
    ));
    add(p("no budget", &base, flag_refused(&[USAGE], "--time", "required")));
    add(p(
        "no --scene",
        &["plan", "--out", "{out}", "--iterations", "10"],
        flag_refused(&[USAGE], "--scene", "required"),
    ));
    add(p(
        "--scene missing",
        &["plan", "--scene", "{missing}", "--out", "{out}", "--iterations", "10"],
        flag_refused(&[PLAN_BAD_INPUT], "{missing}", "No such file"),
    ));
    add(p(
        "--scene a directory",
        &["plan", "--scene", "{dir}", "--out", "{out}", "--iterations", "10"],
        flag_refused(&[PLAN_BAD_INPUT], "{dir}", "not a regular file"),
    ));
    add(p(
        "--out a file",
        &["plan", "--scene", "{scene}", "--out", "{file}", "--iterations", "10", "--quiet"],
        flag_refused(&[PLAN_BAD_INPUT], "{file}", ""),
    ));
    add(p(
        "--out under a file",
        &["plan", "--scene", "{scene}", "--out", "{file}/sub", "--iterations", "10", "--quiet"],
        flag_refused(&[PLAN_BAD_INPUT], "{file}/sub", ""),
    ));
    add(p(
        "--out in /proc",
        &["plan", "--scene", "{scene}", "--out", "/proc/aura-bad-input", "--iterations", "10", "--quiet"],
        flag_refused(&[PLAN_BAD_INPUT], "/proc/aura-bad-input", ""),
    ));
    add(p(
        "an unknown flag",
        &with(&["--iterations", "10", "--frobnicate"]),
        flag_refused(&[USAGE], "--frobnicate", "unexpected"),
    ));
    add(cli("an unknown command", &["frobnicate"], flag_refused(&[USAGE], "frobnicate", "unrecognized")));
    add(cli("no command", &[], flag_refused(&[USAGE], "Usage", "")));
    // aura launch: command-line values.
    let l = |name: &str, argv: &[&'static str], expect: Expect| cli(&format!("launch {name}"), argv, expect);
    add(l("no scenario", &["launch"], flag_refused(&[USAGE], "SCENARIO", "required")));
    add(l(
        "a missing scenario",
        &["launch", "{missing}", "--out", "{out}"],
        flag_refused(&[LAUNCH_BAD_SCENARIO], "{missing}", "No such file"),
    ));
    add(l(
        "a directory as the scenario",
        &["launch", "{dir}", "--out", "{out}"],
        flag_refused(&[LAUNCH_BAD_SCENARIO], "{dir}", "not a regular file"),
    ));
    add(l(
        "--out a file",
        &["launch", "{scenario}", "--out", "{file}"],
        flag_refused(LAUNCH_OUT_REFUSED, "{file}", ""),
    ));
    add(l(
        "--out under a file",
        &["launch", "{scenario}", "--out", "{file}/run"],
        flag_refused(LAUNCH_OUT_REFUSED, "{file}/run", ""),
    ));
    add(l(
        "--out in /proc",
        &["launch", "{scenario}", "--out", "/proc/aura-bad-input"],
        flag_refused(LAUNCH_OUT_REFUSED, "/proc/aura-bad-input", ""),
    ));
    add(l("an extra argument", &["launch", "{scenario}", "extra"], flag_refused(&[USAGE], "extra", "unexpected")));
    // Paths as the OS gives them: a non-UTF-8 scenario is a path (missing here); a
    // non-UTF-8 run directory is refused, since the group's processes get it as text.
    add(l(
        "a non-UTF-8 scenario path",
        &["launch", "{non-utf8}", "--out", "{out}"],
        flag_refused(&[LAUNCH_BAD_SCENARIO], "", "No such file"),
    ));
    add(l(
        "--out a non-UTF-8 run directory",
        &["launch", "{scenario}", "--out", "{non-utf8}"],
        flag_refused(&[6], "", "the path is not UTF-8"),
    ));
    add(l(
        "--out twice",
        &["launch", "{scenario}", "--out", "{out}", "--out", "{out}"],
        flag_refused(&[USAGE], "--out", "cannot be used multiple times"),
    ));
    add(l(
        "--out empty",
        &["launch", "{scenario}", "--out", ""],
        flag_refused(&[USAGE], "--out", "a value is required"),
    ));
    add(cli(
        "plan --scene twice",
        &["plan", "--scene", "{scene}", "--scene", "{scene}", "--out", "{out}", "--iterations", "10"],
        flag_refused(&[USAGE], "--scene", "cannot be used multiple times"),
    ));
    add(cli(
        "plan --planner SST",
        &["plan", "--scene", "{scene}", "--out", "{out}", "--iterations", "10", "--planner", "SST"],
        flag_refused(&[USAGE], "--planner", "unknown planner"),
    ));
    add(cli(
        "plan --time 1 --iterations 0",
        &["plan", "--scene", "{scene}", "--out", "{out}", "--time", "1", "--iterations", "0"],
        flag_refused(&[PLAN_BAD_INPUT], "--iterations", "at least 1"),
    ));
    add(cli(
        "plan --out empty",
        &["plan", "--scene", "{scene}", "--out", "", "--iterations", "10", "--quiet"],
        flag_refused(&[USAGE], "--out", "a value is required"),
    ));

    // Handled: accepted values at the edges of what validation allows. Each must end within
    // its budget and stay in memory: a `--time T` run within T + 2 s (process start, index
    // allocation and plan.svg included), so a budget is honoured within one iteration's cost.
    let h = handled_plan;
    let solved_or_not = &[0, 2];
    add(h(
        "collision_step at the 10 000-checks cap, --time 1",
        car(vec![set("", "collision_step", 1e-4)]),
        &["--time", "1"],
        solved_or_not,
        3.0,
    ));
    add(h(
        "collision_step at the cap, --time 1 --parallel --batch 313 (the most it allows)",
        car(vec![set("", "collision_step", 1e-4)]),
        &["--time", "1", "--parallel", "--batch", "313"],
        solved_or_not,
        3.0,
    ));
    add(h(
        "--time 1 --parallel --batch 14545 on the shipped car (the most it allows)",
        car(vec![]),
        &["--time", "1", "--parallel", "--batch", "14545"],
        solved_or_not,
        3.0,
    ));
    add(h(
        "position_weight 1e6 (the issue's 6.5 GB), --time 2",
        car(vec![set("metric", "position_weight", "1e6")]),
        &["--time", "2"],
        solved_or_not,
        6.0,
    ));
    // The edges of what validation allows, on every planner. The crashes (bounds of
    // ±1e9 and ±1e308, radii of 1e-300, double-integrator limits of ±1e308) are refused now;
    // the largest and smallest values still allowed must run within budget and memory.
    let edges: Vec<(&str, Input)> = vec![
        ("car bounds ±1e6", car(vec![set("bounds", "min", "[-1e6, -1e6]"), set("bounds", "max", "[1e6, 1e6]")])),
        (
            "double-integrator bounds ±1e6",
            di(vec![set("bounds", "min", "[-1e6, -1e6, -1e6]"), set("bounds", "max", "[1e6, 1e6, 1e6]")]),
        ),
        ("car radii 1e-6", car(vec![set("sst", "selection_radius", "1e-6"), set("sst", "pruning_radius", "1e-6")])),
        (
            "double-integrator radii 1e-6",
            di(vec![set("sst", "selection_radius", "1e-6"), set("sst", "pruning_radius", "1e-6")]),
        ),
        ("car radii 1e6", car(vec![set("sst", "selection_radius", "1e6"), set("sst", "pruning_radius", "1e6")])),
        ("car position_weight 1e-6", car(vec![set("metric", "position_weight", "1e-6")])),
        ("car angle_weight 1e6", car(vec![set("metric", "angle_weight", "1e6")])),
        ("double-integrator velocity_weight 1e6", di(vec![set("metric", "velocity_weight", "1e6")])),
        (
            "double-integrator limits ±1e6",
            di(vec![set("dynamics", "velocity", "[-1e6, 1e6]"), set("dynamics", "acceleration", "[-1e6, 1e6]")]),
        ),
        ("car goal radius 1e-6", car(vec![set("goal", "radius", "1e-6")])),
        ("car wheelbase 1e-6", car(vec![set("dynamics", "wheelbase", "1e-6")])),
    ];
    for planner in ["sst", "ao-rrt", "ao-est"] {
        for (name, input) in &edges {
            add(h(
                &format!("{name}, {planner}, --time 0.5"),
                input.clone(),
                &["--time", "0.5", "--planner", planner],
                solved_or_not,
                2.5,
            ));
        }
    }
    add(h(
        "zero speed range (the car cannot move)",
        car(vec![set("dynamics", "speed", "[0.0, 0.0]")]),
        &["--iterations", "2000"],
        &[2],
        10.0,
    ));
    let mut capped = h(
        "--time 120 on ao-est: stopped at the memory budget's 1 441 792 tree nodes",
        car(vec![]),
        &["--time", "120", "--planner", "ao-est"],
        &[0],
        90.0,
    );
    capped.expect = Expect::Handled { codes: vec![0], says: "the memory budget" };
    add(capped);
    // 100 obstacles × 10 000 checks per edge: 10⁶ obstacle tests, the most one edge may cost.
    let heaviest = || {
        let text = String::from_utf8(many_obstacles(100)).unwrap();
        assert!(text.contains("\"collision_step\": 0.05"));
        Input::Bytes(
            "heaviest.json",
            text.replacen("\"collision_step\": 0.05", "\"collision_step\": 1e-4", 1).into_bytes(),
        )
    };
    add(h("10⁶ obstacle tests per edge (the cap), --time 1", heaviest(), &["--time", "1"], solved_or_not, 3.0));
    add(h(
        "10⁶ obstacle tests per edge, --time 1 --parallel --batch 15 (the most it allows)",
        heaviest(),
        &["--time", "1", "--parallel", "--batch", "15"],
        solved_or_not,
        3.0,
    ));
    add(cli(
        "plan --batch 16 --parallel with 10⁶ obstacle tests per edge",
        &["plan", "--scene", "{heaviest}", "--out", "{out}", "--quiet", "--time", "1", "--parallel", "--batch", "16"],
        flag_refused(&[PLAN_BAD_INPUT], "--batch", "--batch 15 or less"),
    ));
    add(h(
        "a scene name with markup, quotes and control characters",
        car(vec![set("", "name", "\"<svg onload=x> & \\\" \\u0007 \\u001b[31m\"")]),
        &["--iterations", "200"],
        solved_or_not,
        10.0,
    ));
    add(h(
        "a 100 000-character scene name",
        car(vec![set("", "name", format!("\"{}\"", "n".repeat(100_000)))]),
        &["--iterations", "200"],
        solved_or_not,
        10.0,
    ));
    add(h("empty obstacle list", car_obstacles("[]"), &["--iterations", "2000"], solved_or_not, 10.0));
    add(h(
        "start inside the goal region",
        car(vec![set("goal", "state", "[0.0, -5.0, 1.5707963]")]),
        &["--iterations", "100"],
        &[0],
        10.0,
    ));
    add(h(
        "20 000 obstacles, --time 1",
        Input::Bytes("crowd.json", many_obstacles(20_000)),
        &["--time", "1"],
        solved_or_not,
        5.0,
    ));
    add(h(
        "--time 1e6 with --iterations 500 (whichever first)",
        car(vec![]),
        &["--time", "1e6", "--iterations", "500"],
        solved_or_not,
        10.0,
    ));
    add(h(
        "--time 1 --iterations 1e9",
        car(vec![]),
        &["--time", "1", "--iterations", "1000000000"],
        solved_or_not,
        4.0,
    ));
    add(h("--time 1e-9", car(vec![]), &["--time", "1e-9"], solved_or_not, 10.0));
    add(Row {
        name: "launch: two cycles of the tiny car scenario (handled: goal not reached, exit 3)".into(),
        cmd: Cmd::Launch(Input::Scenario(c, tiny(), None)),
        expect: Expect::Handled { codes: vec![3], says: "" },
        budget: Duration::from_secs(30),
        unprivileged: false,
    });
    add(Row {
        name: "launch: noise_scale 100 on the car, two cycles (handled)".into(),
        cmd: Cmd::Launch(Input::Scenario(
            c,
            {
                let mut t = tiny();
                t.push(set("", "noise_scale", 100.0));
                t
            },
            None,
        )),
        expect: Expect::Handled { codes: vec![0, 3], says: "" },
        budget: Duration::from_secs(30),
        unprivileged: false,
    });
    let launched = |name: &str, base: &'static str, edits: Vec<E>, codes: Vec<i32>| {
        let mut all = tiny();
        all.extend(edits);
        Row {
            name: format!("launch: {name} (handled)"),
            cmd: Cmd::Launch(Input::Scenario(base, all, None)),
            expect: Expect::Handled { codes, says: "" },
            budget: Duration::from_secs(30),
            unprivileged: false,
        }
    };
    add(launched(
        "the tiny double-integrator scenario with ao-est",
        d,
        vec![set("", "planner", "\"ao-est\"")],
        vec![0, 3],
    ));
    add(launched(
        "the tiny car scenario in realtime at time_scale 0.05",
        c,
        vec![set("", "clock", "\"realtime\""), set("", "time_scale", 0.05), set("offline", "seconds", 2.0)],
        vec![0, 3],
    ));
    add(launched(
        "a bridge that never sends a heartbeat, health_timeout_s 1 (exit 4)",
        c,
        vec![set("", "bridge", "[\"/bin/sh\", \"-c\", \"sleep 1000\"]"), set("supervision", "health_timeout_s", 1.0)],
        vec![4],
    ));
    add(launched(
        "a silent bridge that ignores SIGTERM, stop_timeout_s 0.5 (exit 4)",
        c,
        vec![
            set("", "bridge", "[\"/bin/sh\", \"-c\", \"trap '' TERM; sleep 1000\"]"),
            set("supervision", "health_timeout_s", 1.0),
            set("supervision", "stop_timeout_s", 0.5),
        ],
        vec![4],
    ));
    add(launched("limits.max_path = 1: no plan fits a message", c, vec![set("limits", "max_path", 1)], vec![0, 3]));
    add(launched("limits.max_children = 1", c, vec![set("limits", "max_children", 1)], vec![0, 3]));
    add(launched("limits.max_tree_edges = 0", c, vec![set("limits", "max_tree_edges", 0)], vec![0, 3]));
    add(launched("max_cycles = 1", c, vec![set("", "max_cycles", 1)], vec![0, 3]));
    add(launched(
        "a bridge that exits at once (exit 4, the bridge named)",
        c,
        vec![set("", "bridge", "[\"/bin/true\"]")],
        vec![4],
    ));
    rows.extend(budget_and_odd_file_rows(c));
    rows
}

/// Budgets that cannot fit their type or the run's wall limit, odd files where the tools
/// expect a file (a FIFO, a link to /dev/zero, a directory), non-UTF-8 paths and `--`.
fn budget_and_odd_file_rows(c: &'static str) -> Vec<Row> {
    let mut rows = Vec::new();
    let mut add = |r: Row| rows.push(r);
    add(scenario_refused(
        "lockstep [mppi] iterations = 10^12 with max_wall_s = 5",
        c,
        vec![set("", "strategy", "\"mppi\""), set("", "max_wall_s", 5.0), set("mppi", "iterations", "1000000000000")],
        "mppi.iterations",
        "iterations",
    ));
    add(scenario_refused(
        "realtime offline.seconds = 1e5 with max_wall_s = 10",
        c,
        vec![
            set("", "clock", "\"realtime\""),
            set("", "time_scale", 1.0),
            set("", "max_wall_s", 10.0),
            set("offline", "seconds", "1e5"),
        ],
        "offline.seconds",
        "longer than the whole run",
    ));
    let usage = |name: &str, argv: &[&'static str], flag: &str, reason: &'static str| {
        cli(name, argv, flag_refused(&[USAGE], flag, reason))
    };
    add(usage("bench planners --time 1e30", &["bench", "planners", "--time", "1e30"], "--time", "at most 1e6 s"));
    add(usage(
        "bench tree-sizes --max-seconds 1e30",
        &["bench", "tree-sizes", "--max-seconds", "1e30"],
        "--max-seconds",
        "at most 1e6 s",
    ));
    add(usage("bench planners --time nan", &["bench", "planners", "--time", "nan"], "--time", "not a finite"));
    add(usage("bench pushing-model --samples 0", &["bench", "pushing-model", "--samples", "0"], "--samples", "1..="));
    add(usage(
        "experiment tracking --trials 2^64-1",
        &["experiment", "tracking", "--system", "car", "--out", "{out}", "--trials", "18446744073709551615"],
        "--trials",
        "1..=10000",
    ));
    add(usage(
        "experiment cost --seed 2^64-1",
        &["experiment", "cost", "--out", "{out}", "--seed", "18446744073709551615"],
        "--seed",
        "9223372036854775807",
    ));
    add(cli(
        "experiment cost: seeds past 2^63-1 within the trials",
        &["experiment", "cost", "--out", "{out}", "--trials", "10", "--seed", "9223372036854775800"],
        flag_refused(&[1], "--seed", "2^63"),
    ));
    add(usage("bench replan --reroots 0", &["bench", "replan", "--reroots", "0"], "--reroots", "1..="));
    add(usage(
        "train pushing --epochs 2^64",
        &["train", "pushing", "--epochs", "18446744073709551616"],
        "--epochs",
        "invalid value",
    ));
    // Odd files where a tool reads one: refused by path and reason, never a hang.
    let odd = |name: &str, argv: &[&'static str], path: &str, reason: &'static str| {
        cli(name, argv, flag_refused(&[1], path, reason))
    };
    add(odd("trace: cycles.csv a FIFO", &["trace", "{fifo-run}"], "{fifo-run}/cycles.csv", "a FIFO"));
    add(odd("trace: cycles.csv a link to /dev/zero", &["trace", "{zero-run}"], "{zero-run}/cycles.csv", "a device"));
    add(odd("trace: cycles.csv a directory", &["trace", "{dir-run}"], "{dir-run}/cycles.csv", "a directory"));
    for (what, run, reason) in [("a FIFO", "{fifo-run}", "a FIFO"), ("a link to /dev/zero", "{zero-run}", "a device")] {
        for (argv, file) in [
            (vec!["trace", "--rebuild", run], "trajectory.csv"),
            (vec!["experiment", "summarise", run], "experiment.json"),
        ] {
            let name = format!("{} {}: {file} {what}", argv[0], argv[1]);
            add(odd(&name, &argv, &format!("{run}/{file}"), reason));
        }
    }
    add(odd(
        "trace --rebuild: the lock a FIFO",
        &["trace", "--rebuild", "{fifo-lock-run}"],
        "{fifo-lock-run}/.lock",
        "",
    ));
    add(odd(
        "plan --scene a FIFO",
        &["plan", "--scene", "{fifo}", "--out", "{out}", "--iterations", "10"],
        "{fifo}",
        "a FIFO",
    ));
    add(odd(
        "plan --scene a link to /dev/zero",
        &["plan", "--scene", "{zero}", "--out", "{out}", "--iterations", "10"],
        "{zero}",
        "a device",
    ));
    add(cli(
        "launch a link to /dev/zero as the scenario",
        &["launch", "{zero}", "--out", "{out}"],
        flag_refused(&[LAUNCH_BAD_SCENARIO], "{zero}", "a device"),
    ));
    add(odd(
        "bench pushing-model --model a FIFO",
        &["bench", "pushing-model", "--model", "{fifo}"],
        "{fifo}",
        "a FIFO",
    ));
    add(odd(
        "train pushing --data a link to /dev/zero",
        &["train", "pushing", "--data", "{zero}"],
        "{zero}",
        "a device",
    ));
    // Non-UTF-8 paths: taken as paths (a missing file here), no panic.
    add(odd(
        "plan --scene a non-UTF-8 path",
        &["plan", "--scene", "{non-utf8}", "--out", "{out}", "--iterations", "10"],
        "No such file",
        "",
    ));
    add(odd("trace a non-UTF-8 run directory", &["trace", "{non-utf8}"], "No such file", ""));
    // `--` as clap has it: what follows is positional, so `--help` is a scenario path.
    add(cli(
        "launch -- --help (a scenario path that does not exist)",
        &["launch", "--", "--help"],
        flag_refused(&[LAUNCH_BAD_SCENARIO], "--help", "No such file"),
    ));
    rows
}

// ---------------------------------------------------------------------------------------
// Running a row

/// The binaries under test: those of the profile that runs the tests, or `AURA_BIN_DIR`
/// (e.g. `target/release`, built beforehand with the services) to run the table against
/// another build.
fn aura_bin_dir() -> PathBuf {
    std::env::var_os("AURA_BIN_DIR").map(PathBuf::from).unwrap_or_else(bin_dir)
}

fn build_aura() {
    if std::env::var_os("AURA_BIN_DIR").is_none() {
        aura_tool();
    }
}

struct Ran {
    code: Option<i32>,
    signal: Option<i32>,
    timed_out: bool,
    wall: Duration,
    max_rss: u64,
    output: String,
}

fn run_measured(argv: &[OsString], cwd: &Path, budget: Duration, unprivileged: bool) -> std::io::Result<Ran> {
    let out_path = cwd.join("row.output");
    let out = std::fs::File::create(&out_path)?;
    let mut cmd = Command::new(aura_bin_dir().join("aura"));
    cmd.args(argv)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(out.try_clone()?)
        .stderr(out)
        .process_group(0)
        .env("RUST_BACKTRACE", "0")
        .env_remove("RUST_LOG");
    // SAFETY: geteuid cannot fail.
    let drop_to = unprivileged && unsafe { libc::geteuid() } == 0;
    // SAFETY: only async-signal-safe calls (setrlimit, setgid, setuid) between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit { rlim_cur: MEMORY_LIMIT, rlim_max: MEMORY_LIMIT };
            if libc::setrlimit(libc::RLIMIT_DATA, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if drop_to
                && (libc::setgroups(0, std::ptr::null()) != 0 || libc::setgid(65534) != 0 || libc::setuid(65534) != 0)
            {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let start = Instant::now();
    let child = cmd.spawn()?;
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: a zeroed rusage is a valid value.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let mut timed_out = false;
    loop {
        // SAFETY: plain syscall on our own child.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut ru) };
        if r == pid {
            break;
        }
        assert!(r == 0, "wait4: {}", std::io::Error::last_os_error());
        if start.elapsed() > budget {
            timed_out = true;
            // SAFETY: signals our own child's process group, then reaps it.
            unsafe {
                libc::killpg(pid, libc::SIGKILL);
                libc::wait4(pid, &mut status, 0, &mut ru);
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let wall = start.elapsed();
    drop(child);
    let (code, signal) = if libc::WIFEXITED(status) {
        (Some(libc::WEXITSTATUS(status)), None)
    } else {
        (None, libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)))
    };
    let output = String::from_utf8_lossy(&std::fs::read(&out_path).unwrap_or_default()).into_owned();
    Ok(Ran { code, signal, timed_out, wall, max_rss: ru.ru_maxrss as u64 * 1024, output })
}

/// Kills what a launch row may have left (it is killed on timeout) and removes its files.
fn clean_launch(out: &Path) {
    let text = std::fs::read_to_string(out.join("processes.csv")).unwrap_or_default();
    let mut prefix = None;
    for l in text.lines() {
        let f: Vec<&str> = l.splitn(4, ',').collect();
        if let Some(pid) = f.get(1).and_then(|p| p.parse::<i32>().ok()) {
            if alive(pid as u32) {
                let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL);
            }
        }
        if let Some(args) = f.get(3) {
            let mut it = args.split(' ');
            while let Some(a) = it.next() {
                if a == "--prefix" {
                    prefix = it.next().map(str::to_string);
                }
            }
        }
    }
    if let Some(p) = prefix {
        for f in shm_files(&p) {
            let _ = std::fs::remove_file(f);
        }
    }
}

/// Processes whose working directory is `dir` (every process a row starts inherits it, the
/// bridge's own children too), other than zombies; waits up to 2 s for them to go.
fn leftovers(dir: &Path) -> Vec<String> {
    let until = Instant::now() + Duration::from_secs(2);
    loop {
        let mut left = Vec::new();
        for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
            let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
            if std::fs::read_link(e.path().join("cwd")).is_ok_and(|cwd| cwd.starts_with(dir)) && alive(pid) {
                let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
                let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
                left.push(format!("{pid} {}", cmd.trim()));
            }
        }
        if left.is_empty() || Instant::now() > until {
            for l in &left {
                if let Some(pid) = l.split(' ').next().and_then(|p| p.parse::<i32>().ok()) {
                    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL);
                }
            }
            return left;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn module_logs(out: &Path) -> String {
    let mut all = String::new();
    if let Ok(entries) = std::fs::read_dir(out.join("logs")) {
        for e in entries.flatten() {
            all.push_str(&std::fs::read_to_string(e.path()).unwrap_or_default());
        }
    }
    all
}

/// Runs one row in `dir`; returns what went wrong, if anything.
/// Run directories of odd files for the `{…-run}` placeholders, and `{fifo}` / `{zero}`:
/// a FIFO nobody writes, and a link to /dev/zero.
fn odd_run_dirs(dir: &Path) -> Vec<(&'static str, PathBuf)> {
    let fifo = |p: &Path| nix::unistd::mkfifo(p, nix::sys::stat::Mode::from_bits_truncate(0o600)).expect("mkfifo");
    let zero = |p: &Path| std::os::unix::fs::symlink("/dev/zero", p).unwrap();
    let made = |name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    let fifo_run = made("fifo-run");
    let zero_run = made("zero-run");
    let dir_run = made("dir-run");
    let lock_run = made("fifo-lock-run");
    for f in ["cycles.csv", "trajectory.csv", "experiment.json"] {
        fifo(&fifo_run.join(f));
        zero(&zero_run.join(f));
        std::fs::create_dir_all(dir_run.join(f)).unwrap();
    }
    std::fs::write(lock_run.join("trajectory.csv"), "cycle\n").unwrap();
    fifo(&lock_run.join(".lock"));
    fifo(&dir.join("a-fifo.toml"));
    zero(&dir.join("zero.toml"));
    vec![
        ("{fifo-run}", fifo_run),
        ("{zero-run}", zero_run),
        ("{dir-run}", dir_run),
        ("{fifo-lock-run}", lock_run),
        ("{fifo}", dir.join("a-fifo.toml")),
        ("{zero}", dir.join("zero.toml")),
    ]
}

fn check_row(row: &Row, dir: &Path) -> Result<String, String> {
    let out = dir.join("out");
    let (argv, named): (Vec<OsString>, Option<String>) = match &row.cmd {
        Cmd::Plan(input, args) => {
            let p = input.materialise(dir);
            let mut a: Vec<OsString> =
                vec!["plan".into(), "--scene".into(), p.clone().into(), "--out".into(), out.clone().into()];
            a.extend(args.iter().map(OsString::from));
            (a, Some(p.display().to_string()))
        }
        Cmd::Launch(input) => {
            let p = input.materialise(dir);
            let named = match &row.expect {
                Expect::Refused { names: Names::Scene, .. } => input.scene_path(dir).map(|s| s.display().to_string()),
                _ => Some(p.display().to_string()),
            };
            (vec!["launch".into(), p.into(), "--out".into(), out.clone().into()], named)
        }
        Cmd::Argv(args) => {
            let file = dir.join("plain-file");
            std::fs::write(&file, "not a directory").unwrap();
            let sdir = dir.join("a-dir.toml");
            std::fs::create_dir_all(&sdir).unwrap();
            let scenario = Input::Scenario("car_two_routes", tiny(), None).materialise(dir);
            let slow = car(vec![set("", "collision_step", 1e-4)]).materialise(dir);
            let text = String::from_utf8(many_obstacles(100)).unwrap().replacen(
                "\"collision_step\": 0.05",
                "\"collision_step\": 1e-4",
                1,
            );
            let heaviest = dir.join("heaviest.json");
            std::fs::write(&heaviest, text).unwrap();
            let runs = odd_run_dirs(dir);
            let subst = |a: &str| {
                let mut a = a.to_string();
                for (token, path) in &runs {
                    a = a.replace(token, &path.display().to_string());
                }
                a.replace("{scene}", &repo().join("config/scenes/car_two_routes.toml").display().to_string())
                    .replace("{scenario}", &scenario.display().to_string())
                    .replace("{out}", &out.display().to_string())
                    .replace("{file}", &file.display().to_string())
                    .replace("{dir}", &sdir.display().to_string())
                    .replace("{missing}", &dir.join("missing.toml").display().to_string())
                    .replace("{slow-scene}", &slow.display().to_string())
                    .replace("{heaviest}", &heaviest.display().to_string())
            };
            let named = match &row.expect {
                Expect::Refused { field, .. } => Some(subst(field)),
                _ => None,
            };
            let arg = |a: &str| {
                if a == "{non-utf8}" {
                    use std::os::unix::ffi::OsStringExt;
                    let mut p = dir.as_os_str().as_encoded_bytes().to_vec();
                    p.extend(b"/caf\xe9-\xff.toml");
                    OsString::from_vec(p)
                } else {
                    OsString::from(subst(a))
                }
            };
            (args.iter().map(|a| arg(a)).collect(), named)
        }
    };
    let ran = run_measured(&argv, dir, row.budget, row.unprivileged);
    let ran = match ran {
        Ok(r) => r,
        Err(e) => {
            clean_launch(&out);
            let why = format!("cannot run here: {e}");
            return if std::env::var("CI").is_ok_and(|v| v == "true") {
                Err(why)
            } else {
                Ok(format!("SKIPPED ({why})"))
            };
        }
    };
    let logs = module_logs(&out);
    let left = leftovers(dir);
    clean_launch(&out);
    let mut problems = Vec::new();
    if !left.is_empty() {
        problems.push(format!("processes left running: {}", left.join("; ")));
    }
    if ran.timed_out {
        problems.push(format!("did not end within its budget of {:?} (killed)", row.budget));
    }
    if let Some(s) = ran.signal.filter(|_| !ran.timed_out) {
        problems.push(format!("killed by signal {s} (abort, crash or OOM)"));
    }
    if ran.code == Some(101) || ran.output.contains("panicked") {
        problems.push("panicked".into());
    }
    if logs.contains("panicked") {
        problems.push("a module panicked (see its log)".into());
    }
    if ran.max_rss >= MEMORY_LIMIT {
        problems.push(format!("peak RSS {} MiB", ran.max_rss >> 20));
    }
    match &row.expect {
        Expect::Refused { codes, names, field, reason } => {
            if !ran.code.is_some_and(|c| codes.contains(&c)) {
                problems.push(format!("exit code {:?}, expected {codes:?}", ran.code));
            }
            let path = match names {
                Names::Nothing => None,
                Names::Input | Names::Scene => named.clone(),
            };
            if let Some(path) = path {
                if !ran.output.contains(&path) {
                    problems.push(format!("does not name the file {path}"));
                }
            }
            let field = match &row.cmd {
                Cmd::Argv(_) => named.clone().unwrap_or_default(),
                _ => field.clone(),
            };
            if !ran.output.contains(&field) {
                problems.push(format!("does not name {field}"));
            }
            if !ran.output.contains(reason) {
                problems.push(format!("does not say `{reason}`"));
            }
            if matches!(row.cmd, Cmd::Launch(_)) && out.join("processes.csv").exists() {
                let started = std::fs::read_to_string(out.join("processes.csv")).unwrap_or_default();
                if started.lines().count() > 0 {
                    problems.push("processes were started".into());
                }
            }
        }
        Expect::Handled { codes, says } => {
            if !ran.output.contains(says) {
                problems.push(format!("does not say `{says}`"));
            }
            if !ran.code.is_some_and(|c| codes.contains(&c)) {
                problems.push(format!("exit code {:?}, expected one of {codes:?}", ran.code));
            }
            // Exit 2 is also a usage error: a handled run must have written its results.
            let result = if matches!(row.cmd, Cmd::Plan(..)) { "plan.json" } else { "summary.json" };
            if !out.join(result).is_file() {
                problems.push(format!("no {result}: it did not run"));
            }
        }
    }
    let summary = format!(
        "exit {:>4} {:>7.0} ms {:>6} MiB",
        ran.code.map_or(format!("s{}", ran.signal.unwrap_or(0)), |c| c.to_string()),
        ran.wall.as_secs_f64() * 1e3,
        ran.max_rss >> 20
    );
    if problems.is_empty() {
        Ok(summary)
    } else {
        let last =
            ran.output.lines().rfind(|l| !l.trim().is_empty()).unwrap_or("").chars().take(400).collect::<String>();
        Err(format!("{summary}: {} | output: {last}", problems.join("; ")))
    }
}

#[test]
fn every_bad_input_is_refused_or_handled_within_its_budget() {
    build_aura();
    let rows = rows();
    assert!(rows.len() >= 100, "{} rows", rows.len());
    let filter = std::env::var("AURA_ROWS").ok();
    let tmp = Scratch::new("bad-input");
    // Let the unprivileged rows traverse the scratch directory.
    std::fs::set_permissions(&tmp.0, std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut failures = Vec::new();
    let started = Instant::now();
    let (mut ran, mut skipped) = (0, 0);
    for (i, row) in rows.iter().enumerate() {
        if filter.as_ref().is_some_and(|f| !row.name.contains(f.as_str())) {
            continue;
        }
        ran += 1;
        let dir = tmp.0.join(format!("row{i:03}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        match check_row(row, &dir) {
            Ok(s) if s.starts_with("SKIPPED") => {
                skipped += 1;
                eprintln!("SKIP {i:3} {s}  {}", row.name);
            }
            Ok(s) => eprintln!("ok   {i:3} {s}  {}", row.name),
            Err(e) => {
                eprintln!("FAIL {i:3} {}: {e}", row.name);
                failures.push(format!("{i} {}: {e}", row.name));
            }
        }
    }
    eprintln!("{ran} rows in {:.1} s, {skipped} of them skipped", started.elapsed().as_secs_f64());
    assert!(failures.is_empty(), "{} of {ran} rows failed:\n{}", failures.len(), failures.join("\n"));
    assert!(ran > skipped, "no row ran (AURA_ROWS = {filter:?} selected {ran}, {skipped} skipped)");
    if filter.is_none() {
        assert_eq!(ran, rows.len(), "every row ran");
    }
}
