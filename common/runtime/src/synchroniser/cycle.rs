//! One synchroniser cycle: what it waits for, how it begins (command + target), when it
//! is ready, and how it ends (record, decision, next cycle or the run's end).
use crate::convert::{from_bus, to_bus};
use crate::decide::{decide, Decision, Rules, Source};
use crate::error::Result;
use crate::optimiser::scene_loss;
use crate::plans::{self, Plan};
use crate::scenario::{ClockMode, Scenario, Strategy};
use aura_bus::*;
use aura_model::{Control, State, System};
use aura_optimise::{Candidates, Child};
use aura_planning::Problem;
use std::collections::BTreeMap;

/// What the current cycle is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// Cycle 0: plan for T_init.
    Offline,
    /// Execute a control while replanning and optimising.
    Apply,
    /// Hold the plant while a restart plan is made (blocking).
    Hold,
}

/// The cycle in flight and what it waits for.
#[derive(Debug, Clone)]
pub struct Cycle<const NX: usize, const NU: usize> {
    pub(super) k: u64,
    pub(super) kind: Kind,
    pub(super) start_ns: u64,
    /// Realtime: when the observation is due.
    pub(super) due_ns: u64,
    pub(super) control: Control<NU>,
    /// The state the control should reach (the hold state for a hold).
    pub(super) expected: State<NX>,
    /// The tree node of `expected` (key in `Sync::tree`'s epoch), [`NODE_NONE`] if none.
    pub(super) node: u64,
    /// Index of π* in the plan set the control came from, and why this control.
    pub(super) plan: u32,
    pub(super) source: u32,
    pub(super) fallbacks: u32,
    pub(super) children: Vec<Child<NX, NU>>,
    /// The tree node of each child.
    pub(super) child_nodes: Vec<u64>,
    pub(super) expect_replanner: bool,
    pub(super) expect_optimiser: bool,
    /// Realtime: the optimiser was wanted but is down (not waited for; still a fallback).
    pub(super) optimiser_down: bool,
    /// The target as published, to send again to a restarted module.
    pub(super) target: Option<(TargetHeader, Vec<Edge>)>,
    pub(super) obs: Option<Observation>,
    pub(super) plans: Option<(PlanSetHeader, Vec<Plan<NX, NU>>)>,
    pub(super) candidates: Option<(CandidateHeader, Candidates<NX, NU>)>,
    pub(super) last_input_ns: u64,
}

impl<const NX: usize, const NU: usize> Cycle<NX, NU> {
    /// Takes the observation of this cycle (`now`: when it arrived).
    pub fn accept_observation(&mut self, o: Observation, now: u64) {
        if o.header.cycle == self.k {
            self.obs = Some(o);
            self.last_input_ns = self.last_input_ns.max(now);
        }
    }

    /// Takes the plan set of this cycle.
    pub fn accept_plan_set(&mut self, h: PlanSetHeader, entries: &[PlanEntry], now: u64) {
        if h.header.cycle == self.k {
            self.plans = Some((h, plans::decode::<NX, NU>(h.plans, entries)));
            self.last_input_ns = self.last_input_ns.max(now);
        }
    }

    /// Takes the candidate batch of this cycle; an empty batch is an answer too.
    pub fn accept_candidates(&mut self, h: CandidateHeader, records: &[Candidate], now: u64) {
        if h.header.cycle == self.k {
            if h.samples == 0 {
                self.expect_optimiser = false;
            } else {
                self.candidates = Some((h, candidates_of::<NX, NU>(&h, records)));
            }
            self.last_input_ns = self.last_input_ns.max(now);
        }
    }
}

/// Running totals for the summary.
#[derive(Debug, Default)]
pub(super) struct Totals {
    pub(super) offline_ns: u64,
    pub(super) execution_ns: u64,
    pub(super) blocking_ns: u64,
    pub(super) cost: f64,
    pub(super) tracking_sum: f64,
    pub(super) tracking_n: u64,
    pub(super) late_optimiser: u64,
    pub(super) late_replanner: u64,
    pub(super) restart_plans: u64,
}

