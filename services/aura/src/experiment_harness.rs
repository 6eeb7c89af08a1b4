//! The harness's command line: options, the progress bar, the closing table.
use anyhow::{Context, Result};
use aura_experiments::harness::{self, Check, Experiment, HarnessConfig, Progress, SummaryRow};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct HarnessArgs {
    /// Trials per cell (default: cost 3, wall-time 5, hyperparameters 3; with --paper 50,
    /// 50, 10).
    #[arg(long, value_parser = crate::flags::trials())]
    pub trials: Option<usize>,
    /// Trial i of every cell runs with seed SEED + i (the strategies' trials are paired).
    #[arg(long, default_value_t = 0, value_parser = crate::flags::seed())]
    pub seed: u64,
    /// The experiment directory (default results/NAME). Running the same command again
    /// resumes: finished trials are kept and not run again.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Wall seconds per plant second (default: the shipped scenarios' own 4× clock, at which
    /// results/ was measured). Every budget is in plant seconds and scales alike; times are
    /// reported in plant seconds.
    #[arg(long, default_value_t = 0.25, value_parser = crate::flags::factor)]
    pub time_scale: f64,
    /// The paper's sweep points and trial counts (hours on 2 cores).
    #[arg(long)]
    pub paper: bool,
    /// Only these systems (car, double-integrator, pushing); repeatable.
    #[arg(long = "system")]
    pub systems: Vec<String>,
    /// Only these planners (sst, ao-rrt, ao-est); repeatable. Wall time uses the first
    /// (default sst); hyperparameters always AO-RRT.
    #[arg(long = "planner")]
    pub planners: Vec<String>,
    /// Only these strategies of the wall-time experiment (aura, restart, mppi, open-loop).
    #[arg(long = "strategy")]
    pub strategies: Vec<String>,
    /// Replace the T_init values (seconds, comma-separated).
    #[arg(long, value_delimiter = ',', value_parser = crate::flags::seconds)]
    pub t_init: Option<Vec<f64>>,
    /// Replace the Δt values of the hyperparameter grid (seconds, comma-separated).
    #[arg(long, value_delimiter = ',', value_parser = crate::flags::seconds)]
    pub dt: Option<Vec<f64>>,
    /// The folder of the base scenarios (default config/scenarios).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
}

/// A folder given on the command line, or the default relative to the current directory,
/// then to the workspace this binary was built from.
fn resolve_dir(given: Option<PathBuf>, default: &str) -> PathBuf {
    given.unwrap_or_else(|| {
        let here = PathBuf::from(default);
        if here.is_dir() {
            here
        } else {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(default)
        }
    })
}

pub fn run(experiment: Experiment, a: HarnessArgs) -> Result<ExitCode> {
    let exe = std::env::current_exe().context("cannot find the aura executable")?;
    let scenarios = resolve_dir(a.scenarios, "config/scenarios");
    let out = a.out.unwrap_or_else(|| PathBuf::from("results").join(experiment.name()));
    let config = HarnessConfig {
        experiment,
        trials: a.trials.unwrap_or(harness::cells::default_trials(experiment, a.paper)),
        seed: a.seed,
        out: out.clone(),
        time_scale: a.time_scale,
        paper: a.paper,
        systems: a.systems,
        planners: a.planners,
        strategies: a.strategies,
        t_init: a.t_init,
        dt: a.dt,
        commit: harness::commit_of(&scenarios),
        machine: harness::machine(),
        scenarios,
        bin_dir: exe.parent().map(Path::to_path_buf).unwrap_or_default(),
    };
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} trials, {elapsed} (eta {eta}) {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(experiment.name());
    // indicatif draws nothing when stderr is not a terminal (nohup, CI, a log file): there
    // each finished trial is a plain line on stdout, with its count.
    let plain = !std::io::stderr().is_terminal();
    let progress = |p: Progress| {
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
        let Some(r) = p.last else {
            bar.set_message(format!("running {}", p.cell));
            return;
        };
        let line = format!(
            "{} trial {}: {} in {} cycles, cost {:.2}, task time {:.1} s",
            r.cell, r.trial, r.outcome, r.cycles, r.cost, r.task_time_s
        );
        if plain {
            println!("[{}/{}] {line}", p.done, p.total);
        } else {
            bar.println(line);
        }
    };
    let s = harness::run(&config, &progress);
    bar.finish_and_clear();
    let s = s.with_context(|| format!("the {} experiment in {}", experiment.name(), out.display()))?;
    if s.resumed > 0 {
        println!("resumed: {} trials were already in {}", s.resumed, out.join("trials.csv").display());
    }
    print_summary(&s.rows, &s.checks);
    println!("files in {} (summary.md, summary.json, trials.csv, pictures)", out.display());
    Ok(ExitCode::SUCCESS)
}

pub fn summarise(dir: &Path) -> Result<ExitCode> {
    let (e, rows, checks) =
        harness::summarise_existing(dir).with_context(|| format!("cannot summarise {}", dir.display()))?;
    println!("{}: summary recomputed from {}", e.name(), dir.join("trials.csv").display());
    print_summary(&rows, &checks);
    Ok(ExitCode::SUCCESS)
}

fn print_summary(rows: &[SummaryRow], checks: &[Check]) {
    let f = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.2}"));
    println!(
        "{:<18} {:<7} {:<10} {:>7} {:>5} {:>8} {:>10} {:>12}",
        "system", "planner", "strategy", "T_init", "Δt", "reached", "cost", "task time s"
    );
    for r in rows {
        println!(
            "{:<18} {:<7} {:<10} {:>7} {:>5} {:>8} {:>10} {:>12}",
            r.system,
            r.planner,
            r.strategy,
            r.t_init_s,
            r.dt_s,
            format!("{}/{}", r.successes, r.trials),
            f(r.median_cost),
            f(r.median_wall_time_s)
        );
    }
    for c in checks {
        println!("{} {}: {}", if c.holds { "holds" } else { "FAILS" }, c.claim, c.detail);
    }
}
