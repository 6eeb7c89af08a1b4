//! Scenes: a planning problem (system, workspace, obstacles, start, goal, metric, edge
//! duration and collision step, SST parameters, execution noise).
//!
//! Two file formats share one schema (see `config/scenes/README.md`): the neutral JSON
//! used to compare planners (`*.json`), and the project's own TOML (`*.toml`). Every file is
//! validated as it is read; a bad one is refused with a [`SceneError`] naming the file, the
//! field and the reason.

mod format;
mod validate;

use crate::car::KinematicCar;
use crate::collision::CollisionWorld;
use crate::double_integrator::DoubleIntegrator;
use crate::system::{State, System};
use std::path::{Path, PathBuf};

pub use format::RawScene;

/// A scene that has passed validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    pub name: String,
    /// The file it was read from (used in error messages and outputs).
    pub source: PathBuf,
    pub system: SystemSpec,
    pub world: CollisionWorld,
    pub start: Vec<f64>,
    pub goal: Vec<f64>,
    pub goal_radius: f64,
    /// Δt: every tree edge holds one control for exactly this long.
    pub control_duration: f64,
    /// Validity is checked every `collision_step` seconds along an edge.
    pub collision_step: f64,
    pub sst: SstParams,
    /// Standard deviation of the additive Gaussian execution noise, per state component.
    pub noise_sigma: Vec<f64>,
    /// The schema form, kept to write the resolved scene back out.
    pub raw: RawScene,
}

/// SST parameters in the scene's metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SstParams {
    pub selection_radius: f64,
    pub pruning_radius: f64,
    pub goal_bias: f64,
}

/// The system of a scene, with its parameters and metric weights.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemSpec {
    KinematicCar(KinematicCar),
    DoubleIntegrator(DoubleIntegrator),
}

/// Code that is generic over the system of a scene: [`Scene::visit`] calls it with the
/// concrete model, so the hot loops are monomorphised per system.
pub trait SystemVisitor {
    type Output;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Self::Output;
}

/// A scene file that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: field `{field}`: {reason}", file.display())]
pub struct SceneError {
    pub file: PathBuf,
    pub field: String,
    pub reason: String,
}

impl SceneError {
    pub(crate) fn new(file: &Path, field: impl Into<String>, reason: impl Into<String>) -> Self {
        SceneError { file: file.to_path_buf(), field: field.into(), reason: reason.into() }
    }
}

impl Scene {
    /// Reads and validates a scene file; the format follows the extension (`.json`, `.toml`).
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError::new(path, "(file)", format!("cannot read the file: {e}")))?;
        let raw = match path.extension().and_then(|e| e.to_str()) {
            Some("json") => format::parse_json(&text, path)?,
            Some("toml") => format::parse_toml(&text, path)?,
            _ => return Err(SceneError::new(path, "(file)", "unknown scene format: expected a .json or .toml file")),
        };
        validate::validate(raw, path)
    }

    /// Parses and validates neutral JSON text (`path` only names it in errors).
    pub fn from_json(text: &str, path: &Path) -> Result<Scene, SceneError> {
        validate::validate(format::parse_json(text, path)?, path)
    }

    /// Parses and validates the project's TOML text (`path` only names it in errors).
    pub fn from_toml(text: &str, path: &Path) -> Result<Scene, SceneError> {
        validate::validate(format::parse_toml(text, path)?, path)
    }

    /// Calls `v` with the concrete system of this scene.
    pub fn visit<V: SystemVisitor>(&self, v: V) -> V::Output {
        match &self.system {
            SystemSpec::KinematicCar(s) => v.visit::<3, 2, _>(s, self),
            SystemSpec::DoubleIntegrator(s) => v.visit::<6, 3, _>(s, self),
        }
    }

    /// The start state (dimension checked at validation).
    pub fn start_state<const NX: usize>(&self) -> State<NX> {
        State::<NX>::from_column_slice(&self.start)
    }

    /// The centre of the goal region.
    pub fn goal_state<const NX: usize>(&self) -> State<NX> {
        State::<NX>::from_column_slice(&self.goal)
    }

    /// The noise standard deviations as a state vector.
    pub fn noise_sigma_state<const NX: usize>(&self) -> State<NX> {
        State::<NX>::from_column_slice(&self.noise_sigma)
    }

    /// The scene in its schema form, as neutral JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.raw).expect("a scene always serialises")
    }

    /// Whether a state is valid: system-intrinsic validity and a clear workspace position.
    pub fn state_valid<const NX: usize, const NU: usize, S: System<NX, NU>>(&self, s: &S, x: &State<NX>) -> bool {
        s.intrinsically_valid(x) && self.world.position_valid(&s.position(x))
    }
}

#[cfg(test)]
mod tests;
