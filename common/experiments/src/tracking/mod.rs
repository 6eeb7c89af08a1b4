//! The tracking-error experiment (paper Table "Mean Step-wise Tracking Error", Gaussian
//! rows).
//!
//! Each trial draws a reference trajectory of `steps` random nominal controls from a random
//! valid start (every edge valid in the scene), then executes it twice under the same
//! additive Gaussian noise (drawn once per control interval, after nominal propagation):
//! open loop (the nominal controls) and AURA (while control k executes, optimise b samples
//! around its predicted end towards reference state k + 2 with reference control k + 1 as
//! the initial guess, c = 1; on observing the state, pick the optimised control that lands
//! closest, or the nominal one).
//!
//! The step error is the distance the optimiser minimises, √L: for the car
//! ‖Δxy‖ + 0.5·|wrap Δθ| (the scene metric, and OMPL's SE(2) distance with its 0.5
//! weight on the angle), for the double integrator the Euclidean norm in R⁶ (OMPL's
//! real-vector distance). The plain Euclidean norm of the state difference (angle wrapped)
//! is reported beside it. Step errors are averaged over steps 1..=T (the start is exact).

mod output;
mod plant;
mod reference;
mod trial;

use crate::harness::SummaryRow;
use aura_model::{Scene, System, SystemVisitor};
use aura_optimise::{AdamSettings, OptimiseError, OptimiserSettings, RecoveryOptimiser, SystemLoss, TerminalLoss};
use aura_stats::{mean, std_dev};
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;

pub use plant::Environment;
pub use trial::Trial;

/// What to run.
#[derive(Debug, Clone)]
pub struct TrackingConfig {
    pub scene: Scene,
    /// Where the controls execute: the nominal model + Gaussian noise, or MuJoCo.
    pub environment: Environment,
    pub trials: usize,
    pub seed: u64,
    /// Controls per reference trajectory (10 in the paper).
    pub steps: usize,
    /// b: samples around each predicted state.
    pub samples: usize,
    /// Adam steps per row.
    pub iterations: usize,
    pub adam: AdamSettings,
    /// σ of the sampling around the prediction; the scene's noise σ when `None`.
    pub sample_sigma: Option<Vec<f64>>,
    /// Where the CSV, JSON, markdown and SVG files go (created if missing).
    pub out_dir: PathBuf,
}

impl TrackingConfig {
    /// The paper's settings (10 steps, b = 5000, 25 Adam steps, lr 0.05) on `scene`.
    pub fn paper(scene: Scene, trials: usize, seed: u64, out_dir: PathBuf) -> Self {
        TrackingConfig {
            scene,
            environment: Environment::Gaussian,
            trials,
            seed,
            steps: 10,
            samples: 5000,
            iterations: 25,
            adam: AdamSettings::default(),
            sample_sigma: None,
            out_dir,
        }
    }
}

/// Why the experiment could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrackingError {
    #[error("bad optimiser settings: {0}")]
    Optimiser(#[from] OptimiseError),
    #[error("bad experiment settings: {0}")]
    Config(String),
    #[error("trial {trial}: no valid reference trajectory of {steps} steps found in scene `{scene}` after {attempts} attempts")]
    NoReference { trial: usize, steps: usize, scene: String, attempts: usize },
    #[error("{0}")]
    Plant(String),
    #[error("cannot write {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

/// The settings a result was obtained with (written next to it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackingSettings {
    /// `gaussian` or `mujoco` ([`Environment::name`]).
    pub environment: String,
    pub control_duration: f64,
    pub noise_sigma: Vec<f64>,
    pub sample_sigma: Vec<f64>,
    pub samples: usize,
    pub children: usize,
    pub iterations: usize,
    pub learning_rate: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub epsilon: f64,
    pub steps: usize,
    pub trials: usize,
    pub seed: u64,
}

/// Mean error per step, both methods (steps 1..=T).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerStep {
    pub step: Vec<usize>,
    pub aura_mean_error: Vec<f64>,
    pub open_loop_mean_error: Vec<f64>,
    pub oracle_mean_error: Vec<f64>,
}

/// The paper's numbers for the same row of its table, for comparison.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    pub aura_mean_error: f64,
    pub open_loop_mean_error: f64,
    pub reduction_percent: f64,
}

