//! SST, as published by Li, Littlefield & Bekris (IJRR 2016).
//!
//! Best-near selection among active nodes, Monte-Carlo propagation, a witness set of
//! radius δ_s whose representative is the cheapest node seen in its region. A replaced
//! representative becomes inactive and dead leaves are removed in a cascade (OMPL's
//! control::SST never deactivates, so its pruning never runs).
use crate::cells::Cells;
use crate::core::PlannerCore;
use crate::grid::Grid;
use crate::planner::{PlannerKind, PlannerSettings};
use crate::probe::{NoProbe, Phase, Probe, Reprobe};
use crate::problem::Problem;
use crate::search::{Expand, Hint, Proposal, Search};
use crate::state_index::StateIndex;
use crate::tree::{NodeId, Tree};
use aura_model::rng::Rng;
use aura_model::{State, System};
use rand::Rng as _;

/// Up to this many witnesses created earlier in a batch are scanned directly (a grid query
/// in the serial apply phase cost more: 1024 rather than 64 gave the double integrator 8%
/// more iterations per second with batches of 256).
const NEW_WITNESS_SCAN: usize = 1024;

/// A witness: a point of the state space and the cheapest node in its δ_s-ball.
#[derive(Debug, Clone)]
struct Witness<const NX: usize> {
    state: State<NX>,
    rep: Option<NodeId>,
}

