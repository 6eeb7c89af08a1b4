//! The experiment harness end to end: a `--trials 1` smoke run of each experiment on the
//! real runtime (test-sized scenarios, a fast clock) and of one pushing cell, a resume
//! that runs only the missing trials and leaves the finished ones as they were, and
//! summaries that the raw CSV reproduces.
use aura_tests::*;
use std::path::Path;
use std::process::Command;

/// Runs `aura experiment ARGS` on the test-sized scenarios at 20× real time.
fn experiment(args: &[&str], out: &Path) -> String {
    let scenarios = repo().join("tests/scenarios");
    let output = Command::new(aura_tool())
        .arg("experiment")
        .args(args)
        .arg("--out")
        .arg(out)
        .arg("--scenarios")
        .arg(&scenarios)
        .args(["--time-scale", "0.05"])
        .output()
        .expect("aura runs");
    let text = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "aura experiment {args:?} failed:\n{text}");
    text
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// The data rows of trials.csv, as lines.
fn trial_lines(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    text.lines().skip(1).map(str::to_string).collect()
}

fn column(out: &Path, name: &str) -> Vec<String> {
    csv_column(&std::fs::read_to_string(out.join("trials.csv")).unwrap(), name)
}

#[test]
fn the_cost_experiment_resumes_without_redoing_trials_and_its_summary_is_the_csvs() {
    let tmp = Scratch::new("harness-cost");
    let out = tmp.0.join("cost");
    let args = ["cost", "--system", "car", "--planner", "sst", "--t-init", "5", "--trials", "1"];
    experiment(&args, &out);
    let first = trial_lines(&out);
    assert_eq!(first.len(), 1);
    let run0 = out.join("runs/car_two_routes-sst-aura-t5-dt1/trial-0/run/summary.json");
    let stamp = std::fs::metadata(&run0).unwrap().modified().unwrap();

    // Two trials asked for: only trial 1 runs; trial 0's row and run stay as they were.
    let mut more = args.to_vec();
    *more.last_mut().unwrap() = "2";
    let text = experiment(&more, &out);
    assert!(text.contains("resumed: 1 trials"), "{text}");
    let second = trial_lines(&out);
    assert_eq!(second.len(), 2);
    assert_eq!(second[0], first[0], "the finished trial's row is untouched");
    assert_eq!(std::fs::metadata(&run0).unwrap().modified().unwrap(), stamp, "trial 0 did not run again");
    assert_eq!(column(&out, "seed"), ["0", "1"]);
    assert_eq!(column(&out, "trial"), ["0", "1"]);

    // Noise-free: a row for AURA and one for the vanilla planner, from the same trials.
    let summary = json(&out.join("summary.json"));
    let rows = summary["rows"].as_array().unwrap();
    let strategies: Vec<&str> = rows.iter().map(|r| r["strategy"].as_str().unwrap()).collect();
    assert_eq!(strategies, ["vanilla", "aura"]);
    for r in rows {
        for key in [
            "system",
            "planner",
            "t_init_s",
            "dt_s",
            "trials",
            "successes",
            "median_cost",
            "median_wall_time_s",
            "ci95_wall_time_s",
            "mean_tracking_error",
        ] {
            assert!(r.get(key).is_some(), "row lacks {key}: {r}");
        }
        assert_eq!(r["system"], "kinematic_car");
        assert_eq!(r["trials"], 2);
    }
    // The medians are the CSV's: recomputed here from the raw columns.
    let median2 = |v: Vec<String>| -> f64 {
        let x: Vec<f64> = v.iter().map(|s| s.parse().unwrap()).collect();
        0.5 * (x[0] + x[1])
    };
    let reached = column(&out, "reached_goal");
    assert_eq!(reached, ["true", "true"], "noise-free runs of the easy car scenario reach the goal");
    let aura_cost = rows[1]["median_cost"].as_f64().unwrap();
    assert!((aura_cost - median2(column(&out, "cost"))).abs() < 1e-9);
    let vanilla_cost = rows[0]["median_cost"].as_f64().unwrap();
    assert!((vanilla_cost - median2(column(&out, "first_plan_cost"))).abs() < 1e-9);
    let time = rows[1]["median_wall_time_s"].as_f64().unwrap();
    assert!((time - median2(column(&out, "task_time_s"))).abs() < 1e-9);
    // Task time is in plant seconds: T_init plus at least one 1 s cycle.
    assert!(time > 5.0, "{time}");

    // `aura experiment summarise` recomputes the same files from trials.csv.
    let before = std::fs::read_to_string(out.join("summary.json")).unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let output = Command::new(aura_tool()).args(["experiment", "summarise"]).arg(&out).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), before);
    for f in ["summary.md", "cost_kinematic_car.svg", "experiment.json"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let manifest = json(&out.join("experiment.json"));
    assert_eq!(manifest["experiment"], "cost");
    assert!(manifest["machine"].as_str().unwrap().contains("cores"));
}

