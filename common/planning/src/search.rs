//! What every planner shares: the tree, the goal nodes and best solution, the iteration
//! count, and the batched expansion driver (serial or parallel, deterministic either way).
use crate::planner::{Budget, Improvement, PlannerSettings, Progress, Solution};
use crate::probe::{Phase, Probe};
use crate::problem::Problem;
use crate::tree::{NodeId, Tree};
use aura_model::rng::{self, Rng};
use aura_model::{Control, State, System};
use rand::Rng as _;
use std::time::Instant;

/// The tree, its goal nodes and the best solution.
#[derive(Debug, Clone)]
pub struct Search<const NX: usize, const NU: usize, S: System<NX, NU>> {
    pub problem: Problem<NX, NU, S>,
    pub settings: PlannerSettings,
    pub tree: Tree<NX, NU>,
    pub iterations: u64,
    pub improvements: Vec<Improvement>,
    /// Live nodes inside the goal region.
    pub goal_nodes: Vec<NodeId>,
    /// The cheapest of `goal_nodes`.
    pub best: Option<NodeId>,
    /// The start state of the original problem (what `clear` returns to).
    original_start: State<NX>,
    /// The root is within the robot's radius of an obstacle (a restart from an observed
    /// state): edges are checked with [`Problem::propagate_valid_out`] until the next root.
    start_in_collision: bool,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Search<NX, NU, S> {
    pub fn new(problem: Problem<NX, NU, S>, settings: PlannerSettings) -> Self {
        let tree = Tree::new(problem.start);
        let original_start = problem.start;
        let start_in_collision = !problem.state_valid(&problem.start);
        let mut s = Search {
            problem,
            settings,
            tree,
            iterations: 0,
            improvements: Vec::new(),
            goal_nodes: Vec::new(),
            best: None,
            original_start,
            start_in_collision,
        };
        s.note_new_node(0);
        s
    }

    /// Back to a single root at `start`, no solutions, iteration count zero.
    pub fn restart(&mut self, start: State<NX>) {
        self.set_start(start);
        self.tree.reset(start);
        self.iterations = 0;
        self.improvements.clear();
        self.goal_nodes.clear();
        self.best = None;
        self.note_new_node(0);
    }

    pub fn clear(&mut self) {
        self.restart(self.original_start);
    }

    /// As a search newly built for the same problem from `start` to `goal` with `seed`,
    /// keeping every allocation.
    pub fn reset(&mut self, start: State<NX>, goal: State<NX>, seed: u64) {
        self.problem.goal = goal;
        self.settings.seed = seed;
        self.original_start = start;
        self.restart(start);
    }

    /// The best cost, infinite without a solution.
    pub fn best_cost(&self) -> f64 {
        self.best.map_or(f64::INFINITY, |b| self.tree.cost(b))
    }

    /// A random target: the goal state with probability `goal_bias`, else a uniform state.
    pub fn sample_target(&self, rng: &mut Rng) -> State<NX> {
        if rng.random::<f64>() < self.problem.goal_bias {
            self.problem.goal
        } else {
            let (lo, hi) = self.problem.bounds();
            self.problem.system.sample_state(rng, lo, hi)
        }
    }

    /// Holds a random control from `parent` for one control duration: the proposal, or
    /// `None` if the edge is invalid. `probe` is told of the sampling and of the edge.
    pub fn extend<P: Probe>(
        &self,
        parent: NodeId,
        rng: &mut Rng,
        probe: &P,
        mark: &mut P::Mark,
    ) -> Option<Proposal<NX, NU>> {
        let control = self.problem.system.sample_control(rng);
        let from = self.tree.state(parent);
        probe.lap(Phase::Sample, mark);
        probe.edge(from, &control);
        let state = if self.start_in_collision {
            self.problem.propagate_valid_out(from, &control)
        } else {
            self.problem.propagate_valid(from, &control)
        };
        probe.lap(Phase::Edge, mark);
        let state = state?;
        let parent_generation = self.tree.node(parent).generation;
        Some(Proposal { parent, parent_generation, state, control, hint: Hint::default() })
    }

    /// Edge cost: the metric distance between consecutive states.
    #[inline]
    pub fn edge_cost(&self, a: &State<NX>, b: &State<NX>) -> f64 {
        self.problem.system.distance(a, b)
    }

    /// Call after adding a node: records it if it reaches the goal. Returns whether the
    /// best solution improved.
    pub fn note_new_node(&mut self, id: NodeId) -> bool {
        if !self.problem.in_goal(self.tree.state(id)) {
            return false;
        }
        self.goal_nodes.push(id);
        if self.tree.cost(id) < self.best_cost() {
            self.best = Some(id);
            self.improvements.push(Improvement {
                iteration: self.iterations,
                at: Instant::now(),
                cost: self.tree.cost(id),
            });
            return true;
        }
        false
    }

    /// Call before a node is removed from the tree.
    pub fn forget_node(&mut self, id: NodeId) {
        if let Some(at) = self.goal_nodes.iter().position(|&g| g == id) {
            self.goal_nodes.remove(at);
            if self.best == Some(id) {
                self.best = self.cheapest_goal();
            }
        }
    }

    fn cheapest_goal(&self) -> Option<NodeId> {
        self.goal_nodes.iter().copied().min_by(|&a, &b| self.tree.cost(a).total_cmp(&self.tree.cost(b)))
    }

    /// After the tree was re-rooted: remaps goal nodes and picks the best again.
    pub fn remap(&mut self, map: &[Option<NodeId>]) {
        self.goal_nodes = self.goal_nodes.iter().filter_map(|&g| map[g as usize]).collect();
        self.best = self.cheapest_goal();
        self.set_start(*self.tree.state(self.tree.root()));
    }

    /// The problem's start, and with it whether the search checks edges out of collision.
    fn set_start(&mut self, start: State<NX>) {
        self.problem.start = start;
        self.start_in_collision = !self.problem.state_valid(&start);
    }

    /// The path from the root to `goal`.
    pub fn solution(&self, goal: NodeId) -> Solution<NX, NU> {
        let nodes = self.tree.path_to(goal);
        let states = nodes.iter().map(|&n| *self.tree.state(n)).collect();
        let controls: Vec<Control<NU>> = nodes[1..].iter().map(|&n| self.tree.node(n).control).collect();
        Solution { cost: self.tree.cost(goal), nodes, states, controls }
    }

    pub fn solutions(&self, k: usize) -> Vec<Solution<NX, NU>> {
        let mut goals = self.goal_nodes.clone();
        goals.sort_by(|&a, &b| self.tree.cost(a).total_cmp(&self.tree.cost(b)).then(a.cmp(&b)));
        goals.into_iter().take(k).map(|g| self.solution(g)).collect()
    }
}

/// A new edge proposed from the tree as it was at the start of a batch.
#[derive(Debug, Clone)]
pub struct Proposal<const NX: usize, const NU: usize> {
    pub parent: NodeId,
    pub parent_generation: u32,
    pub state: State<NX>,
    pub control: Control<NU>,
    /// Read-only work a planner did for its own `apply` while proposing in parallel
    /// (SST: the nearest witness among those that existed at the batch start).
    pub hint: Hint,
}

/// See [`Proposal::hint`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Hint {
    pub nearest: Option<u32>,
    /// How many items the planner's index held when the hint was computed.
    pub known: u32,
}

