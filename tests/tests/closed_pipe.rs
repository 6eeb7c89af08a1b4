//! A launch whose stderr reader goes away (`aura launch X 2>&1 | head -c 10`): the run
//! completes with its records and summary and exits as it would without the pipe; no
//! process panics on a log line it cannot write.
use aura_tests::*;
use std::io::Read;
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn a_launch_whose_stderr_is_closed_completes_with_its_records() {
    build_services();
    let tmp = Scratch::new("closed-pipe");
    let path = scenario("car_two_routes.toml", &[], &tmp.0);
    let out = tmp.0.join("run");
    let mut child = Command::new(bin_dir().join("aura"))
        .arg("launch")
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("aura launch starts");
    // Read the first ten bytes, as `head -c 10` does, then close the pipe's only reader.
    let mut first = [0u8; 10];
    child.stderr.take().expect("stderr").read_exact(&mut first).expect("ten bytes");
    let status = {
        let mut status = None;
        poll_until(Duration::from_secs(180), || {
            status = child.try_wait().expect("wait");
            status.is_some()
        });
        status.unwrap_or_else(|| {
            let _ = child.kill();
            panic!("the launch did not end within 180 s")
        })
    };
    assert_eq!(status.code(), Some(0), "exit as without the pipe (goal reached)");
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    assert!(summary.contains("\"reached_goal\": true"), "{summary}");
    let rows = trajectory_rows(&std::fs::read_to_string(out.join("trajectory.csv")).expect("trajectory.csv"));
    assert!(summary.contains(&format!("\"cycles\": {}", rows.len())), "every cycle on disk: {summary}");
    for log in std::fs::read_dir(out.join("logs")).expect("logs") {
        let text = std::fs::read_to_string(log.unwrap().path()).unwrap_or_default();
        assert!(!text.contains("panicked"), "{text}");
    }
}
