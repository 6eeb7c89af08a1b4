//! Scenarios: a scene plus everything the runtime needs (planner, Δt, T_init, noise,
//! budgets, clock mode, bridge, supervision), read from TOML and checked up front. A bad
//! file is refused with a [`ScenarioError`] naming the file, the field and the reason.
use aura_model::scene::{read_config_text, MAGNITUDE, MAX_TREE_NODES, MEMORY_BUDGET};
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

/// What runs the robot: AURA, one of its ablations, or a baseline. Every strategy runs on
/// the same bridge with the same plant-noise stream for a seed, so trials are paired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// The full loop: re-root and replan, recovery controls, the decision from the
    /// observed state.
    #[default]
    Aura,
    /// Ablation: the replanner on, the optimiser off (the planner's controls).
    ReplanOnly,
    /// Ablation: the replanner off; the optimiser steers towards the first plan's next
    /// states.
    OptimiseOnly,
    /// Execute the first plan's controls.
    OpenLoop,
    /// The reference baseline: the first plan open loop, and a blocking fresh plan from
    /// the observed state (budget `replan.restart_*`, the paper's: one Δt) whenever a
    /// cycle's tracking error exceeds `tracking_threshold`.
    Restart,
    /// The MPPI baseline (`aura-mppi`): one process (`aura-mppi`, in the synchroniser's
    /// slot) in place of replanner, optimiser and synchroniser; the paper's parameters per
    /// system, overridable in `[mppi]`. No offline phase, no plan.
    Mppi,
}

/// `[mppi]`: overrides of the paper's MPPI parameters ([`aura_mppi::MppiSettings::for_system`]);
/// each field optional, only read by `strategy = "mppi"`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MppiOverrides {
    /// H: steps in the horizon (car 15, double integrator 5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<usize>,
    /// K: rollouts per iteration (512).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// λ: the temperature of the weights (2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// σ per control component (car (0.23, 0.12), double integrator 0.18 each).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<Vec<f64>>,
    /// Iterations per cycle: the lockstep count, and the realtime cap (a deadline of
    /// `optimise.fraction × dt` may stop earlier). 1, the original's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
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
    /// The most nodes the replanner's tree may hold: planning pauses there until a
    /// re-root or restart frees some. Bounds its memory in realtime, where a budget of
    /// seconds does not (at most the scene format's `MAX_TREE_NODES`).
    #[serde(default = "default_max_nodes")]
    pub max_nodes: u64,
    /// Heap (MiB) the replanner takes at start and never gives back, 0 for none: its
    /// resident memory is then flat from the first cycle and no cycle page-faults (see
    /// `heap.rs`). The tree and its indices are carved from it, so it should hold their
    /// peak; the replanner warns once if its heap outgrows it. Off by default: a reserve
    /// for the default `max_nodes` would be about 0.5 GB per run.
    #[serde(default)]
    pub reserve_mib: u64,
    /// A braking margin, metres, for every plan the replanner makes (offline, per cycle,
    /// restart): each planned state must be able to brake to a stop at least this far
    /// beyond the robot's radius from every obstacle and inside the bounds (from a state
    /// already inside the margin: no closer than it). Plant noise then cannot carry the
    /// robot from a planned state into one from which every control collides. A system
    /// that stops at once (the car, pushing) gets this much extra clearance at each
    /// state. Absent: no braking check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_margin: Option<f64>,
}

/// About 0.5 GB of tree at the measured ≤ 512 B per node: with the index grids' worst case
/// and the bus slices, within the per-process memory budget. The shipped realtime runs
/// peak at about 110 000 nodes.
pub const DEFAULT_MAX_NODES: u64 = 1_000_000;

fn default_max_nodes() -> u64 {
    DEFAULT_MAX_NODES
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

/// Preallocated message sizes (each field optional: the defaults below).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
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

/// The default cap of each module's log, MiB.
pub const DEFAULT_LOG_CAP_MIB: f64 = 64.0;
const MIN_LOG_CAP_MIB: f64 = 0.0625;
const MAX_LOG_CAP_MIB: f64 = 1_048_576.0;

/// Restart policy and shutdown timing (each field optional: the defaults below).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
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
    /// Each module's log (`logs/MODULE.log`) is rotated to `MODULE.log.1` at this size, MiB
    /// (the older `.1` is discarded): a module's logs take at most twice this.
    pub log_cap_mib: f64,
}

impl Default for Supervision {
    fn default() -> Self {
        Supervision {
            max_restarts: 3,
            backoff_ms: 200,
            health_timeout_s: 60.0,
            stop_timeout_s: 2.0,
            log_cap_mib: DEFAULT_LOG_CAP_MIB,
        }
    }
}

/// How late the bridge may answer an actuation (realtime), in intervals (Δt × time_scale of
/// wall time); each field optional: the defaults below.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeTiming {
    /// An answer later than its due time by more than this counts as late (`late_answers`).
    pub late: f64,
    /// An answer later than this ends the run as a bridge fault (exit 5).
    pub tolerance: f64,
}

/// Defaults of [`BridgeTiming`]: a tenth of an interval is far beyond a bus hop (under a
/// millisecond) yet small beside the interval; by two intervals late the executor has held
/// the plant for a whole interval and the control loop has lost its schedule.
pub const DEFAULT_LATE_INTERVALS: f64 = 0.1;
pub const DEFAULT_TOLERANCE_INTERVALS: f64 = 2.0;