fn candidates_of<const NX: usize, const NU: usize>(h: &CandidateHeader, records: &[Candidate]) -> Candidates<NX, NU> {
    let (b, c) = (h.samples as usize, h.children as usize);
    let mut samples = vec![State::<NX>::zeros(); b];
    let mut controls = vec![Control::<NU>::zeros(); b * c];
    let mut errors = vec![f64::INFINITY; b * c];
    for r in records {
        let (s, j) = (r.sample as usize, r.child as usize);
        if s < b && j < c {
            samples[s] = from_bus::<NX>(&r.start);
            controls[s * c + j] = from_bus::<NU>(&r.control);
            errors[s * c + j] = r.end_error;
        }
    }
    Candidates { children: c, samples, controls, errors, iterations: h.steps as usize }
}

/// Where the synchroniser's messages go: the bus, or (in-process lockstep) plain queues.
pub trait SyncPorts {
    /// A header from the synchroniser for `cycle`, stamped now.
    fn header(&self, cycle: u64) -> Header;
    fn command(&self, c: Command) -> Result<()>;
    /// Publishes a target; returns how many edges it carries (the slice is sized up front).
    fn target(&self, h: TargetHeader, edges: &[Edge]) -> Result<usize>;
    fn record(&self, r: CycleRecord) -> Result<()>;
    fn summary(&self, s: RunSummary) -> Result<()>;
    fn report(&self, r: Report);
}

pub(super) struct Sync<'a, const NX: usize, const NU: usize, S: System<NX, NU>, P: SyncPorts> {
    pub(super) ports: P,
    pub(super) scenario: &'a Scenario,
    pub(super) problem: Problem<NX, NU, S>,
    pub(super) up: BTreeMap<u32, bool>,
    /// π*, the plan being followed (root = the state the current control leads to... once
    /// advanced), for a late replanner.
    pub(super) pi_star: Option<Plan<NX, NU>>,
    pub(super) observed: State<NX>,
    pub(super) totals: Totals,
    pub(super) run_start_ns: u64,
    pub(super) offline_attempts: u32,
    pub(super) finished: bool,
    pub(super) command_sent_ns: u64,
    /// Realtime: the absolute schedule of the applied cycles, `(k0, t0)`: cycle `k` starts
    /// at `t0 + (k − k0)·Δt·time_scale`. Set at the first applied cycle after the offline
    /// phase or a blocking restart plan, and again after a cycle that missed its slot.
    pub(super) schedule: Option<(u64, u64)>,
    /// Cycles that started more than one interval behind the schedule.
    pub(super) missed: u64,
    /// Laps completed (a run of several laps plans back and forth between start and goal).
    pub(super) laps_done: u32,
    /// A one-thread pool that runs on this thread: the candidate evaluation (parallel
    /// code in aura-optimise) never waits for another thread to wake up.
    pub(super) pool: rayon::ThreadPool,
    /// The replanner's tree as the last plan set named it: its epoch and its root's key.
    pub(super) tree: (u64, u64),
    /// The root of the last restart target, while the tree still grows from it (no re-root
    /// since): a hold at the same state continues that search.
    pub(super) restart_root: Option<State<NX>>,
}

impl<'a, const NX: usize, const NU: usize, S: System<NX, NU>, P: SyncPorts> Sync<'a, NX, NU, S, P> {
    pub(super) fn new(scenario: &'a Scenario, system: &S, ports: P) -> Result<Self> {
        Ok(Sync {
            ports,
            scenario,
            problem: Problem::from_scene(system, &scenario.scene),
            up: BTreeMap::new(),
            pi_star: None,
            observed: scenario.scene.start_state::<NX>(),
            totals: Totals::default(),
            run_start_ns: monotonic_ns(),
            offline_attempts: 0,
            finished: false,
            command_sent_ns: 0,
            schedule: None,
            missed: 0,
            laps_done: 0,
            tree: (0, NODE_NONE),
            restart_root: None,
            pool: rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .use_current_thread()
                .build()
                .map_err(|e| crate::error::other(format!("thread pool: {e}")))?,
        })
    }

    pub(super) fn realtime(&self) -> bool {
        self.scenario.file.clock == ClockMode::Realtime
    }

    /// Wall nanoseconds of `plant_s` plant seconds, saturating (validation keeps every
    /// budget far below the clamp).
    pub(super) fn wall_ns(&self, plant_s: f64) -> u64 {
        scaled_ns(plant_s, self.scenario.file.time_scale)
    }