#[test]
fn the_wall_time_experiment_runs_every_strategy_once_on_paired_seeds() {
    let tmp = Scratch::new("harness-wall");
    let out = tmp.0.join("wall");
    experiment(&["wall-time", "--system", "car", "--trials", "1", "--t-init", "5"], &out);
    assert_eq!(column(&out, "strategy"), ["aura", "restart", "mppi", "open-loop"]);
    assert_eq!(column(&out, "seed"), ["0", "0", "0", "0"], "paired trials");
    let summary = json(&out.join("summary.json"));
    let rows = summary["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    let aura = &rows[0];
    assert_eq!(aura["strategy"], "aura");
    assert_eq!(aura["successes"], 1, "AURA reaches the goal on the easy scenario: {aura}");
    // A scenario of the restart baseline carries its threshold and a one-Δt budget.
    let restart =
        std::fs::read_to_string(out.join("runs/car_two_routes-sst-restart-t5-dt1/trial-0/scenario.toml")).unwrap();
    let t: toml::Table = restart.parse().unwrap();
    assert_eq!(t["tracking_threshold"].as_float(), Some(0.02));
    assert_eq!(t["replan"]["restart_seconds"].as_float(), Some(1.0));
    assert!(out.join("wall_time.svg").is_file());
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("| kinematic_car | sst | mppi |"), "{md}");
}

#[test]
fn a_pushing_cost_cell_runs_on_the_learned_model() {
    // One trial of one pushing cell (test-sized scenario, T_init 4 s at 20× real time).
    let tmp = Scratch::new("harness-push");
    let out = tmp.0.join("cost");
    experiment(&["cost", "--system", "pushing", "--planner", "sst", "--t-init", "4", "--trials", "1"], &out);
    assert_eq!(column(&out, "cell"), ["push_gaussian-sst-aura-t4-dt1"]);
    assert_eq!(column(&out, "system"), ["pushing"]);
    assert_eq!(column(&out, "noise_scale"), ["0"]);
    let first: f64 = column(&out, "first_plan_cost")[0].parse().unwrap();
    assert!(first.is_finite() && first > 1.0, "the first plan crosses the table: {first}");
    let summary = json(&out.join("summary.json"));
    let rows = summary["rows"].as_array().unwrap();
    assert_eq!(rows.iter().map(|r| r["strategy"].as_str().unwrap()).collect::<Vec<_>>(), ["vanilla", "aura"]);
    assert!(rows.iter().all(|r| r["system"] == "pushing"));
    assert!(out.join("cost_pushing.svg").is_file());
    assert!(summary["paper"].as_str().unwrap().contains("pushing [4…20] s"), "{}", summary["paper"]);
}

#[test]
fn the_hyperparameter_experiment_fills_its_grid() {
    let tmp = Scratch::new("harness-hyper");
    let out = tmp.0.join("hyper");
    experiment(&["hyperparameters", "--trials", "1", "--t-init", "5", "--dt", "1,2"], &out);
    assert_eq!(column(&out, "dt_s"), ["1", "2"]);
    assert_eq!(column(&out, "planner"), ["ao-rrt", "ao-rrt"]);
    let svg = std::fs::read_to_string(out.join("wall_time_heatmap.svg")).unwrap();
    assert!(svg.starts_with("<svg") && !svg.contains("NaN"));
}

#[test]
fn a_resume_with_other_options_is_refused_with_the_reason() {
    let tmp = Scratch::new("harness-refuse");
    let out = tmp.0.join("e");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join("experiment.json"),
        r#"{"experiment":"cost","seed":7,"time_scale":0.05,"paper":false,"commit":"x","machine":"y","scenarios":"/","cells":[]}"#,
    )
    .unwrap();
    let output = Command::new(aura_tool())
        .args(["experiment", "cost", "--trials", "1", "--time-scale", "0.05", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(err.contains("--seed was 7"), "{err}");
}
