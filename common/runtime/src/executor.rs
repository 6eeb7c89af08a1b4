//! The executor: owns the control clock and the safety fallback. It checks every command
//! before it actuates (dimension, finite numbers, control bounds, duration), checks every
//! state the plant sends back before the synchroniser sees it, holds the plant when no
//! command comes by the deadline, and latches a bridge fault: after one refused state the
//! plant is stopped once and nothing more is actuated or forwarded.
use crate::convert::from_bus;
use crate::error::Result;
use crate::node::Step;
use crate::scenario::ClockMode;
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use aura_model::{Scene, System};

/// What the executor makes of a state the bridge sent: usable, or refused with a reason.
pub fn check_state(state: &Vector, dim: usize) -> std::result::Result<(), String> {
    state.check(dim).map_err(|why| format!("the bridge sent an unusable state: {why}"))
}

/// Whether a command may be actuated: its mode, its control (dimension, finite, inside the
/// system's bounds) and its duration (finite, not negative, at most `max_duration_s`).
pub fn check_command<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    c: &Command,
    max_duration_s: f64,
) -> std::result::Result<(), String> {
    if c.mode != MODE_APPLY && c.mode != MODE_HOLD {
        return Err(format!("mode {} is neither apply nor hold", c.mode));
    }
    c.control.check(NU).map_err(|why| format!("control: {why}"))?;
    let u = from_bus::<NU>(&c.control);
    if system.clamp_control(&u) != u {
        return Err(format!("control {:?} is outside the system's bounds", u.as_slice()));
    }
    if !(c.duration_s.is_finite() && (0.0..=max_duration_s).contains(&c.duration_s)) {
        return Err(format!("duration_s = {} is not in [0, {max_duration_s}]", c.duration_s));
    }
    Ok(())
}

/// The executor process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    service::run_for_scene::<Job>(ctx)
}

struct Job;