    /// Realtime: how late past its due time the bridge's answer may come
    /// (`bridge_timing.tolerance` intervals) before the run ends as a bridge fault.
    pub(super) fn tolerance_ns(&self) -> u64 {
        let f = &self.scenario.file;
        self.wall_ns(f.bridge_timing.tolerance * f.dt)
    }

    /// Realtime: how long past its due time an answer is waited for at all. Past the
    /// tolerance the run is over either way; the wait tells a late answer (named with its
    /// lateness) from none.
    pub(super) fn answer_wait_ns(&self) -> u64 {
        self.tolerance_ns().saturating_add(self.wall_ns(self.scenario.file.dt).max(1_000_000_000))
    }

    /// Why an observation came too late to be used (realtime), if it did.
    fn too_late(&self, c: &Cycle<NX, NU>, obs: &Observation) -> Option<String> {
        let late = obs.received_ns.saturating_sub(c.due_ns);
        if !self.realtime() || c.due_ns == 0 || late <= self.tolerance_ns() {
            return None;
        }
        let f = &self.scenario.file;
        let interval = self.wall_ns(f.dt).max(1) as f64;
        Some(format!(
            "the bridge answered cycle {} {:.0} ms late ({:.2} intervals; tolerance {})",
            c.k,
            late as f64 * 1e-6,
            late as f64 / interval,
            f.bridge_timing.tolerance
        ))
    }

    pub(super) fn is_up(&self, m: Module) -> bool {
        self.up.get(&(m as u32)).copied().unwrap_or(false)
    }