impl Default for BridgeTiming {
    fn default() -> Self {
        BridgeTiming { late: DEFAULT_LATE_INTERVALS, tolerance: DEFAULT_TOLERANCE_INTERVALS }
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
    /// aura | replan-only | optimise-only | open-loop | restart | mppi.
    #[serde(default)]
    pub strategy: Strategy,
    /// Overrides of the MPPI baseline's parameters (strategy `mppi`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mppi: Option<MppiOverrides>,
    /// The restart baseline's threshold on a cycle's tracking error (scene metric; the
    /// paper's: car 0.02, double integrator 0.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking_threshold: Option<f64>,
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
    /// Legs of the run: at the goal, a run of more than one lap plans back to the start
    /// (then to the goal again, …) until the laps are done or a limit is hit. Soak runs.
    #[serde(default = "one_lap")]
    pub laps: u32,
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
    #[serde(default)]
    pub bridge_timing: BridgeTiming,
    /// An iceoryx2 config file to start from (QoS defaults), relative to the scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iceoryx2_config: Option<PathBuf>,
}

fn one() -> f64 {
    1.0
}

fn one_lap() -> u32 {
    1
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
        let text = read_config_text(path).map_err(|why| ScenarioError::new(path, "(file)", why))?;
        Self::from_toml(&text, path)
    }

    /// Parses and checks scenario text (`path` names it in errors and anchors relative paths).
    pub fn from_toml(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
        if text.trim().is_empty() {
            return Err(ScenarioError::new(path, "(top level)", "the file is empty"));
        }
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ScenarioError::new(path, "(syntax)", e.to_string().trim().replace('\n', " "))
        })?;
        let mut file: ScenarioFile = serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let field = e.path().to_string();
            let field = if field == "." { "(top level)".to_string() } else { field };
            ScenarioError::new(path, field, e.into_inner().to_string().trim().to_string())
        })?;
        if file.scene.as_os_str().is_empty() {
            return Err(ScenarioError::new(path, "scene", "is empty: name a scene file (.toml or .json)"));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        file.scene = absolute(base, &file.scene);
        file.iceoryx2_config = file.iceoryx2_config.as_ref().map(|p| absolute(base, p));
        // A bridge program given as a path is relative to the scenario, like the scene: made
        // absolute so that the resolved copy in the run directory names the same program.
        if let BridgeSpec::Command(argv) = &mut file.bridge {
            if let Some(program) = argv.first_mut().filter(|p| p.contains('/')) {
                *program = absolute(base, Path::new(program.as_str())).display().to_string();
            }
        }
        check(&file, path)?;
        let scene = Scene::load(&file.scene).map_err(|e| {
            // A scene file that cannot be read: name the scenario's field, and the file.
            if e.field == "(file)" {
                ScenarioError::new(path, "scene", format!("{}: {}", file.scene.display(), e.reason))
            } else {
                e.into()
            }
        })?;
        // Δt replaces the scene's control duration: checked as the scene's own would be.
        let scene = scene.with_control_duration(file.dt).map_err(|e| {
            ScenarioError::new(path, "dt", format!("with the scene {}: {}", file.scene.display(), e.reason))
        })?;
        if let Some(why) = scene.noise_leaves_workspace(file.noise_scale) {
            return Err(ScenarioError::new(
                path,
                "noise_scale",
                format!("{} × the σ of {}: {why}", file.noise_scale, file.scene.display()),
            ));
        }
        check_cost(&file, &scene, path)?;
        if file.strategy == Strategy::Mppi || file.mppi.is_some() {
            mppi_settings_of(&file, &scene, path)?;
        }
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

    /// The MPPI baseline's settings: the paper's for the scene's system at Δt, the scenario's
    /// seed, and the `[mppi]` overrides (checked when the scenario was read).
    pub fn mppi_settings(&self) -> Result<aura_mppi::MppiSettings, ScenarioError> {
        mppi_settings_of(&self.file, &self.scene, &self.source)
    }

    /// The noise σ per state component the sim bridge applies.
    pub fn noise_sigma(&self) -> Vec<f64> {
        self.scene.noise_sigma.iter().map(|s| s * self.file.noise_scale).collect()
    }
}

/// [`Scenario::mppi_settings`] before the scenario exists: errors name `mppi.FIELD`.
fn mppi_settings_of(f: &ScenarioFile, scene: &Scene, path: &Path) -> Result<aura_mppi::MppiSettings, ScenarioError> {
    struct Dims;
    impl aura_model::SystemVisitor for Dims {
        type Output = (&'static str, usize);
        fn visit<const NX: usize, const NU: usize, S: aura_model::System<NX, NU>>(
            self,
            s: &S,
            _: &Scene,
        ) -> (&'static str, usize) {
            (s.name(), NU)
        }
    }
    let (system, nu) = scene.visit(Dims);
    let field = if f.strategy == Strategy::Mppi { "strategy" } else { "mppi" };
    let mut m = aura_mppi::MppiSettings::for_system(system, f.dt)
        .ok_or_else(|| ScenarioError::new(path, field, format!("MPPI has no settings for the system `{system}`")))?;
    m.seed = f.seed;
    if let Some(o) = &f.mppi {
        m.horizon = o.horizon.unwrap_or(m.horizon);
        m.samples = o.samples.unwrap_or(m.samples);
        m.lambda = o.lambda.unwrap_or(m.lambda);
        m.sigma = o.sigma.clone().unwrap_or(m.sigma);
        m.iterations = o.iterations.unwrap_or(m.iterations);
    }
    m.validate().map_err(|e| ScenarioError::new(path, format!("mppi.{}", e.field), e.reason))?;
    // Lockstep runs every iteration of a cycle: even at 1 ns a rollout step they must fit
    // in the run's wall limit.
    let call_s = m.iterations as f64 * m.samples as f64 * m.horizon as f64 * MIN_ROLLOUT_STEP_S;
    if f.clock == ClockMode::Lockstep && call_s > f.max_wall_s {
        return Err(ScenarioError::new(
            path,
            "mppi.iterations",
            format!(
                "{} iterations × {} samples × {} steps take at least {call_s:.3e} s a cycle ({MIN_ROLLOUT_STEP_S:e} s \
                 a rollout step), longer than the whole run (max_wall_s = {})",
                m.iterations, m.samples, m.horizon, f.max_wall_s
            ),
        ));
    }
    if m.sigma.len() != nu {
        return Err(ScenarioError::new(
            path,
            "mppi.sigma",
            format!("{} components but the system `{system}` has {nu} controls", m.sigma.len()),
        ));
    }
    Ok(m)
}

fn absolute(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        let joined = base.join(p);
        // A missing file stays absolute too: a relative result would be joined to the
        // scenario's directory a second time by whoever reads it (`runs/runs/./x.py`).
        std::fs::canonicalize(&joined).or_else(|_| std::path::absolute(&joined)).unwrap_or(joined)
    }
}

