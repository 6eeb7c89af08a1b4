//! From a file's schema form to a checked [`Scene`].
use super::format::RawScene;
use super::{Scene, SceneError, SstParams, SystemSpec};
use crate::car::KinematicCar;
use crate::collision::{CollisionWorld, Obstacle};
use crate::double_integrator::DoubleIntegrator;
use crate::pushing::Pushing;
use crate::system::System;
use aura_learned::Mlp;
use std::path::Path;
use std::sync::Arc;

/// The largest size of any number of a scene (metres, seconds, weights).
pub const MAGNITUDE: f64 = 1e6;

/// Most validity checks along one edge (control_duration / collision_step): each
/// iteration runs them all, and a budget is honoured only between iterations.
pub const MAX_COLLISION_STEPS: f64 = 10_000.0;

/// Most obstacle tests along one edge (validity checks × obstacles, each check a test
/// against every obstacle): about a millisecond, the most one iteration may cost.
pub const MAX_OBSTACLE_TESTS_PER_EDGE: f64 = 1e6;

pub(crate) struct Checker<'a> {
    pub(crate) file: &'a Path,
}

impl Checker<'_> {
    pub(crate) fn err(&self, field: impl Into<String>, reason: impl Into<String>) -> SceneError {
        SceneError::new(self.file, field, reason)
    }

    fn finite(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if self.finite(field, v)? > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be positive, got {v}")))
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if self.finite(field, v)? >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must not be negative, got {v}")))
        }
    }

    /// A finite number of at most [`MAGNITUDE`] in size: larger ones are no physical scene
    /// and overflow what samplers, indices and step counts are built from.
    fn sane(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if self.finite(field, v)?.abs() <= MAGNITUDE {
            Ok(v)
        } else {
            Err(self.err(field, format!("{v} is beyond ±{MAGNITUDE:e}: no physical scene needs it")))
        }
    }

    fn range(&self, field: &str, r: Option<[f64; 2]>) -> Result<[f64; 2], SceneError> {
        let r = r.ok_or_else(|| self.err(field, "missing"))?;
        self.sane(field, r[0])?;
        self.sane(field, r[1])?;
        if r[0] > r[1] {
            return Err(self.err(field, format!("lower bound {} is above upper bound {}", r[0], r[1])));
        }
        Ok(r)
    }

    fn vector(&self, field: &str, v: &[f64], dim: usize) -> Result<[f64; 3], SceneError> {
        if v.len() != dim {
            return Err(self.err(field, format!("expected {dim} numbers, got {}", v.len())));
        }
        let mut out = [0.0; 3];
        for (i, x) in v.iter().enumerate() {
            out[i] = self.sane(&format!("{field}[{i}]"), *x)?;
        }
        Ok(out)
    }

    fn weight(&self, field: &str, w: Option<f64>) -> Result<f64, SceneError> {
        self.scale(field, w.ok_or_else(|| self.err(field, "missing"))?)
    }

    /// A positive factor within [1/MAGNITUDE, MAGNITUDE] (metric weights, lengths, durations).
    pub(crate) fn scale(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        let v = self.positive(field, v)?;
        if (1.0 / MAGNITUDE..=MAGNITUDE).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(field, format!("{v} is outside [{:e}, {MAGNITUDE:e}]", 1.0 / MAGNITUDE)))
        }
    }

    fn sigma(&self, field: &str, s: Option<f64>) -> Result<f64, SceneError> {
        self.non_negative(field, self.sane(field, s.unwrap_or(0.0))?)
    }

    /// A key that the file's system does not read: refused, as a typo would be.
    fn foreign<T>(&self, field: &str, v: &Option<T>, system: &str, owner: &str) -> Result<(), SceneError> {
        match v {
            Some(_) => Err(self.err(field, format!("a {system} scene has no such field (it is a {owner} field)"))),
            None => Ok(()),
        }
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

/// The pushing system of a scene: its model file loaded (path made absolute in `raw`, so
/// that a resolved scene written elsewhere still finds it), its control ranges within the
/// ranges the model was trained on, its metric; car and double-integrator fields refused.
fn pushing_model(c: &Checker, raw: &mut RawScene) -> Result<Pushing, SceneError> {
    let d = &raw.dynamics;
    for (field, set) in [
        ("dynamics.wheelbase", d.wheelbase.is_some()),
        ("dynamics.speed", d.speed.is_some()),
        ("dynamics.steering", d.steering.is_some()),
        ("dynamics.velocity", d.velocity.is_some()),
        ("dynamics.acceleration", d.acceleration.is_some()),
        ("metric.velocity_weight", raw.metric.velocity_weight.is_some()),
        ("noise.velocity_sigma", raw.noise.velocity_sigma.is_some()),
    ] {
        c.foreign(field, &set.then_some(()), "pushing", "car or double-integrator")?;
    }
    let rel = d.model.as_deref().ok_or_else(|| c.err("dynamics.model", "missing (the learned model's weight file)"))?;
    let path = c.file.parent().unwrap_or(Path::new(".")).join(rel);
    let mlp = Mlp::load(&path).map_err(|e| c.err("dynamics.model", e.to_string()))?;
    if (mlp.inputs(), mlp.outputs()) != (3, 3) {
        return Err(c.err(
            "dynamics.model",
            format!("a pushing model maps 3 inputs to 3 outputs, this one {} to {}", mlp.inputs(), mlp.outputs()),
        ));
    }
    let mut p = Pushing::new(Arc::new(mlp), c.scale("control_duration", raw.control_duration)?);
    // The model was trained on side ±0.4 and distance 0–0.13 m: no extrapolation.
    let within = |field: &str, r: Option<[f64; 2]>, trained: [f64; 2]| {
        let r = c.range(field, r)?;
        if r[0] < trained[0] || r[1] > trained[1] {
            return Err(c.err(field, format!("{r:?} leaves the range the model was trained on, {trained:?}")));
        }
        Ok(r)
    };
    p.side = within("dynamics.side", d.side, p.side)?;
    p.distance = within("dynamics.distance", d.distance, p.distance)?;
    p.position_weight = c.scale("metric.position_weight", raw.metric.position_weight)?;
    p.angle_weight = c.weight("metric.angle_weight", raw.metric.angle_weight)?;
    raw.dynamics.model = Some(std::fs::canonicalize(&path).unwrap_or(path).display().to_string());
    Ok(p)
}

pub(crate) fn validate(mut raw: RawScene, file: &Path) -> Result<Scene, SceneError> {
    let c = Checker { file };
    if raw.system != "pushing" {
        for (field, v) in [
            ("dynamics.model", raw.dynamics.model.is_some()),
            ("dynamics.side", raw.dynamics.side.is_some()),
            ("dynamics.distance", raw.dynamics.distance.is_some()),
        ] {
            c.foreign(field, &v.then_some(()), &raw.system, "pushing")?;
        }
    }
    let pushing = if raw.system == "pushing" { Some(pushing_model(&c, &mut raw)?) } else { None };
    let d = &raw.dynamics;
    let (system, noise_sigma) = match raw.system.as_str() {
        "kinematic_car" => {
            let (me, di) = ("kinematic_car", "double_integrator");
            c.foreign("dynamics.velocity", &d.velocity, me, di)?;
            c.foreign("dynamics.acceleration", &d.acceleration, me, di)?;
            c.foreign("metric.velocity_weight", &raw.metric.velocity_weight, me, di)?;
            c.foreign("noise.velocity_sigma", &raw.noise.velocity_sigma, me, di)?;
            let car = KinematicCar {
                wheelbase: c
                    .scale("dynamics.wheelbase", d.wheelbase.ok_or_else(|| c.err("dynamics.wheelbase", "missing"))?)?,
                speed: c.range("dynamics.speed", d.speed)?,
                steering: c.range("dynamics.steering", d.steering)?,
                position_weight: c.scale("metric.position_weight", raw.metric.position_weight)?,
                angle_weight: c.weight("metric.angle_weight", raw.metric.angle_weight)?,
            };
            if car.steering[0].abs() >= std::f64::consts::FRAC_PI_2
                || car.steering[1].abs() >= std::f64::consts::FRAC_PI_2
            {
                return Err(c.err("dynamics.steering", "steering angles must lie strictly within ±π/2"));
            }
            let p = c.sigma("noise.position_sigma", raw.noise.position_sigma)?;
            let a = c.sigma("noise.angle_sigma", raw.noise.angle_sigma)?;
            (SystemSpec::KinematicCar(car), vec![p, p, a])
        }
        "double_integrator" => {
            let (me, car) = ("double_integrator", "kinematic_car");
            c.foreign("dynamics.wheelbase", &d.wheelbase, me, car)?;
            c.foreign("dynamics.speed", &d.speed, me, car)?;
            c.foreign("dynamics.steering", &d.steering, me, car)?;
            c.foreign("metric.angle_weight", &raw.metric.angle_weight, me, car)?;
            c.foreign("noise.position_sigma", &raw.noise.position_sigma, me, car)?;
            c.foreign("noise.angle_sigma", &raw.noise.angle_sigma, me, car)?;
            let di = DoubleIntegrator {
                velocity: c.range("dynamics.velocity", d.velocity)?,
                acceleration: c.range("dynamics.acceleration", d.acceleration)?,
                position_weight: c.scale("metric.position_weight", raw.metric.position_weight)?,
                velocity_weight: c.weight("metric.velocity_weight", raw.metric.velocity_weight)?,
            };
            let v = c.sigma("noise.velocity_sigma", raw.noise.velocity_sigma)?;
            (SystemSpec::DoubleIntegrator(di), vec![0.0, 0.0, 0.0, v, v, v])
        }
        "pushing" => {
            let p = c.sigma("noise.position_sigma", raw.noise.position_sigma)?;
            let a = c.sigma("noise.angle_sigma", raw.noise.angle_sigma)?;
            (SystemSpec::Pushing(pushing.expect("loaded above")), vec![p, p, a])
        }
        other => {
            return Err(c.err(
                "system",
                format!("unknown system `{other}`: expected `kinematic_car`, `double_integrator` or `pushing`"),
            ))
        }
    };
    let (dims, state_dim) = match &system {
        SystemSpec::KinematicCar(_) | SystemSpec::Pushing(_) => (2, 3),
        SystemSpec::DoubleIntegrator(_) => (3, 6),
    };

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
        noise_sigma,
        raw,
    };
    check_endpoints(&scene, &c)?;
    if let Some(why) = scene.noise_leaves_workspace(1.0) {
        let field = match scene.system {
            SystemSpec::KinematicCar(_) | SystemSpec::Pushing(_) => "noise.position_sigma",
            SystemSpec::DoubleIntegrator(_) => "noise.velocity_sigma",
        };
        return Err(c.err(field, why));
    }
    Ok(scene)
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
    match &scene.system {
        SystemSpec::KinematicCar(s) => check(s, scene, c),
        SystemSpec::DoubleIntegrator(s) => check(s, scene, c),
        SystemSpec::Pushing(s) => check(s, scene, c),
    }
}
