//! From a file's schema form to a checked [`Scene`].
use super::format::RawScene;
use super::{Scene, SceneError, SstParams};
use crate::collision::{CollisionWorld, Obstacle};
use crate::registry::{SpecVisitor, SystemSpec};
use crate::system::System;
use std::path::Path;

/// The largest size of any number of a scene (metres, seconds, weights).
pub const MAGNITUDE: f64 = 1e6;

/// Most validity checks along one edge (control_duration / collision_step): each
/// iteration runs them all, and a budget is honoured only between iterations.
pub const MAX_COLLISION_STEPS: f64 = 10_000.0;

/// Most obstacle tests along one edge (validity checks × obstacles, each check a test
/// against every obstacle): about a millisecond, the most one iteration may cost.
pub const MAX_OBSTACLE_TESTS_PER_EDGE: f64 = 1e6;

/// Checks one scene file's numbers; every error names the file, the field and the reason.
#[derive(Debug)]
pub struct Checker<'a> {
    pub(crate) file: &'a Path,
}

impl Checker<'_> {
    /// The scene file (relative paths inside it are relative to its folder).
    pub fn file(&self) -> &Path {
        self.file
    }

    pub fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> SceneError {
        SceneError::new(self.file, field, reason)
    }

    pub fn finite(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }

    pub fn positive(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if self.finite(field, v)? > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be positive, got {v}")))
        }
    }

    pub fn non_negative(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if self.finite(field, v)? >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must not be negative, got {v}")))
        }
    }

    /// A finite number of at most [`MAGNITUDE`] in size: larger ones are no physical scene
    /// and overflow what samplers, indices and step counts are built from.
    pub fn sane(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if self.finite(field, v)?.abs() <= MAGNITUDE {
            Ok(v)
        } else {
            Err(self.err(field, format!("{v} is beyond ±{MAGNITUDE:e}: no physical scene needs it")))
        }
    }

    pub fn range(&self, field: &str, r: Option<[f64; 2]>) -> Result<[f64; 2], SceneError> {
        let r = r.ok_or_else(|| self.err(field, "missing"))?;
        self.sane(field, r[0])?;
        self.sane(field, r[1])?;
        if r[0] > r[1] {
            return Err(self.err(field, format!("lower bound {} is above upper bound {}", r[0], r[1])));
        }
        Ok(r)
    }

    pub fn vector(&self, field: &str, v: &[f64], dim: usize) -> Result<[f64; 3], SceneError> {
        if v.len() != dim {
            return Err(self.err(field, format!("expected {dim} numbers, got {}", v.len())));
        }
        let mut out = [0.0; 3];
        for (i, x) in v.iter().enumerate() {
            out[i] = self.sane(&format!("{field}[{i}]"), *x)?;
        }
        Ok(out)
    }

    pub fn weight(&self, field: &str, w: Option<f64>) -> Result<f64, SceneError> {
        self.scale(field, w.ok_or_else(|| self.err(field, "missing"))?)
    }

    /// A positive factor within [1/MAGNITUDE, MAGNITUDE] (metric weights, lengths, durations).
    pub fn scale(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        let v = self.positive(field, v)?;
        if (1.0 / MAGNITUDE..=MAGNITUDE).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(field, format!("{v} is outside [{:e}, {MAGNITUDE:e}]", 1.0 / MAGNITUDE)))
        }
    }

    pub fn sigma(&self, field: &str, s: Option<f64>) -> Result<f64, SceneError> {
        self.non_negative(field, self.sane(field, s.unwrap_or(0.0))?)
    }
}

/// The cost of one iteration: the validity checks along an edge, each against every obstacle.
pub(crate) fn check_edge_cost(
    c: &Checker,
    control_duration: f64,
    collision_step: f64,
    obstacles: usize,
) -> Result<(), SceneError> {
    if collision_step > control_duration {
        return Err(
            c.err("collision_step", format!("{collision_step} is longer than control_duration {control_duration}"))
        );
    }
    let steps = control_duration / collision_step;
    if steps > MAX_COLLISION_STEPS {
        return Err(c.err(
            "collision_step",
            format!(
                "{collision_step} makes {steps:.0} checks per edge (control_duration {control_duration}); at most \
                 {MAX_COLLISION_STEPS} keep one iteration short enough for a time budget"
            ),
        ));
    }
    let tests = steps.ceil() * obstacles.max(1) as f64;
    if tests > MAX_OBSTACLE_TESTS_PER_EDGE {
        return Err(c.err(
            "obstacles",
            format!(
                "{obstacles} obstacles × {:.0} checks per edge (collision_step {collision_step}) make {tests:e} \
                 obstacle tests per edge; at most {MAX_OBSTACLE_TESTS_PER_EDGE:e} keep one iteration short enough \
                 for a time budget",
                steps.ceil()
            ),
        ));
    }
    Ok(())
}

