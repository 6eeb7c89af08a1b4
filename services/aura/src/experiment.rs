//! `aura experiment cost | wall-time | hyperparameters | tracking | summarise`: the paper's
//! experiments. The first three run trials as launches of the multi-process runtime
//! (aura_experiments::harness); tracking drives the optimiser directly.
use crate::experiment_harness::{self, HarnessArgs};
use anyhow::{bail, Context, Result};
use aura_experiments::tracking::{self, Environment, TrackingConfig};
use aura_model::{Scene, SystemInfo};
use aura_optimise::AdamSettings;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Noise-free: AURA's executed cost against the vanilla planner's first solution over a
    /// sweep of T_init, for SST, AO-RRT and AO-EST on the car and the double integrator.
    Cost(HarnessArgs),
    /// Gaussian noise: task wall time (offline + execution + blocking replans) of aura,
    /// restart, mppi and open-loop on the car and the double integrator.
    WallTime(HarnessArgs),
    /// Car, AO-RRT, car_two_routes: task wall time over a T_init × Δt grid (a heat map).
    Hyperparameters(HarnessArgs),
    /// Recompute summary.json, summary.md and the pictures of an experiment directory from
    /// its trials.csv.
    Summarise {
        /// The experiment's --out directory.
        dir: PathBuf,
    },
    /// Mean step-wise tracking error under Gaussian noise or in MuJoCo: open loop vs AURA's recovery
    /// controls; writes steps.csv, trials.csv, summary.json, summary.md, error_per_step.svg.
    Tracking(TrackingArgs),
}

/// A registered system chosen on the command line by its option (`--system car`); its
/// example scene is the default scene. `--help` lists the registry's options.
pub fn system_parser() -> impl clap::builder::TypedValueParser<Value = &'static SystemInfo> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(aura_model::SYSTEMS.iter().map(|s| s.option))
        .map(|o| SystemInfo::find(&o).expect("a registered option"))
}

#[derive(Debug, Args)]
pub struct TrackingArgs {
    /// The system (its example scene unless --scene is given).
    #[arg(long, value_parser = system_parser())]
    pub system: &'static SystemInfo,
    #[arg(long, default_value_t = 100, value_parser = crate::flags::trials())]
    pub trials: usize,
    /// Trial i runs with seed SEED + i.
    #[arg(long, default_value_t = 0, value_parser = crate::flags::seed())]
    pub seed: u64,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Scene file; by default the system's example scene (config/scenes/).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Where the controls execute: `gaussian` (the nominal model + the scene's noise, the
    /// paper's Gaussian rows) or `mujoco` (services/mujoco/plant_server.py in the repository's
    /// .venv: the car and pushing systems; the MuJoCo rows).
    #[arg(long, value_parser = ["gaussian", "mujoco"], default_value = "gaussian")]
    pub environment: String,
    /// b: states sampled around each predicted state.
    #[arg(long, default_value_t = 5000, value_parser = crate::flags::count(1, 1_000_000))]
    pub samples: usize,
    /// Adam steps per (sample, child) row.
    #[arg(long, default_value_t = 25, value_parser = crate::flags::count(1, 100_000))]
    pub iterations: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 0.05, value_parser = crate::flags::factor)]
    pub lr: f64,
    /// Controls per reference trajectory.
    #[arg(long, default_value_t = 10, value_parser = crate::flags::count(1, 10_000))]
    pub steps: usize,
    /// Sampling σ around the prediction as a multiple of the scene's noise σ.
    #[arg(long, default_value_t = 1.0, value_parser = crate::flags::factor)]
    pub sample_sigma_scale: f64,
}

pub fn run(cmd: ExperimentCommand) -> Result<ExitCode> {
    use aura_experiments::harness::Experiment;
    match cmd {
        ExperimentCommand::Cost(a) => experiment_harness::run(Experiment::Cost, a),
        ExperimentCommand::WallTime(a) => experiment_harness::run(Experiment::WallTime, a),
        ExperimentCommand::Hyperparameters(a) => experiment_harness::run(Experiment::Hyperparameters, a),
        ExperimentCommand::Summarise { dir } => experiment_harness::summarise(&dir),
        ExperimentCommand::Tracking(a) => run_tracking(a),
    }
}