/// The SST planner (`P`: what watches its work, nothing unless profiling).
#[derive(Debug, Clone)]
pub struct Sst<const NX: usize, const NU: usize, S: System<NX, NU>, P: Probe = NoProbe> {
    search: Search<NX, NU, S>,
    /// Active nodes (selection candidates) with their costs, bucketed by index point.
    active: StateIndex<NX>,
    /// Per tree slot: whether the node is active.
    is_active: Vec<bool>,
    witnesses: Vec<Witness<NX>>,
    /// Witnesses whose representative left the tree at a re-root: out of the grid, kept in
    /// `witnesses` (numbers stay put) until they outnumber the live ones.
    dead_witnesses: usize,
    /// Witness numbers with their states (inline: a query reads them all).
    witness_grid: Grid<(u32, State<NX>)>,
    probe: P,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Sst<NX, NU, S> {
    pub fn new(problem: Problem<NX, NU, S>, settings: PlannerSettings) -> Self {
        // Both indices bucket the system's index points (position and angle or velocity,
        // scaled so that Euclidean distances bound the metric): radii are metric radii.
        let sys = &problem.system;
        let (lo, hi) = sys.index_bounds(&problem.world.min, &problem.world.max);
        let cells = |cell: f64| {
            let dims = Cells::affordable_dims(sys.index_dims(), &lo, &hi, cell);
            Cells::new(dims, &lo, &hi, cell, sys.index_periodic())
        };
        let varies = std::array::from_fn(|i| hi[i] > lo[i]);
        let active = StateIndex::new(cells(problem.sst.selection_radius), sys.index_groups(), varies);
        let witness_grid = Grid::from_cells(cells(problem.sst.pruning_radius));
        let mut sst = Sst {
            search: Search::new(problem, settings),
            active,
            is_active: Vec::new(),
            witnesses: Vec::new(),
            dead_witnesses: 0,
            witness_grid,
            probe: NoProbe,
        };
        sst.reset_indices();
        sst
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, P: Probe> Reprobe<NX, NU, S> for Sst<NX, NU, S, P> {
    type With<Q: Probe> = Sst<NX, NU, S, Q>;
    fn with_probe<Q: Probe>(self, probe: Q) -> Sst<NX, NU, S, Q> {
        let Sst { search, active, is_active, witnesses, dead_witnesses, witness_grid, probe: _ } = self;
        Sst { search, active, is_active, witnesses, dead_witnesses, witness_grid, probe }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, P: Probe> Sst<NX, NU, S, P> {
    fn system(&self) -> &S {
        &self.search.problem.system
    }

    fn tree(&self) -> &Tree<NX, NU> {
        &self.search.tree
    }

    /// Fresh indices for a tree holding only its root, which becomes the first witness.
    fn reset_indices(&mut self) {
        self.active.clear();
        self.witness_grid.clear();
        self.witnesses.clear();
        self.dead_witnesses = 0;
        self.is_active.clear();
        let root = self.tree().root();
        let state = *self.tree().state(root);
        self.activate(root);
        self.add_witness(state, Some(root));
    }

    fn activate(&mut self, id: NodeId) {
        let p = self.system().index_point(self.tree().state(id));
        if self.is_active.len() <= id as usize {
            self.is_active.resize(id as usize + 1, false);
        }
        self.is_active[id as usize] = true;
        self.active.insert(id, &p, self.tree().cost(id), *self.tree().state(id));
    }

    fn deactivate(&mut self, id: NodeId) {
        let p = self.system().index_point(self.tree().state(id));
        self.is_active[id as usize] = false;
        self.active.remove(id, &p, self.tree().cost(id));
    }

    fn add_witness(&mut self, state: State<NX>, rep: Option<NodeId>) -> usize {
        let p = self.system().index_point(&state);
        let w = self.witnesses.len();
        self.witnesses.push(Witness { state, rep });
        self.witness_grid.insert((w as u32, state), &p);
        w
    }

    /// BestNear: the cheapest active node within δ_BN of `target`, else the nearest one.
    fn best_near(&self, target: &State<NX>, mark: &mut P::Mark) -> NodeId {
        let sys = self.system();
        let radius = self.search.problem.sst.selection_radius;
        let p = sys.index_point(target);
        let distance = |s: &State<NX>| sys.distance(s, target);
        let found = self.active.best_near(&p, radius, |s| distance(s) <= radius);
        self.probe.lap(Phase::Select, mark);
        match found {
            Some((id, _)) => id,
            None => {
                let id = self.nearest_active(target);
                self.probe.lap(Phase::Nearest, mark);
                id
            }
        }
    }

    /// The active node nearest to `target`.
    fn nearest_active(&self, target: &State<NX>) -> NodeId {
        let sys = self.system();
        let p = sys.index_point(target);
        self.active.nearest(&p, 1.0, |s| sys.distance(s, target)).expect("the root is always active").0
    }

    /// The witness nearest to `x` within δ_s among those numbered `from` and up.
    fn near_witness(&self, x: &State<NX>, from: usize) -> Option<(usize, f64)> {
        let sys = self.system();
        let radius = self.search.problem.sst.pruning_radius;
        let mut best: Option<(usize, f64)> = None;
        self.witness_grid.for_each_near(&sys.index_point(x), radius, |(w, state)| {
            let w = w as usize;
            if w < from {
                return;
            }
            let d = sys.distance(&state, x);
            if d <= radius && best.is_none_or(|(bw, bd)| d < bd || (d == bd && w < bw)) {
                best = Some((w, d));
            }
        });
        best
    }

    /// The nearest witness within δ_s now, given the one found when the proposal was made
    /// (`hint`, among the first `known` witnesses): only newer witnesses need a look.
    fn near_witness_now(&self, x: &State<NX>, hint: Option<u32>, known: usize) -> Option<usize> {
        let old = hint.map(|w| (w as usize, self.system().distance(&self.witnesses[w as usize].state, x)));
        let new = match self.witnesses.len() - known {
            0 => None,
            // Few witnesses are new in this batch: a scan of them beats a grid query.
            n if n <= NEW_WITNESS_SCAN => {
                let sys = self.system();
                let radius = self.search.problem.sst.pruning_radius;
                (known..self.witnesses.len())
                    .map(|w| (w, sys.distance(&self.witnesses[w].state, x)))
                    .filter(|&(_, d)| d <= radius)
                    .fold(None, |best: Option<(usize, f64)>, (w, d)| match best {
                        Some((_, bd)) if bd <= d => best,
                        _ => Some((w, d)),
                    })
            }
            _ => self.near_witness(x, known),
        };
        match (old, new) {
            (Some(o), Some(n)) => Some(if n.1 < o.1 { n.0 } else { o.0 }),
            (o, n) => o.or(n).map(|(w, _)| w),
        }
    }

    /// Removes inactive leaves upwards from `id`, never the root or the best goal node.
    fn prune_dead_branch(&mut self, mut id: NodeId) {
        loop {
            let n = self.tree().node(id);
            let removable = n.alive
                && n.children.is_empty()
                && n.parent.is_some()
                && !self.is_active[id as usize]
                && self.search.best != Some(id);
            if !removable {
                return;
            }
            self.search.forget_node(id);
            id = self.search.tree.remove_leaf(id);
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, P: Probe> Expand<NX, NU, S> for Sst<NX, NU, S, P> {
    type Probe = P;

    fn search(&self) -> &Search<NX, NU, S> {
        &self.search
    }

    fn search_mut(&mut self) -> &mut Search<NX, NU, S> {
        &mut self.search
    }

    fn probe(&self) -> &P {
        &self.probe
    }

    fn propose(&self, rng: &mut Rng, mark: &mut P::Mark) -> Option<Proposal<NX, NU>> {
        let target = self.search.sample_target(rng);
        self.probe.lap(Phase::Sample, mark);
        let goal = &self.search.problem.goal;
        // Half the goal-biased samples extend the active node nearest the goal, as AO-RRT
        // and AO-EST do, rather than the cheapest one within δ_BN of it: BestNear alone
        // keeps extending a node up to δ_BN away, which rarely lands in a small goal region
        // (di_boxes: median first solution over 16 seeds ≈ 70 000 iterations, 8 000 with
        // this). The other samples, 1 − goal_bias/2 of all, keep SST's selection and its
        // guarantees.
        let parent = if target == *goal && rng.random::<bool>() {
            let id = self.nearest_active(goal);
            self.probe.lap(Phase::Nearest, mark);
            id
        } else {
            self.best_near(&target, mark)
        };
        let mut p = self.search.extend(parent, rng, &self.probe, mark)?;
        p.hint =
            Hint { nearest: self.near_witness(&p.state, 0).map(|(w, _)| w as u32), known: self.witnesses.len() as u32 };
        self.probe.lap(Phase::Witness, mark);
        Some(p)
    }

    fn apply(&mut self, p: Proposal<NX, NU>) {
        let mut mark = self.probe.mark();
        if !self.tree().is_current(p.parent, p.parent_generation) {
            self.probe.lap(Phase::Insert, &mut mark);
            return; // its parent was pruned earlier in this batch
        }
        let edge = self.search.edge_cost(self.tree().state(p.parent), &p.state);
        let cost = self.tree().cost(p.parent) + edge;
        // IsNodeLocallyBest: a new witness region, or cheaper than its representative.
        let w = match self.near_witness_now(&p.state, p.hint.nearest, p.hint.known as usize) {
            Some(w) => w,
            None => self.add_witness(p.state, None),
        };
        let old = self.witnesses[w].rep;
        if old.is_some_and(|r| cost >= self.tree().cost(r)) {
            self.probe.lap(Phase::Witness, &mut mark);
            return;
        }
        self.probe.lap(Phase::Witness, &mut mark);
        let id = self.search.tree.add(p.parent, p.state, p.control, edge);
        self.activate(id);
        self.witnesses[w].rep = Some(id);
        let previous_best = self.search.best;
        self.search.note_new_node(id);
        self.probe.lap(Phase::Insert, &mut mark);
        if let Some(r) = old {
            self.deactivate(r);
            self.probe.lap(Phase::Insert, &mut mark);
            self.prune_dead_branch(r);
        }
        // A superseded best goal node was protected from pruning; release it.
        if let Some(b) = previous_best.filter(|&b| self.search.best != Some(b)) {
            if self.tree().contains(b) && !self.is_active[b as usize] {
                self.prune_dead_branch(b);
            }
        }
        self.probe.lap(Phase::Prune, &mut mark);
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, P: Probe> PlannerCore<NX, NU, S> for Sst<NX, NU, S, P> {
    const KIND: PlannerKind = PlannerKind::Sst;

    fn after_reroot(&mut self, map: &[Option<NodeId>]) {
        // The active index is renumbered in place: its surviving nodes stay active.
        self.is_active = vec![false; self.tree().slots()];
        let tree = &self.search.tree;
        let is_active = &mut self.is_active;
        self.active.remap(|old| {
            let new = map[old as usize]?;
            is_active[new as usize] = true;
            Some((new, tree.cost(new)))
        });
        // The new root is always a selection candidate.
        let root = tree.root();
        if !self.is_active[root as usize] {
            self.activate(root);
        }
        let sys = &self.search.problem.system;
        // A witness whose representative left the tree goes too, so that the set stays
        // bounded by the live tree over a session of re-roots (each live witness has its own
        // representative, an active node). Dropping it changes no acceptance: a witness
        // without a representative admits any node in its ball, as a new witness would.
        // It leaves the grid now; the list is compacted once the dead outnumber the live,
        // so a re-root costs what it drops, not the whole set.
        let mut dropped = Vec::new();
        for (w, witness) in self.witnesses.iter_mut().enumerate() {
            if let Some(r) = witness.rep {
                witness.rep = map[r as usize];
                if witness.rep.is_none() {
                    dropped.push(w);
                }
            }
        }
        for &w in &dropped {
            let state = self.witnesses[w].state;
            self.witness_grid.remove_where(&sys.index_point(&state), |&(x, _)| x as usize == w);
        }
        self.dead_witnesses += dropped.len();
        if self.dead_witnesses > self.witnesses.len() - self.dead_witnesses {
            self.witnesses.retain(|w| w.rep.is_some());
            self.dead_witnesses = 0;
            self.witness_grid.clear();
            for (w, witness) in self.witnesses.iter().enumerate() {
                self.witness_grid.insert((w as u32, witness.state), &sys.index_point(&witness.state));
            }
        }
    }

    fn witness_count(&self) -> Option<usize> {
        Some(self.witnesses.len() - self.dead_witnesses)
    }

    fn after_restart(&mut self) {
        self.reset_indices();
    }
}

#[cfg(test)]
mod tests {
    use crate::planner::{build, Budget, PlannerKind, PlannerSettings};
    use crate::problem::Problem;
    use aura_model::{Scene, System, SystemVisitor};
    use rand::Rng;

    /// A replanning session: every cycle re-roots at a child of the root (the next node of
    /// the best plan when there is one) and searches on. The witness set must follow the
    /// live tree, not every iteration ever made.
    struct Session;
    impl SystemVisitor for Session {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            let settings = PlannerSettings { seed: 5, ..PlannerSettings::default() };
            let mut p = build(PlannerKind::Sst, Problem::from_scene(sys, scene), settings);
            p.run(Budget::iterations(5_000));
            let mut rng = aura_model::rng::stream(5, 1);
            let mut most = 0f64;
            for _ in 0..300 {
                let tree = p.tree();
                let next = match p.best() {
                    Some(best) if best.nodes.len() > 2 => Some(best.nodes[1]),
                    _ => {
                        let children: Vec<_> = tree.children(tree.root()).map(|(c, _, _)| c).collect();
                        (!children.is_empty()).then(|| children[rng.random_range(0..children.len())])
                    }
                };
                if let Some(next) = next {
                    p.reroot(next).unwrap();
                    let (w, n) = (p.witness_count().unwrap(), p.tree().len());
                    assert!(w <= n, "{w} witnesses for a tree of {n} nodes after a re-root");
                }
                p.run(Budget::iterations(300));
                most = most.max(p.witness_count().unwrap() as f64 / p.tree().len() as f64);
            }
            // Between re-roots new witnesses come with new nodes: still within 3×.
            assert!(most <= 3.0, "witnesses reached {most:.2}× the tree");
        }
    }

    #[test]
    fn witnesses_stay_bounded_by_the_live_tree_over_reroots() {
        for name in ["car_two_routes", "di_boxes"] {
            let path =
                std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenes/{name}.toml"));
            Scene::load(path).unwrap().visit(Session);
        }
    }
}
