//! The experiment harness: the paper's comparisons run on the runtime a user launches.
//!
//! Each trial is one `aura-supervisor` launch of a scenario written from a shipped base
//! scenario (config/scenarios/NAME.toml) with the cell's planner, strategy, T_init, Δt and
//! noise, in realtime at `time_scale` wall seconds per plant second. Every budget is in
//! plant seconds (T_init, the replanner's and optimiser's fractions of Δt, the restart
//! baseline's one-Δt fresh plan), so scaling the clock scales all of them alike, and task
//! wall times are reported in plant seconds: (offline + execution + blocking replans) /
//! time_scale. Trials run one at a time, since each group uses every core.
//!
//! Files in DIR: experiment.json (what was asked, commit, machine), trials.csv (one row per
//! finished trial, flushed as it ends), runs/CELL/trial-N/ (the scenario, the launch log
//! and the run directory), and from trials.csv: summary.json (`rows` and `checks`),
//! summary.md, and the pictures. Running the same command again resumes: finished trials
//! are not run again.

pub mod cells;
mod output;
pub mod record;
pub mod summarise;
mod trial;

pub use cells::Cell;
pub use record::TrialRow;
pub use summarise::{Check, SummaryRow};

use aura_model::{number, open};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The experiments of the harness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// Noise-free: AURA's executed cost against the vanilla planner's first solution over
    /// a sweep of T_init, for every planner and system.
    Cost,
    /// Gaussian noise: task wall time of aura, restart, mppi and open loop.
    WallTime,
    /// Car, AO-RRT: wall time over a T_init × Δt grid.
    Hyperparameters,
}

impl Experiment {
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Cost => "cost",
            Experiment::WallTime => "wall-time",
            Experiment::Hyperparameters => "hyperparameters",
        }
    }
}

/// What to run, and where.
#[derive(Debug, Clone)]
pub struct HarnessConfig {
    pub experiment: Experiment,
    pub trials: usize,
    /// Trial i of every cell runs with seed `seed + i`: the strategies of a cell group see
    /// the same plant-noise stream (paired trials).
    pub seed: u64,
    pub out: PathBuf,
    /// Wall seconds per plant second.
    pub time_scale: f64,
    /// The paper's sweep points (and, unless `trials` says otherwise, trial counts).
    pub paper: bool,
    /// Filters: option names of systems (`car`, `double-integrator`, `pushing`), planners,
    /// strategies; empty = all.
    pub systems: Vec<String>,
    pub planners: Vec<String>,
    pub strategies: Vec<String>,
    /// Replace the T_init sweep (or wall-time T_init) and the Δt grid.
    pub t_init: Option<Vec<f64>>,
    pub dt: Option<Vec<f64>>,
    /// The folder of the base scenarios (config/scenarios).
    pub scenarios: PathBuf,
    /// The folder of `aura-supervisor` and the services.
    pub bin_dir: PathBuf,
    /// Recorded with every trial.
    pub commit: String,
    pub machine: String,
}

#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    #[error("{0}")]
    Config(String),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("a trial failed to run: {0}")]
    Trial(String),
    #[error("interrupted: the finished trials are in trials.csv; run the same command again to resume")]
    Interrupted,
}

/// What the harness reports while it runs.
#[derive(Debug)]
pub struct Progress<'a> {
    pub done: usize,
    pub total: usize,
    /// Trials found finished in trials.csv when the run started.
    pub resumed: usize,
    pub cell: &'a str,
    pub last: Option<&'a TrialRow>,
}

/// What experiment.json records: the options that must match for a resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Manifest {
    experiment: Experiment,
    seed: u64,
    time_scale: f64,
    paper: bool,
    commit: String,
    machine: String,
    scenarios: PathBuf,
    cells: Vec<Cell>,
}

/// The result of a run: the summary rows and the claims checked on them.
#[derive(Debug, Clone)]
pub struct HarnessSummary {
    pub rows: Vec<SummaryRow>,
    pub checks: Vec<Check>,
    pub ran: usize,
    pub resumed: usize,
}

fn check_config(c: &HarnessConfig) -> Result<(), HarnessError> {
    number::named("--trials", number::count(c.trials as u64, 1, number::MAX_TRIALS)).map_err(HarnessError::Config)?;
    number::named("--seed", number::seed_range(c.seed, c.trials as u64)).map_err(HarnessError::Config)?;
    if !(c.time_scale.is_finite() && c.time_scale > 0.0 && c.time_scale <= 10.0) {
        return Err(HarnessError::Config(format!("--time-scale must be in (0, 10], got {}", c.time_scale)));
    }
    for (name, list) in [("--t-init", &c.t_init), ("--dt", &c.dt)] {
        if let Some(v) = list {
            if v.is_empty() || v.iter().any(|x| number::seconds(*x, 1e4).is_err()) {
                return Err(HarnessError::Config(format!("{name} must be values in (0, 10000] s, got {v:?}")));
            }
        }
    }
    let known = |what: &str, given: &[String], all: &[&str]| -> Result<(), HarnessError> {
        match given.iter().find(|g| !all.contains(&g.as_str())) {
            Some(g) => Err(HarnessError::Config(format!("unknown {what} `{g}` (one of {})", all.join(", ")))),
            None => Ok(()),
        }
    };
    known("system", &c.systems, &cells::SYSTEMS.map(|s| s.option()))?;
    known("planner", &c.planners, &cells::PLANNERS)?;
    known("strategy", &c.strategies, &cells::WALL_TIME_STRATEGIES)?;
    let supervisor = c.bin_dir.join("aura-supervisor");
    if !supervisor.is_file() {
        return Err(HarnessError::Config(format!(
            "{} not found: build the services (cargo build --release --workspace)",
            supervisor.display()
        )));
    }
    Ok(())
}

