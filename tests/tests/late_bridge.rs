//! A bridge that answers late is named for it: every late answer is counted in summary.json
//! (`late_answers`, `max_lateness_ms`) and said on the final line; within
//! `bridge_timing.tolerance` the run goes on, beyond it the run ends as a bridge fault that
//! names the lateness (never "no observation" when the answer came). And errors that point
//! to the cause: a bridge that exits at once is reported with its log's path and its last
//! line; a missing bridge path in a relative scenario path is named once, absolute; the
//! wait for a first heartbeat is said with its limit.
use aura_tests::*;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// The realtime benchmark scenario (0.1 s of wall time per cycle) on the late bridge,
/// noise-free, with `extra` appended.
fn late_scenario(tmp: &Scratch, late: f64, extra: &str) -> std::path::PathBuf {
    let bridge = format!("bridge = [\"{}\", \"{late}\", \"1\"]", env!("CARGO_BIN_EXE_aura-test-late-bridge"));
    let path = scenario(
        "car_realtime_bench.toml",
        &[("bridge =", &bridge), ("noise_scale =", "noise_scale = 0.0"), ("max_cycles =", "max_cycles = 60")],
        &tmp.0,
    );
    let mut f = std::fs::OpenOptions::new().append(true).open(&path).unwrap();
    writeln!(f, "\n{extra}").unwrap();
    path
}

fn summary(run: &Run) -> serde_json::Value {
    serde_json::from_str(&run.file("summary.json")).expect("summary.json")
}

/// The summary line (`aura: OUTCOME in N cycles, …`).
fn final_line(run: &Run) -> String {
    run.stderr()
        .lines()
        .rev()
        .find(|l| l.starts_with("aura: ") && l.contains(" s wall;"))
        .unwrap_or_default()
        .to_string()
}

/// The very last line: the outcome (`aura: …` on success, `error: …` otherwise).
fn last_line(run: &Run) -> String {
    run.stderr().lines().last().unwrap_or_default().to_string()
}

#[test]
fn a_bridge_one_and_a_half_intervals_late_is_counted_and_named_not_a_plain_success() {
    let tmp = Scratch::new("late-1.5");
    let mut run = Run::start(&late_scenario(&tmp, 1.5, ""), &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(180));
    let err = run.stderr();
    // Within the default tolerance (2 intervals): not a bridge fault.
    assert!(matches!(status.code(), Some(0 | 3)), "{status:?}: {err}");
    let s = summary(&run);
    // Every applied cycle was answered late (holds are answered at once).
    let rows = trajectory_rows(&run.file("trajectory.csv"));
    let applied = rows.iter().filter(|r| r.source != 2).count() as u64;
    assert!(applied > 0, "{err}");
    assert_eq!(s["late_answers"].as_u64(), Some(applied), "{s}");
    let max = s["max_lateness_ms"].as_f64().expect("max_lateness_ms");
    assert!(max >= 150.0, "1.5 intervals of 100 ms at least: {max}");
    let line = final_line(&run);
    assert!(line.contains(&format!("the bridge answered late {applied} of ")), "{line}");
    assert!(line.contains("ms after its due time"), "{line}");
    // Never a plain success: the outcome itself says it.
    let last = last_line(&run);
    assert!(last.contains("the bridge answered late"), "{last}");
    if status.code() == Some(0) {
        assert!(s["outcome"].as_str().unwrap_or("").starts_with("goal reached; the bridge answered late"), "{s}");
        assert_eq!(s["reached_goal"], true);
    }
    // The executor held the plant for the missing commands and said why.
    let executor = run.file("logs/executor.log");
    assert!(executor.contains("the bridge has not answered cycle"), "{executor}");
}

#[test]
fn a_bridge_later_than_the_tolerance_is_a_bridge_fault_naming_the_lateness() {
    let tmp = Scratch::new("late-tolerance");
    let mut run = Run::start(&late_scenario(&tmp, 1.5, "[bridge_timing]\ntolerance = 1.0"), &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(120));
    let err = run.stderr();
    assert_eq!(status.code(), Some(5), "{err}");
    let line = final_line(&run);
    assert!(line.contains("bridge fault: the bridge answered cycle 1 ") && line.contains("ms late"), "{line}");
    assert!(line.contains("tolerance 1"), "{line}");
    assert_eq!(summary(&run)["late_answers"].as_u64(), Some(1));
}

#[test]
fn an_answer_two_and_a_half_intervals_late_is_named_late_not_missing() {
    let tmp = Scratch::new("late-2.5");
    let mut run = Run::start(&late_scenario(&tmp, 2.5, ""), &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(120));
    let err = run.stderr();
    assert_eq!(status.code(), Some(5), "{err}");
    let line = final_line(&run);
    assert!(line.contains("the bridge answered cycle 1 ") && line.contains("(2.5"), "{line}");
    assert!(!line.contains("no observation"), "{line}");
}

