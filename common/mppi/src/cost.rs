//! The rollout cost: distance to the goal in the scene's metric, plus penalties for
//! collisions, for leaving the workspace and for coming close to obstacles.
use crate::settings::{CostWeights, GoalShape, SettingsError};
use aura_model::{Control, Scene, State, System};

/// The cost of a rollout x₀ →u₀→ x₁ → … →u_{H−1}→ x_H in a scene:
///
/// ```text
/// S = Σ_t [ goal·d(x_{t+1}, g)²  +  collision·[edge t refused]
///           + bounds·out(x_{t+1})²  +  clearance·s·softplus((m − c(x_{t+1}))/s) ]
///     + terminal·d(x_H, g)²
/// ```
///
/// `d` is the system's metric ([`System::distance`], the one the scene's goal region and
/// the planners use), `g` the centre of the goal region, `out` the distance of the
/// position outside the workspace box, `c` the clearance to the nearest obstacle (surface
/// distance minus robot radius). An edge is refused when [`Scene::state_valid`] fails at
/// any of the points every `collision_step` seconds along it, exactly as the planners and
/// the optimiser check edges. The controller adds the path-integral control cost.
#[derive(Debug, Clone)]
pub struct SceneCost<const NX: usize> {
    scene: Scene,
    goal: State<NX>,
    weights: CostWeights,
}

