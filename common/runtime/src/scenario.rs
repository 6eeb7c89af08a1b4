//! Scenarios: a scene plus everything the runtime needs (planner, Δt, T_init, noise,
//! budgets, clock mode, bridge, supervision), read from TOML and checked up front. A bad
//! file is refused with a [`ScenarioError`] naming the file, the field and the reason.
use aura_model::{Scene, SceneError};
use aura_planning::PlannerKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A scenario file that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: field `{field}`: {reason}", file.display())]
pub struct ScenarioError {
    pub file: PathBuf,
    pub field: String,
    pub reason: String,
}

impl ScenarioError {
    fn new(file: &Path, field: impl Into<String>, reason: impl Into<String>) -> Self {
        ScenarioError { file: file.to_path_buf(), field: field.into(), reason: reason.into() }
    }
}

impl From<SceneError> for ScenarioError {
    fn from(e: SceneError) -> Self {
        ScenarioError { file: e.file, field: e.field, reason: e.reason }
    }
}

/// How cycles are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClockMode {
    /// The wall clock paces cycles; budgets are wall time.
    Realtime,
    /// Budgets are planner iterations and optimiser steps; a cycle ends when every module
    /// has reported. Bit-for-bit repeatable for fixed seeds.
    Lockstep,
}

/// The plant: the built-in simulator, or a program the user names (argv).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BridgeSpec {
    /// `"builtin"`: nominal model + seeded Gaussian noise with the scene's σ.
    Builtin(String),
    /// A program and its arguments, e.g. `["python3", "mujoco_bridge.py"]`.
    Command(Vec<String>),
}

/// The offline phase (T_init).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Offline {
    /// Lockstep budget in planner iterations.
    pub iterations: u64,
    /// Realtime budget, seconds.
    pub seconds: f64,
    /// Extra offline rounds of the same budget when no solution was found yet.
    #[serde(default = "default_offline_retries")]
    pub retries: u32,
}

fn default_offline_retries() -> u32 {
    3
}

/// The replanner's per-cycle work and the synchroniser's plan choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Replan {
    /// Lockstep budget per cycle in planner iterations.
    pub iterations: u64,
    /// Realtime budget per cycle as a fraction of Δt.
    pub fraction: f64,
    /// |Π|: how many solutions the replanner publishes.
    pub plans: usize,
    /// Observed state farther than this (scene metric) from every plan → restart plan.
    pub restart_threshold: f64,
    /// Budget of a restart plan (lockstep iterations / realtime seconds).
    pub restart_iterations: u64,
    pub restart_seconds: f64,
}

/// The recovery optimiser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Optimise {
    /// b: states sampled around the predicted state (row 0 is the prediction).
    pub samples: usize,
    /// Adam steps per cycle (the lockstep budget; the realtime cap).
    pub steps: usize,
    pub learning_rate: f64,
    /// Realtime budget per cycle as a fraction of Δt.
    pub fraction: f64,
}

/// Preallocated message sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// States per published plan (longer plans are refused as too long).
    pub max_path: usize,
    /// Children of a node carried to the optimiser.
    pub max_children: usize,
    /// Tree edges in the final snapshot.
    pub max_tree_edges: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_path: 512, max_children: 64, max_tree_edges: 40_000 }
    }
}

/// Restart policy and shutdown timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Supervision {
    /// Restarts allowed for the replanner and for the optimiser (each); the executor,
    /// synchroniser and bridge are never restarted: their loss ends the run.
    pub max_restarts: u32,
    /// Delay before the first restart; doubled for each further one.
    pub backoff_ms: u64,
    /// A module silent for this long is declared hung and killed.
    pub health_timeout_s: f64,
    /// Grace between stop → SIGTERM → SIGKILL.
    pub stop_timeout_s: f64,
}

impl Default for Supervision {
    fn default() -> Self {
        Supervision { max_restarts: 3, backoff_ms: 200, health_timeout_s: 60.0, stop_timeout_s: 2.0 }
    }
}

/// A scenario as written in its file (paths relative to it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    /// The scene file, relative to the scenario file.
    pub scene: PathBuf,
    pub planner: PlannerKind,
    pub seed: u64,
    pub clock: ClockMode,
    /// Δt, seconds: overrides the scene's control duration (every tree edge, every cycle).
    pub dt: f64,
    /// Realtime only: wall seconds per plant second (0.1 runs ten times faster).
    #[serde(default = "one")]
    pub time_scale: f64,
    /// × the scene's noise σ (0 = noise-free execution).
    pub noise_scale: f64,
    pub max_cycles: u64,
    /// Wall-clock limit of the whole run, seconds.
    pub max_wall_s: f64,
    pub bridge: BridgeSpec,
    pub offline: Offline,
    pub replan: Replan,
    pub optimise: Optimise,
    #[serde(default)]
    pub limits: Limits,
    #[serde(default)]
    pub supervision: Supervision,
    /// An iceoryx2 config file to start from (QoS defaults), relative to the scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iceoryx2_config: Option<PathBuf>,
}

