//! AO-RRT, as published by Hauser & Zhou (T-RO 2016): RRT in state-cost space.
//!
//! A target (x, c) is sampled with c ~ U[0, c_best]; the node nearest to it under
//! √(d_x² + w·Δc²) is extended with a random control; a node whose cost plus a lower bound
//! on its cost-to-go cannot beat c_best is rejected, and on every improvement the nodes
//! that can no longer beat it are pruned. Before the first solution, c_best is infinite
//! and the cost coordinate is ignored (plain RRT).
use crate::core::PlannerCore;
use crate::grid::{Grid, MAX_DIMS};
use crate::planner::{PlannerKind, PlannerSettings};
use crate::problem::Problem;
use crate::prune;
use crate::search::{Expand, Proposal, Search};
use crate::tree::NodeId;
use aura_model::rng::Rng;
use aura_model::{State, System};
use rand::Rng as _;

/// The AO-RRT planner.
#[derive(Debug, Clone)]
pub struct AoRrt<const NX: usize, const NU: usize, S: System<NX, NU>> {
    search: Search<NX, NU, S>,
    /// Nodes by position: nearest neighbours before the first solution.
    nodes: Grid,
    /// Nodes by (position, cost · `cost_scale`): nearest neighbours in state-cost space,
    /// where √(d_x² + w·Δc²) ≥ position_weight · ‖Δ(point)‖ keeps the grid search exact.
    state_cost: Grid,
    cost_scale: f64,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> AoRrt<NX, NU, S> {
    pub fn new(problem: Problem<NX, NU, S>, settings: PlannerSettings) -> Self {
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
        let mut p = AoRrt { search: Search::new(problem, settings), nodes, state_cost, cost_scale };
        p.rebuild_index();
        p
    }

    /// The point of a node in state-cost space.
    fn state_cost_point(&self, x: &State<NX>, cost: f64) -> [f64; MAX_DIMS] {
        let dims = self.search.problem.world.dims;
        let mut q = [0.0; MAX_DIMS];
        q[..dims].copy_from_slice(&self.search.problem.system.position(x)[..dims]);
        q[dims] = cost * self.cost_scale;
        q
    }

    fn rebuild_index(&mut self) {
        prune::rebuild_grid(&self.search, &mut self.nodes);
        self.state_cost.clear();
        let ids: Vec<NodeId> = self.search.tree.ids().collect();
        for id in ids {
            let q = self.state_cost_point(self.search.tree.state(id), self.search.tree.cost(id));
            self.state_cost.insert(id, &q);
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Expand<NX, NU, S> for AoRrt<NX, NU, S> {
    fn search(&self) -> &Search<NX, NU, S> {
        &self.search
    }

    fn search_mut(&mut self) -> &mut Search<NX, NU, S> {
        &mut self.search
    }

    fn propose(&self, rng: &mut Rng) -> Option<Proposal<NX, NU>> {
        let s = &self.search;
        let sys = &s.problem.system;
        let tree = &s.tree;
        let target = s.sample_target(rng);
        let c_best = s.best_cost();
        let pw = sys.position_weight();
        let (parent, _) = if c_best.is_finite() {
            let w = s.settings.cost_weight;
            let target_cost = rng.random_range(0.0..=c_best);
            self.state_cost.nearest(&self.state_cost_point(&target, target_cost), pw, |id| {
                let dx = sys.distance(tree.state(id), &target);
                let dc = tree.cost(id) - target_cost;
                (dx * dx + w * dc * dc).sqrt()
            })?
        } else {
            self.nodes.nearest(&sys.position(&target), pw, |id| sys.distance(tree.state(id), &target))?
        };
        s.extend(parent, rng)
    }

    fn apply(&mut self, p: Proposal<NX, NU>) {
        let Some(id) = prune::insert_if_promising(&mut self.search, &p) else { return };
        let pos = self.search.problem.system.position(&p.state);
        self.nodes.insert(id, &pos);
        let q = self.state_cost_point(&p.state, self.search.tree.cost(id));
        self.state_cost.insert(id, &q);
        if self.search.best == Some(id) {
            let mut removed = Vec::new();
            prune::by_bound(&mut self.search, |id, x, c| removed.push((id, *x, c)));
            for (id, x, c) in removed {
                self.nodes.remove(id, &self.search.problem.system.position(&x));
                let q = self.state_cost_point(&x, c);
                self.state_cost.remove(id, &q);
            }
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> PlannerCore<NX, NU, S> for AoRrt<NX, NU, S> {
    const KIND: PlannerKind = PlannerKind::AoRrt;

    fn after_reroot(&mut self, _map: &[Option<NodeId>]) {
        self.rebuild_index();
    }

    fn after_restart(&mut self) {
        self.rebuild_index();
    }
}