pub(crate) fn validate(mut raw: RawScene, file: &Path) -> Result<Scene, SceneError> {
    let c = Checker { file };
    let (system, noise) = SystemSpec::parse(&mut raw, &c)?;
    let (dims, state_dim) = system.visit(Dims);

    let min = c.vector("bounds.min", &raw.bounds.min, dims)?;
    let max = c.vector("bounds.max", &raw.bounds.max, dims)?;
    if let Some(i) = (0..dims).find(|&i| min[i] >= max[i]) {
        return Err(c.err("bounds", format!("min[{i}] = {} must be below max[{i}] = {}", min[i], max[i])));
    }
    let robot_radius = c.non_negative("robot_radius", c.sane("robot_radius", raw.robot_radius)?)?;
    let mut obstacles = Vec::with_capacity(raw.obstacles.len());
    for (k, o) in raw.obstacles.iter().enumerate() {
        let at = format!("obstacles[{k}]");
        obstacles.push(match (&o.aabb, &o.circle) {
            (Some(b), None) => {
                let lo = c.vector(&format!("{at}.box.min"), &b.min, dims)?;
                let hi = c.vector(&format!("{at}.box.max"), &b.max, dims)?;
                if let Some(i) = (0..dims).find(|&i| lo[i] > hi[i]) {
                    return Err(c.err(format!("{at}.box"), format!("min[{i}] is above max[{i}]")));
                }
                Obstacle::Box { min: lo, max: hi }
            }
            (None, Some(b)) => {
                let field = format!("{at}.circle.radius");
                Obstacle::Ball {
                    center: c.vector(&format!("{at}.circle.center"), &b.center, dims)?,
                    radius: c.non_negative(&field, c.sane(&field, b.radius)?)?,
                }
            }
            _ => return Err(c.err(at, "an obstacle has exactly one of `box` or `circle` (`sphere`)")),
        });
    }
    let world = CollisionWorld { dims, min, max, robot_radius, obstacles };

    for (field, v) in [("start", &raw.start), ("goal.state", &raw.goal.state)] {
        if v.len() != state_dim {
            return Err(c.err(field, format!("a {} state has {state_dim} components, got {}", raw.system, v.len())));
        }
        for (i, x) in v.iter().enumerate() {
            c.sane(&format!("{field}[{i}]"), *x)?;
        }
    }
    let goal_radius = c.scale("goal.radius", raw.goal.radius)?;
    let control_duration = c.scale("control_duration", raw.control_duration)?;
    let collision_step = c.scale("collision_step", raw.collision_step)?;
    check_edge_cost(&c, control_duration, collision_step, raw.obstacles.len())?;
    let sst = SstParams {
        selection_radius: c.scale("sst.selection_radius", raw.sst.selection_radius)?,
        pruning_radius: c.scale("sst.pruning_radius", raw.sst.pruning_radius)?,
        goal_bias: c.non_negative("sst.goal_bias", raw.sst.goal_bias)?,
    };
    if sst.goal_bias > 1.0 {
        return Err(c.err("sst.goal_bias", format!("is a probability, got {}", sst.goal_bias)));
    }

    let scene = Scene {
        name: raw.name.clone(),
        source: file.to_path_buf(),
        system,
        world,
        start: raw.start.clone(),
        goal: raw.goal.state.clone(),
        goal_radius,
        control_duration,
        collision_step,
        sst,
        noise_sigma: noise.sigma,
        noise_reach: noise.reach,
        noise_field: noise.field,
        raw,
    };
    check_endpoints(&scene, &c)?;
    if let Some(why) = scene.noise_leaves_workspace(1.0) {
        return Err(c.err(scene.noise_field, why));
    }
    Ok(scene)
}

/// The workspace's and the state's dimensions of a system.
struct Dims;

impl SpecVisitor for Dims {
    type Output = (usize, usize);
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S) -> (usize, usize) {
        (s.workspace_dims(), NX)
    }
}

/// Start and goal must be valid states; the goal region must not be empty of valid states
/// (its centre is checked, as a planner samples it for the goal bias).
fn check_endpoints(scene: &Scene, c: &Checker) -> Result<(), SceneError> {
    fn check<const NX: usize, const NU: usize, S: System<NX, NU>>(
        s: &S,
        scene: &Scene,
        c: &Checker,
    ) -> Result<(), SceneError> {
        for (field, v) in [("start", &scene.start), ("goal.state", &scene.goal)] {
            let x = crate::system::State::<NX>::from_column_slice(v);
            if !s.intrinsically_valid(&x) {
                return Err(c.err(field, "violates the system's state bounds (e.g. velocity)"));
            }
            if let Some(why) = scene.world.explain(&s.position(&x)) {
                return Err(c.err(field, format!("is not a valid state: {why}")));
            }
        }
        Ok(())
    }
    struct Endpoints<'a>(&'a Scene, &'a Checker<'a>);
    impl SpecVisitor for Endpoints<'_> {
        type Output = Result<(), SceneError>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S) -> Self::Output {
            check(s, self.0, self.1)
        }
    }
    scene.system.visit(Endpoints(scene, c))
}