/// The experiment's result (also written as `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackingSummary {
    pub system: String,
    pub scene: String,
    pub error_norm: String,
    /// Mean step error over all trials and steps.
    pub aura_mean_error: f64,
    pub open_loop_mean_error: f64,
    /// 100·(1 − AURA / open loop) of the means.
    pub reduction_percent: f64,
    /// Standard deviations across trials of each trial's mean step error.
    pub aura_std_error: f64,
    pub open_loop_std_error: f64,
    /// Standard deviation across trials of each trial's own reduction.
    pub reduction_percent_std: f64,
    /// Standard deviations over all individual step errors.
    pub aura_std_step_error: f64,
    pub open_loop_std_step_error: f64,
    /// The same means in the plain Euclidean norm of the state difference (angle wrapped).
    pub aura_mean_error_euclidean: f64,
    pub open_loop_mean_error_euclidean: f64,
    pub reduction_percent_euclidean: f64,
    /// A diagnostic bound (not a method of the paper): the mean step error when every
    /// control is optimised from the observed state itself, after it is known.
    pub oracle_mean_error: f64,
    /// Fraction of AURA's decisions that used an optimised control (not the nominal one).
    pub optimised_fraction: f64,
    pub settings: TrackingSettings,
    pub per_step: PerStep,
    pub paper: Option<PaperRow>,
    /// The same result in the harness's row schema (one row per method), so every
    /// experiment's summary.json can be read alike.
    pub rows: Vec<SummaryRow>,
}

/// Runs the experiment, writes its files into `config.out_dir` and returns the summary.
/// `progress` is called once per finished trial (from any thread). Trials run in parallel
/// on the current rayon pool; the files depend only on the config, not on the threads.
pub fn run(config: &TrackingConfig, progress: &(dyn Fn() + Sync)) -> Result<TrackingSummary, TrackingError> {
    if config.trials == 0 || config.steps < 2 {
        return Err(TrackingError::Config(format!(
            "need at least one trial and two steps, got {} trials of {} steps",
            config.trials, config.steps
        )));
    }
    // The loss is the system's own (the optimiser's in a launched run).
    struct Run<'a>(&'a TrackingConfig, &'a (dyn Fn() + Sync));
    impl SystemVisitor for Run<'_> {
        type Output = Result<TrackingSummary, TrackingError>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, _: &Scene) -> Self::Output {
            run_with(system, SystemLoss::for_system(system), self.0, self.1)
        }
    }
    config.scene.visit(Run(config, progress))
}

/// The error-norm description written with the results.
fn error_norm<const NX: usize, const NU: usize, S: System<NX, NU>>(system: &S) -> String {
    match system.planar_angle_weight() {
        Some(w) => {
            format!("sqrt of the optimiser's loss: |dxy| + {w}*|wrap(dtheta)| (scene metric, OMPL SE(2) distance)")
        }
        None => format!("sqrt of the optimiser's loss: Euclidean norm in R^{NX} (OMPL real-vector distance)"),
    }
}

