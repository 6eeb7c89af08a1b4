//! MPPI's settings: plain, serialisable data, checked by [`MppiSettings::validate`].
use serde::{Deserialize, Serialize};
use std::fmt;

/// Most horizon steps accepted (a guard against a typo allocating gigabytes).
pub const MAX_HORIZON: usize = 10_000;
/// Most rollouts per iteration accepted.
pub const MAX_SAMPLES: usize = 1 << 20;
/// Most (sample, step) pairs per iteration accepted: the perturbations are stored.
pub const MAX_SAMPLE_STEPS: usize = 1 << 24;
/// The most iterations of one call.
pub const MAX_ITERATIONS: usize = 100_000;
/// The most rollout steps (iterations × samples × horizon) of one call: about ten seconds.
pub const MAX_CALL_STEPS: u64 = 1 << 30;

/// How the goal distance d enters the running and terminal goal terms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalShape {
    /// `w · d`: a constant pull down to the goal region (our default; see
    /// [`CostWeights::car`]).
    #[default]
    Distance,
    /// `w · d²`: the authors' MPPI (its pull fades near the goal).
    Squared,
}

/// The weights of the rollout cost (see [`crate::SceneCost`] for the formula).
///
/// Sources. The project's reference notes give MPPI's horizon, samples, λ and σ but no
/// cost; the numbers below come from the authors' published MPPI baseline (elpis-lab/AURA,
/// `methods/MPPI.py` at commit 7f99373): running goal weight 4 and terminal 30 for the
/// car, 6 and 40 for the double integrator, bounds 250 on the squared violation, and a
/// clearance term 60·0.08·softplus(−(clearance − 0.10)/0.08). Two choices are ours:
/// - the goal term is the scene's metric distance d itself ([`GoalShape::Distance`]), not
///   the original's squared error: with λ = 2, d² flattens near the goal until the
///   rollouts' costs differ by less than λ, the weights spread evenly and the car stalls
///   0.2–0.3 m from the goal (closed loops on `car_two_routes` from three starts above the
///   wall, five seeds each: with d² 3 of 15 never entered the 0.2 goal region in 100
///   steps, with d all 15 did, in 8–75 steps).
///   [`GoalShape::Squared`] restores the original's shape.
/// - a hard penalty of 10⁶ for every step whose edge the scene's own collision check
///   refuses (the original has only the soft clearance term). At 10³ the car drove
///   through the 0.4 m wall of `car_two_routes`: one step's penalty was cheaper than the
///   detour. 10⁶ exceeds any sum of goal terms in the shipped workspaces (at most about
///   (15·6 + 40)·17 ≈ 2·10³ for d, 4·10⁴ for d²), so a colliding rollout never outweighs
///   a clear one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostWeights {
    /// d or d² (d = the scene's metric distance to the goal centre); d if left out.
    #[serde(default)]
    pub goal_shape: GoalShape,
    /// Running goal weight: `goal · d(x_t, goal)` (or d²) for every step's end state.
    pub goal: f64,
    /// Terminal goal weight: `terminal · d(x_H, goal)` (or d²) once, at the horizon's end.
    pub terminal: f64,
    /// Added once for every step whose edge the scene's collision check refuses (an
    /// obstacle, the workspace bounds or the system's own validity such as the double
    /// integrator's velocity bounds), checked every `collision_step` of the scene.
    pub collision: f64,
    /// `bounds · (distance outside the workspace box)²` at every step's end state: a
    /// slope back inside that the flat collision penalty does not give.
    pub bounds: f64,
    /// Soft clearance: `clearance · s · softplus((margin − c) / s)` at every step's end
    /// state, with `c` the clearance to the nearest obstacle (surface distance minus the
    /// robot radius) and `s = clearance_softness`. Zero switches it off.
    pub clearance: f64,
    /// The clearance (m) below which the soft term grows quickly.
    pub clearance_margin: f64,
    /// The width (m) of the softplus ramp.
    pub clearance_softness: f64,
}

