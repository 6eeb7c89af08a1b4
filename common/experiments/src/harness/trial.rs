//! One trial: the cell's scenario written from its base file, launched as the runtime a
//! user launches (`aura-supervisor`, every module its own process, the built-in bridge),
//! and its run directory's summary.json read back into a row.
use super::cells::Cell;
use super::record::TrialRow;
use super::{HarnessConfig, HarnessError};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The paper's limits per run: at most 200 control steps and 300 s.
const MAX_STEPS: f64 = 200.0;
const MAX_TASK_S: f64 = 300.0;

/// The scenario of one trial: the base file with the cell's settings, realtime at the
/// harness's time scale. Paths become absolute, so the file works from the trial's folder.
pub fn scenario_text(base: &Path, cell: &Cell, seed: u64, time_scale: f64) -> Result<String, HarnessError> {
    let text = aura_model::open::read_text(base, aura_model::open::MAX_CONFIG_BYTES)
        .map_err(|e| HarnessError::Config(e.to_string()))?;
    let mut t: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| HarnessError::Config(format!("{}: {}", base.display(), e.message())))?;
    let dir = base.parent().unwrap_or(Path::new("."));
    for key in ["scene", "iceoryx2_config"] {
        if let Some(toml::Value::String(p)) = t.get(key) {
            let abs = std::path::absolute(dir.join(p)).unwrap_or_else(|_| dir.join(p));
            t.insert(key.into(), abs.display().to_string().into());
        }
    }
    let max_cycles = (MAX_TASK_S / cell.dt_s).min(MAX_STEPS).floor().max(1.0);
    let retries = table(&t, "offline").get("retries").and_then(|v| v.as_integer()).unwrap_or(3) as f64;
    // The supervisor's own limit: every offline round, every cycle twice over, and slack.
    let max_wall_s = ((retries + 1.0) * cell.t_init_s + 2.0 * max_cycles * cell.dt_s) * time_scale + 30.0;
    t.insert("name".into(), cell.id().into());
    t.insert("planner".into(), cell.planner.clone().into());
    t.insert("strategy".into(), cell.strategy.clone().into());
    let seed = aura_model::number::named("seed", aura_model::number::toml_seed(seed)).map_err(HarnessError::Config)?;
    t.insert("seed".into(), seed.into());
    t.insert("clock".into(), "realtime".into());
    t.insert("dt".into(), cell.dt_s.into());
    t.insert("time_scale".into(), time_scale.into());
    t.insert("noise_scale".into(), cell.noise_scale.into());
    t.insert("max_cycles".into(), (max_cycles as i64).into());
    t.insert("max_wall_s".into(), max_wall_s.into());
    t.insert("bridge".into(), "builtin".into());
    match cell.tracking_threshold {
        Some(th) => t.insert("tracking_threshold".into(), th.into()),
        None => t.remove("tracking_threshold"),
    };
    table_mut(&mut t, "offline").insert("seconds".into(), cell.t_init_s.into());
    if cell.strategy == "restart" {
        // The paper's restart baseline: a blocking fresh plan with one control duration.
        table_mut(&mut t, "replan").insert("restart_seconds".into(), cell.dt_s.into());
    }
    Ok(toml::to_string(&t).expect("a TOML table always serialises"))
}

fn table<'a>(t: &'a toml::Table, key: &str) -> &'a toml::Table {
    static EMPTY: std::sync::OnceLock<toml::Table> = std::sync::OnceLock::new();
    t.get(key).and_then(|v| v.as_table()).unwrap_or_else(|| EMPTY.get_or_init(toml::Table::new))
}

fn table_mut<'a>(t: &'a mut toml::Table, key: &str) -> &'a mut toml::Table {
    let v = t.entry(key).or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if !v.is_table() {
        *v = toml::Value::Table(toml::Table::new());
    }
    v.as_table_mut().expect("made a table above")
}

/// Where a trial's files go: DIR/runs/CELL/trial-N/{scenario.toml, launch.log, run/}.
pub fn trial_dir(out: &Path, cell: &Cell, trial: usize) -> PathBuf {
    out.join("runs").join(cell.id()).join(format!("trial-{trial}"))
}

