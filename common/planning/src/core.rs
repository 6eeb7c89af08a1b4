//! The [`AnytimePlanner`] implementation every planner gets from its [`Expand`] step and
//! two index hooks, so that the contract (run, best, Π, re-root, restart, clear) is
//! written once.
use crate::planner::{AnytimePlanner, Budget, Improvement, PlannerKind, Progress, RerootError, Solution};
use crate::problem::Problem;
use crate::search::{self, Expand};
use crate::tree::{NodeId, Tree};
use aura_model::{State, System};

/// What a planner adds to the shared search: its kind and how its indices follow the tree.
pub trait PlannerCore<const NX: usize, const NU: usize, S: System<NX, NU>>: Expand<NX, NU, S> + Send {
    const KIND: PlannerKind;
    /// The tree was re-rooted and compacted (`map`: old slot → new id); rebuild indices once.
    fn after_reroot(&mut self, map: &[Option<NodeId>]);
    /// The tree was reset to a single root.
    fn after_restart(&mut self);
    /// How many witnesses the planner keeps, if it keeps any (SST).
    fn witness_count(&self) -> Option<usize> {
        None
    }
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>, P: PlannerCore<NX, NU, S>> AnytimePlanner<NX, NU, S> for P {
    fn kind(&self) -> PlannerKind {
        P::KIND
    }

    fn problem(&self) -> &Problem<NX, NU, S> {
        &self.search().problem
    }

    fn run(&mut self, budget: Budget) -> Progress {
        search::run(self, budget)
    }

    fn iterations(&self) -> u64 {
        self.search().iterations
    }

    fn best(&self) -> Option<Solution<NX, NU>> {
        self.search().best.map(|b| self.search().solution(b))
    }

    fn solutions(&self, k: usize) -> Vec<Solution<NX, NU>> {
        self.search().solutions(k)
    }

    fn tree(&self) -> &Tree<NX, NU> {
        &self.search().tree
    }

    fn improvements(&self) -> &[Improvement] {
        &self.search().improvements
    }

    fn witness_count(&self) -> Option<usize> {
        PlannerCore::witness_count(self)
    }

    fn reroot(&mut self, node: NodeId) -> Result<(), RerootError> {
        if !self.search().tree.contains(node) {
            return Err(RerootError::UnknownNode(node));
        }
        let s = self.search_mut();
        let sys = s.problem.system.clone();
        let map = s.tree.reroot(node, |a, b| sys.distance(a, b));
        s.remap(&map);
        self.after_reroot(&map);
        Ok(())
    }

    fn restart(&mut self, start: State<NX>) {
        self.search_mut().restart(start);
        self.after_restart();
    }

    fn clear(&mut self) {
        self.search_mut().clear();
        self.after_restart();
    }

    fn reset(&mut self, start: State<NX>, goal: State<NX>, seed: u64) {
        self.search_mut().reset(start, goal, seed);
        self.after_restart();
    }
}
