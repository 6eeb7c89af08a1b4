//! The MPPI baseline as a process (`aura-mppi`, strategy `mppi`): in place of replanner,
//! optimiser and synchroniser, on the same bridge and executor (so the same plant-noise
//! stream for a seed). It joins the bus as [`Module::Synchroniser`] (it takes that slot:
//! the executor accepts its commands, the supervisor its cycle records, reports and
//! summary), waits until bridge and executor are up, then every cycle k = 1, 2, …:
//!
//! 1. computes the control with [`aura_mppi::Mppi::control`] from the latest observed
//!    state (cycle 1: the scene's start), cycle seed `seed ⊕ k`; deadline: realtime
//!    `optimise.fraction × dt × time_scale` of wall time from the start of the
//!    computation (iterations up to `[mppi] iterations`), lockstep the run's wall limit
//!    only (exactly the settings' iterations unless that limit comes first); a stop order or
//!    SIGTERM ends the iterations after the one in flight;
//! 2. publishes command k (apply, Δt, expected = Γ(x, u), the MPPI nominal next state;
//!    realtime: the cycle's slot on the absolute schedule and the executor's deadline, as
//!    the synchroniser does) and a work report (`cycles.csv`: module `synchroniser`,
//!    `work`, the computation's span, budget = the deadline in ns (realtime) or the
//!    iterations (lockstep), done = iterations run);
//! 3. waits for observation k and records cycle k (`CycleRecord`: source `SOURCE_MPPI`,
//!    the controller's own control; plan 0; nominal = the expected state);
//! 4. ends at the goal region, the cycle limit, the wall limit, or a rejected (or missing,
//!    realtime) observation, with the synchroniser's summary: cost = Σ metric distance
//!    between consecutive observed states, mean tracking error (observed vs expected),
//!    offline_s = 0, execution_s = the cycles' spans from the start of each computation to
//!    its observation (MPPI's compute is counted in the task's wall time).
use crate::convert::{from_bus, to_bus};
use crate::error::{other, Result};
use crate::node::Step;
use crate::records::RecordLink;
use crate::scenario::ClockMode;
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use aura_model::{Control, Scene, State, System};
use aura_mppi::Mppi;
use aura_planning::Problem;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The MPPI process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    service::run_for_scene::<Job>(ctx)
}

struct Job;

/// The cycle in flight: its command is out, its observation awaited.
struct Cycle<const NX: usize, const NU: usize> {
    k: u64,
    /// When the computation of its control began.
    start_ns: u64,
    /// Realtime: when the observation is due (0 in lockstep).
    due_ns: u64,
    control: Control<NU>,
    expected: State<NX>,
    obs: Option<(Observation, u64)>,
}

#[derive(Default)]
struct Totals {
    execution_ns: u64,
    cost: f64,
    tracking_sum: f64,
    tracking_n: u64,
}