/// Runs one trial to its end and reads its outcome.
pub fn run(c: &HarnessConfig, cell: &Cell, trial: usize, seed: u64) -> Result<TrialRow, HarnessError> {
    let base = c.scenarios.join(format!("{}.toml", cell.scenario));
    let dir = trial_dir(&c.out, cell, trial);
    std::fs::create_dir_all(&dir).map_err(|e| HarnessError::Io { path: dir.clone(), source: e })?;
    let scenario = dir.join("scenario.toml");
    let text = scenario_text(&base, cell, seed, c.time_scale)?;
    std::fs::write(&scenario, text).map_err(|e| HarnessError::Io { path: scenario.clone(), source: e })?;
    let log_path = dir.join("launch.log");
    let log = std::fs::File::create(&log_path).map_err(|e| HarnessError::Io { path: log_path.clone(), source: e })?;
    let supervisor = c.bin_dir.join("aura-supervisor");
    let run_dir = dir.join("run");
    let status = Command::new(&supervisor)
        .arg(&scenario)
        .arg("--out")
        .arg(&run_dir)
        .arg("--replace")
        .stdin(Stdio::null())
        .stdout(log.try_clone().map_err(|e| HarnessError::Io { path: log_path.clone(), source: e })?)
        .stderr(log)
        .status()
        .map_err(|e| HarnessError::Io { path: supervisor.clone(), source: e })?;
    let code = status.code().unwrap_or(-1);
    match code {
        // goal reached, not reached, a service failed, a bridge fault: all outcomes of a trial.
        0 | 3 | 4 | 5 => {}
        2 => {
            return Err(HarnessError::Config(format!(
                "bad scenario {} (see {})",
                scenario.display(),
                log_path.display()
            )))
        }
        130 | -1 => return Err(HarnessError::Interrupted),
        _ => {
            return Err(HarnessError::Trial(format!(
                "{} exited with {code} (see {})",
                supervisor.display(),
                log_path.display()
            )))
        }
    }
    let summary_path = run_dir.join("summary.json");
    let summary: serde_json::Value = aura_model::open::read_text(&summary_path, aura_model::open::MAX_CONFIG_BYTES)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .ok_or_else(|| {
            HarnessError::Trial(format!("no readable {} (see {})", summary_path.display(), log_path.display()))
        })?;
    let rel = dir.strip_prefix(&c.out).unwrap_or(&dir).join("run");
    Ok(TrialRow::from_summary(c, cell, trial, seed, code, &summary, &rel))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenarios/car_two_routes.toml")
    }

    fn restart_cell() -> Cell {
        Cell {
            scenario: "car_two_routes".into(),
            system: "kinematic_car".into(),
            planner: "ao-rrt".into(),
            strategy: "restart".into(),
            t_init_s: 7.5,
            dt_s: 0.5,
            noise_scale: 1.0,
            tracking_threshold: Some(0.02),
        }
    }

    #[test]
    fn a_trial_scenario_carries_the_cell_and_absolute_paths() {
        let text = scenario_text(&base(), &restart_cell(), 42, 0.1).unwrap();
        let t: toml::Table = text.parse().unwrap();
        assert_eq!(t["planner"].as_str(), Some("ao-rrt"));
        assert_eq!(t["strategy"].as_str(), Some("restart"));
        assert_eq!(t["seed"].as_integer(), Some(42));
        assert_eq!(t["clock"].as_str(), Some("realtime"));
        assert_eq!(t["dt"].as_float(), Some(0.5));
        assert_eq!(t["tracking_threshold"].as_float(), Some(0.02));
        assert_eq!(t["offline"]["seconds"].as_float(), Some(7.5));
        assert_eq!(t["replan"]["restart_seconds"].as_float(), Some(0.5), "restart's budget is one Δt");
        assert_eq!(t["max_cycles"].as_integer(), Some(200));
        assert!(Path::new(t["scene"].as_str().unwrap()).is_absolute());
    }

    #[test]
    fn only_the_restart_baseline_gets_a_threshold() {
        let cell = Cell { strategy: "aura".into(), tracking_threshold: None, ..restart_cell() };
        let t: toml::Table = scenario_text(&base(), &cell, 1, 0.1).unwrap().parse().unwrap();
        assert!(t.get("tracking_threshold").is_none());
    }
}
