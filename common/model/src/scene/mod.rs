//! Scenes: a planning problem (system, workspace, obstacles, start, goal, metric, edge
//! duration and collision step, SST parameters, execution noise).
//!
//! Two file formats share one schema (see `config/scenes/README.md`): the neutral JSON
//! used to compare planners (`*.json`), and the project's own TOML (`*.toml`). Every file is
//! validated as it is read; a bad one is refused with a [`SceneError`] naming the file, the
//! field and the reason.

mod format;
pub(crate) mod model;
pub(crate) mod validate;

use crate::collision::CollisionWorld;
use crate::registry::{SpecVisitor, SystemSpec};
use crate::system::{State, System};
use std::path::{Path, PathBuf};

pub use format::{RawScene, Section};
pub use model::{NoiseReach, NoiseSpec, SceneModel, Sections};
pub use validate::Checker;
pub use validate::{MAGNITUDE, MAX_COLLISION_STEPS, MAX_OBSTACLE_TESTS_PER_EDGE};

/// The memory one process of ours may plan for: a scene, a scenario or a command line whose
/// numbers would need more (an index, a preallocated buffer, a tree of one node per budgeted
/// iteration) is refused up front, with the estimate in the message.
pub const MEMORY_BUDGET: u64 = 1 << 30;

/// What one planner tree node costs with its indices (state, control, cost, parent,
/// children, neighbour-index and witness entries): measured 450-490 B per node on the
/// shipped scenes (`aura plan`, 300 000 iterations, peak RSS over tree nodes), rounded up.
/// A run's tree is bounded by [`MAX_TREE_NODES`].
pub const BYTES_PER_TREE_NODE: u64 = 512;

/// What a planner's neighbour-index grids may take whatever the scene: each grid is capped
/// at `aura_planning::grid::MAX_CELLS` (2²¹) cells by coarsening; scenes that hit the cap
/// (bounds ±1e6, radii 1e-6, position weight 1e6) peak at 250–282 MiB with a small tree.
pub const INDEX_GRID_BYTES: u64 = 320 << 20;

/// The most tree nodes a planner may hold within [`MEMORY_BUDGET`], its grids included:
/// `aura plan` stops there, and a scenario whose budgets would pass it is refused.
pub const MAX_TREE_NODES: u64 = (MEMORY_BUDGET - INDEX_GRID_BYTES) / BYTES_PER_TREE_NODE;

/// The most bytes of a scene or scenario file; longer files are refused before they are read.
pub const MAX_FILE_BYTES: u64 = crate::open::MAX_CONFIG_BYTES;

/// Reads a configuration file as text: a regular file (not a directory, FIFO or device, which
/// would block or never end) of at most [`MAX_FILE_BYTES`], in UTF-8 ([`crate::open`]). The
/// error is the reason, without the path.
pub fn read_config_text(path: &Path) -> Result<String, String> {
    crate::open::read_text(path, MAX_FILE_BYTES).map_err(|e| e.reason)
}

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
    /// How far that noise moves the position per interval.
    pub noise_reach: NoiseReach,
    /// The scene field that sets `noise_reach`.
    pub noise_field: &'static str,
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
        let ext = path.extension().and_then(|e| e.to_str());
        if !matches!(ext, Some("json" | "toml")) {
            return Err(SceneError::new(path, "(file)", "unknown scene format: expected a .json or .toml file"));
        }
        let text = read_config_text(path).map_err(|why| SceneError::new(path, "(file)", why))?;
        let raw = match ext {
            Some("json") => format::parse_json(&text, path)?,
            _ => format::parse_toml(&text, path)?,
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

    /// The scene with every edge `dt` long (a scenario's Δt), checked again as the file's
    /// `control_duration` would be (range, checks per edge, noise against the workspace): a
    /// Δt can make a valid scene unreasonable. The error names `control_duration`.
    pub fn with_control_duration(mut self, dt: f64) -> Result<Scene, SceneError> {
        let c = validate::Checker { file: &self.source.clone() };
        self.control_duration = c.scale("control_duration", dt)?;
        self.collision_step = self.collision_step.min(dt);
        validate::check_edge_cost(&c, dt, self.collision_step, self.world.obstacles.len())?;
        self.raw.control_duration = dt;
        self.raw.collision_step = self.collision_step;
        if let Some(why) = self.noise_leaves_workspace(1.0) {
            return Err(c.err("control_duration", why));
        }
        Ok(self)
    }

    /// Why execution noise of `scale` × the scene's σ would be unreasonable, if it is: when
    /// three standard deviations of the position change in one interval (σ of the position,
    /// or σ of the velocity × Δt) reach the smallest extent of the workspace, one step of
    /// the plant can leave it, and no plan means anything.
    pub fn noise_leaves_workspace(&self, scale: f64) -> Option<String> {
        let (sigma, what) = match self.noise_reach {
            NoiseReach::Position(s) => (s, "position"),
            NoiseReach::Velocity(s) => (s * self.control_duration, "velocity × Δt"),
        };
        let step = 3.0 * sigma * scale;
        let extent = (0..self.world.dims).map(|i| self.world.max[i] - self.world.min[i]).fold(f64::INFINITY, f64::min);
        (step.is_nan() || step >= extent).then(|| {
            format!(
                "3σ of the position change per interval ({what}) is {step:e} m, not below the workspace's smallest \
                 extent {extent} m: the plant would leave the workspace in one step"
            )
        })
    }

    /// Calls `v` with the concrete system of this scene.
    pub fn visit<V: SystemVisitor>(&self, v: V) -> V::Output {
        struct WithScene<'a, V>(V, &'a Scene);
        impl<V: SystemVisitor> SpecVisitor for WithScene<'_, V> {
            type Output = V::Output;
            fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S) -> V::Output {
                self.0.visit(s, self.1)
            }
        }
        self.system.visit(WithScene(v, self))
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