    /// Publishes command and target of a new cycle.
    pub(super) fn begin(&mut self, mut c: Cycle<NX, NU>) -> Result<Cycle<NX, NU>> {
        let f = &self.scenario.file;
        let now = monotonic_ns();
        c.start_ns = now;
        let (epoch, tree_root) = self.tree;
        let (kind, root, node, iterations, budget_s) = match c.kind {
            // Further offline rounds continue the same search from the start (its root).
            Kind::Offline if self.offline_attempts > 0 => {
                (TARGET_REROOT, c.expected, tree_root, f.offline.iterations, f.offline.seconds)
            }
            Kind::Offline => (TARGET_RESTART, c.expected, NODE_NONE, f.offline.iterations, f.offline.seconds),
            Kind::Hold => {
                // Naming the tree's root asks to continue the search a hold here began.
                let again = self.restart_root == Some(self.observed);
                let node = if again { tree_root } else { NODE_NONE };
                (TARGET_RESTART, self.observed, node, f.replan.restart_iterations, f.replan.restart_seconds)
            }
            // A next state that is no tree node (the final approach's landing): plan afresh there.
            Kind::Apply if c.node == NODE_NONE => {
                (TARGET_RESTART, c.expected, NODE_NONE, f.replan.iterations, f.dt * f.replan.fraction)
            }
            Kind::Apply => (TARGET_REROOT, c.expected, c.node, f.replan.iterations, f.dt * f.replan.fraction),
        };
        self.restart_root = match kind {
            TARGET_RESTART => Some(root),
            _ if c.kind == Kind::Offline => self.restart_root,
            _ => None,
        };
        let realtime = self.realtime();
        let interval_s = match c.kind {
            Kind::Apply => f.dt,
            _ => budget_s,
        };
        let slot_start = if realtime { self.slot_start(c.k, c.kind, now) } else { now };
        c.due_ns = if realtime { deadline_after(slot_start, self.wall_ns(interval_s)) } else { 0 };
        if c.kind != Kind::Offline {
            let mode = if c.kind == Kind::Hold { MODE_HOLD } else { MODE_APPLY };
            // The executor holds the plant if the next command is not here a whole
            // interval after this one is due.
            let next_deadline_ns =
                if realtime { deadline_after(c.due_ns, self.wall_ns(f.dt).max(100_000_000)) } else { 0 };
            self.ports.command(Command {
                header: self.ports.header(c.k),
                mode,
                _pad: 0,
                control: to_bus(&c.control),
                expected: to_bus(&c.expected),
                duration_s: if c.kind == Kind::Hold { 0.0 } else { f.dt },
                next_deadline_ns,
                // The plant answers at the end of the cycle's slot, not Δt after the
                // command arrived: hop latencies do not add up from cycle to cycle.
                end_ns: if realtime && c.kind == Kind::Apply { c.due_ns } else { 0 },
            })?;
            self.command_sent_ns = monotonic_ns();
        }
        let predicted = self.problem.system.propagate(&self.observed, &c.control, f.dt);
        let edges: Vec<Edge> =
            c.children.iter().map(|ch| Edge { state: to_bus(&ch.state), control: to_bus(&ch.control) }).collect();
        let strategy = f.strategy;
        // Which module an applied cycle's target is for: both (AURA), one (the ablations),
        // or none (open loop, restart baseline: the plan is followed as it is).
        let (for_replanner, for_optimiser) = match (c.kind, strategy) {
            (Kind::Apply, Strategy::Aura) => (true, true),
            (Kind::Apply, Strategy::ReplanOnly) => (true, false),
            (Kind::Apply, Strategy::OptimiseOnly) => (false, true),
            (Kind::Apply, Strategy::OpenLoop | Strategy::Restart) => (false, false),
            _ => (true, false),
        };
        let only = match (for_replanner, for_optimiser) {
            (true, false) if c.kind == Kind::Apply => Module::Replanner as u32,
            (false, true) => Module::Optimiser as u32,
            _ => 0,
        };
        let header = TargetHeader {
            header: self.ports.header(c.k),
            kind,
            children: edges.len() as u32,
            only,
            _pad: 0,
            root: to_bus(&root),
            predicted: to_bus(&predicted),
            planner_iterations: if realtime { 0 } else { iterations },
            optimiser_steps: if realtime { 0 } else { f.optimise.steps as u64 },
            deadline_ns: if realtime { deadline_after(now, self.wall_ns(budget_s)) } else { 0 },
            goal: to_bus(&self.problem.goal),
            epoch,
            node,
        };
        if for_replanner || for_optimiser {
            let sent = self.ports.target(header, &edges)?;
            c.children.truncate(sent);
            c.child_nodes.truncate(sent);
            c.target = Some((TargetHeader { children: sent as u32, ..header }, edges[..sent].to_vec()));
        }
        // Lockstep waits for a module that is down: the supervisor restarts it (and the
        // target is sent again to its successor) or ends the run. Realtime goes on with
        // fallbacks, except for a restart plan: there is nothing else to follow.
        let lockstep = !realtime;
        c.expect_replanner = for_replanner && (lockstep || self.is_up(Module::Replanner) || c.kind != Kind::Apply);
        let wants_optimiser = for_optimiser && c.kind == Kind::Apply && !c.children.is_empty();
        c.expect_optimiser = wants_optimiser && (lockstep || self.is_up(Module::Optimiser));
        c.optimiser_down = wants_optimiser && !c.expect_optimiser;
        tracing::info!(cycle = c.k, kind = ?c.kind, "cycle started");
        Ok(c)
    }

    /// Where cycle `k` starts on the absolute schedule (realtime): `t0 + (k − k0)·Δt` for an
    /// applied cycle on time; `now` for the offline phase, a hold, and the cycle that
    /// (re)anchors the schedule.
    pub(super) fn slot_start(&mut self, k: u64, kind: Kind, now: u64) -> u64 {
        if kind != Kind::Apply {
            self.schedule = None;
            return now;
        }
        let dt = self.wall_ns(self.scenario.file.dt);
        if let Some((k0, t0)) = self.schedule {
            let slot = deadline_after(t0, k.saturating_sub(k0).saturating_mul(dt));
            if k > k0 && now <= deadline_after(slot, dt) {
                return slot;
            }
            self.missed += 1;
            tracing::warn!(
                cycle = k,
                late_ms = (now.saturating_sub(slot)) as f64 * 1e-6,
                "missed its slot: re-anchoring the schedule"
            );
        }
        self.schedule = Some((k, now));
        now
    }

    /// Sends the cycle's target again, for `to` only (a restarted module that missed it).
    pub(super) fn resend_target(&self, c: &Cycle<NX, NU>, to: Module) -> Result<()> {
        if let Some((h, edges)) = &c.target {
            let h = TargetHeader { header: self.ports.header(c.k), only: to as u32, ..*h };
            self.ports.target(h, edges)?;
            tracing::info!(cycle = c.k, module = to.name(), "target sent again");
        }
        Ok(())
    }