fn run_with<const NX: usize, const NU: usize, S, L>(
    system: &S,
    loss: L,
    config: &TrackingConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<TrackingSummary, TrackingError>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX> + Clone,
{
    let scene = &config.scene;
    let sample_sigma = config.sample_sigma.clone().unwrap_or_else(|| scene.noise_sigma.clone());
    let opt_settings = OptimiserSettings {
        samples: config.samples,
        sigma: sample_sigma.clone(),
        iterations: config.iterations,
        adam: config.adam,
        control_duration: scene.control_duration,
    };
    let optimiser = RecoveryOptimiser::new(system.clone(), loss.clone(), opt_settings)?;
    let oracle = RecoveryOptimiser::new(system.clone(), loss, trial::oracle_settings(scene.control_duration, NX))?;
    let trials: Vec<Trial<NX, NU>> = (0..config.trials)
        .into_par_iter()
        .map(|t| {
            let r = trial::run_trial(&optimiser, &oracle, scene, &config.environment, config.steps, config.seed, t);
            progress();
            r
        })
        .collect::<Result<_, _>>()?;

    let settings = TrackingSettings {
        environment: config.environment.name().into(),
        control_duration: scene.control_duration,
        noise_sigma: scene.noise_sigma.clone(),
        sample_sigma,
        samples: config.samples,
        children: 1,
        iterations: config.iterations,
        learning_rate: config.adam.learning_rate,
        beta1: config.adam.beta1,
        beta2: config.adam.beta2,
        epsilon: config.adam.epsilon,
        steps: config.steps,
        trials: config.trials,
        seed: config.seed,
    };
    let summary = summarise(system.name(), &error_norm(system), scene, &trials, settings);
    output::write_all(&config.out_dir, system, &trials, &summary)?;
    Ok(summary)
}

fn summarise<const NX: usize, const NU: usize>(
    system: &str,
    error_norm: &str,
    scene: &Scene,
    trials: &[Trial<NX, NU>],
    settings: TrackingSettings,
) -> TrackingSummary {
    let all = |f: fn(&Trial<NX, NU>) -> &[f64]| trials.iter().flat_map(|t| f(t).iter().copied()).collect::<Vec<f64>>();
    let aura = all(|t| &t.aura_error);
    let open = all(|t| &t.open_loop_error);
    let aura_e = all(|t| &t.aura_error_euclidean);
    let open_e = all(|t| &t.open_loop_error_euclidean);
    let per_trial = |f: fn(&Trial<NX, NU>) -> &[f64]| trials.iter().map(|t| mean(f(t))).collect::<Vec<f64>>();
    let (aura_t, open_t) = (per_trial(|t| &t.aura_error), per_trial(|t| &t.open_loop_error));
    let reductions: Vec<f64> = aura_t.iter().zip(&open_t).map(|(a, o)| 100.0 * (1.0 - a / o)).collect();
    let steps = settings.steps;
    let step_mean =
        |f: fn(&Trial<NX, NU>) -> &[f64], k: usize| mean(&trials.iter().map(|t| f(t)[k]).collect::<Vec<_>>());
    let decisions = trials.iter().map(|t| t.optimised.len()).sum::<usize>();
    let optimised = trials.iter().map(|t| t.optimised.iter().filter(|o| **o).count()).sum::<usize>();
    TrackingSummary {
        system: system.into(),
        scene: scene.name.clone(),
        error_norm: error_norm.into(),
        aura_mean_error: mean(&aura),
        open_loop_mean_error: mean(&open),
        reduction_percent: 100.0 * (1.0 - mean(&aura) / mean(&open)),
        aura_std_error: std_dev(&aura_t),
        open_loop_std_error: std_dev(&open_t),
        reduction_percent_std: std_dev(&reductions),
        aura_std_step_error: std_dev(&aura),
        open_loop_std_step_error: std_dev(&open),
        aura_mean_error_euclidean: mean(&aura_e),
        open_loop_mean_error_euclidean: mean(&open_e),
        reduction_percent_euclidean: 100.0 * (1.0 - mean(&aura_e) / mean(&open_e)),
        oracle_mean_error: mean(&all(|t| &t.oracle_error)),
        optimised_fraction: optimised as f64 / decisions.max(1) as f64,
        per_step: PerStep {
            step: (1..=steps).collect(),
            aura_mean_error: (0..steps).map(|k| step_mean(|t| &t.aura_error, k)).collect(),
            open_loop_mean_error: (0..steps).map(|k| step_mean(|t| &t.open_loop_error, k)).collect(),
            oracle_mean_error: (0..steps).map(|k| step_mean(|t| &t.oracle_error, k)).collect(),
        },
        paper: paper_row(system, &settings.environment),
        rows: ["aura", "open-loop"]
            .into_iter()
            .zip([mean(&aura), mean(&open)])
            .map(|(strategy, error)| harness_row(system, &scene.name, strategy, error, &settings))
            .collect(),
        settings,
    }
}

/// One method's result as a harness row: no planner (the reference is random controls),
/// no cost or wall time, every trial a success.
fn harness_row(system: &str, scene: &str, strategy: &str, error: f64, s: &TrackingSettings) -> SummaryRow {
    SummaryRow {
        system: system.into(),
        scenario: scene.into(),
        planner: "none".into(),
        strategy: strategy.into(),
        t_init_s: 0.0,
        dt_s: s.control_duration,
        trials: s.trials,
        successes: s.trials,
        median_cost: None,
        ci95_cost: None,
        median_wall_time_s: None,
        ci95_wall_time_s: None,
        mean_tracking_error: Some(error),
        median_cycles: Some(s.steps as f64),
        mean_fallbacks: None,
    }
}

/// The paper's row for the system in the environment (its Gaussian-noise and MuJoCo rows).
fn paper_row(system: &str, environment: &str) -> Option<PaperRow> {
    let (a, o) = match (system, environment) {
        ("kinematic_car", "gaussian") => (0.0188, 0.0689),
        ("double_integrator", "gaussian") => (0.0048, 0.0130),
        ("pushing", "gaussian") => (0.0515, 0.0744),
        ("kinematic_car", "mujoco") => (0.0475, 0.0894),
        ("pushing", "mujoco") => (0.1051, 0.1495),
        _ => return None,
    };
    Some(PaperRow { aura_mean_error: a, open_loop_mean_error: o, reduction_percent: 100.0 * (1.0 - a / o) })
}

#[cfg(test)]
mod tests;
