//! The replanner: holds the anytime planner and its tree. Each cycle it re-roots at the
//! target x_next (deleting every non-descendant), continues the same search for the
//! cycle's budget and publishes the plan set; a restart target (offline phase, restart
//! plan) plans afresh from the given state. A replanner that lost its tree (a restarted
//! process) plans afresh from the target root with the offline budget.
use crate::convert::{from_bus, to_bus};
use crate::error::Result;
use crate::node::Step;
use crate::plans::{self, Plan};
use crate::scenario::{ClockMode, Scenario};
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use aura_model::{Scene, State, System};
use aura_optimise::Child;
use aura_planning::{build, AnytimePlanner, Budget, NodeId, PlannerSettings, Problem, Progress};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The longest slice of planning between two looks at the cancel flag.
const SLICE: Duration = Duration::from_millis(20);
/// The most iterations in one slice (a slice ends at whichever comes first).
const SLICE_ITERATIONS: u64 = 256;

/// Runs `planner` for `budget` in slices of at most [`SLICE`] and [`SLICE_ITERATIONS`],
/// stopping early once `cancel` is raised or the tree holds `max_nodes` nodes (checked
/// between slices: at most one slice's iterations over). Iterations carry on from slice to
/// slice, so the tree is the one a single call with `budget` would grow.
pub fn run_cancellable<const NX: usize, const NU: usize, S: System<NX, NU>>(
    planner: &mut dyn AnytimePlanner<NX, NU, S>,
    budget: Budget,
    max_nodes: usize,
    cancel: &AtomicBool,
) -> Progress {
    let start = planner.iterations();
    let mut progress = Progress::NoSolution;
    loop {
        let done = planner.iterations() - start;
        let left = budget.iterations.map(|n| n.saturating_sub(done));
        let now = Instant::now();
        if left == Some(0)
            || budget.deadline.is_some_and(|d| now >= d)
            || cancel.load(Ordering::Relaxed)
            || planner.tree().len() >= max_nodes
        {
            return progress;
        }
        let slice_end = now + SLICE;
        // An iteration budget (lockstep) is sliced by count alone, and no slice outgrows the
        // node cap by more than an iteration: where the search stops must not depend on the
        // machine's speed.
        let room = max_nodes.saturating_sub(planner.tree().len()) as u64;
        let slice = Budget {
            iterations: Some(left.unwrap_or(SLICE_ITERATIONS).min(SLICE_ITERATIONS).min(room.max(1))),
            deadline: match (budget.iterations, budget.deadline) {
                (_, Some(d)) => Some(d.min(slice_end)),
                (Some(_), None) => None,
                (None, None) => Some(slice_end),
            },
        };
        progress = match (progress, planner.run(slice)) {
            (Progress::Improved, _) | (_, Progress::Improved) => Progress::Improved,
            (_, p) => p,
        };
    }
}

/// How deep below the root a re-root target may lie: a child of the root, or deeper when
/// the replanner fell behind (a late plan set: the synchroniser followed π* on).
const TARGET_DEPTH: usize = 3;

/// The Instant of a CLOCK_MONOTONIC stamp (Instant is CLOCK_MONOTONIC on Linux).
pub fn instant_of(stamp_ns: u64) -> Instant {
    let (now, instant) = (monotonic_ns(), Instant::now());
    let shifted = if stamp_ns >= now {
        instant.checked_add(Duration::from_nanos(stamp_ns - now))
    } else {
        instant.checked_sub(Duration::from_nanos(now - stamp_ns))
    };
    // Beyond what an Instant holds: the far future stays far (a year), the far past is now.
    shifted.unwrap_or_else(|| match stamp_ns >= now {
        true => instant + Duration::from_secs(365 * 86_400),
        false => instant,
    })
}

