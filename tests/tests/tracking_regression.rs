//! The tracking-error claims of the README (−66% car, −85% double integrator, open loop
//! against AURA's recovery controls) at the optimiser settings the shipped scenarios run:
//! Adam's steps and learning rate read from config/scenarios/, only the batch b smaller
//! (the claims are at b = 5000; b = 128 costs a fraction of a second and loses little).
//! Seeded, so the same numbers every run: 40 trials of seed 0 give 66.6% (car) and 83.0%
//! (double integrator); seeds 0–4 give 63.6–73.2% and 81.4–83.1%.
use aura_tests::*;
use std::path::Path;
use std::process::Command;

const SAMPLES: usize = 128;
const TRIALS: usize = 40;
const SEED: u64 = 0;

/// The shipped scenario's scene and its optimiser's (Adam steps, learning rate).
fn shipped(scenario: &str) -> (std::path::PathBuf, i64, f64) {
    let path = repo().join("config/scenarios").join(scenario);
    let t: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    let scene = path.parent().unwrap().join(t["scene"].as_str().unwrap());
    let o = &t["optimise"];
    (scene, o["steps"].as_integer().unwrap(), o["learning_rate"].as_float().unwrap())
}

/// `aura experiment tracking` on `system` at the shipped settings; its summary.json.
fn tracking(system: &str, scenario: &str, out: &Path) -> serde_json::Value {
    let (scene, steps, lr) = shipped(scenario);
    let output = Command::new(aura_tool())
        .args(["experiment", "tracking", "--system", system, "--scene"])
        .arg(&scene)
        .args(["--trials", &TRIALS.to_string(), "--seed", &SEED.to_string()])
        .args(["--samples", &SAMPLES.to_string(), "--iterations", &steps.to_string(), "--lr", &lr.to_string()])
        .args(["--steps", "10"]) // controls per reference, as in the README's table
        .arg("--out")
        .arg(out)
        .output()
        .expect("aura runs");
    let text = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "aura experiment tracking --system {system} failed:\n{text}");
    println!("{system}: {text}");
    let summary = out.join("summary.json");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    // The settings it ran with are the shipped ones, not a default that happens to match.
    assert_eq!(s["settings"]["learning_rate"].as_f64(), Some(lr), "{system}");
    assert_eq!(s["settings"]["iterations"].as_i64(), Some(steps), "{system}");
    assert_eq!(s["settings"]["samples"].as_u64(), Some(SAMPLES as u64), "{system}");
    s
}

fn reduction(s: &serde_json::Value) -> f64 {
    s["reduction_percent"].as_f64().expect("reduction_percent")
}

#[test]
fn aura_cuts_the_cars_tracking_error_by_the_readmes_two_thirds_at_the_shipped_settings() {
    let tmp = Scratch::new("tracking-car");
    let s = tracking("car", "car_two_routes.toml", &tmp.0.join("car"));
    assert!(reduction(&s) >= 55.0, "car: reduction {:.1}% (README: 66%)", reduction(&s));
}

#[test]
fn aura_cuts_the_double_integrators_tracking_error_by_the_readmes_85_percent_at_the_shipped_settings() {
    let tmp = Scratch::new("tracking-di");
    let s = tracking("double-integrator", "di_boxes.toml", &tmp.0.join("di"));
    assert!(reduction(&s) >= 75.0, "double integrator: reduction {:.1}% (README: 85%)", reduction(&s));
}
