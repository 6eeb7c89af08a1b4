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
    /// obstacle, inside the bounds. `None`: edges are checked along their length only.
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
        let steps = (duration / self.collision_step - 1e-9).ceil().max(1.0) as usize;
        let mut end = None;
        let valid = self.system.walk_edge(x, u, duration, steps, |p| {
            end = Some(*p);
            self.state_valid(p)
        });
        match (valid, end, self.stop_margin) {
            (true, Some(end), Some(margin)) => self.can_stop(&end, margin).then_some(end),
            (true, end, None) => end,
            _ => None,
        }
    }

    /// Whether the robot can brake from `x` to a stop `margin` clear of every obstacle.
    #[inline]
    pub fn can_stop(&self, x: &State<NX>, margin: f64) -> bool {
        let (lo, hi) = self.system.stopping_box(x);
        self.world.box_clear(&lo, &hi, margin)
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