/// The planner's solutions with the children of each one's next state.
pub fn plan_set<const NX: usize, const NU: usize, S: System<NX, NU>>(
    planner: &dyn AnytimePlanner<NX, NU, S>,
    k: usize,
) -> Vec<Plan<NX, NU>> {
    let tree = planner.tree();
    let key = |id: NodeId| tree.node(id).key;
    planner
        .solutions(k)
        .into_iter()
        .map(|s| {
            let children: Vec<_> = match s.nodes.get(1) {
                Some(&n) => tree.children(n).collect(),
                None => Vec::new(),
            };
            Plan {
                states: s.states,
                controls: s.controls,
                cost: s.cost,
                next_children: children.iter().map(|(_, st, u)| Child { state: **st, control: **u }).collect(),
                nodes: s.nodes.iter().map(|&id| key(id)).collect(),
                next_child_nodes: children.iter().map(|(id, _, _)| key(*id)).collect(),
            }
        })
        .collect()
}

/// The replanner process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    service::run_for_scene::<Job>(ctx)
}

struct Job;

/// Budget of one planning call: iterations in lockstep, the target's deadline in realtime,
/// but never further away than [`longest_budget_ns`].
fn budget(scenario: &Scenario, iterations: u64, deadline_ns: u64, seconds: f64) -> Budget {
    match scenario.file.clock {
        ClockMode::Lockstep => Budget::iterations(iterations.max(1)),
        ClockMode::Realtime if deadline_ns > 0 => {
            let latest = deadline_after(monotonic_ns(), longest_budget_ns(scenario));
            Budget::until(instant_of(deadline_ns.min(latest)))
        }
        ClockMode::Realtime => Budget::seconds(seconds * scenario.file.time_scale),
    }
}

/// The longest wall time the synchroniser ever gives a realtime target (the offline plan, a
/// restart plan, one cycle's share). Its deadlines are `now + budget`, so capping at this
/// from receipt never shortens one; a deadline further ahead (the validators allow up to
/// `MAX_SPAN_NS`) would take the replanner out of the run until its tree is full.
fn longest_budget_ns(scenario: &Scenario) -> u64 {
    let f = &scenario.file;
    scaled_ns(f.offline.seconds.max(f.replan.restart_seconds).max(f.dt * f.replan.fraction), f.time_scale)
}

/// The replanner's work without any bus: one target in, one plan set out.
pub struct ReplannerCore<const NX: usize, const NU: usize, S: System<NX, NU>> {
    pub planner: Box<dyn AnytimePlanner<NX, NU, S>>,
    scenario: Scenario,
    /// A fresh process has no tree: its first re-root target cannot be honoured.
    has_tree: bool,
    /// Restart searches begun afresh because the tree was full: each takes its own seed
    /// (a restart resets the iteration count, and with it the random stream).
    fresh_at_cap: u64,
    /// This process's part of every epoch it publishes (its pid, high bits): a restarted
    /// replanner's trees are never taken for its predecessor's.
    epoch_base: u64,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> std::fmt::Debug for ReplannerCore<NX, NU, S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplannerCore").field("has_tree", &self.has_tree).finish_non_exhaustive()
    }
}

