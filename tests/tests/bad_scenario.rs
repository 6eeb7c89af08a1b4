//! Malformed scenarios are refused before any process starts: the error names the file and
//! the field, the exit code is 2, and nothing is left running.
use aura_tests::*;
use std::path::Path;
use std::time::Duration;

fn refused(scenario: &Path, tmp: &Path, file: &Path, field: &str) {
    let mut run = Run::start(scenario, &tmp.join("run"));
    let status = run.wait(Duration::from_secs(30));
    let err = run.stderr();
    assert_eq!(status.code(), Some(2), "{err}");
    assert!(err.contains(&file.display().to_string()), "names the file {}: {err}", file.display());
    assert!(err.contains(&format!("`{field}`")), "names the field `{field}`: {err}");
    assert!(run.processes().is_empty(), "no process was started");
}

#[test]
fn a_missing_field_is_named() {
    let tmp = Scratch::new("missing");
    let s = scenario("car_two_routes.toml", &[("planner =", "")], &tmp.0);
    refused(&s, &tmp.0, &s, "planner");
}

#[test]
fn a_wrong_type_is_named() {
    let tmp = Scratch::new("type");
    let s = scenario("car_two_routes.toml", &[("max_cycles =", "max_cycles = \"many\"")], &tmp.0);
    refused(&s, &tmp.0, &s, "max_cycles");
}

#[test]
fn an_unknown_planner_is_named() {
    let tmp = Scratch::new("planner");
    let s = scenario("car_two_routes.toml", &[("planner =", "planner = \"rrt-connect\"")], &tmp.0);
    refused(&s, &tmp.0, &s, "planner");
}

/// A copy of the car scene with one line replaced, and a scenario pointing at it.
fn with_scene_edit(tmp: &Path, key: &str, line: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let text = std::fs::read_to_string(repo().join("config/scenes/car_two_routes.toml")).unwrap();
    let edited: Vec<String> =
        text.lines().map(|l| if l.starts_with(key) { line.to_string() } else { l.to_string() }).collect();
    let scene = tmp.join("scene.toml");
    std::fs::write(&scene, edited.join("\n")).unwrap();
    let s = scenario("car_two_routes.toml", &[("scene =", &format!("scene = \"{}\"", scene.display()))], tmp);
    (s, scene)
}

#[test]
fn a_start_in_collision_is_named() {
    let tmp = Scratch::new("collision");
    // (0, 0) is inside the wall at y = 0.
    let (s, scene) = with_scene_edit(&tmp.0, "start =", "start = [0.0, 0.0, 1.5707963]");
    refused(&s, &tmp.0, &scene, "start");
}

#[test]
fn a_goal_out_of_bounds_is_named() {
    let tmp = Scratch::new("goal");
    let (s, scene) = with_scene_edit(&tmp.0, "state =", "state = [0.0, 9.0, 1.5707963]");
    refused(&s, &tmp.0, &scene, "goal.state");
}