impl service::SystemBody for Job {
    fn run<const NX: usize, const NU: usize, S: System<NX, NU>>(ctx: Ctx, system: &S, scene: &Scene) -> Result<Exit> {
        let ctx = &ctx;
        let f = &ctx.scenario.file;
        let settings = ctx.scenario.mppi_settings()?;
        let mut mppi = Mppi::new(system.clone(), scene, settings.clone()).map_err(|e| other(format!("MPPI: {e}")))?;
        let problem = Problem::from_scene(system, scene);
        let realtime = f.clock == ClockMode::Realtime;
        let wall_ns = |plant_s: f64| scaled_ns(plant_s, f.time_scale);
        let dt_ns = wall_ns(f.dt);
        let grace_ns = dt_ns.max(500_000_000);
        let budget_ns = wall_ns(f.dt * f.optimise.fraction);
        // Cycle k0 + n of a schedule anchored at t0.
        let slot_of = |t0: u64, n: u64| deadline_after(t0, n.saturating_mul(dt_ns));

        let observations = ctx.bus.inbox::<Observation>(&names::OBSERVATION)?;
        let health = ctx.bus.inbox::<Health>(&names::HEALTH)?;
        let command = ctx.bus.outbox::<Command>(&names::COMMAND)?;
        let link = RecordLink::open(ctx)?;
        tracing::info!(
            horizon = settings.horizon,
            samples = settings.samples,
            lambda = settings.lambda,
            sigma = ?settings.sigma,
            iterations = settings.iterations,
            "MPPI in the synchroniser's slot"
        );

        let mut up: BTreeMap<u32, bool> = BTreeMap::new();
        let mut started = false;
        let mut finished = false;
        let mut cycle: Option<Cycle<NX, NU>> = None;
        let mut observed = scene.start_state::<NX>();
        let mut totals = Totals::default();
        let mut run_start_ns = monotonic_ns();
        // Realtime: cycle k starts at t0 + (k − k0)·Δt·time_scale (see the synchroniser).
        let mut schedule: Option<(u64, u64)> = None;
        let mut missed = 0u64;

        let finish = |k: u64, totals: &Totals, outcome: u32, detail: &str| -> Result<()> {
            let mut s = RunSummary {
                header: ctx.bus.header(k),
                outcome,
                records: 0,
                cycles: k,
                offline_s: 0.0,
                execution_s: totals.execution_ns as f64 * 1e-9,
                blocking_replan_s: 0.0,
                cost: totals.cost,
                mean_tracking_error: if totals.tracking_n > 0 {
                    totals.tracking_sum / totals.tracking_n as f64
                } else {
                    0.0
                },
                late_optimiser: 0,
                late_replanner: 0,
                restart_plans: 0,
                safe_holds: 0,
                detail: [0; 96],
            };
            s.set_detail(detail);
            link.finish(s);
            link.pump(ctx)?;
            tracing::info!(outcome, cycles = k, cost = totals.cost, detail, "run finished");
            Ok(())
        };

        // Computes and publishes cycle k's command from `x`; `Err(exit)` if stopped meanwhile.
        let begin = |k: u64,
                     run_start_ns: u64,
                     x: State<NX>,
                     mppi: &mut Mppi<NX, NU, S>,
                     schedule: &mut Option<(u64, u64)>,
                     missed: &mut u64|
         -> Result<std::result::Result<Cycle<NX, NU>, Exit>> {
            let start_ns = monotonic_ns();
            let cycle_end = realtime.then(|| Instant::now().checked_add(Duration::from_nanos(budget_ns))).flatten();
            // No cycle may run past the run's wall limit.
            let wall_end =
                Instant::now().checked_add(Duration::from_nanos(wall_left_ns(run_start_ns, start_ns, f.max_wall_s)));
            let deadline = match (cycle_end, wall_end) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            let cycle_seed = f.seed ^ k;
            let step = match ctx.work(k, |stop| mppi.control_until(&x, cycle_seed, deadline, stop))? {
                Ok(step) => step,
                Err(exit) => return Ok(Err(exit)),
            };
            let end_ns = monotonic_ns();
            let expected = system.propagate(&x, &step.control, f.dt);
            let now = monotonic_ns();
            let slot = if realtime {
                match *schedule {
                    Some((k0, t0)) if k > k0 && now <= deadline_after(slot_of(t0, k - k0), dt_ns) => {
                        slot_of(t0, k - k0)
                    }
                    prev => {
                        if let Some((k0, t0)) = prev {
                            *missed += 1;
                            let slot = slot_of(t0, k.saturating_sub(k0));
                            tracing::warn!(
                                cycle = k,
                                late_ms = now.saturating_sub(slot) as f64 * 1e-6,
                                missed = *missed,
                                "missed its slot: re-anchoring the schedule"
                            );
                        }
                        *schedule = Some((k, now));
                        now
                    }
                }
            } else {
                now
            };
            let due_ns = if realtime { deadline_after(slot, dt_ns) } else { 0 };
            command.send(Command {
                header: ctx.bus.header(k),
                mode: MODE_APPLY,
                _pad: 0,
                control: to_bus(&step.control),
                expected: to_bus(&expected),
                duration_s: f.dt,
                next_deadline_ns: if realtime { deadline_after(due_ns, dt_ns.max(100_000_000)) } else { 0 },
                end_ns: due_ns,
            })?;
            let (unit, budget) =
                if realtime { (UNIT_NANOSECONDS, budget_ns) } else { (UNIT_ITERATIONS, settings.iterations as u64) };
            ctx.report_span(k, WHAT_WORK, start_ns, end_ns, budget, unit, step.iterations as u64);
            tracing::debug!(
                cycle = k,
                iterations = step.iterations,
                deadline_hit = step.deadline_hit,
                stopped = step.stopped,
                cost = step.cost,
                ms = step.elapsed.as_secs_f64() * 1e3,
                "MPPI control"
            );
            Ok(Ok(Cycle { k, start_ns, due_ns, control: step.control, expected, obs: None }))
        };

        ctx.serve(&[observations.listener(), health.listener(), link.listener()], || {
            let resend_by = link.pump(ctx)?;
            while let Some(h) = health.receive()? {
                if !ctx.admit_valid("a health message", &h.header, &[Module::Supervisor], &h) {
                    continue;
                }
                let is_up = h.state == HEALTH_UP;
                if up.insert(h.module, is_up).unwrap_or(false) != is_up {
                    tracing::info!(module = ?Module::from_u32(h.module), up = is_up, "health");
                }
            }
            while let Some(o) = observations.receive()? {
                let now = monotonic_ns();
                if !ctx.admit_valid("an observation", &o.header, &[Module::Executor], &o) {
                    continue;
                }
                ctx.report_hop(o.header.cycle, HOP_OBSERVATION, o.header.stamp_ns, now);
                if let Some(c) = cycle.as_mut().filter(|c| c.k == o.header.cycle && c.obs.is_none()) {
                    c.obs = Some((o, now));
                }
            }
            if finished {
                return Ok(Step::idle(0).or_by(resend_by));
            }
            let is_up = |m: Module| up.get(&(m as u32)).copied().unwrap_or(false);
            match cycle.take() {
                None if !started && is_up(Module::Bridge) && is_up(Module::Executor) => {
                    started = true;
                    run_start_ns = monotonic_ns();
                    tracing::info!("bridge and executor are up: cycle 1");
                    if problem.in_goal(&observed) {
                        finish(0, &totals, OUTCOME_GOAL, "the start is in the goal region")?;
                        finished = true;
                        return Ok(Step::idle(0));
                    }
                    match begin(1, run_start_ns, observed, &mut mppi, &mut schedule, &mut missed)? {
                        Ok(c) => cycle = Some(c),
                        Err(exit) => return Ok(Step::exit(exit)),
                    }
                }
                None => {}
                // Lockstep: wait for the supervisor to take the records.
                Some(c) if c.obs.is_some() && !realtime && !link.has_room(c.k) => cycle = Some(c),
                Some(c) if c.obs.is_some() => {
                    run_start_ns = run_start_ns.saturating_add(link.take_wait_ns(c.k));
                    let (obs, received_ns) = c.obs.expect("checked");
                    if obs.status != OBS_OK {
                        let why = match obs.state.check(NX) {
                            Err(why) => format!("the bridge sent an unusable state: {why}"),
                            Ok(()) => "the bridge sent an unusable state".to_string(),
                        };
                        finish(c.k, &totals, OUTCOME_BRIDGE_FAULT, &why)?;
                        finished = true;
                        return Ok(Step::idle(c.k));
                    }
                    let x = from_bus::<NX>(&obs.state);
                    totals.execution_ns += monotonic_ns().saturating_sub(c.start_ns);
                    totals.tracking_sum += system.distance(&x, &c.expected);
                    totals.tracking_n += 1;
                    totals.cost += system.distance(&observed, &x);
                    observed = x;
                    link.send(CycleRecord {
                        header: ctx.bus.header(c.k),
                        observed: to_bus(&x),
                        nominal: to_bus(&c.expected),
                        control: to_bus(&c.control),
                        plan: 0,
                        source: SOURCE_MPPI,
                        fallbacks: 0,
                        seq: 0,
                        last_input_ns: received_ns,
                        decided_ns: 0,
                    })?;
                    let ending = if problem.in_goal(&x) {
                        Some((OUTCOME_GOAL, ""))
                    } else if c.k >= f.max_cycles {
                        Some((OUTCOME_CYCLE_LIMIT, "cycle limit"))
                    } else if seconds_between(run_start_ns, monotonic_ns()) > f.max_wall_s {
                        Some((OUTCOME_TIME_LIMIT, "wall-clock limit"))
                    } else {
                        None
                    };
                    if let Some((outcome, detail)) = ending {
                        finish(c.k, &totals, outcome, detail)?;
                        finished = true;
                        return Ok(Step::idle(c.k));
                    }
                    match begin(c.k + 1, run_start_ns, x, &mut mppi, &mut schedule, &mut missed)? {
                        Ok(next) => {
                            // Last input (the observation) → the next command published.
                            ctx.report(Report {
                                header: ctx.bus.header(c.k),
                                unit: UNIT_NANOSECONDS,
                                what: WHAT_DECISION,
                                start_ns: received_ns,
                                end_ns: monotonic_ns(),
                                ..Report::default()
                            });
                            cycle = Some(next);
                        }
                        Err(exit) => return Ok(Step::exit(exit)),
                    }
                }
                Some(c) => {
                    // Realtime: the plant must answer within its interval and a grace.
                    if realtime && c.due_ns > 0 && monotonic_ns() > deadline_after(c.due_ns, grace_ns) {
                        finish(c.k, &totals, OUTCOME_BRIDGE_FAULT, "no observation from the bridge")?;
                        finished = true;
                        return Ok(Step::idle(c.k));
                    }
                    cycle = Some(c);
                }
            }
            let now = monotonic_ns();
            let step = match &cycle {
                Some(c) if c.due_ns > 0 => Step::by(deadline_after(c.due_ns, grace_ns).max(now + 1_000_000), c.k),
                Some(c) => Step::idle(c.k),
                None => Step::idle(0),
            };
            Ok(step.or_by(resend_by))
        })
    }
}

/// Nanoseconds left at `now_ns` of a run that started at `start_ns` and may last `max_wall_s`.
fn wall_left_ns(start_ns: u64, now_ns: u64, max_wall_s: f64) -> u64 {
    let limit_ns = (max_wall_s * 1e9).min(u64::MAX as f64) as u64;
    limit_ns.saturating_sub(now_ns.saturating_sub(start_ns))
}

#[cfg(test)]
mod tests {
    use super::wall_left_ns;

    #[test]
    fn the_wall_limit_leaves_what_remains_and_never_less_than_nothing() {
        assert_eq!(wall_left_ns(0, 2_000_000_000, 5.0), 3_000_000_000);
        assert_eq!(wall_left_ns(0, 9_000_000_000, 5.0), 0);
        assert_eq!(wall_left_ns(10, 5, 1e300), u64::MAX);
    }
}