impl CostWeights {
    /// The car's weights: goal term d, running 4, terminal 30 (the original's weights of
    /// its `shared_state_metric` goal cost), bounds 250, clearance 60 with margin 0.10 m
    /// and softness 0.08 m, hard collision penalty 10⁶.
    pub fn car() -> Self {
        CostWeights {
            goal_shape: GoalShape::Distance,
            goal: 4.0,
            terminal: 30.0,
            collision: 1.0e6,
            bounds: 250.0,
            clearance: 60.0,
            clearance_margin: 0.10,
            clearance_softness: 0.08,
        }
    }

    /// The double integrator's weights: running 6, terminal 40 (the original weighs
    /// position 6 and velocity 3 while running, both 40 at the end; our metric adds the
    /// two norms, so one weight), the rest as [`CostWeights::car`].
    pub fn double_integrator() -> Self {
        CostWeights { goal: 6.0, terminal: 40.0, ..CostWeights::car() }
    }

    /// The pushing system's weights: the car's ([`CostWeights::car`]). The reference gives
    /// no pushing cost, and the object's pose has the car's metric (‖Δxy‖ + 0.5·|Δθ|), so
    /// the goal term is the same distance in the same units. Scale check against λ = 0.5:
    /// one push moves the box about 0.056 m (the data's mean), so the terminal term of two
    /// rollouts that differ by one good push differs by about 30 · 0.056 ≈ 1.7 ≈ 3.4 λ:
    /// the weights favour the better rollouts clearly without collapsing onto one. The
    /// clearance term (margin 0.10 m, softness 0.08 m) leaves lanes of 0.07 m on either
    /// side of the stand of `push_table` (0.17 m between its inflated surface and the
    /// table's edge) at a cost of 2–3 per step, about one push's worth of goal progress;
    /// leaving the table is refused by the scene's collision check (10⁶) and sloped by the
    /// bounds term.
    pub fn pushing() -> Self {
        CostWeights::car()
    }
}

/// What one MPPI controller does.
///
/// Sources of the defaults ([`MppiSettings::car`], [`MppiSettings::double_integrator`]):
/// horizon, samples, λ and σ are the paper's MPPI baseline as recorded in the project's
/// reference notes (`aura-reference.md`, Experiments: car horizon 15, 512 samples, λ 2,
/// σ (0.23, 0.12); double integrator horizon 5, 512, λ 2, σ 0.18). The step duration of
/// 1.0 s is the reference's propagation step ("Propagation step 1.0 s"), and its MPPI
/// holds every action for one such step; one iteration per call and the control-cost
/// scale 1 are also the original's. The cost weights are documented on [`CostWeights`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MppiSettings {
    /// H: steps in the horizon.
    pub horizon: usize,
    /// K: rollouts per iteration (sample 0 is the nominal sequence itself, unperturbed).
    pub samples: usize,
    /// λ: the temperature of the importance weights exp(−(S − min S)/λ).
    pub lambda: f64,
    /// σ: standard deviation of the control perturbation, one per control component.
    pub sigma: Vec<f64>,
    /// How long each control of the sequence is held (s); the first one is what the
    /// plant executes, so this is the runtime's control duration Δt.
    pub dt: f64,
    /// Sample–weight–update rounds per call (a deadline may stop earlier; at least one
    /// always runs).
    #[serde(default = "one")]
    pub iterations: usize,
    /// Mixed with each call's `cycle_seed` and the iteration number into the seed of the
    /// perturbations.
    #[serde(default)]
    pub seed: u64,
    /// γ: the scale of the path-integral control cost γ·λ·uᵀΣ⁻¹ε added per step (0 turns
    /// it off).
    #[serde(default = "unit")]
    pub control_cost: f64,
    /// The rollout cost's weights.
    pub cost: CostWeights,
    /// Which control components are discrete (a category such as the pushing face, whose
    /// values the system's `clamp_control` snaps to): empty, or one flag per component.
    /// A discrete component is sampled like the others (Gaussian, then snapped by the
    /// clamp), but it takes no part in the control cost (uᵀΣ⁻¹ε of a category label
    /// would favour the categories with small labels), and the update does not average
    /// it: each step takes the discrete values with the largest total weight (the
    /// weighted mode) and averages the continuous components over the rollouts that
    /// share them. Empty (the default): every component continuous, the plain update.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub discrete: Vec<bool>,
}

