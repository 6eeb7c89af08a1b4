//! The synchroniser: the cycle barrier and the decision. It runs the offline phase, then
//! every cycle publishes the command and the target, waits for the observation, the plan
//! set and the candidates (lockstep: until every live module reported; realtime: until
//! the observation, whoever is late gets a fallback), decides, and records the cycle.
mod cycle;

use crate::error::Result;
use crate::node::Step;
use crate::records::RecordLink;
use crate::scenario::Scenario;
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use aura_model::{Scene, System};
pub use cycle::{Cycle, SyncPorts};
use cycle::{Kind, Sync};

/// The synchroniser process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    service::run_for_scene::<Job>(ctx)
}

struct Job;

impl service::SystemBody for Job {
    fn run<const NX: usize, const NU: usize, S: System<NX, NU>>(ctx: Ctx, system: &S, scene: &Scene) -> Result<Exit> {
        let ctx = &ctx;
        let scenario = &ctx.scenario;
        let f = &scenario.file;
        let observations = ctx.bus.inbox::<Observation>(&names::OBSERVATION)?;
        let plan_sets = ctx.bus.slice_inbox::<PlanSetHeader, PlanEntry>(&names::PLAN_SET)?;
        let cand_in = ctx.bus.slice_inbox::<CandidateHeader, Candidate>(&names::CANDIDATES)?;
        let health = ctx.bus.inbox::<Health>(&names::HEALTH)?;
        let link = RecordLink::open(ctx)?;
        let ports = BusPorts {
            ctx,
            command: ctx.bus.outbox(&names::COMMAND)?,
            target: ctx.bus.slice_outbox(&names::TARGET, f.limits.max_children)?,
            link: &link,
        };
        let mut sync = Sync::new(scenario, system, ports)?;
        let needed = [Module::Bridge, Module::Executor, Module::Replanner, Module::Optimiser];
        let mut cycle: Option<Cycle<NX, NU>> = None;
        let listeners =
            [observations.listener(), plan_sets.listener(), cand_in.listener(), health.listener(), link.listener()];
        ctx.serve(&listeners, || {
            let resend_by = link.pump(ctx)?;
            while let Some(h) = health.receive()? {
                if !ctx.admit_valid("a health message", &h.header, &[Module::Supervisor], &h) {
                    continue;
                }
                let up = h.state == HEALTH_UP;
                let was = sync.up.insert(h.module, up).unwrap_or(false);
                if was != up {
                    tracing::info!(module = ?Module::from_u32(h.module), up, "health");
                }
                if let (Some(c), Some(m)) = (cycle.as_mut(), Module::from_u32(h.module)) {
                    if !up && sync.realtime() {
                        // Realtime does not wait for the dead: fallbacks (see begin()).
                        if m == Module::Optimiser {
                            c.optimiser_down |= c.expect_optimiser;
                            c.expect_optimiser = false;
                        }
                        if m == Module::Replanner && c.kind == Kind::Apply {
                            c.expect_replanner = false;
                        }
                    }
                    // A successor that came up after this cycle's target was published.
                    let pending = (m == Module::Replanner && c.expect_replanner && c.plans.is_none())
                        || (m == Module::Optimiser && c.expect_optimiser && c.candidates.is_none());
                    if up && !was && pending {
                        sync.resend_target(c, m)?;
                    }
                }
            }
            while let Some(o) = observations.receive()? {
                let now = monotonic_ns();
                if !ctx.admit_valid("an observation", &o.header, &[Module::Executor], &o) {
                    continue;
                }
                ctx.report_hop(o.header.cycle, HOP_OBSERVATION, o.header.stamp_ns, now);
                if let Some(c) = cycle.as_mut() {
                    c.accept_observation(o, now);
                }
            }
            while let Some(sample) = plan_sets.receive()? {
                let now = monotonic_ns();
                let h = *sample.user_header();
                if !ctx.admit_slice("a plan set", &h.header, &[Module::Replanner], &h, sample.payload()) {
                    continue;
                }
                ctx.report_hop(h.header.cycle, HOP_PLAN_SET, h.header.stamp_ns, now);
                if let Some(c) = cycle.as_mut() {
                    c.accept_plan_set(h, sample.payload(), now);
                }
            }
            while let Some(sample) = cand_in.receive()? {
                let now = monotonic_ns();
                let h = *sample.user_header();
                if !ctx.admit_slice("a candidate batch", &h.header, &[Module::Optimiser], &h, sample.payload()) {
                    continue;
                }
                ctx.report_hop(h.header.cycle, HOP_CANDIDATES, h.header.stamp_ns, now);
                if let Some(c) = cycle.as_mut() {
                    c.accept_candidates(h, sample.payload(), now);
                }
            }
            if !sync.finished {
                match cycle.take() {
                    None => {
                        if needed.iter().all(|m| sync.is_up(*m)) {
                            tracing::info!("every module is up: offline phase");
                            sync.run_start_ns = monotonic_ns();
                            let offline = Cycle {
                                kind: Kind::Offline,
                                expected: scene.start_state::<NX>(),
                                ..Sync::<NX, NU, S, BusPorts>::blank(0)
                            };
                            cycle = Some(sync.begin(offline)?);
                        }
                    }
                    Some(c) if sync.ready(&c) && !sync.realtime() && !link.has_room(c.k) => cycle = Some(c),
                    Some(c) if sync.ready(&c) => {
                        sync.run_start_ns = sync.run_start_ns.saturating_add(link.take_wait_ns(c.k));
                        cycle = sync.conclude(c)?;
                    }
                    Some(c) => {
                        // Realtime: an answer within the tolerance is used, a later one ends
                        // the run by its lateness (in `conclude`), none at all ends it here.
                        if sync.realtime() && c.kind != Kind::Offline && c.obs.is_none() && c.due_ns > 0 {
                            let wait = sync.answer_wait_ns();
                            if monotonic_ns() > deadline_after(c.due_ns, wait) {
                                let why = format!(
                                    "no observation from the bridge: none for cycle {} within {:.1} s of its due time",
                                    c.k,
                                    wait as f64 * 1e-9
                                );
                                sync.finish(&c, OUTCOME_BRIDGE_FAULT, &why)?;
                                return Ok(Step::idle(c.k));
                            }
                        }
                        cycle = Some(c);
                    }
                }
            }
            // Realtime: wake at the cycle's due time, then when the wait for the bridge's answer ends.
            let now = monotonic_ns();
            let step = match &cycle {
                Some(c) if c.due_ns > now => Step::by(c.due_ns, c.k),
                Some(c) if c.due_ns > 0 && c.obs.is_none() => {
                    Step::by(deadline_after(c.due_ns, sync.answer_wait_ns()).max(now + 1_000_000), c.k)
                }
                Some(c) => Step::idle(c.k),
                None => Step::idle(0),
            };
            Ok(step.or_by(resend_by))
        })
    }
}