    /// Whether the cycle can be decided now.
    pub(super) fn ready(&self, c: &Cycle<NX, NU>) -> bool {
        let plans_in = c.plans.is_some() || !c.expect_replanner;
        let cands_in = c.candidates.is_some() || !c.expect_optimiser;
        match c.kind {
            Kind::Offline => c.plans.is_some(),
            _ if self.realtime() => c.obs.is_some() && (plans_in && cands_in || monotonic_ns() >= c.due_ns),
            _ => c.obs.is_some() && plans_in && cands_in,
        }
    }

    pub(super) fn finish(&mut self, c: &Cycle<NX, NU>, outcome: u32, detail: &str) -> Result<()> {
        let t = &self.totals;
        let mut s = RunSummary {
            header: self.ports.header(c.k),
            outcome,
            records: 0,
            cycles: c.k,
            offline_s: t.offline_ns as f64 * 1e-9,
            execution_s: t.execution_ns as f64 * 1e-9,
            blocking_replan_s: t.blocking_ns as f64 * 1e-9,
            cost: t.cost,
            mean_tracking_error: if t.tracking_n > 0 { t.tracking_sum / t.tracking_n as f64 } else { 0.0 },
            late_optimiser: t.late_optimiser,
            late_replanner: t.late_replanner,
            restart_plans: t.restart_plans,
            safe_holds: 0,
            detail: [0; 96],
        };
        s.set_detail(detail);
        self.ports
            .target(TargetHeader { header: self.ports.header(c.k), kind: TARGET_FINISH, ..Default::default() }, &[])?;
        self.ports.summary(s)?;
        self.finished = true;
        tracing::info!(outcome, cycles = c.k, cost = t.cost, detail, "run finished");
        Ok(())
    }