fn one() -> usize {
    1
}

fn unit() -> f64 {
    1.0
}

/// A setting that cannot be used: which field, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct SettingsError {
    /// The field, as written in a config (`sigma[1]`, `cost.goal`).
    pub field: String,
    pub reason: String,
}

impl SettingsError {
    pub(crate) fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SettingsError { field: field.into(), reason: reason.into() }
    }
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "MPPI setting `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for SettingsError {}

impl MppiSettings {
    /// The paper's MPPI for the kinematic car: horizon 15, 512 samples, λ 2,
    /// σ (0.23, 0.12), steps of `dt` seconds (the reference: 1.0), car cost weights.
    pub fn car(dt: f64) -> Self {
        MppiSettings {
            horizon: 15,
            samples: 512,
            lambda: 2.0,
            sigma: vec![0.23, 0.12],
            dt,
            iterations: 1,
            seed: 0,
            control_cost: 1.0,
            cost: CostWeights::car(),
            discrete: Vec::new(),
        }
    }

    /// The paper's MPPI for the double integrator: horizon 5, 512 samples, λ 2, σ 0.18 on
    /// each axis, steps of `dt` seconds (the reference: 1.0), double-integrator weights.
    pub fn double_integrator(dt: f64) -> Self {
        MppiSettings {
            horizon: 5,
            samples: 512,
            lambda: 2.0,
            sigma: vec![0.18; 3],
            dt,
            iterations: 1,
            seed: 0,
            control_cost: 1.0,
            cost: CostWeights::double_integrator(),
            discrete: Vec::new(),
        }
    }

    /// MPPI for the learned pushing system (control (face, side, distance)): horizon 2,
    /// 2048 samples and λ 0.5 are the paper's (`aura-reference.md`, Experiments); the
    /// reference gives no σ, so ours:
    ///
    /// - side σ 0.16 and distance σ 0.026 m: 20% of each range (side ±0.4, distance
    ///   0–0.13 m), the car's proportion (σ (0.23, 0.12) against ranges 1.15 and 0.6).
    ///   0.026 m of pusher travel is about 0.4 of a mean push (the data's mean
    ///   displacement 0.056 m for a mean travel of 0.065 m); 0.16 is a fifth of the
    ///   side's range, whose ends turn the box by up to 28° a push.
    /// - face σ 0.25, one face spacing. The face is sampled as nominal + N(0, σ²) and snapped to the nearest face by
    ///   `Pushing::clamp_control`: from an inner face a rollout step tries a neighbour
    ///   face with probability 0.55 (0.31 towards the nearer end face, 0.24 the other
    ///   way) and the face two away with 0.07; from the end faces 0 and ¾ the next face
    ///   with 0.24, two away 0.06 and three away 0.006 (about 13 of 2048 rollouts). So
    ///   every face is tried every cycle, and the face does change in closed loop (the
    ///   run from `push_table`'s start goes ¼, ½, ¼, 0, ¼). With a smaller σ
    ///   the far faces drop out (σ 0.15 from an end face: 0.6% two faces away, 0.002%
    ///   three away). The face is marked discrete ([`MppiSettings::discrete`]): the
    ///   update takes the weighted mode of the faces and averages side and distance
    ///   over the rollouts that push that face. The plain update averages the faces
    ///   too, and the clamp snaps the average again: a mix of rollouts pushing
    ///   different faces averages to a face, side and distance no rollout evaluated.
    ///   Measured (noise-free closed loops from `push_table`'s start, 120 steps, seeds
    ///   0–4, release build): discrete σ 0.25 reaches the goal 5/5 in 44–58 steps,
    ///   discrete σ 0.15 4/5 in 53–92; the plain update 0/5 at σ 0.25, and at σ 0.15
    ///   it executed a refused push (through the stand or off the table) in 5/5 within
    ///   26 steps.
    ///
    /// One iteration per call (as the others); cost weights [`CostWeights::pushing`].
    pub fn pushing(dt: f64) -> Self {
        MppiSettings {
            horizon: 2,
            samples: 2048,
            lambda: 0.5,
            sigma: vec![0.25, 0.16, 0.026],
            dt,
            iterations: 1,
            seed: 0,
            control_cost: 1.0,
            cost: CostWeights::pushing(),
            discrete: vec![true, false, false],
        }
    }