/// The synchroniser's ports on the bus.
struct BusPorts<'a> {
    ctx: &'a Ctx,
    command: Outbox<Command>,
    target: SliceOutbox<TargetHeader, Edge>,
    link: &'a RecordLink,
}

impl SyncPorts for BusPorts<'_> {
    fn header(&self, cycle: u64) -> Header {
        self.ctx.bus.header(cycle)
    }
    fn command(&self, c: Command) -> Result<()> {
        Ok(self.command.send(c)?)
    }
    fn target(&self, h: TargetHeader, edges: &[Edge]) -> Result<usize> {
        let mut h = h;
        h.children = h.children.min(self.target.max_len() as u32);
        Ok(self.target.send(h, edges)?)
    }
    fn record(&self, r: CycleRecord) -> Result<()> {
        self.link.send(r)
    }
    fn summary(&self, s: RunSummary) -> Result<()> {
        self.link.finish(s);
        self.link.pump(self.ctx).map(drop)
    }
    fn report(&self, r: Report) {
        self.ctx.report(r)
    }
}

/// A synchroniser driven by calls instead of a bus: lockstep, every module up, each cycle
/// concluded once its inputs were handed to the [`Cycle`] (in-process composition).
pub struct LockstepSync<'a, const NX: usize, const NU: usize, S: System<NX, NU>, P: SyncPorts>(Sync<'a, NX, NU, S, P>);

impl<const NX: usize, const NU: usize, S: System<NX, NU>, P: SyncPorts> std::fmt::Debug
    for LockstepSync<'_, NX, NU, S, P>
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LockstepSync").finish_non_exhaustive()
    }
}

impl<'a, const NX: usize, const NU: usize, S: System<NX, NU>, P: SyncPorts> LockstepSync<'a, NX, NU, S, P> {
    /// Begins the offline phase; its target is in `ports`.
    pub fn start(scenario: &'a Scenario, system: &S, ports: P) -> Result<(Self, Cycle<NX, NU>)> {
        let mut sync = Sync::new(scenario, system, ports)?;
        for m in [Module::Bridge, Module::Executor, Module::Replanner, Module::Optimiser] {
            sync.up.insert(m as u32, true);
        }
        let offline = Cycle {
            kind: Kind::Offline,
            expected: scenario.scene.start_state::<NX>(),
            ..Sync::<NX, NU, S, P>::blank(0)
        };
        let first = sync.begin(offline)?;
        Ok((LockstepSync(sync), first))
    }

    /// Concludes `c` (all its inputs given) and begins the next cycle, or ends the run.
    pub fn step(&mut self, c: Cycle<NX, NU>) -> Result<Option<Cycle<NX, NU>>> {
        if !self.0.ready(&c) {
            return Err(crate::error::other(format!("cycle {} is missing an input", c.k)));
        }
        self.0.conclude(c)
    }
}