/// experiment.json: written on the first run, compared on every later one.
fn manifest(c: &HarnessConfig, cells: &[Cell]) -> Result<(), HarnessError> {
    let path = c.out.join("experiment.json");
    let me = Manifest {
        experiment: c.experiment,
        seed: c.seed,
        time_scale: c.time_scale,
        paper: c.paper,
        commit: c.commit.clone(),
        machine: c.machine.clone(),
        scenarios: std::path::absolute(&c.scenarios).unwrap_or_else(|_| c.scenarios.clone()),
        cells: cells.to_vec(),
    };
    let old = open::read_text_if_any(&path, open::MAX_CONFIG_BYTES).map_err(|e| HarnessError::Config(e.to_string()))?;
    if let Some(text) = old {
        let old: Manifest = serde_json::from_str(&text)
            .map_err(|e| HarnessError::Config(format!("{}: not the harness's file ({e})", path.display())))?;
        let differs = [
            ("the experiment", old.experiment != me.experiment, old.experiment.name().to_string()),
            ("--seed", old.seed != me.seed, old.seed.to_string()),
            ("--time-scale", old.time_scale != me.time_scale, old.time_scale.to_string()),
        ];
        if let Some((what, _, was)) = differs.iter().find(|d| d.1) {
            return Err(HarnessError::Config(format!(
                "{} holds an experiment whose {what} was {was}: resume with the same options, or choose another --out",
                c.out.display()
            )));
        }
        // Cells asked for now that the first run did not have join the manifest.
        let mut merged = old.clone();
        for cell in cells {
            if !merged.cells.contains(cell) {
                merged.cells.push(cell.clone());
            }
        }
        if merged == old {
            return Ok(());
        }
        return write_json(&path, &merged);
    }
    write_json(&path, &me)
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), HarnessError> {
    let text = serde_json::to_string_pretty(v).expect("serialisable") + "\n";
    std::fs::write(path, text).map_err(|e| HarnessError::Io { path: path.to_path_buf(), source: e })
}

/// Runs (or resumes) the experiment, then writes the summary files from trials.csv.
pub fn run(c: &HarnessConfig, progress: &dyn Fn(Progress)) -> Result<HarnessSummary, HarnessError> {
    check_config(c)?;
    let cells = cells::cells(c)?;
    std::fs::create_dir_all(&c.out).map_err(|e| HarnessError::Io { path: c.out.clone(), source: e })?;
    manifest(c, &cells)?;
    let csv = c.out.join("trials.csv");
    let finished = record::read(&csv)?;
    record::rewrite(&csv, &finished)?;
    let todo: Vec<(&Cell, usize)> = cells
        .iter()
        .flat_map(|cell| (0..c.trials).map(move |t| (cell, t)))
        .filter(|(cell, t)| !finished.iter().any(|r| r.cell == cell.id() && r.trial == *t))
        .collect();
    let total = cells.len() * c.trials;
    let resumed = total - todo.len();
    for (done, (cell, t)) in (resumed..).zip(&todo) {
        let id = cell.id();
        progress(Progress { done, total, resumed, cell: &id, last: None });
        let row = trial::run(c, cell, *t, c.seed + *t as u64)?;
        record::append(&csv, &row)?;
        progress(Progress { done: done + 1, total, resumed, cell: &id, last: Some(&row) });
    }
    let (rows, checks) = summarise_dir(&c.out, c.experiment)?;
    Ok(HarnessSummary { rows, checks, ran: todo.len(), resumed })
}

/// Recomputes summary.json, summary.md and the pictures of DIR from its trials.csv alone.
pub fn summarise_dir(dir: &Path, experiment: Experiment) -> Result<(Vec<SummaryRow>, Vec<Check>), HarnessError> {
    let trials = record::read(&dir.join("trials.csv"))?;
    let trials: Vec<TrialRow> = trials.into_iter().filter(|r| r.experiment == experiment.name()).collect();
    let rows = summarise::rows(&trials);
    let checks = summarise::checks(experiment.name(), &rows);
    output::write_all(dir, experiment, &trials, &rows, &checks)?;
    Ok((rows, checks))
}

/// Recomputes the summary files of an experiment directory (its experiment.json names the
/// experiment).
pub fn summarise_existing(dir: &Path) -> Result<(Experiment, Vec<SummaryRow>, Vec<Check>), HarnessError> {
    let path = dir.join("experiment.json");
    let text = open::read_text(&path, open::MAX_CONFIG_BYTES).map_err(|e| HarnessError::Config(e.to_string()))?;
    let m: Manifest = serde_json::from_str(&text)
        .map_err(|e| HarnessError::Config(format!("{}: not the harness's file ({e})", path.display())))?;
    let (rows, checks) = summarise_dir(dir, m.experiment)?;
    Ok((m.experiment, rows, checks))
}

/// The commit of the repository at `dir` (`+dirty` with uncommitted changes), or "unknown".
pub fn commit_of(dir: &Path) -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(dir)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(h) => match git(&["status", "--porcelain", "--untracked-files=no"]) {
            Some(s) if !s.is_empty() => format!("{h}+dirty"),
            _ => h,
        },
        None => "unknown".into(),
    }
}

/// This machine in one line: host, cores, CPU model.
pub fn machine() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default().trim().to_string();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    format!("{host}: {cores} cores, {cpu}")
}
