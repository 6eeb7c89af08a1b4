//! The anytime-planner contract shared by SST, AO-RRT and AO-EST.
use crate::problem::Problem;
use crate::tree::{NodeId, Tree};
use aura_model::{Control, State, System};
use std::time::Instant;

/// How long one call to [`AnytimePlanner::run`] may search: whichever limit comes first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    pub iterations: Option<u64>,
    pub deadline: Option<Instant>,
}

impl Budget {
    pub fn iterations(n: u64) -> Self {
        Budget { iterations: Some(n), deadline: None }
    }
    pub fn until(deadline: Instant) -> Self {
        Budget { iterations: None, deadline: Some(deadline) }
    }
    /// A deadline `s` seconds from now; none when that is past what a clock can hold
    /// (`--time 1e300` plans until stopped rather than panicking).
    pub fn seconds(s: f64) -> Self {
        Budget { iterations: None, deadline: instant_after(Instant::now(), s) }
    }
}

/// `start + seconds` (negative counts as 0), or `None` when that cannot be represented.
pub fn instant_after(start: Instant, seconds: f64) -> Option<Instant> {
    std::time::Duration::try_from_secs_f64(seconds.max(0.0)).ok().and_then(|d| start.checked_add(d))
}

/// What a call to [`AnytimePlanner::run`] achieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// The best solution improved (or the first one was found).
    Improved,
    /// A solution exists but did not improve.
    Unchanged,
    /// Still no solution.
    NoSolution,
}

/// A path through the tree from its root to a node in the goal region.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<const NX: usize, const NU: usize> {
    /// Node ids from the root to the goal node (valid until the tree next changes shape).
    pub nodes: Vec<NodeId>,
    /// States along the path, root first.
    pub states: Vec<State<NX>>,
    /// `controls[i]` drives `states[i]` to `states[i + 1]` in one control duration.
    pub controls: Vec<Control<NU>>,
    /// J: the sum of metric distances between consecutive states.
    pub cost: f64,
}

/// A record of the best cost improving.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Improvement {
    /// Iterations done (since construction or the last clear) when it happened.
    pub iteration: u64,
    pub at: Instant,
    pub cost: f64,
}

/// Which planner to build (the names used in config and on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    Sst,
    AoRrt,
    AoEst,
}

impl PlannerKind {
    pub const ALL: [PlannerKind; 3] = [PlannerKind::Sst, PlannerKind::AoRrt, PlannerKind::AoEst];

    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Sst => "sst",
            PlannerKind::AoRrt => "ao-rrt",
            PlannerKind::AoEst => "ao-est",
        }
    }
}

impl std::str::FromStr for PlannerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        PlannerKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown planner `{s}`: expected sst, ao-rrt or ao-est"))
    }
}

impl std::fmt::Display for PlannerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Settings every planner shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerSettings {
    pub seed: u64,
    /// Iterations proposed together. 1 is the textbook serial algorithm; larger batches
    /// select and propagate in parallel (rayon) against the tree as it was at the batch
    /// start, then insert in order, so results depend on the batch size but never on the
    /// thread count.
    pub batch: usize,
    /// Run proposal in parallel on rayon's pool (only meaningful with `batch > 1`).
    pub parallel: bool,
    /// AO-RRT / AO-EST: weight of the cost coordinate in state-cost space.
    pub cost_weight: f64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings { seed: 0, batch: 1, parallel: false, cost_weight: 1.0 }
    }
}

/// Why a re-root was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RerootError {
    #[error("node {0} is not in the tree")]
    UnknownNode(NodeId),
}

/// An anytime, re-rootable kinodynamic planner.
///
/// It always holds its best result so far; [`AnytimePlanner::run`] refines it within a
/// budget and may be called again and again, also after [`AnytimePlanner::reroot`], which
/// keeps the search going from the pruned tree.
pub trait AnytimePlanner<const NX: usize, const NU: usize, S: System<NX, NU>>: Send {
    fn kind(&self) -> PlannerKind;

    /// The problem being solved (its start is the current root's state).
    fn problem(&self) -> &Problem<NX, NU, S>;

    /// Searches until the budget is spent.
    fn run(&mut self, budget: Budget) -> Progress;

    /// Iterations done since construction or the last [`AnytimePlanner::clear`].
    fn iterations(&self) -> u64;

    /// The best solution, if any.
    fn best(&self) -> Option<Solution<NX, NU>>;

    /// Π: up to `k` best solutions ending at distinct goal nodes, cheapest first.
    fn solutions(&self, k: usize) -> Vec<Solution<NX, NU>>;

    /// The search tree.
    fn tree(&self) -> &Tree<NX, NU>;

    /// Every time the best cost improved, in order.
    fn improvements(&self) -> &[Improvement];

    /// How many witnesses the planner keeps (SST's sparse set), `None` for planners
    /// without them.
    fn witness_count(&self) -> Option<usize>;

    /// Makes `node` the root: deletes every node that is not its descendant, rebuilds the
    /// neighbour indices once, recomputes costs from the new root, and keeps the search
    /// state so that [`AnytimePlanner::run`] continues the same search.
    fn reroot(&mut self, node: NodeId) -> Result<(), RerootError>;

    /// Forgets the tree and every solution; the next run starts from `start`.
    fn restart(&mut self, start: State<NX>);

    /// Forgets everything and starts again from the problem's original start.
    fn clear(&mut self);

    /// Becomes what [`build`] would make for this problem from `start` to `goal` with
    /// `seed`, keeping the tree's and the indices' allocations (a new leg of a lap, a new
    /// search with a seed of its own): memory is taken once, not again for every search.
    fn reset(&mut self, start: State<NX>, goal: State<NX>, seed: u64);
}

/// Builds a boxed planner of the given kind.
pub fn build<const NX: usize, const NU: usize, S: System<NX, NU>>(
    kind: PlannerKind,
    problem: Problem<NX, NU, S>,
    settings: PlannerSettings,
) -> Box<dyn AnytimePlanner<NX, NU, S>> {
    match kind {
        PlannerKind::Sst => Box::new(crate::sst::Sst::new(problem, settings)),
        PlannerKind::AoRrt => Box::new(crate::ao_rrt::AoRrt::new(problem, settings)),
        PlannerKind::AoEst => Box::new(crate::ao_est::AoEst::new(problem, settings)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_budgets_have_no_deadline_instead_of_panicking() {
        for s in [1e300, f64::INFINITY, f64::MAX] {
            assert_eq!(Budget::seconds(s).deadline, None, "{s}");
        }
        let now = Instant::now();
        assert_eq!(instant_after(now, -3.0), Some(now));
        assert!(Budget::seconds(0.5).deadline.is_some());
    }
}