/// A scene file given on the command line, or the default one: relative to the current
/// directory first, then to the workspace this binary was built from.
pub(crate) fn resolve_scene(given: Option<&Path>, default: &str) -> Result<Scene> {
    let path = match given {
        Some(p) => p.to_path_buf(),
        None => {
            let here = PathBuf::from(default);
            if here.exists() {
                here
            } else {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(default)
            }
        }
    };
    Ok(Scene::load(&path)?)
}

/// The MuJoCo plant server and the Python that runs it: in the working directory's
/// repository, else in the one this binary was built from.
fn mujoco_plant() -> Result<Environment> {
    let root = [PathBuf::from("."), Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")]
        .into_iter()
        .find(|r| r.join("services/mujoco/plant_server.py").exists())
        .context("services/mujoco/plant_server.py not found (run from the repository)")?;
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        bail!("{} is missing: deploy/python-env.sh creates it (MuJoCo and iceoryx2 from PyPI)", python.display());
    }
    Ok(Environment::Mujoco { python, server: root.join("services/mujoco/plant_server.py") })
}

fn run_tracking(a: TrackingArgs) -> Result<ExitCode> {
    let scene = resolve_scene(a.scene.as_deref(), a.system.example_scene)?;
    if scene.system.name() != a.system.name {
        bail!("scene {} is not a {} scene", scene.source.display(), a.system.name);
    }
    if !(a.sample_sigma_scale.is_finite() && a.sample_sigma_scale >= 0.0) {
        bail!("--sample-sigma-scale must be finite and >= 0, got {}", a.sample_sigma_scale);
    }
    let sample_sigma = scene.noise_sigma.iter().map(|s| s * a.sample_sigma_scale).collect();
    let environment = match a.environment.as_str() {
        "mujoco" => mujoco_plant()?,
        _ => Environment::Gaussian,
    };
    let config = TrackingConfig {
        environment,
        trials: a.trials,
        steps: a.steps,
        samples: a.samples,
        iterations: a.iterations,
        adam: AdamSettings { learning_rate: a.lr, ..AdamSettings::default() },
        sample_sigma: Some(sample_sigma),
        ..TrackingConfig::paper(scene, a.trials, a.seed, a.out.clone())
    };
    let bar = ProgressBar::new(a.trials as u64).with_style(
        ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} trials, {elapsed} (eta {eta})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("tracking {} ({})", a.system.option, a.environment));
    let start = Instant::now();
    let s = tracking::run(&config, &|| bar.inc(1)).context("the tracking experiment failed")?;
    bar.finish_and_clear();
    println!(
        "{} on {}: {} trials in {:.1} s (b = {}, {} Adam steps, lr {})",
        s.system,
        s.scene,
        a.trials,
        start.elapsed().as_secs_f64(),
        a.samples,
        a.iterations,
        a.lr
    );
    println!(
        "  mean step error  AURA {:.4} ± {:.4}   open loop {:.4} ± {:.4}   reduction {:.1}%",
        s.aura_mean_error, s.aura_std_error, s.open_loop_mean_error, s.open_loop_std_error, s.reduction_percent
    );
    if let Some(p) = s.paper {
        println!(
            "  paper            AURA {:.4}            open loop {:.4}            reduction {:.1}%",
            p.aura_mean_error, p.open_loop_mean_error, p.reduction_percent
        );
    }
    println!("  files in {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(system: &'static SystemInfo, scene: Option<PathBuf>, out: PathBuf) -> TrackingArgs {
        TrackingArgs {
            environment: "gaussian".into(),
            system,
            trials: 2,
            seed: 1,
            out,
            scene,
            samples: 20,
            iterations: 2,
            lr: 0.05,
            steps: 3,
            sample_sigma_scale: 1.0,
        }
    }

    fn di() -> &'static SystemInfo {
        SystemInfo::find("double-integrator").unwrap()
    }

    #[test]
    fn tracking_runs_on_the_default_scene_and_refuses_a_scene_of_another_system() {
        let out = std::env::temp_dir().join(format!("aura-cli-tracking-{}", std::process::id()));
        run_tracking(args(di(), None, out.clone())).unwrap();
        for f in ["steps.csv", "trials.csv", "summary.json", "summary.md", "error_per_step.svg"] {
            assert!(out.join(f).exists(), "{f} missing");
        }
        let car_scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenes/car_two_routes.toml");
        let e = run_tracking(args(di(), Some(car_scene), out.clone())).unwrap_err();
        assert!(e.to_string().contains("is not a double_integrator scene"), "{e}");
        let _ = std::fs::remove_dir_all(out);
    }
}