#[test]
fn a_bridge_that_exits_at_once_is_reported_with_its_log_and_last_line() {
    let tmp = Scratch::new("exits");
    let bridge =
        r#"bridge = ["/bin/sh", "-c", "echo starting; echo 'my_bridge: No module named iceoryx2' >&2; exit 1"]"#;
    let scenario = scenario("car_two_routes.toml", &[("bridge =", bridge)], &tmp.0);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(60));
    let line = final_line(&run);
    assert_eq!(status.code(), Some(4), "{}", run.stderr());
    let log = tmp.0.join("run/logs/bridge.log");
    let log = std::fs::canonicalize(&log).unwrap_or(log);
    assert!(line.contains("bridge exited (exit status: 1)"), "{line}");
    assert!(line.contains(&log.display().to_string()), "the log's path: {line}");
    assert!(line.contains("my_bridge: No module named iceoryx2"), "its last line: {line}");
    let s = summary(&run);
    assert!(s["outcome"].as_str().unwrap_or("").contains("No module named iceoryx2"), "{s}");
}

#[test]
fn a_missing_bridge_in_a_relative_scenario_path_is_named_once_absolute() {
    let tmp = Scratch::new("relative");
    std::fs::create_dir_all(tmp.0.join("runs")).unwrap();
    let scenario = scenario("car_two_routes.toml", &[("bridge =", r#"bridge = ["./x.py"]"#)], &tmp.0.join("runs"));
    assert!(scenario.exists());
    build_services();
    let out = Command::new(bin_dir().join("aura-supervisor"))
        .arg(Path::new("runs").join("car_two_routes.toml"))
        .arg("--out")
        .arg("out")
        .current_dir(&tmp.0)
        .stdin(Stdio::null())
        .output()
        .expect("aura-supervisor runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let root = std::fs::canonicalize(&tmp.0).unwrap();
    let expected = root.join("runs/x.py");
    assert!(err.contains(&format!("{} does not exist", expected.display())), "{err}");
    assert!(!err.contains("runs/runs"), "{err}");
}

#[test]
fn the_wait_for_a_first_heartbeat_is_said_with_its_limit() {
    let tmp = Scratch::new("first-beat");
    let scenario = scenario("car_two_routes.toml", &[("bridge =", r#"bridge = ["sh", "-c", "sleep 60"]"#)], &tmp.0);
    let mut f = std::fs::OpenOptions::new().append(true).open(&scenario).unwrap();
    writeln!(f, "\n[supervision]\nhealth_timeout_s = 4.0\nstop_timeout_s = 1.0").unwrap();
    drop(f);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(60));
    let err = run.stderr();
    assert_eq!(status.code(), Some(4), "{err}");
    let note = err.lines().find(|l| l.contains("waiting for the first heartbeat of ")).unwrap_or_default();
    assert!(note.contains("bridge") && note.ends_with(" s of 4 s (supervision.health_timeout_s)"), "{err}");
    assert!(final_line(&run).contains("sent no heartbeat within 4 s of its start"), "{err}");
}

#[test]
fn aura_finds_its_sibling_binaries_through_bin_dir_or_aura_bin_dir() {
    let tmp = Scratch::new("bin-dir");
    let alone = tmp.0.join("alone");
    std::fs::create_dir_all(&alone).unwrap();
    // A link keeps the path it was started by (/proc/self/exe): `aura` away from its siblings.
    let aura = alone.join("aura");
    std::fs::hard_link(aura_tool(), &aura).or_else(|_| std::fs::copy(aura_tool(), &aura).map(drop)).unwrap();
    let scenario = scenario("car_two_routes.toml", &[], &tmp.0);
    let launch = |out: &str, flag: Option<&Path>, env: Option<&Path>| {
        let mut cmd = Command::new(&aura);
        cmd.arg("launch").arg(&scenario).arg("--out").arg(tmp.0.join(out)).stdin(Stdio::null());
        cmd.env_remove("AURA_BIN_DIR");
        if let Some(d) = flag {
            cmd.arg("--bin-dir").arg(d);
        }
        if let Some(d) = env {
            cmd.env("AURA_BIN_DIR", d);
        }
        cmd.output().expect("aura runs")
    };
    let lost = launch("none", None, None);
    let err = String::from_utf8_lossy(&lost.stderr);
    assert!(!lost.status.success() && err.contains("--bin-dir"), "{err}");
    for (out, flag, env) in [("flag", Some(bin_dir()), None), ("env", None, Some(bin_dir()))] {
        let o = launch(out, flag.as_deref(), env.as_deref());
        assert_eq!(o.status.code(), Some(0), "{out}: {}", String::from_utf8_lossy(&o.stderr));
    }
}