impl<const NX: usize> SceneCost<NX> {
    /// The cost for `scene` with `weights`; refuses a scene whose goal is not an
    /// `NX`-dimensional state.
    pub fn new(scene: &Scene, weights: CostWeights) -> Result<Self, SettingsError> {
        if scene.goal.len() != NX {
            return Err(SettingsError::new(
                "scene.goal",
                format!("the goal has {} components but the system's state has {NX}", scene.goal.len()),
            ));
        }
        Ok(SceneCost { scene: scene.clone(), goal: scene.goal_state::<NX>(), weights })
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn goal(&self) -> &State<NX> {
        &self.goal
    }

    pub fn weights(&self) -> &CostWeights {
        &self.weights
    }

    /// d(x, goal centre) in the system's metric.
    #[inline]
    pub fn goal_distance<const NU: usize, S: System<NX, NU>>(&self, system: &S, x: &State<NX>) -> f64 {
        system.distance(x, &self.goal)
    }

    /// Whether `x` lies in the goal region (metric distance at most the goal radius).
    pub fn reached<const NU: usize, S: System<NX, NU>>(&self, system: &S, x: &State<NX>) -> bool {
        self.goal_distance(system, x) <= self.scene.goal_radius
    }

    /// The scene's collision check along the edge from `x` holding `u` for `dt`, at every
    /// `collision_step` (the end point included; `end` is Γ(x, u, dt), already known,
    /// and checked first). The points along the edge come from [`System::walk_edge`], as
    /// in the planners' check: for the learned pushing model one network pass for the
    /// whole edge rather than one per point.
    #[inline]
    pub fn edge_valid<const NU: usize, S: System<NX, NU>>(
        &self,
        system: &S,
        x: &State<NX>,
        u: &Control<NU>,
        dt: f64,
        end: &State<NX>,
    ) -> bool {
        if !self.scene.state_valid(system, end) {
            return false;
        }
        let steps = (dt / self.scene.collision_step - 1e-9).ceil().max(1.0) as usize;
        if steps == 1 {
            return true;
        }
        // The first steps − 1 points (the end is checked above).
        let mut k = 0;
        system.walk_edge(x, u, dt, steps, |p| {
            k += 1;
            k == steps || self.scene.state_valid(system, p)
        })
    }

    /// The penalties that depend on a state alone: (bounds, clearance).
    #[inline]
    fn state_penalties<const NU: usize, S: System<NX, NU>>(&self, system: &S, x: &State<NX>) -> f64 {
        let w = &self.weights;
        let world = &self.scene.world;
        let p = system.position(x);
        let mut cost = 0.0;
        if w.bounds > 0.0 {
            let mut out = 0.0;
            for i in 0..world.dims {
                let d = (world.min[i] - p[i]).max(p[i] - world.max[i]).max(0.0);
                out += d * d;
            }
            cost += w.bounds * out;
        }
        if w.clearance > 0.0 && !world.obstacles.is_empty() {
            let nearest = world.obstacles.iter().map(|o| o.distance(&p, world.dims)).fold(f64::INFINITY, f64::min);
            let c = nearest - world.robot_radius;
            let s = w.clearance_softness;
            cost += w.clearance * s * softplus((w.clearance_margin - c) / s);
        }
        cost
    }

    /// The cost of one step: the edge from `x` holding `u` for `dt` ending at `end`.
    #[inline]
    pub fn step_cost<const NU: usize, S: System<NX, NU>>(
        &self,
        system: &S,
        x: &State<NX>,
        u: &Control<NU>,
        dt: f64,
        end: &State<NX>,
    ) -> f64 {
        let w = &self.weights;
        let mut cost = w.goal * self.goal_term(system, end) + self.state_penalties(system, end);
        if w.collision > 0.0 && !self.edge_valid(system, x, u, dt, end) {
            cost += w.collision;
        }
        cost
    }

    /// The terminal cost of the horizon's last state.
    #[inline]
    pub fn terminal_cost<const NU: usize, S: System<NX, NU>>(&self, system: &S, x: &State<NX>) -> f64 {
        self.weights.terminal * self.goal_term(system, x)
    }

    /// d or d², as the weights ask.
    #[inline]
    fn goal_term<const NU: usize, S: System<NX, NU>>(&self, system: &S, x: &State<NX>) -> f64 {
        let d = self.goal_distance(system, x);
        match self.weights.goal_shape {
            GoalShape::Distance => d,
            GoalShape::Squared => d * d,
        }
    }

    /// The state cost of a whole control sequence from `x0` (no control cost), each
    /// control clamped into the bounds first, as the controller executes it.
    pub fn sequence_cost<const NU: usize, S: System<NX, NU>>(
        &self,
        system: &S,
        x0: &State<NX>,
        controls: &[Control<NU>],
        dt: f64,
    ) -> f64 {
        let mut x = *x0;
        let mut cost = 0.0;
        for u in controls {
            let u = system.clamp_control(u);
            let end = system.propagate(&x, &u, dt);
            cost += self.step_cost(system, &x, &u, dt, &end);
            x = end;
        }
        cost + self.terminal_cost(system, &x)
    }
}

/// ln(1 + eᶻ), without overflow.
#[inline]
fn softplus(z: f64) -> f64 {
    z.max(0.0) + (-z.abs()).exp().ln_1p()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::{car_scene, di_scene};
    use aura_model::SystemSpec;

    #[test]
    fn softplus_is_smooth_and_stable() {
        assert!((softplus(0.0) - 2f64.ln()).abs() < 1e-15);
        assert!((softplus(800.0) - 800.0).abs() < 1e-12);
        assert!(softplus(-800.0) >= 0.0 && softplus(-800.0) < 1e-300);
    }

    #[test]
    fn penalties_follow_the_scene() {
        let scene = car_scene();
        let SystemSpec::KinematicCar(car) = scene.system.clone() else { panic!("not a car") };
        let cost = SceneCost::<3>::new(&scene, CostWeights::car()).unwrap();
        let goal = *cost.goal();
        assert_eq!(cost.terminal_cost(&car, &goal), 0.0);
        assert!(cost.reached(&car, &goal));
        // Driving north through the wall at y ∈ [-0.2, 0.2] (x = 0) for 1 s from y = -0.6:
        // the end point at y = 0.35 is clear, the middle of the edge is not.
        let x = State::<3>::new(0.0, -0.6, std::f64::consts::FRAC_PI_2);
        let u = Control::<2>::new(0.95, 0.0);
        let end = car.propagate(&x, &u, 1.0);
        assert!(scene.state_valid(&car, &end) && !cost.edge_valid(&car, &x, &u, 1.0, &end));
        let through = cost.step_cost(&car, &x, &u, 1.0, &end);
        let back = Control::<2>::new(-0.2, 0.0);
        let end_back = car.propagate(&x, &back, 1.0);
        assert!(cost.edge_valid(&car, &x, &back, 1.0, &end_back));
        assert!(through > 1.0e6, "{through}");
        // Outside the workspace: a bounds penalty on top of the collision.
        let outside = State::<3>::new(6.5, 0.0, 0.0);
        let inside = State::<3>::new(5.5, -3.0, 0.0);
        assert!(cost.state_penalties(&car, &outside) > cost.state_penalties(&car, &inside) + 50.0);
    }

    #[test]
    fn the_pushing_cost_is_the_pose_metric_with_the_stand_and_the_table_edge() {
        let scene = crate::tests::shipped("push_table");
        let SystemSpec::Pushing(p) = scene.system.clone() else { panic!("not a pushing scene") };
        let cost = SceneCost::<3>::new(&scene, CostWeights::pushing()).unwrap();
        let goal = *cost.goal();
        assert_eq!(cost.terminal_cost(&p, &goal), 0.0);
        // The goal term is the system's metric ‖Δxy‖ + 0.5·|Δθ|: the start is 1.05 m and
        // a quarter turn away.
        let start = scene.start_state::<3>();
        let d = cost.goal_distance(&p, &start);
        assert!((d - (1.05 + 0.5 * std::f64::consts::FRAC_PI_2)).abs() < 1e-6, "{d}");
        assert_eq!(cost.terminal_cost(&p, &start), 30.0 * d);
        // A push that ends inside the stand (centre (−0.05, −0.6), radius 0.08 + 0.05) is
        // refused; so is one whose middle crosses it.
        let push = Control::<3>::new(0.5, 0.0, 0.13); // the −x face: the box moves +x
        let x = State::<3>::new(-0.15, -0.6, 0.0);
        let end = p.propagate(&x, &push, 1.0);
        assert!(end[0] > x[0] + 0.05, "{end}");
        assert!(!cost.edge_valid(&p, &x, &push, 1.0, &end));
        assert!(cost.step_cost(&p, &x, &push, 1.0, &end) > 1.0e6);
        let far = State::<3>::new(-0.6, -0.6, 0.0);
        let far_end = p.propagate(&far, &push, 1.0);
        assert!(cost.edge_valid(&p, &far, &push, 1.0, &far_end));
        // The clearance term grows towards the stand; the bounds term off the table.
        let near = State::<3>::new(-0.05, -0.76, 0.0);
        let clear = State::<3>::new(-0.6, -0.6, 0.0);
        assert!(cost.state_penalties(&p, &near) > cost.state_penalties(&p, &clear) + 1.0);
        let off = State::<3>::new(0.3, -0.2, 0.0);
        assert!(!scene.state_valid(&p, &off));
        assert!(cost.state_penalties(&p, &off) > cost.state_penalties(&p, &State::<3>::new(0.3, -0.4, 0.0)) + 1.0);
    }

    #[test]
    fn the_edge_check_sees_the_points_the_scene_checks() {
        // edge_valid walks the edge through System::walk_edge: the same points as checking
        // every collision step by propagation.
        let scene = car_scene();
        let SystemSpec::KinematicCar(car) = scene.system.clone() else { panic!("not a car") };
        let cost = SceneCost::<3>::new(&scene, CostWeights::car()).unwrap();
        let mut r = aura_model::rng::stream(5, 0);
        let steps = (1.0 / scene.collision_step - 1e-9).ceil() as usize;
        let (mut valid, mut refused) = (0, 0);
        for _ in 0..400 {
            let x = car.sample_state(&mut r, &[-6.0, -6.0, 0.0], &[6.0, 6.0, 0.0]);
            let u = car.sample_control(&mut r);
            let end = car.propagate(&x, &u, 1.0);
            let pointwise =
                (1..=steps).all(|k| scene.state_valid(&car, &car.propagate(&x, &u, k as f64 / steps as f64)));
            assert_eq!(cost.edge_valid(&car, &x, &u, 1.0, &end), pointwise, "{x} {u}");
            if pointwise {
                valid += 1
            } else {
                refused += 1
            }
        }
        assert!(valid > 50 && refused > 20, "{valid} {refused}");
    }

    #[test]
    fn double_integrator_velocity_bounds_count_as_collisions() {
        let scene = di_scene();
        let SystemSpec::DoubleIntegrator(di) = scene.system.clone() else { panic!("not a double integrator") };
        let cost = SceneCost::<6>::new(&scene, CostWeights::double_integrator()).unwrap();
        let mut x = State::<6>::zeros();
        x[0] = 2.0;
        x[1] = -2.0;
        x[2] = 1.0;
        x[3] = 0.45;
        let u = Control::<3>::new(0.2, 0.0, 0.0); // ends at 0.65 m/s > 0.5
        let end = di.propagate(&x, &u, 1.0);
        assert!(!cost.edge_valid(&di, &x, &u, 1.0, &end));
        assert!(SceneCost::<3>::new(&scene, CostWeights::car()).is_err());
    }
}