/// The longest time any field may give (seconds): about 11.6 days, far beyond any run, and
/// small enough that every deadline and `Duration` built from it stays representable.
pub const MAX_SECONDS: f64 = aura_model::number::MAX_SECONDS;

/// The shortest health timeout: four heartbeat periods (modules beat every 250 ms).
pub const MIN_HEALTH_TIMEOUT_S: f64 = 1.0;

/// Most optimiser rollouts per cycle (samples × children × Adam steps): a lockstep cycle
/// waits for all of them.
pub const MAX_OPTIMISER_ROLLOUTS: f64 = 1e8;

/// A lower bound of one planner iteration's time (seconds): 1 µs, plus 1 ns per obstacle
/// test along its edge (both several times below what this project measures: ~10 µs and
/// ~11 ns), so that only budgets no machine can meet are refused.
pub const MIN_ITERATION_S: f64 = 1e-6;
pub const MIN_OBSTACLE_TEST_S: f64 = 1e-9;
/// The least one MPPI rollout step may take, on any machine.
pub const MIN_ROLLOUT_STEP_S: f64 = 1e-9;

/// What one tree node costs the replanner with its indices (aura-model's measured figure).
pub const BYTES_PER_TREE_NODE: f64 = aura_model::scene::BYTES_PER_TREE_NODE as f64;

/// Samples that one slice publisher preallocates (iceoryx2: subscribers × (buffer +
/// borrowed) + history + loans, for the largest of our slice services): each holds the
/// whole preallocated slice.
pub const SLICE_POOL_SAMPLES: f64 = 18.0;

/// The optimiser's working memory per (sample, child) row: Adam's moments, gradients and the
/// rolled-out states of one control, with room to spare.
pub const OPTIMISER_BYTES_PER_ROW: f64 = 1024.0;

fn size_of<T>() -> f64 {
    std::mem::size_of::<T>() as f64
}

fn human(bytes: f64) -> String {
    if bytes >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", bytes / (1u64 << 30) as f64)
    } else {
        format!("{:.1} MiB", bytes / (1u64 << 20) as f64)
    }
}

/// One item of a process's memory estimate: what it is, the field that sizes it, bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryItem {
    pub process: &'static str,
    pub field: &'static str,
    pub what: String,
    pub bytes: f64,
}

