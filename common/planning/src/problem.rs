//! A planning problem: the system, the world, start and goal, and how edges are checked.
use aura_model::{CollisionWorld, Control, Scene, SstParams, State, System};

/// Everything a planner needs to know about the task, independent of the planner.
#[derive(Debug, Clone)]
pub struct Problem<const NX: usize, const NU: usize, S: System<NX, NU>> {
    pub system: S,
    pub world: CollisionWorld,
    pub start: State<NX>,
    pub goal: State<NX>,
    pub goal_radius: f64,
    /// Every edge holds one control for exactly this long.
    pub control_duration: f64,
    /// Validity is checked every this many seconds along an edge and at its end.
    pub collision_step: f64,
    /// Probability of sampling the goal state instead of a uniform state.
    pub goal_bias: f64,
    pub sst: SstParams,
    /// A braking margin, metres: every edge's end state must be able to brake to a stop
    /// ([`System::stopping_box`]) at least this far beyond the robot's radius from every
    /// obstacle and this far inside the bounds, or no closer than its start where that is
    /// already inside. `None`: edges are checked along their length only.
    pub stop_margin: Option<f64>,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Problem<NX, NU, S> {
    /// The problem a scene describes, for `system` (the scene's own system).
    pub fn from_scene(system: &S, scene: &Scene) -> Self {
        Problem {
            system: system.clone(),
            world: scene.world.clone(),
            start: scene.start_state::<NX>(),
            goal: scene.goal_state::<NX>(),
            goal_radius: scene.goal_radius,
            control_duration: scene.control_duration,
            collision_step: scene.collision_step,
            goal_bias: scene.sst.goal_bias,
            sst: scene.sst,
            stop_margin: None,
        }
    }

    /// The same problem from another start state (a restart plan).
    pub fn with_start(&self, start: State<NX>) -> Self {
        Problem { start, ..self.clone() }
    }

    /// The same problem with a braking margin (see [`Problem::stop_margin`]).
    pub fn with_stop_margin(self, stop_margin: Option<f64>) -> Self {
        Problem { stop_margin, ..self }
    }

    /// Whether a single state is valid.
    #[inline]
    pub fn state_valid(&self, x: &State<NX>) -> bool {
        self.system.intrinsically_valid(x) && self.world.position_valid(&self.system.position(x))
    }

    /// The end state of holding `u` from `x` for one control duration, or `None` if any
    /// checked point along the edge is invalid.
    #[inline]
    pub fn propagate_valid(&self, x: &State<NX>, u: &Control<NU>) -> Option<State<NX>> {
        self.propagate_valid_for(x, u, self.control_duration)
    }

    /// As [`Problem::propagate_valid`] for an edge of `duration` seconds.
    pub fn propagate_valid_for(&self, x: &State<NX>, u: &Control<NU>, duration: f64) -> Option<State<NX>> {
        self.walk_valid(x, u, duration, false)
    }

    /// As [`Problem::propagate_valid`], except that from a state within the robot's radius
    /// of an obstacle (or out of the bounds) an edge that leads out, never deeper, is valid
    /// ([`CollisionWorld::position_valid_from`]): the search from a start that noise carried
    /// there. Kept apart from `propagate_valid` so that a search from a valid start pays
    /// nothing for it (the extra check costs about 4% of the double integrator's rate).
    pub fn propagate_valid_out(&self, x: &State<NX>, u: &Control<NU>) -> Option<State<NX>> {
        self.walk_valid(x, u, self.control_duration, true)
    }

    #[inline]
    fn walk_valid(&self, x: &State<NX>, u: &Control<NU>, duration: f64, out: bool) -> Option<State<NX>> {
        let steps = (duration / self.collision_step - 1e-9).ceil().max(1.0) as usize;
        let mut end = None;
        let from = self.system.position(x);
        let valid = self.system.walk_edge(x, u, duration, steps, |p| {
            end = Some(*p);
            let at = self.system.position(p);
            self.system.intrinsically_valid(p)
                && if out { self.world.position_valid_from(&from, &at) } else { self.world.position_valid(&at) }
        });
        match (valid, end, self.stop_margin) {
            (true, Some(end), Some(margin)) => self.keeps_braking_margin(x, &end, margin).then_some(end),
            (true, end, None) => end,
            _ => None,
        }
    }

    /// An edge from `from` to `end` keeps the braking margin if `end` can brake to a stop
    /// `margin` clear, or, from a state already inside the margin (an observed state the
    /// noise carried there, a start beside a wall), if it is no closer than `from`: a
    /// restart plan can then lead out of the margin rather than find no edge at all.
    #[inline]
    fn keeps_braking_margin(&self, from: &State<NX>, end: &State<NX>, margin: f64) -> bool {
        let spare = self.braking_spare(end);
        // Rounding: the stop of a full-braking edge's end is the stop of its start, computed
        // along another path.
        spare >= margin || spare >= self.braking_spare(from) - 1e-9
    }

    /// How much clearance the robot has left once it brakes from `x` to a stop: the
    /// [`CollisionWorld::box_spare`] of its [`System::stopping_box`] (negative: it cannot
    /// brake clear of everything).
    #[inline]
    pub fn braking_spare(&self, x: &State<NX>) -> f64 {
        let (lo, hi) = self.system.stopping_box(x);
        self.world.box_spare(&lo, &hi)
    }

    /// Whether the robot can brake from `x` to a stop at least `margin` clear of every
    /// obstacle and bound.
    #[inline]
    pub fn can_stop(&self, x: &State<NX>, margin: f64) -> bool {
        self.braking_spare(x) >= margin
    }

    /// Metric distance to the goal state.
    #[inline]
    pub fn goal_distance(&self, x: &State<NX>) -> f64 {
        self.system.distance(x, &self.goal)
    }

    /// Whether `x` lies in the goal region.
    #[inline]
    pub fn in_goal(&self, x: &State<NX>) -> bool {
        self.goal_distance(x) <= self.goal_radius
    }

    /// Workspace bounds as 3-vectors (unused coordinates zero).
    pub fn bounds(&self) -> (&[f64; 3], &[f64; 3]) {
        (&self.world.min, &self.world.max)
    }

    /// A lower bound on the cost from `x` to the goal region (for pruning): the metric
    /// distance to the goal minus the region's radius.
    #[inline]
    pub fn cost_to_go_lower_bound(&self, x: &State<NX>) -> f64 {
        (self.goal_distance(x) - self.goal_radius).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::{DoubleIntegrator, Obstacle};

    /// A double integrator heading at 0.3 m/s for a wall that spans the workspace, 1 cm
    /// inside a 2 cm margin: only full braking keeps its spare clearance, and no edge
    /// reaches the margin, so that edge is the way out.
    #[test]
    fn a_state_inside_the_margin_may_only_brake_out_of_it() {
        let problem = Problem {
            system: DoubleIntegrator {
                velocity: [-0.5, 0.5],
                acceleration: [-0.2, 0.2],
                position_weight: 1.0,
                velocity_weight: 1.0,
            },
            world: CollisionWorld {
                dims: 3,
                min: [-3.0, -3.0, 0.0],
                max: [3.0, 3.0, 3.0],
                robot_radius: 0.05,
                obstacles: vec![Obstacle::Box { min: [1.0, -3.0, 0.0], max: [2.0, 3.0, 3.0] }],
            },
            start: State::<6>::zeros(),
            goal: State::<6>::zeros(),
            goal_radius: 0.1,
            control_duration: 1.0,
            collision_step: 0.05,
            goal_bias: 0.05,
            sst: SstParams { selection_radius: 0.5, pruning_radius: 0.1, goal_bias: 0.05 },
            stop_margin: Some(0.02),
        };
        // Braking stops it 0.225 m on: 0.01 m short of the radius from the wall.
        let x = State::<6>::from_column_slice(&[0.715, 0.0, 1.5, 0.3, 0.0, 0.0]);
        assert!((problem.braking_spare(&x) - 0.01).abs() < 1e-12);
        let brake = Control::<3>::new(-0.2, 0.0, 0.0);
        let end = problem.propagate_valid(&x, &brake).expect("full braking leads out");
        assert!(!problem.can_stop(&end, 0.02), "the end is still inside the margin");
        for ax in [-0.15, -0.1, 0.0, 0.2] {
            for ay in [-0.2, 0.0, 0.2] {
                let u = Control::<3>::new(ax, ay, 0.0);
                assert!(problem.propagate_valid(&x, &u).is_none(), "{u}: less braking ends closer");
            }
        }
        // Without a margin the collision check alone decides: easing off is valid for a second.
        let free = Problem { stop_margin: None, ..problem.clone() };
        assert!(free.propagate_valid(&x, &Control::<3>::new(-0.15, 0.0, 0.0)).is_some());
    }
}
