//! AO-EST: Hauser & Zhou's AO-X meta-algorithm over EST.
//!
//! EST grows the tree from nodes in sparsely covered regions: a node is chosen by picking
//! an occupied density cell uniformly and then a node in it, so thin regions are extended
//! as often as crowded ones. In AO-EST the density cells cover state-cost space (a
//! position cell × a cost bin), and the same bound as AO-RRT rejects and prunes nodes that
//! cannot beat the best solution ([`AoX`]). The goal bias selects the node nearest to the goal.
use crate::ao_x::{AoIndex, AoX};
use crate::grid::Grid;
use crate::planner::{PlannerKind, PlannerSettings};
use crate::probe::{Phase, Probe};
use crate::problem::Problem;
use crate::search::Search;
use crate::tree::NodeId;
use aura_model::rng::Rng;
use aura_model::{State, System};
use rand::Rng as _;
use std::collections::HashMap;

/// The AO-EST planner.
pub type AoEst<const NX: usize, const NU: usize, S> = AoX<NX, NU, S, EstIndex>;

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

/// AO-EST's indices: density cells for selection, positions for the goal bias.
#[derive(Debug, Clone)]
pub struct EstIndex {
    /// All nodes by position (for the goal-biased nearest node).
    nodes: Grid,
    density: Density,
    /// Width of a cost bin of the density cells.
    cost_bin: f64,
}

impl EstIndex {
    /// The density cell of a node at position `pos`.
    fn key(&self, pos: &[f64], cost: f64) -> CellKey {
        (self.nodes.cell_of(pos), (cost / self.cost_bin).floor().min(u32::MAX as f64) as u32)
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> AoIndex<NX, NU, S> for EstIndex {
    const KIND: PlannerKind = PlannerKind::AoEst;

    fn new(problem: &Problem<NX, NU, S>, settings: &PlannerSettings) -> Self {
        let cell = problem.sst.selection_radius / problem.system.position_weight();
        let nodes = Grid::new(problem.world.dims, &problem.world.min, &problem.world.max, cell);
        let cost_bin = problem.sst.selection_radius / settings.cost_weight.max(1e-9);
        EstIndex { nodes, density: Density::default(), cost_bin }
    }

    fn insert(&mut self, problem: &Problem<NX, NU, S>, id: NodeId, x: &State<NX>, cost: f64) {
        let pos = problem.system.position(x);
        self.nodes.insert(id, &pos);
        self.density.insert(self.key(&pos, cost), id);
    }

    fn remove(&mut self, problem: &Problem<NX, NU, S>, id: NodeId, x: &State<NX>, cost: f64) {
        let pos = problem.system.position(x);
        self.density.remove(self.key(&pos, cost), id);
        self.nodes.remove(id, &pos);
    }

    fn clear(&mut self) {
        self.nodes.clear();
        self.density.clear();
    }

    fn select<P: Probe>(&self, s: &Search<NX, NU, S>, rng: &mut Rng, probe: &P, mark: &mut P::Mark) -> Option<NodeId> {
        if rng.random::<f64>() < s.problem.goal_bias {
            probe.lap(Phase::Sample, mark);
            let (sys, tree, goal) = (&s.problem.system, &s.tree, &s.problem.goal);
            let nearest =
                self.nodes.nearest(&sys.position(goal), sys.position_weight(), |id| sys.distance(tree.state(id), goal));
            probe.lap(Phase::Nearest, mark);
            nearest.map(|(id, _)| id)
        } else {
            probe.lap(Phase::Sample, mark);
            let picked = self.density.pick(rng);
            probe.lap(Phase::Select, mark);
            picked
        }
    }
}
