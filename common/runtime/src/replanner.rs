//! The replanner: holds the anytime planner and its tree. Each cycle it re-roots at the
//! target x_next (deleting every non-descendant), continues the same search for the
//! cycle's budget and publishes the plan set; a restart target (offline phase, restart
//! plan) plans afresh from the given state. A replanner that lost its tree (a restarted
//! process) plans afresh from the target root with the offline budget.
use crate::convert::{from_bus, to_bus};
use crate::error::Result;
use crate::plans::{self, Plan};
use crate::scenario::{ClockMode, Scenario};
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use aura_model::{Scene, State, System};
use aura_optimise::Child;
use aura_planning::{build, AnytimePlanner, Budget, NodeId, PlannerSettings, Problem, Tree};
use std::time::{Duration, Instant};

/// The node whose state is exactly `state`, searched breadth-first from the root to `depth`
/// (the target is a child of the root, or deeper when the replanner fell behind).
pub fn find_node<const NX: usize, const NU: usize>(
    tree: &Tree<NX, NU>,
    state: &State<NX>,
    depth: usize,
) -> Option<NodeId> {
    let mut level = vec![tree.root()];
    for _ in 0..=depth {
        if let Some(&id) = level.iter().find(|&&id| tree.state(id) == state) {
            return Some(id);
        }
        level = level.iter().flat_map(|&id| tree.children(id).map(|(c, _, _)| c)).collect();
    }
    None
}

/// The Instant of a CLOCK_MONOTONIC stamp (Instant is CLOCK_MONOTONIC on Linux).
pub fn instant_of(stamp_ns: u64) -> Instant {
    let now = monotonic_ns();
    if stamp_ns >= now {
        Instant::now() + Duration::from_nanos(stamp_ns - now)
    } else {
        Instant::now() - Duration::from_nanos(now - stamp_ns)
    }
}

/// The planner's solutions with the children of each one's next state.
pub fn plan_set<const NX: usize, const NU: usize, S: System<NX, NU>>(
    planner: &dyn AnytimePlanner<NX, NU, S>,
    k: usize,
) -> Vec<Plan<NX, NU>> {
    let tree = planner.tree();
    planner
        .solutions(k)
        .into_iter()
        .map(|s| {
            let next_children = match s.nodes.get(1) {
                Some(&n) => tree.children(n).map(|(_, st, u)| Child { state: *st, control: *u }).collect(),
                None => Vec::new(),
            };
            Plan { states: s.states, controls: s.controls, cost: s.cost, next_children }
        })
        .collect()
}

/// The replanner process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    service::run_for_scene::<Job>(ctx)
}

struct Job;

/// Budget of one planning call: iterations in lockstep, the target's deadline in realtime.
fn budget(scenario: &Scenario, iterations: u64, deadline_ns: u64, seconds: f64) -> Budget {
    match scenario.file.clock {
        ClockMode::Lockstep => Budget::iterations(iterations.max(1)),
        ClockMode::Realtime if deadline_ns > 0 => Budget::until(instant_of(deadline_ns)),
        ClockMode::Realtime => Budget::seconds(seconds * scenario.file.time_scale),
    }
}

/// The replanner's work without any bus: one target in, one plan set out.
pub struct ReplannerCore<const NX: usize, const NU: usize, S: System<NX, NU>> {
    pub planner: Box<dyn AnytimePlanner<NX, NU, S>>,
    scenario: Scenario,
    /// A fresh process has no tree: its first re-root target cannot be honoured.
    has_tree: bool,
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
            planner: build(f.planner, Problem::from_scene(system, &scenario.scene), settings),
            scenario: scenario.clone(),
            has_tree: false,
        }
    }

    /// Re-roots (or restarts), plans for the target's budget and returns the plan set.
    pub fn answer(&mut self, t: &TargetHeader) -> Result<PlanAnswer> {
        let f = &self.scenario.file;
        let root = from_bus::<NX>(&t.root);
        let planner = &mut self.planner;
        let mut fresh = 0;
        let reroot_start = monotonic_ns();
        // A restart from the root it already has (a hold that found nothing yet)
        // continues that search rather than repeating it.
        let same_root = self.has_tree && planner.tree().state(planner.tree().root()) == &root;
        let found = if (t.kind == TARGET_REROOT && self.has_tree) || same_root {
            find_node(planner.tree(), &root, 3)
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
                (budget(&self.scenario, f.offline.iterations, 0, f.offline.seconds), REPLAN_FRESH)
            }
        };
        // Counted after a restart, which resets the planner's iteration count.
        let before = planner.iterations();
        let start = monotonic_ns();
        let reroot_ns = start - reroot_start;
        let progress = planner.run(b);
        let search_ns = monotonic_ns().saturating_sub(start);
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
        let mut core = ReplannerCore::<NX, NU, S>::new(system, &ctx.scenario);
        let targets = ctx.bus.slice_inbox::<TargetHeader, Edge>(&names::TARGET)?;
        let out = ctx.bus.slice_outbox::<PlanSetHeader, PlanEntry>(
            &names::PLAN_SET,
            plans::slice_len(f.replan.plans, f.limits.max_path, f.limits.max_children),
        )?;
        let tree_out = ctx.bus.slice_outbox::<TreeHeader, TreeSegment>(&names::TREE, f.limits.max_tree_edges)?;
        let waitset = service::waitset()?;
        let _t = waitset.attach_notification(targets.listener());
        let _c = waitset.attach_notification(ctx.control_listener());
        ctx.heartbeat(0);
        loop {
            if let Some(exit) = service::sleep(&waitset, service::HEARTBEAT_PERIOD)? {
                return Ok(exit);
            }
            if ctx.stop_requested() {
                return Ok(Exit::Stopped);
            }
            targets.take_events();
            while let Some(sample) = targets.receive()? {
                let received = monotonic_ns();
                let t = *sample.user_header();
                drop(sample);
                if let Err(why) = t.header.check(ctx.bus.run_id) {
                    tracing::warn!("ignoring a target: {why}");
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
                let start = monotonic_ns();
                let a = core.answer(&t)?;
                out.send(
                    PlanSetHeader {
                        header: ctx.bus.header(cycle),
                        plans: a.plans,
                        fresh: a.fresh,
                        root: a.root,
                        iterations: a.iterations,
                        tree_nodes: a.tree_nodes,
                        target_received_ns: received,
                        work_start_ns: start,
                    },
                    &a.entries,
                )?;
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
            }
            ctx.heartbeat(0);
        }
    }
}