    /// Ends cycle `c`: records it, decides the next one (or finishes).
    pub(super) fn conclude(&mut self, mut c: Cycle<NX, NU>) -> Result<Option<Cycle<NX, NU>>> {
        let f = self.scenario.file.clone();
        let loss = scene_loss(&self.problem.system, &self.scenario.scene);
        let _span = tracing::info_span!("cycle", module = "synchroniser", cycle = c.k).entered();
        if c.kind == Kind::Offline {
            let (h, plans) = c.plans.take().expect("ready");
            self.tree = (h.epoch, h.root_node);
            self.totals.offline_ns += monotonic_ns().saturating_sub(c.start_ns);
            if self.problem.in_goal(&self.observed) {
                self.finish(&c, OUTCOME_GOAL, "the start is in the goal region")?;
                return Ok(None);
            }
            let Some(best) = plans.into_iter().next().filter(|p| p.states.len() >= 2) else {
                self.offline_attempts += 1;
                if self.offline_attempts > f.offline.retries {
                    self.finish(&c, OUTCOME_NO_PLAN, "no solution within the offline budget")?;
                    return Ok(None);
                }
                tracing::warn!(attempt = self.offline_attempts, "no solution yet: planning on");
                let again = Cycle { kind: Kind::Offline, plans: None, ..c };
                return Ok(Some(self.begin(again)?));
            };
            let next = self.follow(&c, best, 0, Source::Planner, 0);
            return Ok(Some(self.begin(next)?));
        }

        let obs = c.obs.expect("ready");
        let decided_from = c.last_input_ns;
        if obs.status != OBS_OK {
            let why = match obs.state.check(NX) {
                Err(why) => format!("the bridge sent an unusable state: {why}"),
                Ok(()) => "the bridge sent an unusable state".to_string(),
            };
            self.finish(&c, OUTCOME_BRIDGE_FAULT, &why)?;
            return Ok(None);
        }
        if let Some(why) = self.too_late(&c, &obs) {
            self.finish(&c, OUTCOME_BRIDGE_FAULT, &why)?;
            return Ok(None);
        }
        let x_prev = self.observed;
        let x = from_bus::<NX>(&obs.state);
        self.observed = x;
        let elapsed = monotonic_ns().saturating_sub(c.start_ns);
        match c.kind {
            Kind::Hold => self.totals.blocking_ns += elapsed,
            _ => {
                self.totals.execution_ns += elapsed;
                self.totals.tracking_sum += self.problem.system.distance(&x, &c.expected);
                self.totals.tracking_n += 1;
            }
        }
        self.totals.cost += self.problem.system.distance(&x_prev, &x);

        // What to decide from: the fresh plan set, or π* one step on (a late replanner).
        let fresh = c.plans.take().map(|(h, p)| {
            self.tree = (h.epoch, h.root_node);
            p
        });
        let plans: Vec<Plan<NX, NU>> = match fresh {
            Some(p) => p,
            None => {
                // Late only if it was asked: without a replanner the plan is followed on.
                if c.kind == Kind::Apply && c.target.as_ref().is_some_and(|(h, _)| h.only != Module::Optimiser as u32) {
                    c.fallbacks |= FALLBACK_LATE_REPLANNER;
                    self.totals.late_replanner += 1;
                }
                let pi = self.pi_star.take();
                pi.and_then(|p| {
                    let first = self.problem.system.distance(&p.states[0], &p.states[1]);
                    p.advanced(first)
                })
                .into_iter()
                .collect()
            }
        };
        let candidates = c.candidates.take().map(|(_, cands)| cands);
        if (c.expect_optimiser || c.optimiser_down) && candidates.is_none() {
            c.fallbacks |= FALLBACK_LATE_OPTIMISER;
            self.totals.late_optimiser += 1;
        }

        // The record of the cycle that just ended.
        self.ports.record(CycleRecord {
            header: self.ports.header(c.k),
            observed: to_bus(&x),
            nominal: to_bus(&c.expected),
            control: to_bus(&c.control),
            plan: c.plan,
            source: c.source,
            fallbacks: c.fallbacks,
            seq: 0,
            last_input_ns: decided_from,
            decided_ns: 0,
        })?;

        let at_goal = self.problem.in_goal(&x);
        if at_goal && self.laps_done + 1 >= f.laps {
            self.finish(&c, OUTCOME_GOAL, "")?;
            return Ok(None);
        }
        if c.k >= f.max_cycles {
            self.finish(&c, OUTCOME_CYCLE_LIMIT, "cycle limit")?;
            return Ok(None);
        }
        if seconds_between(self.run_start_ns, monotonic_ns()) > f.max_wall_s {
            self.finish(&c, OUTCOME_TIME_LIMIT, "wall-clock limit")?;
            return Ok(None);
        }
        if at_goal {
            // The next leg: back to where this one started, by a blocking plan from here.
            self.laps_done += 1;
            let scene = &self.scenario.scene;
            self.problem.goal =
                if self.laps_done % 2 == 1 { scene.start_state::<NX>() } else { scene.goal_state::<NX>() };
            tracing::info!(cycle = c.k, lap = self.laps_done, "lap done: planning the next leg");
            self.pi_star = None;
            let leg = Cycle { kind: Kind::Hold, expected: x, source: SOURCE_HOLD, ..Self::blank(c.k + 1) };
            let next = self.begin(leg)?;
            self.report_decision(c.k, decided_from);
            return Ok(Some(next));
        }
        let decision = match f.strategy {
            Strategy::Aura | Strategy::ReplanOnly | Strategy::OptimiseOnly => self.pool.install(|| {
                let rules = Rules {
                    restart_threshold: f.replan.restart_threshold,
                    optimiser: f.strategy != Strategy::ReplanOnly,
                };
                decide(&self.problem, &loss, &plans, &c.child_nodes, candidates.as_ref(), &x, rules)
            }),
            // Mppi: never here (aura-mppi runs in the synchroniser's slot instead).
            Strategy::OpenLoop | Strategy::Restart | Strategy::Mppi => match plans.first() {
                Some(p) if p.states.len() >= 2 => {
                    Decision::Follow { plan: 0, control: p.controls[0], next: p.states[1], source: Source::Planner }
                }
                _ => Decision::Restart { reason: "the plan has no next state".into() },
            },
        };
        let tracking = self.problem.system.distance(&x, &c.expected);
        let decision = match (f.strategy, decision) {
            // The baseline's one rule: a blocking fresh plan when a step's error is too big.
            (Strategy::Restart, _) if c.kind == Kind::Apply && f.tracking_threshold.is_some_and(|t| tracking > t) => {
                Decision::Restart { reason: format!("tracking error {tracking:.4} > {:?}", f.tracking_threshold) }
            }
            // Without a replanner there is nothing to restart with: the run ends there.
            (Strategy::OpenLoop | Strategy::OptimiseOnly, Decision::Restart { reason }) => {
                self.finish(&c, OUTCOME_NO_PLAN, &format!("{:?}: {reason}", f.strategy))?;
                return Ok(None);
            }
            (_, d) => d,
        };
        let next = match decision {
            Decision::Follow { plan, control, source, .. } => {
                if source == Source::Repair {
                    tracing::info!(cycle = c.k, plan, "repair: the plan's control and every candidate collide from the observed state; a control from there towards the plan's next state");
                }
                let mut chosen = plans[plan].clone();
                chosen.controls[0] = control;
                self.follow(&c, chosen, plan as u32, source, 0)
            }
            Decision::Approach { control, landing } => {
                tracing::info!(cycle = c.k, "final approach: every plan ends in the goal, the robot is just outside");
                let dist = self.problem.system.distance(&x, &landing);
                let approach = Plan::loose(vec![x, landing], vec![control], dist);
                self.follow(&c, approach, 0, Source::Approach, 0)
            }
            Decision::Restart { reason } => {
                tracing::warn!(cycle = c.k, "restart plan: {reason}");
                self.totals.restart_plans += 1;
                self.pi_star = None;
                Cycle {
                    k: c.k + 1,
                    kind: Kind::Hold,
                    control: Control::<NU>::zeros(),
                    expected: x,
                    plan: 0,
                    source: SOURCE_HOLD,
                    fallbacks: FALLBACK_RESTART_PLAN,
                    ..Self::blank(c.k + 1)
                }
            }
        };
        let next = self.begin(next)?;
        self.report_decision(c.k, decided_from);
        Ok(Some(next))
    }