/// A plan set as it goes on the bus (header without its bus header, records).
#[derive(Debug, Clone)]
pub struct PlanAnswer {
    pub plans: u32,
    pub fresh: u32,
    pub root: Vector,
    pub iterations: u64,
    pub tree_nodes: u64,
    /// The tree the entries' node keys belong to, and its root's key.
    pub epoch: u64,
    pub root_node: u64,
    pub entries: Vec<PlanEntry>,
    /// The budget and its unit, for the work report.
    pub budget: u64,
    pub unit: u32,
    /// How the tree was obtained (`REPLAN_*`), and the time to do so vs. the search's.
    pub replan: u32,
    pub reroot_ns: u64,
    pub search_ns: u64,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> ReplannerCore<NX, NU, S> {
    pub fn new(system: &S, scenario: &Scenario) -> Self {
        let f = &scenario.file;
        let settings = PlannerSettings { seed: f.seed, ..PlannerSettings::default() };
        ReplannerCore {
            planner: build(
                f.planner,
                Problem::from_scene(system, &scenario.scene).with_stop_margin(f.replan.stop_margin),
                settings,
            ),
            scenario: scenario.clone(),
            has_tree: false,
            fresh_at_cap: 0,
            epoch_base: u64::from(std::process::id()) << 32,
        }
    }

    /// The epoch of the current tree as published: this process and the tree's resets.
    pub fn epoch(&self) -> u64 {
        published_epoch(self.epoch_base, self.planner.tree())
    }

    /// Why a target cannot be answered, if it cannot: a re-root must name a node of the
    /// current tree by its epoch and key (a stale epoch or an unknown key is refused, like
    /// any bad message). A replanner without a tree (a restarted process) plans afresh
    /// from the target's root instead.
    pub fn refusal(&self, t: &TargetHeader) -> Option<String> {
        if t.kind != TARGET_REROOT || !self.has_tree {
            return None;
        }
        let epoch = self.epoch();
        if t.epoch != epoch {
            return Some(format!("re-root at a node of tree epoch {:#x}; this tree is epoch {epoch:#x}", t.epoch));
        }
        let tree = self.planner.tree();
        let Some(id) = tree.find_key(t.node, TARGET_DEPTH) else {
            return Some(format!(
                "re-root at node {}: not within {TARGET_DEPTH} levels below the root of this tree",
                t.node
            ));
        };
        let root = from_bus::<NX>(&t.root);
        if t.root.dim as usize != NX || tree.state(id) != &root {
            return Some(format!("re-root at node {}: the target's root state is not that node's", t.node));
        }
        None
    }

    /// A new search from `start` to `goal` with `seed`, with no tree yet. The planner is
    /// reset in place rather than built anew: its indices (tens of MB of grid on the
    /// shipped scenes) are allocated once, and no second planner ever stands beside it.
    fn new_search(&mut self, start: State<NX>, goal: State<NX>, seed: u64) {
        self.planner.reset(start, goal, seed);
        self.has_tree = false;
    }

    /// The answer to a refused target: no plans, the tree as it is.
    pub fn empty_answer(&self, t: &TargetHeader) -> PlanAnswer {
        let tree = self.planner.tree();
        PlanAnswer {
            plans: 0,
            fresh: 0,
            root: t.root,
            iterations: 0,
            tree_nodes: tree.len() as u64,
            epoch: self.epoch(),
            root_node: tree.node(tree.root()).key,
            entries: Vec::new(),
            budget: 0,
            unit: UNIT_ITERATIONS,
            replan: REPLAN_NONE,
            reroot_ns: 0,
            search_ns: 0,
        }
    }

    /// Re-roots (or restarts), plans for the target's budget and returns the plan set.
    pub fn answer(&mut self, t: &TargetHeader) -> Result<PlanAnswer> {
        self.answer_cancellable(t, &AtomicBool::new(false))
    }

    /// As [`ReplannerCore::answer`]; planning ends early once `cancel` is raised.
    pub fn answer_cancellable(&mut self, t: &TargetHeader, cancel: &AtomicBool) -> Result<PlanAnswer> {
        let root = from_bus::<NX>(&t.root);
        let (seed, max_nodes) = (self.scenario.file.seed, self.scenario.file.replan.max_nodes);
        let max_nodes = usize::try_from(max_nodes).unwrap_or(usize::MAX);
        if t.goal.dim as usize == NX {
            let goal = from_bus::<NX>(&t.goal);
            if goal != self.planner.problem().goal {
                // A new leg of a run of several laps: a new problem, so a new tree.
                tracing::info!(goal = ?goal.as_slice(), "new goal: a new search");
                self.new_search(root, goal, seed);
            }
        }
        if t.kind == TARGET_RESTART && self.has_tree && self.planner.tree().len() >= max_nodes {
            // A full tree cannot grow: continuing it would plan nothing, and a plain restart
            // would replay the same stream. A new search with a seed of its own.
            self.fresh_at_cap += 1;
            tracing::warn!(nodes = self.planner.tree().len(), "a restart with a full tree: a new search");
            let seed = seed.wrapping_add(self.fresh_at_cap.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let goal = self.planner.problem().goal;
            self.new_search(root, goal, seed);
        }
        let f = &self.scenario.file;
        let planner = &mut self.planner;
        let mut fresh = 0;
        let reroot_start = monotonic_ns();
        // A restart from the root it already has (a hold that found nothing yet: the
        // target names this tree's root) continues that search rather than repeating it.
        let epoch = published_epoch(self.epoch_base, planner.tree());
        let tree = planner.tree();
        let named = self.has_tree && t.epoch == epoch && t.node != NODE_NONE;
        let same_root = named && t.kind == TARGET_RESTART && tree.node(tree.root()).key == t.node;
        let found = if (t.kind == TARGET_REROOT && named) || same_root {
            tree.find_key(t.node, TARGET_DEPTH).filter(|&id| tree.state(id) == &root)
        } else {
            None
        };
        let seconds = if t.kind == TARGET_RESTART { f.replan.restart_seconds } else { f.dt * f.replan.fraction };
        let (b, replan) = match found {
            Some(id) => {
                planner.reroot(id).map_err(|e| crate::error::other(format!("re-root: {e}")))?;
                let replan = if t.kind == TARGET_RESTART { REPLAN_CONTINUE } else { REPLAN_REROOT };
                (budget(&self.scenario, t.planner_iterations, t.deadline_ns, seconds), replan)
            }
            None if t.kind == TARGET_RESTART => {
                planner.restart(root);
                (budget(&self.scenario, t.planner_iterations, t.deadline_ns, f.replan.restart_seconds), REPLAN_RESTART)
            }
            None => {
                tracing::warn!("the target root is not in this tree: planning afresh from it");
                fresh = 1;
                planner.restart(root);
                // Lockstep: as long as the offline plan, to find a solution at all. Realtime:
                // a restarted replanner rejoins the current cycle with that cycle's budget.
                (budget(&self.scenario, f.offline.iterations, t.deadline_ns, f.offline.seconds), REPLAN_FRESH)
            }
        };
        // Counted after a restart, which resets the planner's iteration count.
        let before = planner.iterations();
        let start = monotonic_ns();
        let reroot_ns = start - reroot_start;
        let progress = run_cancellable(planner.as_mut(), b, max_nodes, cancel);
        let search_ns = monotonic_ns().saturating_sub(start);
        if planner.tree().len() >= max_nodes {
            tracing::warn!(nodes = planner.tree().len(), "the tree is at replan.max_nodes: planning paused");
        }
        self.has_tree = true;
        let set = plan_set(planner.as_ref(), f.replan.plans);
        let (n, entries) = plans::encode(&set, f.limits.max_path, f.limits.max_children);
        let done = planner.iterations() - before;
        let (budget_n, unit) = match b.iterations {
            Some(i) => (i, UNIT_ITERATIONS),
            None => (monotonic_ns().saturating_sub(start), UNIT_NANOSECONDS),
        };
        tracing::info!(
            ?progress,
            plans = n,
            iterations = done,
            reroot_us = reroot_ns / 1000,
            search_us = search_ns / 1000,
            nodes = planner.tree().len(),
            best = set.first().map(|p| p.cost),
            "plan set ready"
        );
        Ok(PlanAnswer {
            plans: n,
            fresh,
            root: to_bus(&root),
            iterations: done,
            tree_nodes: planner.tree().len() as u64,
            epoch: published_epoch(self.epoch_base, planner.tree()),
            root_node: planner.tree().node(planner.tree().root()).key,
            entries,
            budget: budget_n,
            unit,
            replan,
            reroot_ns,
            search_ns,
        })
    }

    /// The tree's edges in workspace coordinates (for the run's picture).
    pub fn tree_segments(&self) -> Vec<TreeSegment> {
        let tree = self.planner.tree();
        let system = &self.planner.problem().system;
        tree.ids()
            .filter_map(|id| {
                let n = tree.node(id);
                n.parent.map(|p| TreeSegment { from: system.position(tree.state(p)), to: system.position(&n.state) })
            })
            .collect()
    }
}

impl service::SystemBody for Job {
    fn run<const NX: usize, const NU: usize, S: System<NX, NU>>(ctx: Ctx, system: &S, _scene: &Scene) -> Result<Exit> {
        let f = &ctx.scenario.file;
        // The heap's end once reserved; `None` again after the one warning that it outgrew.
        let mut reserve = reserve_heap(f.replan.reserve_mib);
        let mut core = ReplannerCore::<NX, NU, S>::new(system, &ctx.scenario);
        let targets = ctx.bus.slice_inbox::<TargetHeader, Edge>(&names::TARGET)?;
        let out = ctx.bus.slice_outbox::<PlanSetHeader, PlanEntry>(
            &names::PLAN_SET,
            plans::slice_len(f.replan.plans, f.limits.max_path, f.limits.max_children),
        )?;
        let tree_out = ctx.bus.slice_outbox::<TreeHeader, TreeSegment>(&names::TREE, f.limits.max_tree_edges)?;
        let realtime = f.clock == ClockMode::Realtime;
        let ctx = &ctx;
        let exit = ctx.serve(&[targets.listener()], || {
            while let Some(sample) = targets.receive()? {
                let received = monotonic_ns();
                let t = *sample.user_header();
                let admitted = ctx.admit_slice("a target", &t.header, &[Module::Synchroniser], &t, sample.payload());
                drop(sample);
                if !admitted {
                    continue;
                }
                if t.only != 0 && t.only != Module::Replanner as u32 {
                    continue;
                }
                let cycle = t.header.cycle;
                let _span = tracing::info_span!("cycle", module = "replanner", cycle).entered();
                ctx.report_hop(cycle, HOP_TARGET, t.header.stamp_ns, received);
                if t.kind == TARGET_FINISH {
                    let segments = core.tree_segments();
                    let header = TreeHeader {
                        header: ctx.bus.header(cycle),
                        nodes: core.planner.tree().len() as u64,
                        truncated: (segments.len() > tree_out.max_len()) as u32,
                        _pad: 0,
                    };
                    let sent = tree_out.send(header, &segments)?;
                    tracing::info!(edges = sent, "final tree sent");
                    continue;
                }
                if let Some(why) = core.refusal(&t) {
                    ctx.refuse("a target", &t.header, &why);
                    // Lockstep waits for this cycle's plan set: an empty one makes the
                    // synchroniser ask for a restart plan instead of standing still. Realtime
                    // does not wait: silence is the late replanner's fallback (π* followed on).
                    if !realtime {
                        let a = core.empty_answer(&t);
                        out.send(plan_set_header(ctx.bus.header(cycle), &a, received, received), &a.entries)?;
                    }
                    continue;
                }
                if realtime && t.deadline_ns > 0 && received >= t.deadline_ns {
                    // A target resent to a restarted replanner after its cycle ended: the
                    // synchroniser has moved on, an answer would only be late.
                    tracing::warn!(cycle, "the target's deadline has passed: not answered");
                    continue;
                }
                let start = monotonic_ns();
                let a = match ctx.work(cycle, |cancel| core.answer_cancellable(&t, cancel))? {
                    Ok(a) => a?,
                    Err(exit) => return Ok(Step::exit(exit)),
                };
                out.send(plan_set_header(ctx.bus.header(cycle), &a, received, start), &a.entries)?;
                ctx.report(Report {
                    header: ctx.bus.header(cycle),
                    unit: a.unit,
                    what: WHAT_WORK,
                    start_ns: start,
                    end_ns: monotonic_ns(),
                    budget: a.budget,
                    done: a.iterations,
                    flags: 0,
                    replan: a.replan,
                    reroot_ns: a.reroot_ns,
                    search_ns: a.search_ns,
                    tree_nodes: a.tree_nodes,
                });
                tracing::info!(plans = a.plans, "plan set sent");
                if let Some(reserved) = reserve {
                    let end = crate::heap::heap_end().unwrap_or(0);
                    if end > reserved {
                        reserve = None;
                        tracing::warn!(
                            past_reserve_mib = (end - reserved) >> 20,
                            reserve_mib = f.replan.reserve_mib,
                            tree_nodes = a.tree_nodes,
                            "the heap outgrew replan.reserve_mib: resident memory grows from here; raise it"
                        );
                    }
                }
            }
            Ok(Step::idle(0))
        });
        // A big tree and its indices are millions of small allocations: freeing them takes
        // longer than the 100 ms a stop may take, and the process ends now anyway. (The
        // ports, which own files of the bus, are dropped as usual.)
        std::mem::forget(core);
        exit
    }
}

/// A tree's epoch as published: the process's part (high bits) and the tree's resets.
fn published_epoch<const NX: usize, const NU: usize>(base: u64, tree: &aura_planning::Tree<NX, NU>) -> u64 {
    base | (tree.epoch() & 0xFFFF_FFFF)
}

/// The header of the plan set `a` answers with.
fn plan_set_header(header: Header, a: &PlanAnswer, received: u64, start: u64) -> PlanSetHeader {
    PlanSetHeader {
        header,
        plans: a.plans,
        fresh: a.fresh,
        root: a.root,
        iterations: a.iterations,
        tree_nodes: a.tree_nodes,
        target_received_ns: received,
        work_start_ns: start,
        epoch: a.epoch,
        root_node: a.root_node,
    }
}

/// Takes `mib` of heap for good (see `heap.rs`); the heap's end then, `None` for none.
fn reserve_heap(mib: u64) -> Option<usize> {
    if mib == 0 {
        return None;
    }
    let start = Instant::now();
    let end = crate::heap::reserve((mib << 20) as usize);
    match end {
        Some(_) => tracing::info!(mib, ms = start.elapsed().as_millis() as u64, "heap reserved"),
        None => {
            tracing::warn!(mib, "replan.reserve_mib: this C library cannot keep a reserve (glibc only); none taken")
        }
    }
    end
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::SystemVisitor;
    use aura_planning::PlannerKind;

    fn scene(name: &str) -> Scene {
        Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenes").join(name))
            .expect("shipped scene")
    }

    /// Planning in cancellable slices grows the very tree one call with the same budget grows.
    struct SlicedEqualsWhole;
    impl SystemVisitor for SlicedEqualsWhole {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
            for kind in [PlannerKind::Sst, PlannerKind::AoRrt, PlannerKind::AoEst] {
                let make = || {
                    build(kind, Problem::from_scene(system, scene), PlannerSettings { seed: 5, ..Default::default() })
                };
                let (mut whole, mut sliced) = (make(), make());
                whole.run(Budget::iterations(3_000));
                run_cancellable(sliced.as_mut(), Budget::iterations(3_000), usize::MAX, &AtomicBool::new(false));
                assert_eq!(sliced.iterations(), 3_000, "{kind:?}");
                let states = |p: &dyn AnytimePlanner<NX, NU, S>| {
                    p.tree().ids().map(|id| p.tree().state(id).as_slice().to_vec()).collect::<Vec<_>>()
                };
                assert_eq!(states(whole.as_ref()), states(sliced.as_ref()), "{kind:?}");
                assert_eq!(whole.best().map(|b| b.cost), sliced.best().map(|b| b.cost), "{kind:?}");
            }
        }
    }

    #[test]
    fn slices_grow_the_same_tree_as_one_call() {
        scene("car_two_routes.toml").visit(SlicedEqualsWhole);
        scene("di_boxes.toml").visit(SlicedEqualsWhole);
    }

    struct CancelStopsAtOnce;
    impl SystemVisitor for CancelStopsAtOnce {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
            let mut p = build(PlannerKind::Sst, Problem::from_scene(system, scene), PlannerSettings::default());
            let cancel = AtomicBool::new(true);
            run_cancellable(p.as_mut(), Budget::iterations(1_000_000), usize::MAX, &cancel);
            assert_eq!(p.iterations(), 0, "a raised flag plans nothing");
            // Raised from another thread while an unbounded budget runs: it returns.
            let cancel = AtomicBool::new(false);
            std::thread::scope(|s| {
                s.spawn(|| {
                    std::thread::sleep(Duration::from_millis(50));
                    cancel.store(true, Ordering::Relaxed);
                });
                run_cancellable(p.as_mut(), Budget { iterations: None, deadline: None }, usize::MAX, &cancel);
            });
            assert!(p.iterations() > 0);
        }
    }