impl service::SystemBody for Job {
    fn run<const NX: usize, const NU: usize, S: System<NX, NU>>(ctx: Ctx, system: &S, _scene: &Scene) -> Result<Exit> {
        let realtime = ctx.scenario.file.clock == ClockMode::Realtime;
        let wall_per_s = ctx.scenario.wall_per_plant_second();
        // A command holds the plant for one interval; anything longer is not ours.
        let max_duration_s = ctx.scenario.file.dt;
        // Realtime: an answer this long past its due time counts as late.
        let late_ns = scaled_ns(ctx.scenario.file.bridge_timing.late * ctx.scenario.file.dt, wall_per_s);
        let commands = ctx.bus.inbox::<Command>(&names::COMMAND)?;
        let plant = ctx.bus.inbox::<PlantState>(&names::PLANT_STATE)?;
        let actuate = ctx.bus.outbox::<Actuation>(&names::ACTUATION)?;
        let observe = ctx.bus.outbox::<Observation>(&names::OBSERVATION)?;
        let ctx = &ctx;

        let mut cycle = 0u64;
        let mut deadline_ns = 0u64;
        // The cycle whose actuation the plant has yet to answer: one answer per actuation,
        // so a state for any other cycle (stale, repeated or forged) is refused.
        let mut awaiting: Option<u64> = None;
        // When the answer to the actuation in flight is due (realtime; 0: at once or lockstep).
        let mut due_ns = 0u64;
        // Set by the first refused bridge state; the plant stays stopped from then on.
        let mut fault: Option<String> = None;
        let hold = |cycle: u64, why: &str| -> Result<()> {
            tracing::warn!(cycle, "safe hold: {why}");
            actuate.send(Actuation {
                header: ctx.bus.header(cycle),
                mode: MODE_SAFE_HOLD,
                _pad: 0,
                control: Vector::default(),
                duration_s: 0.0,
                end_ns: 0,
            })?;
            let now = monotonic_ns();
            ctx.report(Report {
                header: ctx.bus.header(cycle),
                unit: UNIT_NANOSECONDS,
                what: WHAT_WORK,
                start_ns: now,
                end_ns: now,
                flags: FLAG_SAFE_HOLD,
                ..Report::default()
            });
            Ok(())
        };
        ctx.serve(&[commands.listener(), plant.listener()], || {
            while let Some(c) = commands.receive()? {
                let received = monotonic_ns();
                if !ctx.admit_valid("a command", &c.header, &[Module::Synchroniser], &c) {
                    continue;
                }
                let _span = tracing::info_span!("cycle", module = "executor", cycle = c.header.cycle).entered();
                ctx.report_hop(c.header.cycle, HOP_COMMAND, c.header.stamp_ns, received);
                if c.header.cycle < cycle {
                    // The synchroniser's cycles only go up: this one is stale (or forged), and
                    // actuating it would take the plant's answer away from the cycle in flight.
                    let why = format!("a command for cycle {} after cycle {cycle}", c.header.cycle);
                    ctx.refuse("a command", &c.header, &why);
                    continue;
                }
                if let Some(why) = &fault {
                    tracing::warn!(cycle = c.header.cycle, "not actuated: the plant is stopped ({why})");
                    continue;
                }
                if let Err(why) = check_command(system, &c, max_duration_s) {
                    ctx.refuse("a command", &c.header, &why);
                    hold(c.header.cycle, &format!("refused command: {why}"))?;
                    deadline_ns = 0;
                    continue;
                }
                cycle = c.header.cycle;
                let one_interval = deadline_after(received, scaled_ns(c.duration_s, wall_per_s));
                let end_ns = match c.end_ns {
                    _ if !realtime => 0,
                    0 => one_interval,
                    // On the schedule, but never beyond one interval from now.
                    at => at.min(one_interval),
                };
                awaiting = Some(cycle);
                // An answer at once (a hold) is due when the actuation leaves.
                due_ns = if realtime { end_ns.max(received) } else { 0 };
                actuate.send(Actuation {
                    header: ctx.bus.header(cycle),
                    mode: c.mode,
                    _pad: 0,
                    control: c.control,
                    duration_s: c.duration_s,
                    end_ns,
                })?;
                deadline_ns = c.next_deadline_ns;
            }
            while let Some(p) = plant.receive()? {
                let received = monotonic_ns();
                if !ctx.admit("a plant state", &p.header, &[Module::Bridge]) {
                    continue;
                }
                if fault.is_some() {
                    ctx.refuse("a plant state", &p.header, "the bridge already sent an unusable state");
                    continue;
                }
                if awaiting != Some(p.header.cycle) {
                    let why = match awaiting {
                        Some(k) => format!("a state for cycle {} while cycle {k} is actuated", p.header.cycle),
                        None => format!("a state for cycle {} with no actuation to answer", p.header.cycle),
                    };
                    ctx.refuse("a plant state", &p.header, &why);
                    continue;
                }
                awaiting = None;
                let _span = tracing::info_span!("cycle", module = "executor", cycle = p.header.cycle).entered();
                ctx.report_hop(p.header.cycle, HOP_PLANT_STATE, p.header.stamp_ns, received);
                if due_ns > 0 {
                    let late = received.saturating_sub(due_ns) > late_ns;
                    if late {
                        let ms = received.saturating_sub(due_ns) as f64 * 1e-6;
                        tracing::warn!(cycle = p.header.cycle, late_ms = ms, "the bridge answered late");
                    }
                    ctx.report(Report {
                        header: ctx.bus.header(p.header.cycle),
                        unit: UNIT_NANOSECONDS,
                        what: WHAT_ANSWER,
                        start_ns: due_ns,
                        end_ns: received,
                        budget: late_ns,
                        flags: if late { FLAG_LATE } else { 0 },
                        ..Report::default()
                    });
                }
                let status = match check_state(&p.state, NX) {
                    Ok(()) => OBS_OK,
                    Err(why) => {
                        tracing::error!(cycle = p.header.cycle, "{why}: stopping the plant");
                        hold(p.header.cycle, &why)?;
                        fault = Some(why);
                        deadline_ns = 0;
                        OBS_REJECTED
                    }
                };
                observe.send(Observation {
                    header: ctx.bus.header(p.header.cycle),
                    status,
                    _pad: 0,
                    state: p.state,
                    bridge_stamp_ns: p.header.stamp_ns,
                    received_ns: received,
                })?;
            }
            if deadline_ns > 0 && monotonic_ns() > deadline_ns {
                let why = match awaiting {
                    Some(k) => format!("no command by the deadline: the bridge has not answered cycle {k}"),
                    None => "no command by the deadline".to_string(),
                };
                hold(cycle + 1, &why)?;
                deadline_ns = 0;
            }
            Ok(Step::by(deadline_ns, cycle))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::DoubleIntegrator;

    #[test]
    fn nan_and_wrong_dimension_are_refused_with_the_reason() {
        let mut v = Vector::from_slice(&[0.0, 1.0, 2.0]);
        assert!(check_state(&v, 3).is_ok());
        assert!(check_state(&v, 6).unwrap_err().contains("expected 6 numbers, got dimension 3"));
        v.v[2] = f64::NAN;
        assert!(check_state(&v, 3).unwrap_err().contains("component 2 is NaN"));
    }

    #[test]
    fn a_command_outside_the_bounds_or_too_long_is_refused() {
        let system = DoubleIntegrator {
            velocity: [-0.5, 0.5],
            acceleration: [-0.2, 0.2],
            position_weight: 1.0,
            velocity_weight: 1.0,
        };
        let ok = Command {
            header: Header::default(),
            mode: MODE_APPLY,
            _pad: 0,
            control: Vector::from_slice(&[0.1, -0.2, 0.0]),
            expected: Vector::default(),
            duration_s: 1.0,
            next_deadline_ns: 0,
            end_ns: 0,
        };
        assert_eq!(check_command(&system, &ok, 1.0), Ok(()));
        let with = |f: fn(&mut Command)| {
            let mut c = ok;
            f(&mut c);
            check_command(&system, &c, 1.0).unwrap_err()
        };
        assert!(with(|c| c.control.v[0] = 0.3).contains("outside the system's bounds"));
        assert!(with(|c| c.control.v[1] = f64::INFINITY).contains("component 1 is inf"));
        assert!(with(|c| c.control.dim = 2).contains("expected 3 numbers"));
        assert!(with(|c| c.duration_s = 2.0).contains("duration_s = 2"));
        assert!(with(|c| c.duration_s = f64::NAN).contains("duration_s = NaN"));
        assert!(with(|c| c.mode = MODE_SAFE_HOLD).contains("mode 2"));
    }
}