    /// The decision latency of cycle `k`: last input received → next command published.
    fn report_decision(&self, k: u64, decided_from: u64) {
        self.ports.report(Report {
            header: self.ports.header(k),
            unit: UNIT_NANOSECONDS,
            what: WHAT_DECISION,
            start_ns: decided_from,
            end_ns: self.command_sent_ns,
            ..Report::default()
        });
    }

    pub(super) fn blank(k: u64) -> Cycle<NX, NU> {
        Cycle {
            k,
            kind: Kind::Apply,
            start_ns: 0,
            due_ns: 0,
            control: Control::<NU>::zeros(),
            expected: State::<NX>::zeros(),
            node: NODE_NONE,
            plan: 0,
            source: SOURCE_PLANNER,
            fallbacks: 0,
            children: Vec::new(),
            child_nodes: Vec::new(),
            expect_replanner: false,
            expect_optimiser: false,
            optimiser_down: false,
            target: None,
            obs: None,
            plans: None,
            candidates: None,
            last_input_ns: 0,
        }
    }

    /// The next cycle follows `plan` (its first control, maybe the optimised one).
    pub(super) fn follow(
        &mut self,
        c: &Cycle<NX, NU>,
        plan: Plan<NX, NU>,
        index: u32,
        source: Source,
        fallbacks: u32,
    ) -> Cycle<NX, NU> {
        let next = Cycle {
            k: c.k + 1,
            kind: Kind::Apply,
            control: plan.controls[0],
            expected: plan.states[1],
            node: plan.node(1),
            plan: index,
            source: match source {
                Source::Optimised => SOURCE_OPTIMISED,
                Source::Repair => SOURCE_REPAIR,
                Source::Approach => SOURCE_APPROACH,
                Source::Planner => SOURCE_PLANNER,
            },
            fallbacks,
            ..Self::blank(c.k + 1)
        };
        let (children, child_nodes) = match self.scenario.file.strategy {
            // No tree to ask: the optimiser steers towards the plan's own next state.
            Strategy::OptimiseOnly => match plan.states.get(2) {
                Some(&state) => (vec![Child { state, control: plan.controls[1] }], vec![plan.node(2)]),
                None => (Vec::new(), Vec::new()),
            },
            _ => (plan.next_children.clone(), plan.next_child_nodes.clone()),
        };
        let next = Cycle { children, child_nodes, ..next };
        self.pi_star = Some(plan);
        next
    }
}