    #[test]
    fn a_raised_flag_ends_an_unbounded_plan() {
        scene("car_two_routes.toml").visit(CancelStopsAtOnce);
    }

    /// An unbounded plan ends at the node cap, one slice over at most, and plans no more
    /// while the tree is there.
    struct CapStopsTheTree;
    impl SystemVisitor for CapStopsTheTree {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
            for kind in [PlannerKind::Sst, PlannerKind::AoRrt, PlannerKind::AoEst] {
                let mut p = build(kind, Problem::from_scene(system, scene), PlannerSettings::default());
                let never = AtomicBool::new(false);
                let unbounded = Budget { iterations: None, deadline: None };
                run_cancellable(p.as_mut(), unbounded, 2_000, &never);
                let n = p.tree().len();
                assert!((2_000..=2_000 + SLICE_ITERATIONS as usize).contains(&n), "{kind:?}: {n} nodes");
                let it = p.iterations();
                run_cancellable(p.as_mut(), unbounded, 2_000, &never);
                assert_eq!(p.iterations(), it, "{kind:?}: a full tree plans nothing");
            }
        }
    }

    #[test]
    fn the_node_cap_ends_an_unbounded_plan() {
        scene("car_two_routes.toml").visit(CapStopsTheTree);
    }

    /// A restart target from the scene's start with a budget of `iterations`.
    fn restart_from_start<const NX: usize>(scene: &Scene, iterations: u64) -> TargetHeader {
        TargetHeader {
            kind: TARGET_RESTART,
            root: to_bus(&State::<NX>::from_column_slice(&scene.start)),
            planner_iterations: iterations,
            ..Default::default()
        }
    }

    /// A re-root target names a node of the current tree by epoch and key: the plan set's
    /// next state is re-rooted at; a stale epoch, an unknown key, or a root state that is
    /// not the named node's are refused.
    struct RerootByNode(Scenario);
    impl SystemVisitor for RerootByNode {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
            let mut core = ReplannerCore::new(system, &self.0);
            let first = core.answer(&restart_from_start::<NX>(scene, 20_000)).unwrap();
            let plans = plans::decode::<NX, NU>(first.plans, &first.entries);
            let next = &plans.first().expect("a plan from the start").nodes;
            let (root, epoch) = (plans[0].states[1], first.epoch);
            assert_eq!((first.root_node, next[0]), (0, 0), "a fresh tree's root is key 0");
            let reroot = TargetHeader {
                kind: TARGET_REROOT,
                root: to_bus(&root),
                planner_iterations: 100,
                epoch,
                node: next[1],
                ..Default::default()
            };
            for (bad, why) in [
                (TargetHeader { epoch: epoch ^ 1, ..reroot }, "epoch"),
                (TargetHeader { node: u64::MAX - 1, ..reroot }, "not within"),
                (TargetHeader { root: to_bus(&plans[0].states[0]), ..reroot }, "not that node's"),
            ] {
                let refused = core.refusal(&bad).expect("refused");
                assert!(refused.contains(why), "{refused}");
            }
            assert_eq!(core.refusal(&reroot), None);
            let a = core.answer(&reroot).unwrap();
            assert_eq!((a.replan, a.epoch, a.root_node), (REPLAN_REROOT, epoch, next[1]), "re-rooted at the node");
            assert_eq!(core.planner.tree().state(core.planner.tree().root()), &root);
            // A restart begins a new epoch: the old one's keys name nothing any more.
            let again = core.answer(&restart_from_start::<NX>(scene, 100)).unwrap();
            assert_ne!(again.epoch, epoch);
            assert!(core.refusal(&reroot).is_some_and(|why| why.contains("epoch")));
        }
    }

    /// A realtime deadline beyond the scenario's longest budget is planned to that budget
    /// only; a nearer one is kept.
    #[test]
    fn a_far_deadline_is_planned_to_the_longest_budget_only() {
        let mut scenario = test_scenario("car_two_routes.toml");
        scenario.file.clock = ClockMode::Realtime;
        let longest = Duration::from_nanos(longest_budget_ns(&scenario));
        assert_eq!(longest, Duration::from_secs_f64(scenario.file.offline.seconds * scenario.file.time_scale));
        let far = budget(&scenario, 0, monotonic_ns() + (MAX_SPAN_NS >> 1), 0.0).deadline.expect("a deadline");
        assert!(far <= Instant::now() + longest, "capped");
        let near_ns = monotonic_ns() + 1_000_000;
        let near = budget(&scenario, 0, near_ns, 0.0).deadline.expect("a deadline");
        let (lo, hi) =
            (instant_of(near_ns) - Duration::from_millis(50), instant_of(near_ns) + Duration::from_millis(50));
        assert!((lo..=hi).contains(&near), "kept");
    }

    #[test]
    fn a_reroot_names_its_node_by_epoch_and_key() {
        let scenario = test_scenario("car_two_routes.toml");
        let scene = scenario.scene.clone();
        scene.visit(RerootByNode(scenario));
    }

    /// A test-sized scenario from tests/scenarios/.
    fn test_scenario(name: &str) -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/scenarios").join(name);
        Scenario::load(&path).expect("test scenario")
    }

    /// A restart target that meets a full tree searches anew with a seed of its own: a
    /// continued search could not grow, and a plain restart would replay the same stream.
    struct FullTreeRestartsAnew(Scenario);
    impl SystemVisitor for FullTreeRestartsAnew {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
            let target = restart_from_start::<NX>(scene, 100_000);
            let states = |c: &ReplannerCore<NX, NU, S>| {
                let tree = c.planner.tree();
                tree.ids().map(|id| tree.state(id).as_slice().to_vec()).collect::<Vec<_>>()
            };
            let run = || {
                let mut core = ReplannerCore::new(system, &self.0);
                let first = core.answer(&target).unwrap();
                assert!(core.planner.tree().len() >= 500 && first.iterations < 100_000, "the cap ends the search");
                let full = states(&core);
                let second = core.answer(&target).unwrap();
                assert!(second.iterations > 0, "a full tree met by a restart plans again");
                assert_ne!(states(&core), full, "with a stream of its own");
                states(&core)
            };
            assert_eq!(run(), run(), "deterministic for the scenario's seed");
        }
    }

    #[test]
    fn a_restart_that_meets_a_full_tree_searches_anew() {
        let mut scenario = test_scenario("car_two_routes.toml");
        scenario.file.replan.max_nodes = 500;
        let scene = scenario.scene.clone();
        scene.visit(FullTreeRestartsAnew(scenario));
    }

    /// `replan.stop_margin` reaches the replanner's planner: every state its plans hold
    /// can brake to a stop that far clear of the obstacles.
    struct MarginReachesThePlanner(Scenario);
    impl SystemVisitor for MarginReachesThePlanner {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) {
            let target = restart_from_start::<NX>(scene, 20_000);
            let mut core = ReplannerCore::new(system, &self.0);
            assert_eq!(core.planner.problem().stop_margin, Some(0.03));
            core.answer(&target).unwrap();
            let (tree, problem) = (core.planner.tree(), core.planner.problem());
            assert!(tree.len() > 1000);
            for id in tree.ids().filter(|&id| id != tree.root()) {
                assert!(problem.can_stop(tree.state(id), 0.03), "node {id} cannot stop clear");
            }
        }
    }

    #[test]
    fn the_stop_margin_reaches_the_planner() {
        let mut scenario = test_scenario("di_boxes.toml");
        scenario.file.replan.stop_margin = Some(0.03);
        let scene = scenario.scene.clone();
        scene.visit(MarginReachesThePlanner(scenario));
    }
}
