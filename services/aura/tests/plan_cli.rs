//! `aura plan` end to end: outputs, determinism, refusals of bad input.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aura-plan-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn plan(scene: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_aura"))
        .args(["plan", "--quiet", "--scene"])
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("aura runs")
}

fn json(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap()
}

#[test]
fn plan_writes_json_and_svg_and_is_deterministic() {
    let scene = repo().join("config/scenes/neutral/car_two_routes.json");
    let (a, b) = (tmp("a"), tmp("b"));
    for dir in [&a, &b] {
        let o = plan(&scene, dir, &["--planner", "ao-est", "--iterations", "150000", "--seed", "3"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let (ja, jb) = (json(&a), json(&b));
    for field in ["solved", "planner", "scene", "seed", "iterations", "seconds", "first_solution_s", "cost", "cost_at"]
    {
        assert!(ja.get(field).is_some(), "plan.json lacks {field}");
    }
    assert_eq!(ja["solved"], true);
    assert_eq!(ja["planner"], "ao-est");
    assert_eq!(ja["scene"], "car_two_routes");
    assert_eq!(ja["iterations"], 150000);
    let states = ja["states"].as_array().unwrap();
    assert_eq!(states.len(), ja["controls"].as_array().unwrap().len() + 1);
    assert_eq!(ja["states"], jb["states"], "same seed, same path");
    assert_eq!(ja["controls"], jb["controls"]);
    assert_eq!(ja["cost"], jb["cost"]);
    let svg = std::fs::read_to_string(a.join("plan.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("best path"));
}

#[test]
fn bad_scene_is_refused_with_file_field_and_reason() {
    let dir = tmp("bad");
    let text = std::fs::read_to_string(repo().join("config/scenes/di_boxes.toml")).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, text.replace("robot_radius = 0.05", "robot_radius = -0.05")).unwrap();
    let o = plan(&bad, &dir.join("out"), &["--iterations", "10"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml") && err.contains("robot_radius") && err.contains("negative"), "{err}");
    assert!(!dir.join("out/plan.json").exists(), "nothing written for a refused scene");
}

#[test]
fn missing_budget_and_unknown_planner_are_usage_errors() {
    let scene = repo().join("config/scenes/car_two_routes.toml");
    let dir = tmp("usage");
    let o = plan(&scene, &dir, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--time"));
    let o = plan(&scene, &dir, &["--iterations", "10", "--planner", "rrt-star"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("rrt-star"));
}

#[test]
fn an_unsolved_budget_exits_two_with_null_cost() {
    let scene = repo().join("config/scenes/di_boxes.toml");
    let dir = tmp("unsolved");
    let o = plan(&scene, &dir, &["--iterations", "5", "--seed", "1"]);
    assert_eq!(o.status.code(), Some(2));
    let j = json(&dir);
    assert_eq!(j["solved"], false);
    assert!(j["cost"].is_null() && j["first_solution_s"].is_null());
}

#[test]
fn absurd_batch_is_refused() {
    let scene = repo().join("config/scenes/car_two_routes.toml");
    let dir = tmp("absurd");
    let o = plan(&scene, &dir, &["--iterations", "10", "--parallel", "--batch", "1000000000"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--batch"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!dir.join("plan.json").exists());
}