impl ScenarioFile {
    /// The memory each module would plan for with these numbers (see the constants above):
    /// the replanner's index grids (bounded whatever the scene), its tree over its largest phase (one node per iteration of the offline
    /// budget and its retries, a restart plan and one cycle; re-rooting drops what is behind
    /// the robot), and every preallocated slice (plan sets, candidates, targets, the tree
    /// snapshot) with its publisher's pool. Each process must stay within [`MEMORY_BUDGET`].
    pub fn memory_estimate(&self) -> Vec<MemoryItem> {
        use aura_bus::{Candidate, Edge, PlanEntry, TreeSegment};
        let (o, r, l) = (&self.offline, &self.replan, &self.limits);
        let offline = o.iterations as f64 * (o.retries as f64 + 1.0);
        let budgeted = offline + r.restart_iterations as f64 + r.iterations as f64;
        // Realtime budgets are seconds: only the cap bounds the tree there.
        let capped = self.clock == ClockMode::Realtime || budgeted > r.max_nodes as f64;
        let nodes = if capped { r.max_nodes as f64 } else { budgeted };
        let node_field = [
            (
                if o.retries as f64 + 1.0 > o.iterations as f64 { "offline.retries" } else { "offline.iterations" },
                offline,
            ),
            ("replan.restart_iterations", r.restart_iterations as f64),
            ("replan.iterations", r.iterations as f64),
        ]
        .into_iter()
        .fold(("offline.iterations", -1.0), |a, b| if b.1 > a.1 { b } else { a })
        .0;
        let node_field = if capped { "replan.max_nodes" } else { node_field };
        let plan_entries = r.plans as f64 * (l.max_path as f64 + l.max_children as f64);
        let plan_field = if r.plans as f64 > l.max_path as f64 + l.max_children as f64 {
            "replan.plans"
        } else if l.max_path >= l.max_children {
            "limits.max_path"
        } else {
            "limits.max_children"
        };
        let plan_set = plan_entries * size_of::<PlanEntry>() * SLICE_POOL_SAMPLES;
        let rows = self.optimise.samples as f64 * l.max_children as f64;
        let rows_field =
            if self.optimise.samples >= l.max_children { "optimise.samples" } else { "limits.max_children" };
        let candidates = rows * size_of::<Candidate>() * SLICE_POOL_SAMPLES;
        let target = l.max_children as f64 * size_of::<Edge>() * SLICE_POOL_SAMPLES;
        let tree = l.max_tree_edges as f64 * size_of::<TreeSegment>() * SLICE_POOL_SAMPLES;
        let item = |process, field, what: String, bytes| MemoryItem { process, field, what, bytes };
        let plan_what = format!("plan-set slices of {plan_entries:e} entries × {} B", size_of::<PlanEntry>());
        let tree_what = format!("tree-snapshot slices of {:e} segments", l.max_tree_edges as f64);
        vec![
            item(
                "replanner",
                node_field,
                format!("neighbour-index grids up to {} MiB", aura_model::scene::INDEX_GRID_BYTES >> 20),
                aura_model::scene::INDEX_GRID_BYTES as f64,
            ),
            item(
                "replanner",
                node_field,
                format!("a tree of up to {nodes:e} nodes × {BYTES_PER_TREE_NODE} B"),
                nodes * BYTES_PER_TREE_NODE,
            ),
            item("replanner", plan_field, plan_what.clone(), plan_set),
            item("replanner", "limits.max_tree_edges", tree_what.clone(), tree),
            item("replanner", "limits.max_children", "target slices".into(), target),
            item(
                "optimiser",
                rows_field,
                format!("{rows:e} (sample, child) rows × {OPTIMISER_BYTES_PER_ROW} B"),
                rows * OPTIMISER_BYTES_PER_ROW,
            ),
            item("optimiser", rows_field, format!("candidate slices of {rows:e} rows"), candidates),
            item("optimiser", "limits.max_children", "target slices".into(), target),
            item("synchroniser", plan_field, plan_what.clone(), plan_set),
            item("synchroniser", rows_field, format!("candidate slices of {rows:e} rows"), candidates),
            item("synchroniser", "limits.max_children", "target slices".into(), target),
            item("supervisor", plan_field, plan_what, plan_set),
            item("supervisor", "limits.max_tree_edges", tree_what, tree),
        ]
    }
}

/// Refuses a scenario whose modules would need more than [`MEMORY_BUDGET`] each, or whose
/// lockstep cycle would be unreasonably long.
fn check_cost(f: &ScenarioFile, scene: &Scene, path: &Path) -> Result<(), ScenarioError> {
    let items = f.memory_estimate();
    // MPPI runs no replanner and no optimiser (its own process holds K × H controls).
    let processes: &[&str] = match f.strategy {
        Strategy::Mppi => &["synchroniser", "supervisor"],
        _ => &["replanner", "optimiser", "synchroniser", "supervisor"],
    };
    for &process in processes {
        let mine: Vec<&MemoryItem> = items.iter().filter(|i| i.process == process).collect();
        let total: f64 = mine.iter().map(|i| i.bytes).sum();
        if total > MEMORY_BUDGET as f64 {
            let top = mine.iter().copied().fold(mine[0], |a, b| if b.bytes > a.bytes { b } else { a });
            let parts: Vec<String> = mine.iter().map(|i| format!("{} {}", i.what, human(i.bytes))).collect();
            return Err(ScenarioError::new(
                path,
                top.field,
                format!(
                    "the {process} would need about {} of memory ({}), over the budget of {} per process",
                    human(total),
                    parts.join(", "),
                    human(MEMORY_BUDGET as f64)
                ),
            ));
        }
    }
    // Lockstep budgets are iterations: one that even a fast machine could not do within the
    // run's wall limit would end the run at that limit, mid-plan.
    if f.clock == ClockMode::Lockstep {
        let tests = (scene.control_duration / scene.collision_step).ceil() * scene.world.obstacles.len().max(1) as f64;
        let per_iteration = MIN_ITERATION_S + tests * MIN_OBSTACLE_TEST_S;
        // The offline budget's retries run one after another when nothing was found.
        let offline_rounds = f.offline.iterations.saturating_mul(u64::from(f.offline.retries) + 1);
        for (field, n) in [
            ("offline.iterations", f.offline.iterations),
            ("offline.retries", offline_rounds),
            ("replan.iterations", f.replan.iterations),
            ("replan.restart_iterations", f.replan.restart_iterations),
        ] {
            let t = n as f64 * per_iteration;
            if t > f.max_wall_s {
                return Err(ScenarioError::new(
                    path,
                    field,
                    format!(
                        "{n} iterations take at least {t:.3e} s ({per_iteration:.3e} s each: {tests:e} obstacle tests \
                         per edge of {}), longer than the whole run (max_wall_s = {})",
                        scene.source.display(),
                        f.max_wall_s
                    ),
                ));
            }
        }
    }
    let rollouts = f.optimise.samples as f64 * f.limits.max_children as f64 * f.optimise.steps as f64;
    if rollouts > MAX_OPTIMISER_ROLLOUTS {
        return Err(ScenarioError::new(
            path,
            "optimise.steps",
            format!(
                "{} samples × {} children × {} steps = {rollouts:e} rollouts per cycle; at most \
                 {MAX_OPTIMISER_ROLLOUTS:e} keep a cycle within seconds",
                f.optimise.samples, f.limits.max_children, f.optimise.steps
            ),
        ));
    }
    Ok(())
}

