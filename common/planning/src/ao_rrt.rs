//! AO-RRT, as published by Hauser & Zhou (T-RO 2016): RRT in state-cost space.
//!
//! A target (x, c) is sampled with c ~ U[0, c_best]; the node nearest to it under
//! √(d_x² + w·Δc²) is extended with a random control; a node whose cost plus a lower bound
//! on its cost-to-go cannot beat c_best is rejected, and on every improvement the nodes
//! that can no longer beat it are pruned. Before the first solution, c_best is infinite
//! and the cost coordinate is ignored (plain RRT).
use crate::core::PlannerCore;
use crate::grid::Grid;
use crate::planner::{PlannerKind, PlannerSettings};
use crate::problem::Problem;
use crate::prune;
use crate::search::{Expand, Hint, Proposal, Search};
use crate::tree::NodeId;
use aura_model::rng::Rng;
use aura_model::System;
use rand::Rng as _;

/// The AO-RRT planner.
#[derive(Debug, Clone)]
pub struct AoRrt<const NX: usize, const NU: usize, S: System<NX, NU>> {
    search: Search<NX, NU, S>,
    nodes: Grid,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> AoRrt<NX, NU, S> {
    pub fn new(problem: Problem<NX, NU, S>, settings: PlannerSettings) -> Self {
        let cell = problem.sst.selection_radius / problem.system.position_weight();
        let nodes = Grid::new(problem.world.dims, problem.world.min, problem.world.max, cell);
        let mut p = AoRrt { search: Search::new(problem, settings), nodes };
        p.rebuild_index();
        p
    }

    fn rebuild_index(&mut self) {
        prune::rebuild_grid(&self.search, &mut self.nodes);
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
        let target = s.sample_target(rng);
        let c_best = s.best_cost();
        let w = s.settings.cost_weight;
        let target_cost = if c_best.is_finite() { rng.random_range(0.0..=c_best) } else { 0.0 };
        let tree = &s.tree;
        let (parent, _) = self.nodes.nearest(&sys.position(&target), sys.position_weight(), |id| {
            let dx = sys.distance(tree.state(id), &target);
            if c_best.is_finite() {
                let dc = tree.cost(id) - target_cost;
                (dx * dx + w * dc * dc).sqrt()
            } else {
                dx
            }
        })?;
        let control = sys.sample_control(rng);
        let state = s.problem.propagate_valid(tree.state(parent), &control)?;
        Some(Proposal {
            parent,
            parent_generation: tree.node(parent).generation,
            state,
            control,
            hint: Hint::default(),
        })
    }

    fn apply(&mut self, p: Proposal<NX, NU>) {
        if let Some(id) = prune::insert_if_promising(&mut self.search, &p) {
            let pos = self.search.problem.system.position(&p.state);
            self.nodes.insert(id, &pos);
            if self.search.best == Some(id) {
                let (sys, grid) = (self.search.problem.system.clone(), &mut self.nodes);
                prune::by_bound(&mut self.search, |id, x, _| grid.remove(id, &sys.position(x)));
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