/// One planner's expansion step, split into a read-only proposal (selection, propagation,
/// validity: the expensive part, run in parallel) and an in-order application.
pub trait Expand<const NX: usize, const NU: usize, S: System<NX, NU>>: Sync + Send {
    /// What watches the planner's work ([`crate::probe::NoProbe`] unless profiling).
    type Probe: Probe;
    fn search(&self) -> &Search<NX, NU, S>;
    fn search_mut(&mut self) -> &mut Search<NX, NU, S>;
    fn probe(&self) -> &Self::Probe;
    /// Selects a node and propagates a random control from it; `None` if the edge is invalid.
    /// `mark`: the probe's mark, from the start of the iteration.
    fn propose(&self, rng: &mut Rng, mark: &mut <Self::Probe as Probe>::Mark) -> Option<Proposal<NX, NU>>;
    /// Inserts the proposal if the planner's acceptance rule allows it.
    fn apply(&mut self, p: Proposal<NX, NU>);
}

/// The random stream of one iteration: a function of the seed and the iteration index
/// only, so results never depend on thread count or scheduling.
#[inline]
pub(crate) fn iteration_rng(seed: u64, iteration: u64) -> Rng {
    rng::stream(seed, iteration)
}

/// Runs iterations in batches until the budget is spent.
pub(crate) fn run<const NX: usize, const NU: usize, S: System<NX, NU>, E: Expand<NX, NU, S>>(
    e: &mut E,
    budget: Budget,
) -> Progress {
    let before = e.search().best_cost();
    if e.search().settings.parallel && e.search().settings.batch > 1 {
        crate::crew::run(e, budget);
    } else {
        run_serial(e, budget);
    }
    let after = e.search().best_cost();
    if after < before {
        Progress::Improved
    } else if after.is_finite() {
        Progress::Unchanged
    } else {
        Progress::NoSolution
    }
}

/// How many iterations the next batch holds: at most `batch`, none once the budget is
/// spent (`done` iterations into it).
pub(crate) fn next_count(budget: &Budget, batch: u64, done: u64) -> u64 {
    if budget.deadline.is_some_and(|d| Instant::now() >= d) {
        return 0;
    }
    budget.iterations.map_or(batch, |limit| batch.min(limit.saturating_sub(done)))
}

/// Applies a batch proposed from iteration `base` on, in order.
pub(crate) fn apply_batch<const NX: usize, const NU: usize, S: System<NX, NU>, E: Expand<NX, NU, S>>(
    e: &mut E,
    base: u64,
    proposals: impl IntoIterator<Item = Option<Proposal<NX, NU>>>,
) {
    for (k, p) in proposals.into_iter().enumerate() {
        // Improvements are stamped with the iteration that produced them.
        e.search_mut().iterations = base + k as u64 + 1;
        if let Some(p) = p {
            e.apply(p);
        }
    }
}

/// Batches proposed on the calling thread (`batch = 1`: the textbook algorithm).
fn run_serial<const NX: usize, const NU: usize, S: System<NX, NU>, E: Expand<NX, NU, S>>(e: &mut E, budget: Budget) {
    let start = e.search().iterations;
    let (seed, batch) = (e.search().settings.seed, e.search().settings.batch.max(1) as u64);
    loop {
        let base = e.search().iterations;
        let n = next_count(&budget, batch, base - start);
        if n == 0 {
            return;
        }
        if n == 1 {
            let mut mark = e.probe().mark();
            let mut rng = iteration_rng(seed, base);
            e.probe().lap(Phase::Sample, &mut mark);
            let p = e.propose(&mut rng, &mut mark);
            apply_batch(e, base, [p]);
            continue;
        }
        let proposals: Vec<Option<Proposal<NX, NU>>> =
            (0..n).map(|k| e.propose(&mut iteration_rng(seed, base + k), &mut e.probe().mark())).collect();
        apply_batch(e, base, proposals);
    }
}
