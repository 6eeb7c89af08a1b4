//! AO-RRT, as published by Hauser & Zhou (T-RO 2016): RRT in state-cost space.
//!
//! A target (x, c) is sampled with c ~ U[0, c_best]; the node nearest to it under
//! √(d_x² + w·Δc²) is extended with a random control; a node whose cost plus a lower bound
//! on its cost-to-go cannot beat c_best is rejected, and on every improvement the nodes
//! that can no longer beat it are pruned ([`AoX`]). Before the first solution, c_best is
//! infinite and the cost coordinate is ignored (plain RRT).
use crate::ao_x::{AoIndex, AoX};
use crate::grid::{Grid, MAX_DIMS};
use crate::planner::{PlannerKind, PlannerSettings};
use crate::probe::{Phase, Probe};
use crate::problem::Problem;
use crate::search::Search;
use crate::tree::NodeId;
use aura_model::rng::Rng;
use aura_model::{State, System};
use rand::Rng as _;

/// The AO-RRT planner.
pub type AoRrt<const NX: usize, const NU: usize, S> = AoX<NX, NU, S, RrtIndex>;

/// Children after which the node nearest to the goal counts as stalled (before the first
/// solution): on di_boxes a productive nearest node is replaced by one of its children
/// within a few extensions, a dead end collects thousands.
const STALLED_CHILDREN: usize = 32;

/// AO-RRT's nearest-neighbour indices.
#[derive(Debug, Clone)]
pub struct RrtIndex {
    /// Nodes by position: nearest neighbours before the first solution.
    nodes: Grid,
    /// Nodes by (position, cost · `cost_scale`): nearest neighbours in state-cost space,
    /// where √(d_x² + w·Δc²) ≥ position_weight · ‖Δ(point)‖ keeps the grid search exact.
    state_cost: Grid,
    /// Position coordinates of a state-cost point (the cost coordinate follows).
    dims: usize,
    cost_scale: f64,
}

impl RrtIndex {
    /// The point in state-cost space of a node at position `pos`.
    fn state_cost_point(&self, pos: &[f64], cost: f64) -> [f64; MAX_DIMS] {
        let mut q = [0.0; MAX_DIMS];
        q[..self.dims].copy_from_slice(&pos[..self.dims]);
        q[self.dims] = cost * self.cost_scale;
        q
    }

    /// A node drawn uniformly from those within the selection radius δ_BN of the goal state
    /// (`None` if there is none).
    ///
    /// Why: under the metric (a sum of norms over position and velocity), a node at rest
    /// near a goal at rest is a local minimum of the distance to the goal over what one
    /// control reaches. Any control moves it towards the goal by half of the velocity it
    /// gains, and so lands farther away. Plain goal bias extends that node for ever: on
    /// di_boxes, seed 0 extended one node at distance 0.273 (goal radius 0.2) 4 700 times
    /// in 100 000 iterations, with no solution. Its children, which have a velocity towards
    /// the goal, need a second control to brake into the goal region, and only a
    /// selection that does not always pick the nearest node extends them.
    fn random_near_goal<const NX: usize, const NU: usize, S: System<NX, NU>>(
        &self,
        s: &Search<NX, NU, S>,
        rng: &mut Rng,
    ) -> Option<NodeId> {
        let (sys, goal) = (&s.problem.system, &s.problem.goal);
        let radius = s.problem.sst.selection_radius;
        let (mut seen, mut pick) = (0u32, None);
        // distance ≥ position_weight · ‖Δposition‖: the grid's ball covers the metric's.
        self.nodes.for_each_near(&sys.position(goal), radius / sys.position_weight(), |id| {
            if sys.distance(s.tree.state(id), goal) <= radius {
                seen += 1;
                if rng.random_range(0..seen) == 0 {
                    pick = Some(id); // reservoir sampling: uniform over the ball
                }
            }
        });
        pick
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> AoIndex<NX, NU, S> for RrtIndex {
    const KIND: PlannerKind = PlannerKind::AoRrt;

    fn new(problem: &Problem<NX, NU, S>, settings: &PlannerSettings) -> Self {
        let pw = problem.system.position_weight();
        let cell = problem.sst.selection_radius / pw;
        let w = &problem.world;
        let nodes = Grid::new(w.dims, &w.min, &w.max, cell);
        // Costs beyond a few workspace diagonals are clamped into the last cells (exact,
        // only slower); paths are rarely that long.
        let diagonal = (0..w.dims).map(|i| (w.max[i] - w.min[i]).powi(2)).sum::<f64>().sqrt();
        let cost_scale = settings.cost_weight.sqrt() / pw;
        let (mut lo, mut hi) = ([0.0; MAX_DIMS], [0.0; MAX_DIMS]);
        lo[..w.dims].copy_from_slice(&w.min[..w.dims]);
        hi[..w.dims].copy_from_slice(&w.max[..w.dims]);
        hi[w.dims] = 3.0 * diagonal * pw * cost_scale;
        // Coarse cells: the state-cost set is sparse and its nearest neighbours are often far
        // (costs are sampled independently of positions), so fine cells mean many rings.
        let state_cost = Grid::new(w.dims + 1, &lo, &hi, (diagonal * pw / 8.0).max(cell));
        RrtIndex { nodes, state_cost, dims: w.dims, cost_scale }
    }

    fn insert(&mut self, problem: &Problem<NX, NU, S>, id: NodeId, x: &State<NX>, cost: f64) {
        let pos = problem.system.position(x);
        self.nodes.insert(id, &pos);
        self.state_cost.insert(id, &self.state_cost_point(&pos, cost));
    }

    fn remove(&mut self, problem: &Problem<NX, NU, S>, id: NodeId, x: &State<NX>, cost: f64) {
        let pos = problem.system.position(x);
        self.nodes.remove(id, &pos);
        self.state_cost.remove(id, &self.state_cost_point(&pos, cost));
    }

    fn clear(&mut self) {
        self.nodes.clear();
        self.state_cost.clear();
    }

    fn select<P: Probe>(&self, s: &Search<NX, NU, S>, rng: &mut Rng, probe: &P, mark: &mut P::Mark) -> Option<NodeId> {
        let sys = &s.problem.system;
        let tree = &s.tree;
        let target = s.sample_target(rng);
        let c_best = s.best_cost();
        let pw = sys.position_weight();
        probe.lap(Phase::Sample, mark);
        let nearest = if c_best.is_finite() {
            let w = s.settings.cost_weight;
            let target_cost = rng.random_range(0.0..=c_best);
            probe.lap(Phase::Sample, mark);
            self.state_cost.nearest(&self.state_cost_point(&sys.position(&target), target_cost), pw, |id| {
                let dx = sys.distance(tree.state(id), &target);
                let dc = tree.cost(id) - target_cost;
                (dx * dx + w * dc * dc).sqrt()
            })
        } else {
            self.nodes.nearest(&sys.position(&target), pw, |id| sys.distance(tree.state(id), &target))
        };
        probe.lap(Phase::Nearest, mark);
        let (parent, _) = nearest?;
        // Before the first solution, a goal-biased sample whose nearest node has already
        // been extended STALLED_CHILDREN times extends a random node near the goal
        // instead: that nearest node is likely a dead end (see `random_near_goal`).
        // Cheapest tests first: this runs every iteration.
        if !c_best.is_finite() && target == s.problem.goal && tree.node(parent).children.len() >= STALLED_CHILDREN {
            let near = self.random_near_goal(s, rng).or(Some(parent));
            probe.lap(Phase::Nearest, mark);
            return near;
        }
        Some(parent)
    }
}