    /// The reference settings for a system by its name ([`aura_model::System::name`]),
    /// or `None` for a system without them.
    pub fn for_system(name: &str, dt: f64) -> Option<Self> {
        match name {
            "kinematic_car" => Some(MppiSettings::car(dt)),
            "double_integrator" => Some(MppiSettings::double_integrator(dt)),
            "pushing" => Some(MppiSettings::pushing(dt)),
            _ => None,
        }
    }

    /// Checks every setting that does not depend on the system (the length of σ is
    /// checked against the control dimension by [`crate::Mppi::new`]); the first bad one
    /// is returned with its field and the reason.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(SettingsError::new(
                "horizon",
                format!("{} steps: the horizon must hold 1 to {MAX_HORIZON} steps", self.horizon),
            ));
        }
        if self.samples < 2 || self.samples > MAX_SAMPLES {
            return Err(SettingsError::new(
                "samples",
                format!(
                    "{}: at least 2 rollouts are needed (sample 0 is the unperturbed sequence), at most {MAX_SAMPLES}",
                    self.samples
                ),
            ));
        }
        if self.samples.saturating_mul(self.horizon) > MAX_SAMPLE_STEPS {
            return Err(SettingsError::new(
                "samples",
                format!(
                    "{} samples x {} steps = {} perturbations per iteration exceeds {MAX_SAMPLE_STEPS}",
                    self.samples,
                    self.horizon,
                    self.samples.saturating_mul(self.horizon)
                ),
            ));
        }
        positive("lambda", self.lambda, "the temperature λ must be finite and > 0")?;
        if self.sigma.is_empty() {
            return Err(SettingsError::new("sigma", "no components: one standard deviation per control component"));
        }
        for (i, &s) in self.sigma.iter().enumerate() {
            positive(&format!("sigma[{i}]"), s, "a perturbation standard deviation must be finite and > 0")?;
        }
        if !self.discrete.is_empty() && self.discrete.len() != self.sigma.len() {
            return Err(SettingsError::new(
                "discrete",
                format!(
                    "{} flags for {} control components: leave it empty or give one flag per component",
                    self.discrete.len(),
                    self.sigma.len()
                ),
            ));
        }
        positive("dt", self.dt, "the step duration (s) must be finite and > 0")?;
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(SettingsError::new(
                "iterations",
                format!("{}: from 1 to {MAX_ITERATIONS} iterations per call", self.iterations),
            ));
        }
        let steps = (self.iterations as f64) * (self.samples as f64) * (self.horizon as f64);
        if steps > MAX_CALL_STEPS as f64 {
            return Err(SettingsError::new(
                "iterations",
                format!(
                    "{} iterations x {} samples x {} steps = {steps:e} rollout steps per call exceeds \
                     {MAX_CALL_STEPS:e}: one control would take minutes",
                    self.iterations, self.samples, self.horizon
                ),
            ));
        }
        non_negative("control_cost", self.control_cost)?;
        let c = &self.cost;
        for (name, v) in [
            ("cost.goal", c.goal),
            ("cost.terminal", c.terminal),
            ("cost.collision", c.collision),
            ("cost.bounds", c.bounds),
            ("cost.clearance", c.clearance),
            ("cost.clearance_margin", c.clearance_margin),
        ] {
            non_negative(name, v)?;
        }
        if c.goal == 0.0 && c.terminal == 0.0 {
            return Err(SettingsError::new(
                "cost.terminal",
                "cost.goal and cost.terminal are both 0: nothing would draw the robot to the goal",
            ));
        }
        positive("cost.clearance_softness", c.clearance_softness, "the softplus width (m) must be finite and > 0")?;
        Ok(())
    }
}

fn positive(field: &str, v: f64, why: &str) -> Result<(), SettingsError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SettingsError::new(field, format!("{v}: {why}")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), SettingsError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SettingsError::new(field, format!("{v}: a weight must be finite and >= 0")))
    }
}