/// Whether the bridge command can be started: a path (relative to the scenario) to an
/// executable file, or a program found on PATH.
fn check_bridge(argv0: &str, path: &Path) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0);
    if argv0.contains('/') {
        let base = path.parent().unwrap_or(Path::new("."));
        let program = base.join(argv0);
        match std::fs::metadata(&program) {
            Err(_) => Err(format!("{} does not exist", program.display())),
            Ok(_) if !executable(&program) => {
                Err(format!("{} is not executable (not a file with an x bit)", program.display()))
            }
            Ok(_) => Ok(()),
        }
    } else {
        let path_var = std::env::var_os("PATH").unwrap_or_default();
        if std::env::split_paths(&path_var).any(|d| executable(&d.join(argv0))) {
            Ok(())
        } else {
            Err(format!("`{argv0}` not found on PATH (or not executable)"))
        }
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
    // A time in seconds: positive, and at most MAX_SECONDS.
    let seconds = |field: &str, v: f64| {
        positive(field, v)?;
        if v <= MAX_SECONDS {
            Ok(())
        } else {
            e(field, format!("{v} s: must be at most {MAX_SECONDS:e} s"))
        }
    };
    // A positive factor within [1/MAGNITUDE, MAGNITUDE], as the scene's.
    let factor = |field: &str, v: f64| {
        positive(field, v)?;
        if (1.0 / MAGNITUDE..=MAGNITUDE).contains(&v) {
            Ok(())
        } else {
            e(field, format!("{v} is outside [{:e}, {MAGNITUDE:e}]", 1.0 / MAGNITUDE))
        }
    };
    let at_most = |field: &str, v: f64, max: f64| {
        if v <= max {
            Ok(())
        } else {
            e(field, format!("{v} must be at most {max:e}"))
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
    if f.name.is_empty() || f.name.len() > 128 || f.name == "." || f.name == ".." {
        return e("name", format!("`{}`: must not be empty, `.` or `..`, nor longer than 128 bytes", f.name));
    }
    if let Some(c) = f.name.chars().find(|c| *c == '/' || *c == '\\' || c.is_control()) {
        return e(
            "name",
            format!("`{}`: names a run directory, so it must not contain {c:?} (no / or control characters)", f.name),
        );
    }
    positive("dt", f.dt)?;
    factor("time_scale", f.time_scale)?;
    seconds("max_wall_s", f.max_wall_s)?;
    if f.clock == ClockMode::Realtime && f.dt * f.time_scale > f.max_wall_s {
        return e(
            "time_scale",
            format!(
                "one cycle lasts dt × time_scale = {} s of wall time, longer than the whole run (max_wall_s = {})",
                f.dt * f.time_scale,
                f.max_wall_s
            ),
        );
    }
    if !(f.noise_scale.is_finite() && f.noise_scale >= 0.0) {
        return e("noise_scale", format!("must be a finite number >= 0, got {}", f.noise_scale));
    }
    at_least_one("max_cycles", f.max_cycles)?;
    at_least_one("laps", f.laps as u64)?;
    if f.strategy == Strategy::Mppi && f.laps > 1 {
        return e("laps", format!("{}: strategy mppi drives one leg (its cost has one goal)", f.laps));
    }
    if matches!(f.strategy, Strategy::OpenLoop | Strategy::OptimiseOnly) && f.laps > 1 {
        return e(
            "laps",
            format!(
                "{}: strategy {} never replans after the offline plan, and a second leg needs one",
                f.laps,
                serde_json::to_string(&f.strategy).unwrap_or_default()
            ),
        );
    }
    match (f.strategy, f.tracking_threshold) {
        (Strategy::Restart, None) => {
            return e(
                "tracking_threshold",
                "the restart strategy needs it (paper: car 0.02, double integrator 0.1)".into(),
            )
        }
        (_, Some(t)) if !(t.is_finite() && t > 0.0) => {
            return e("tracking_threshold", format!("must be a finite number > 0, got {t}"))
        }
        _ => {}
    }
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
        BridgeSpec::Command(argv) => check_bridge(&argv[0], path).or_else(|why| e("bridge", why))?,
        _ => {}
    }
    at_least_one("offline.iterations", f.offline.iterations)?;
    seconds("offline.seconds", f.offline.seconds)?;
    at_least_one("replan.iterations", f.replan.iterations)?;
    fraction("replan.fraction", f.replan.fraction)?;
    at_least_one("replan.plans", f.replan.plans as u64)?;
    positive("replan.restart_threshold", f.replan.restart_threshold)?;
    at_most("replan.restart_threshold", f.replan.restart_threshold, MAGNITUDE)?;
    at_least_one("replan.restart_iterations", f.replan.restart_iterations)?;
    seconds("replan.restart_seconds", f.replan.restart_seconds)?;
    at_least_one("replan.max_nodes", f.replan.max_nodes)?;
    at_most("replan.max_nodes", f.replan.max_nodes as f64, MAX_TREE_NODES as f64)?;
    at_most("replan.reserve_mib", f.replan.reserve_mib as f64, (aura_model::scene::MEMORY_BUDGET >> 20) as f64)?;
    if let Some(m) = f.replan.stop_margin {
        if !(m.is_finite() && m >= 0.0) {
            return e("replan.stop_margin", format!("must be a finite number >= 0 (metres), got {m}"));
        }
        at_most("replan.stop_margin", m, MAGNITUDE)?;
    }
    at_least_one("optimise.samples", f.optimise.samples as u64)?;
    at_least_one("optimise.steps", f.optimise.steps as u64)?;
    positive("optimise.learning_rate", f.optimise.learning_rate)?;
    at_most("optimise.learning_rate", f.optimise.learning_rate, MAGNITUDE)?;
    fraction("optimise.fraction", f.optimise.fraction)?;
    at_least_one("limits.max_path", f.limits.max_path as u64)?;
    at_least_one("limits.max_children", f.limits.max_children as u64)?;
    let s = &f.supervision;
    if s.health_timeout_s.is_nan() || s.health_timeout_s < MIN_HEALTH_TIMEOUT_S {
        return e(
            "supervision.health_timeout_s",
            format!("must be at least {MIN_HEALTH_TIMEOUT_S} s (four heartbeat periods), got {}", s.health_timeout_s),
        );
    }
    seconds("supervision.health_timeout_s", s.health_timeout_s)?;
    seconds("supervision.stop_timeout_s", s.stop_timeout_s)?;
    if !(MIN_LOG_CAP_MIB..=MAX_LOG_CAP_MIB).contains(&s.log_cap_mib) {
        return e(
            "supervision.log_cap_mib",
            format!("must be from {MIN_LOG_CAP_MIB} (64 KiB) to {MAX_LOG_CAP_MIB} MiB, got {}", s.log_cap_mib),
        );
    }
    let t = &f.bridge_timing;
    for (field, v) in [("bridge_timing.late", t.late), ("bridge_timing.tolerance", t.tolerance)] {
        if !(v.is_finite() && (0.0..=1e6).contains(&v)) {
            return e(field, format!("must be a number of intervals from 0 to 1e6, got {v}"));
        }
    }
    if t.late > t.tolerance {
        return e(
            "bridge_timing.late",
            format!("{} intervals is more than bridge_timing.tolerance ({} intervals)", t.late, t.tolerance),
        );
    }
    if f.clock == ClockMode::Realtime {
        // Every realtime budget becomes a deadline `now + budget × time_scale`.
        for (field, plant_s) in
            [("dt", f.dt), ("offline.seconds", f.offline.seconds), ("replan.restart_seconds", f.replan.restart_seconds)]
        {
            let wall_s = plant_s * f.time_scale;
            if wall_s.is_nan() || wall_s > MAX_SECONDS {
                return e(
                    field,
                    format!(
                        "{field} × time_scale = {plant_s} × {} = {wall_s:e} s of wall time: a deadline may lie at \
                         most {MAX_SECONDS:e} s ahead",
                        f.time_scale
                    ),
                );
            }
        }
    }
    if f.clock == ClockMode::Realtime {
        // The offline rounds and a restart plan block the run: each must fit in its wall limit,
        // or the run would plan past the limit it was given.
        let offline_wall = f.offline.seconds * f.time_scale;
        let rounds_wall = offline_wall * (f64::from(f.offline.retries) + 1.0);
        for (field, wall_s, what) in [
            ("offline.seconds", offline_wall, "one offline round"),
            ("offline.retries", rounds_wall, "the offline rounds (retries + 1)"),
            ("replan.restart_seconds", f.replan.restart_seconds * f.time_scale, "one restart plan"),
        ] {
            if wall_s > f.max_wall_s {
                return e(
                    field,
                    format!(
                        "{what} would take {wall_s} s of wall time (× time_scale {}), longer than the whole run \
                         (max_wall_s = {})",
                        f.time_scale, f.max_wall_s
                    ),
                );
            }
        }
    }
    // The n-th restart waits backoff_ms × 2^n: the last one must stay a sane time.
    let last_backoff = s.backoff_ms as f64 / 1e3 * 2f64.powf(s.max_restarts as f64);
    if last_backoff > MAX_SECONDS {
        let field = if s.max_restarts > 32 { "supervision.max_restarts" } else { "supervision.backoff_ms" };
        return e(
            field,
            format!(
                "the back-off before restart {} would be {} ms × 2^{} = {last_backoff:e} s, more than {MAX_SECONDS:e} s",
                s.max_restarts, s.backoff_ms, s.max_restarts
            ),
        );
    }
    if let Some(cfg) = &f.iceoryx2_config {
        read_config_text(cfg)
            .map_err(|why| ScenarioError::new(path, "iceoryx2_config", format!("{}: {why}", cfg.display())))?;
        let mut g = aura_bus::Group::for_run(0);
        g.base_config = Some(cfg.clone());
        g.config().map_err(|why| ScenarioError::new(path, "iceoryx2_config", why.to_string()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenarios/{name}.toml"))
    }

    /// The test-sized lockstep copy (tests/scenarios/).
    fn test_sized(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../tests/scenarios/{name}.toml"))
    }

    /// The car scenario with `key = value` lines replaced (or added to the top), parsed as
    /// if it were the shipped file (so its scene path resolves).
    fn edited(edits: &[(&str, &str)]) -> Result<Scenario, ScenarioError> {
        let path = test_sized("car_two_routes");
        let mut text = std::fs::read_to_string(&path).unwrap();
        for (key, line) in edits {
            match text.lines().position(|l| l.starts_with(&format!("{key} ="))) {
                Some(i) => {
                    let mut lines: Vec<&str> = text.lines().collect();
                    lines[i] = line;
                    text = lines.join("\n");
                }
                // A section goes at the end, a top-level key at the top.
                None if line.starts_with('[') => text.push_str(&format!("\n{line}\n")),
                None => text = format!("{line}\n{text}"),
            }
        }
        Scenario::from_toml(&text, &path)
    }

    #[test]
    fn a_relative_bridge_program_is_made_absolute_so_the_run_directory_copy_finds_it() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("aura-bridge-path-{}", std::process::id()));
        let (here, elsewhere) = (dir.join("scenarios"), dir.join("run"));
        std::fs::create_dir_all(&here).unwrap();
        std::fs::create_dir_all(&elsewhere).unwrap();
        let program = here.join("bridge.sh");
        std::fs::write(&program, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&program, std::fs::Permissions::from_mode(0o755)).unwrap();
        let scene = test_sized("car_two_routes").parent().unwrap().join("../../config/scenes/car_two_routes.toml");
        let text = std::fs::read_to_string(test_sized("car_two_routes"))
            .unwrap()
            .replace(
                "scene = \"../../config/scenes/car_two_routes.toml\"",
                &format!("scene = {:?}", scene.display().to_string()),
            )
            .replace("bridge = \"builtin\"", "bridge = [\"./bridge.sh\", \"--flag\"]");
        let s = Scenario::from_toml(&text, &here.join("s.toml")).unwrap();
        let BridgeSpec::Command(argv) = &s.file.bridge else { panic!("a command bridge") };
        assert_eq!(argv[0], std::fs::canonicalize(&program).unwrap().display().to_string());
        assert_eq!(argv[1], "--flag", "arguments are the program's business");
        // The resolved copy, read from another directory, names the same program.
        Scenario::from_toml(&s.to_toml(), &elsewhere.join("scenario.toml")).unwrap();
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn shipped_scenarios_fit_the_memory_budget() {
        let files = ["car_two_routes", "di_boxes", "car_realtime_bench", "car_soak", "car_mujoco", "push_gaussian"]
            .map(shipped);
        for path in files.into_iter().chain(["car_two_routes", "di_boxes", "push_gaussian"].map(test_sized)) {
            let s = Scenario::load(&path).unwrap();
            let name = path.display();
            for p in ["replanner", "optimiser", "synchroniser", "supervisor"] {
                let total: f64 = s.file.memory_estimate().iter().filter(|i| i.process == p).map(|i| i.bytes).sum();
                // A realtime replanner plans for its node cap, which the default sets near
                // the budget; lockstep budgets leave room.
                let share = if p == "replanner" && s.file.clock == ClockMode::Realtime { 1.0 } else { 0.75 };
                assert!(total < MEMORY_BUDGET as f64 * share, "{name} {p}: {total}");
            }
        }
    }

    #[test]
    fn a_memory_estimate_over_the_budget_is_refused_with_the_estimate() {
        let e = edited(&[("plans", "plans = 1000000000")]).unwrap_err();
        assert_eq!(e.field, "replan.plans", "{e}");
        assert!(e.reason.contains("GiB") && e.reason.contains("over the budget of 1.0 GiB"), "{e}");
        // The node cap bounds the tree whatever the iterations (which are refused as too
        // long instead); a cap at the most a tree may hold leaves no room for the rest.
        let e = edited(&[("iterations", "iterations = 1000000000000")]).unwrap_err();
        assert_eq!(e.field, "offline.iterations", "{e}");
        let most = format!("restart_iterations = 20000\nmax_nodes = {MAX_TREE_NODES}");
        let e = edited(&[("clock", "clock = \"realtime\""), ("restart_iterations", &most)]).unwrap_err();
        assert_eq!(e.field, "replan.max_nodes", "{e}");
        assert!(e.reason.contains("tree of up to"), "{e}");
        let e = edited(&[("iterations", "iterations = 20000\nretries = 1000000000")]).unwrap_err();
        assert_eq!(e.field, "offline.retries", "{e}");
    }

    #[test]
    fn the_node_cap_bounds_the_trees_estimate() {
        let tree = |s: &Scenario| {
            s.file
                .memory_estimate()
                .into_iter()
                .find(|i| i.what.starts_with("a tree"))
                .map(|i| (i.field, i.bytes))
                .unwrap()
        };
        // Lockstep: the budgets bound the tree below the default cap.
        let s = edited(&[]).unwrap();
        assert_eq!(s.file.replan.max_nodes, DEFAULT_MAX_NODES);
        assert_ne!(tree(&s).0, "replan.max_nodes");
        // A cap below the budgets bounds it instead; realtime budgets are seconds, so there
        // the cap always does.
        let s = edited(&[("restart_iterations", "restart_iterations = 20000\nmax_nodes = 1000")]).unwrap();
        assert_eq!(tree(&s), ("replan.max_nodes", 1000.0 * BYTES_PER_TREE_NODE));
        let s = edited(&[("clock", "clock = \"realtime\"")]).unwrap();
        assert_eq!(tree(&s), ("replan.max_nodes", DEFAULT_MAX_NODES as f64 * BYTES_PER_TREE_NODE));
        for bad in ["max_nodes = 0", "max_nodes = 1000000000000"] {
            let e = edited(&[("restart_iterations", &format!("restart_iterations = 20000\n{bad}"))]).unwrap_err();
            assert_eq!(e.field, "replan.max_nodes", "{bad}: {e}");
        }
    }

    #[test]
    fn limits_and_supervision_fields_default_one_by_one() {
        let s = edited(&[("x", "[limits]\nmax_path = 100\n[supervision]\nmax_restarts = 1")]).unwrap();
        assert_eq!(s.file.limits, Limits { max_path: 100, ..Limits::default() });
        assert_eq!(s.file.supervision, Supervision { max_restarts: 1, ..Supervision::default() });
    }

    #[test]
    fn mppi_takes_the_papers_settings_with_the_seed_and_the_overrides() {
        let s = edited(&[("strategy", "strategy = \"mppi\"")]).unwrap();
        assert_eq!(s.file.strategy, Strategy::Mppi);
        let m = s.mppi_settings().unwrap();
        assert_eq!((m.horizon, m.samples, m.lambda, m.iterations), (15, 512, 2.0, 1));
        assert_eq!((m.sigma.clone(), m.dt, m.seed), (vec![0.23, 0.12], s.file.dt, s.file.seed));
        let s = edited(&[("strategy", "strategy = \"mppi\""), ("x", "[mppi]\nhorizon = 7\niterations = 3")]).unwrap();
        let m = s.mppi_settings().unwrap();
        assert_eq!((m.horizon, m.samples, m.iterations), (7, 512, 3));
        // The resolved file (what the services read) keeps the table.
        let again = Scenario::from_toml(&s.to_toml(), &test_sized("car_two_routes")).unwrap();
        assert_eq!(again.mppi_settings().unwrap(), m);
        for (edit, field) in [
            ("[mppi]\nsamples = 1", "mppi.samples"),
            ("[mppi]\nlambda = -1.0", "mppi.lambda"),
            ("[mppi]\nsigma = [0.1]", "mppi.sigma"),
            ("[mppi]\nsigma = [0.1, 0.0]", "mppi.sigma[1]"),
            ("[mppi]\niterations = 0", "mppi.iterations"),
            ("[mppi]\ntemperature = 1.0", "mppi.temperature"),
            ("laps = 2", "laps"),
        ] {
            let key = if edit.starts_with('[') { "x" } else { "laps" };
            let e = edited(&[("strategy", "strategy = \"mppi\""), (key, edit)]).unwrap_err();
            assert_eq!(e.field, field, "{edit}: {e}");
        }
    }

    #[test]
    fn times_durations_and_noise_are_bounded() {
        for (edit, field) in [
            ("max_wall_s = 1e300", "max_wall_s"),
            ("dt = 1e-9", "dt"),
            ("dt = 1000.0", "dt"),
            ("noise_scale = 1e6", "noise_scale"),
            ("time_scale = 1e300", "time_scale"),
            ("name = \"../x\"", "name"),
            ("[supervision]\nhealth_timeout_s = 1e300", "supervision.health_timeout_s"),
            ("[supervision]\nhealth_timeout_s = 0.1", "supervision.health_timeout_s"),
            ("[supervision]\nbackoff_ms = 9000000000000000000", "supervision.backoff_ms"),
            ("[supervision]\nmax_restarts = 100", "supervision.max_restarts"),
            ("bridge = [\"/nonexistent/bridge\"]", "bridge"),
            ("iceoryx2_config = \"/nonexistent.toml\"", "iceoryx2_config"),
        ] {
            let key = edit.split(' ').next().unwrap();
            let e = edited(&[(key, edit)]).unwrap_err();
            assert_eq!(e.field, field, "{edit}: {e}");
        }
        // Noise of 100 × the car's σ stays inside its workspace.
        assert!(edited(&[("noise_scale", "noise_scale = 100.0")]).is_ok());
    }

    #[test]
    fn strategies_that_never_replan_drive_one_leg() {
        for strategy in ["open-loop", "optimise-only"] {
            let line = format!("strategy = \"{strategy}\"");
            assert!(edited(&[("strategy", &line)]).is_ok());
            let e = edited(&[("strategy", &line), ("laps", "laps = 2")]).unwrap_err();
            assert_eq!(e.field, "laps", "{e}");
            assert!(e.reason.contains("never replans"), "{e}");
        }
    }

    #[test]
    fn a_realtime_budget_whose_deadline_cannot_be_represented_is_refused_by_name() {
        let realtime =
            [("clock", "clock = \"realtime\""), ("time_scale", "time_scale = 1e5"), ("max_wall_s", "max_wall_s = 1e6")];
        for (key, line, field) in [
            ("seconds", "seconds = 1e6", "offline.seconds"),
            ("restart_seconds", "restart_seconds = 1e6", "replan.restart_seconds"),
        ] {
            let mut edits = realtime.to_vec();
            edits.push((key, line));
            let e = edited(&edits).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            assert!(e.reason.contains("a deadline may lie at most"), "{e}");
        }
        // The same budget in lockstep, where budgets are iteration counts, is accepted.
        assert!(edited(&[("seconds", "seconds = 1e6")]).is_ok());
    }

    #[test]
    fn realtime_offline_and_restart_budgets_must_fit_the_wall_limit() {
        let realtime = [("clock", "clock = \"realtime\""), ("max_wall_s", "max_wall_s = 10.0")];
        for (key, line, field) in [
            ("seconds", "seconds = 1e5", "offline.seconds"),
            ("seconds", "seconds = 4.0", "offline.retries"),
            ("restart_seconds", "restart_seconds = 11.0", "replan.restart_seconds"),
        ] {
            let mut edits = realtime.to_vec();
            edits.extend([("time_scale", "time_scale = 1.0"), ("seconds", "seconds = 1.0"), (key, line)]);
            let e = edited(&edits).unwrap_err();
            assert_eq!(e.field, field, "{line}: {e}");
            assert!(e.reason.contains("longer than the whole run (max_wall_s = 10)"), "{e}");
        }
    }

    #[test]
    fn lockstep_mppi_iterations_must_fit_the_wall_limit() {
        let mppi = ("strategy", "strategy = \"mppi\"");
        for n in ["1000000000000", "2000000"] {
            let e = edited(&[mppi, ("max_wall_s", "max_wall_s = 5.0"), ("x", &format!("[mppi]\niterations = {n}"))])
                .unwrap_err();
            assert_eq!(e.field, "mppi.iterations", "{n}: {e}");
        }
        assert!(edited(&[mppi, ("x", "[mppi]\niterations = 3")]).is_ok());
    }
}