fn one() -> f64 {
    1.0
}

/// A checked scenario with its scene loaded (Δt applied).
#[derive(Debug, Clone)]
pub struct Scenario {
    pub file: ScenarioFile,
    /// Where it was read from.
    pub source: PathBuf,
    pub scene: Scene,
}

impl Scenario {
    /// Reads and checks a scenario file and the scene it names.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError::new(path, "(file)", format!("cannot read the file: {e}")))?;
        Self::from_toml(&text, path)
    }

    /// Parses and checks scenario text (`path` names it in errors and anchors relative paths).
    pub fn from_toml(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ScenarioError::new(path, "(syntax)", e.to_string().trim().replace('\n', " "))
        })?;
        let mut file: ScenarioFile = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { "(top level)".to_string() } else { field };
            ScenarioError::new(path, field, e.into_inner().to_string().trim().to_string())
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        file.scene = absolute(base, &file.scene);
        file.iceoryx2_config = file.iceoryx2_config.as_ref().map(|p| absolute(base, p));
        check(&file, path)?;
        let mut scene = Scene::load(&file.scene).map_err(|e| {
            // Missing scene file: name the scenario's field, not the absent file.
            if e.field == "(file)" {
                ScenarioError::new(path, "scene", e.reason)
            } else {
                e.into()
            }
        })?;
        scene.control_duration = file.dt;
        scene.collision_step = scene.collision_step.min(file.dt);
        if scene.start.len() > aura_bus::MAX_DIM {
            return Err(ScenarioError::new(
                path,
                "scene",
                format!("states of {} numbers exceed the bus limit of {}", scene.start.len(), aura_bus::MAX_DIM),
            ));
        }
        Ok(Scenario { file, source: path.to_path_buf(), scene })
    }

    /// The resolved scenario as TOML (absolute paths): what the services read.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.file).expect("a scenario always serialises")
    }

    /// The wall duration of one plant second.
    pub fn wall_per_plant_second(&self) -> f64 {
        match self.file.clock {
            ClockMode::Realtime => self.file.time_scale,
            ClockMode::Lockstep => 0.0,
        }
    }

    /// The noise σ per state component the sim bridge applies.
    pub fn noise_sigma(&self) -> Vec<f64> {
        self.scene.noise_sigma.iter().map(|s| s * self.file.noise_scale).collect()
    }
}

fn absolute(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        let joined = base.join(p);
        std::fs::canonicalize(&joined).unwrap_or(joined)
    }
}

fn check(f: &ScenarioFile, path: &Path) -> Result<(), ScenarioError> {
    let e = |field: &str, reason: String| Err(ScenarioError::new(path, field, reason));
    let positive = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            e(field, format!("must be a positive number, got {v}"))
        }
    };
    let fraction = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 && v <= 1.0 {
            Ok(())
        } else {
            e(field, format!("must lie in (0, 1], got {v}"))
        }
    };
    let at_least_one = |field: &str, v: u64| {
        if v >= 1 {
            Ok(())
        } else {
            e(field, "must be at least 1".into())
        }
    };
    positive("dt", f.dt)?;
    positive("time_scale", f.time_scale)?;
    positive("max_wall_s", f.max_wall_s)?;
    if !(f.noise_scale.is_finite() && f.noise_scale >= 0.0) {
        return e("noise_scale", format!("must be a finite number >= 0, got {}", f.noise_scale));
    }
    at_least_one("max_cycles", f.max_cycles)?;
    match &f.bridge {
        BridgeSpec::Builtin(s) if s != "builtin" => {
            return e(
                "bridge",
                format!("`{s}`: expected \"builtin\" or a command as a list, e.g. [\"python3\", \"bridge.py\"]"),
            )
        }
        BridgeSpec::Command(argv) if argv.is_empty() || argv[0].is_empty() => {
            return e("bridge", "the bridge command is empty".into())
        }
        _ => {}
    }
    at_least_one("offline.iterations", f.offline.iterations)?;
    positive("offline.seconds", f.offline.seconds)?;
    at_least_one("replan.iterations", f.replan.iterations)?;
    fraction("replan.fraction", f.replan.fraction)?;
    at_least_one("replan.plans", f.replan.plans as u64)?;
    positive("replan.restart_threshold", f.replan.restart_threshold)?;
    at_least_one("replan.restart_iterations", f.replan.restart_iterations)?;
    positive("replan.restart_seconds", f.replan.restart_seconds)?;
    at_least_one("optimise.samples", f.optimise.samples as u64)?;
    at_least_one("optimise.steps", f.optimise.steps as u64)?;
    positive("optimise.learning_rate", f.optimise.learning_rate)?;
    fraction("optimise.fraction", f.optimise.fraction)?;
    at_least_one("limits.max_path", f.limits.max_path as u64)?;
    at_least_one("limits.max_children", f.limits.max_children as u64)?;
    positive("supervision.health_timeout_s", f.supervision.health_timeout_s)?;
    positive("supervision.stop_timeout_s", f.supervision.stop_timeout_s)?;
    Ok(())
}
