//! AO-EST: Hauser & Zhou's AO-X meta-algorithm over EST.
//!
//! EST grows the tree from nodes in sparsely covered regions: a node is chosen by picking
//! an occupied density cell uniformly and then a node in it, so thin regions are extended
//! as often as crowded ones. In AO-EST the density cells cover state-cost space (a
//! position cell × a cost bin), and the same bound as AO-RRT rejects and prunes nodes that
//! cannot beat the best solution. The goal bias selects the node nearest to the goal.
use crate::core::PlannerCore;
use crate::grid::Grid;
use crate::planner::{PlannerKind, PlannerSettings};
use crate::problem::Problem;
use crate::prune;
use crate::search::{Expand, Proposal, Search};
use crate::tree::NodeId;
use aura_model::rng::Rng;
use aura_model::{State, System};
use rand::Rng as _;
use std::collections::HashMap;

type CellKey = (usize, u32);

/// Occupied density cells with their nodes, for uniform cell-then-node selection.
#[derive(Debug, Clone, Default)]
struct Density {
    cells: Vec<(CellKey, Vec<NodeId>)>,
    index: HashMap<CellKey, usize>,
}

impl Density {
    fn clear(&mut self) {
        self.cells.clear();
        self.index.clear();
    }

    fn insert(&mut self, key: CellKey, id: NodeId) {
        let at = *self.index.entry(key).or_insert_with(|| {
            self.cells.push((key, Vec::new()));
            self.cells.len() - 1
        });
        self.cells[at].1.push(id);
    }

    fn remove(&mut self, key: CellKey, id: NodeId) {
        let at = self.index[&key];
        let members = &mut self.cells[at].1;
        let k = members.iter().position(|&m| m == id).expect("node is in its density cell");
        members.remove(k);
        if members.is_empty() {
            self.index.remove(&key);
            self.cells.swap_remove(at);
            if at < self.cells.len() {
                self.index.insert(self.cells[at].0, at);
            }
        }
    }

    fn pick(&self, rng: &mut Rng) -> Option<NodeId> {
        if self.cells.is_empty() {
            return None;
        }
        let members = &self.cells[rng.random_range(0..self.cells.len())].1;
        Some(members[rng.random_range(0..members.len())])
    }
}

/// The AO-EST planner.
#[derive(Debug, Clone)]
pub struct AoEst<const NX: usize, const NU: usize, S: System<NX, NU>> {
    search: Search<NX, NU, S>,
    /// All nodes by position (for the goal-biased nearest node).
    nodes: Grid,
    density: Density,
    /// Width of a cost bin of the density cells.
    cost_bin: f64,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> AoEst<NX, NU, S> {
    pub fn new(problem: Problem<NX, NU, S>, settings: PlannerSettings) -> Self {
        let cell = problem.sst.selection_radius / problem.system.position_weight();
        let nodes = Grid::new(problem.world.dims, &problem.world.min, &problem.world.max, cell);
        let cost_bin = problem.sst.selection_radius / settings.cost_weight.max(1e-9);
        let mut p = AoEst { search: Search::new(problem, settings), nodes, density: Density::default(), cost_bin };
        p.rebuild_indices();
        p
    }

    fn key(&self, x: &State<NX>, cost: f64) -> CellKey {
        let cell = self.nodes.cell_of(&self.search.problem.system.position(x));
        (cell, (cost / self.cost_bin).floor().min(u32::MAX as f64) as u32)
    }

    fn rebuild_indices(&mut self) {
        prune::rebuild_grid(&self.search, &mut self.nodes);
        self.density.clear();
        let ids: Vec<NodeId> = self.search.tree.ids().collect();
        for id in ids {
            let key = self.key(self.search.tree.state(id), self.search.tree.cost(id));
            self.density.insert(key, id);
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Expand<NX, NU, S> for AoEst<NX, NU, S> {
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
        let parent = if rng.random::<f64>() < s.problem.goal_bias {
            let goal = &s.problem.goal;
            self.nodes.nearest(&sys.position(goal), sys.position_weight(), |id| sys.distance(tree.state(id), goal))?.0
        } else {
            self.density.pick(rng)?
        };
        s.extend(parent, rng)
    }

    fn apply(&mut self, p: Proposal<NX, NU>) {
        let Some(id) = prune::insert_if_promising(&mut self.search, &p) else {
            return;
        };
        let pos = self.search.problem.system.position(&p.state);
        self.nodes.insert(id, &pos);
        let key = self.key(&p.state, self.search.tree.cost(id));
        self.density.insert(key, id);
        if self.search.best == Some(id) {
            let mut removed = Vec::new();
            prune::by_bound(&mut self.search, |id, x, c| removed.push((id, *x, c)));
            for (id, x, c) in removed {
                let key = self.key(&x, c);
                self.density.remove(key, id);
                self.nodes.remove(id, &self.search.problem.system.position(&x));
            }
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> PlannerCore<NX, NU, S> for AoEst<NX, NU, S> {
    const KIND: PlannerKind = PlannerKind::AoEst;

    fn after_reroot(&mut self, _map: &[Option<NodeId>]) {
        self.rebuild_indices();
    }

    fn after_restart(&mut self) {
        self.rebuild_indices();
    }
}
