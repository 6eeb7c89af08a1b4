//! Hauser & Zhou's AO-X meta-algorithm, written once: a node is added only while its cost
//! plus a cost-to-go bound can beat the best solution, and every improvement prunes the
//! nodes that no longer can. The underlying planner (RRT, EST) is only its parent choice
//! and the index that choice reads, an [`AoIndex`].
use crate::core::PlannerCore;
use crate::planner::{PlannerKind, PlannerSettings};
use crate::probe::{NoProbe, Phase, Probe, Reprobe};
use crate::problem::Problem;
use crate::prune;
use crate::search::{Expand, Proposal, Search};
use crate::tree::NodeId;
use aura_model::rng::Rng;
use aura_model::{State, System};

/// What an AO-X planner keeps of the tree to choose parents from, following every live node.
pub trait AoIndex<const NX: usize, const NU: usize, S: System<NX, NU>>: Send + Sync {
    const KIND: PlannerKind;
    /// An empty index for the problem.
    fn new(problem: &Problem<NX, NU, S>, settings: &PlannerSettings) -> Self;
    /// Indexes node `id` at `state` with `cost`.
    fn insert(&mut self, problem: &Problem<NX, NU, S>, id: NodeId, state: &State<NX>, cost: f64);
    /// Un-indexes node `id`, which was inserted with `state` and `cost` (the node may
    /// already be gone from the tree).
    fn remove(&mut self, problem: &Problem<NX, NU, S>, id: NodeId, state: &State<NX>, cost: f64);
    fn clear(&mut self);
    /// The node to extend next; `None` while the index is empty. `probe` is told of the
    /// sampling and the selection queries.
    fn select<P: Probe>(
        &self,
        search: &Search<NX, NU, S>,
        rng: &mut Rng,
        probe: &P,
        mark: &mut P::Mark,
    ) -> Option<NodeId>;
}

/// An AO-X planner over the index `I` (`P`: what watches its work, nothing unless profiling).
#[derive(Debug, Clone)]
pub struct AoX<const NX: usize, const NU: usize, S: System<NX, NU>, I: AoIndex<NX, NU, S>, P: Probe = NoProbe> {
    search: Search<NX, NU, S>,
    index: I,
    probe: P,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, I: AoIndex<NX, NU, S>> AoX<NX, NU, S, I> {
    pub fn new(problem: Problem<NX, NU, S>, settings: PlannerSettings) -> Self {
        let index = I::new(&problem, &settings);
        let mut p = AoX { search: Search::new(problem, settings), index, probe: NoProbe };
        p.rebuild_index();
        p
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, I: AoIndex<NX, NU, S> + Clone, P: Probe> Reprobe<NX, NU, S>
    for AoX<NX, NU, S, I, P>
{
    type With<Q: Probe> = AoX<NX, NU, S, I, Q>;
    fn with_probe<Q: Probe>(self, probe: Q) -> AoX<NX, NU, S, I, Q> {
        AoX { search: self.search, index: self.index, probe }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, I: AoIndex<NX, NU, S>, P: Probe> AoX<NX, NU, S, I, P> {
    /// Indexes every live node again, in id order (after the tree changed shape).
    fn rebuild_index(&mut self) {
        self.index.clear();
        let s = &self.search;
        for id in s.tree.ids() {
            self.index.insert(&s.problem, id, s.tree.state(id), s.tree.cost(id));
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, I: AoIndex<NX, NU, S>, P: Probe> Expand<NX, NU, S>
    for AoX<NX, NU, S, I, P>
{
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
        let parent = self.index.select(&self.search, rng, &self.probe, mark)?;
        self.search.extend(parent, rng, &self.probe, mark)
    }

    fn apply(&mut self, p: Proposal<NX, NU>) {
        let mut mark = self.probe.mark();
        let Some(id) = prune::insert_if_promising(&mut self.search, &p) else {
            self.probe.lap(Phase::Insert, &mut mark);
            return;
        };
        let s = &self.search;
        self.index.insert(&s.problem, id, &p.state, s.tree.cost(id));
        self.probe.lap(Phase::Insert, &mut mark);
        if self.search.best == Some(id) {
            let mut removed = Vec::new();
            prune::by_bound(&mut self.search, |id, x, c| removed.push((id, *x, c)));
            for (id, x, c) in removed {
                self.index.remove(&self.search.problem, id, &x, c);
            }
            self.probe.lap(Phase::Prune, &mut mark);
        }
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, I: AoIndex<NX, NU, S>, P: Probe> PlannerCore<NX, NU, S>
    for AoX<NX, NU, S, I, P>
{
    const KIND: PlannerKind = I::KIND;

    fn after_reroot(&mut self, _map: &[Option<NodeId>]) {
        self.rebuild_index();
    }

    fn after_restart(&mut self) {
        self.rebuild_index();
    }
}
