//! The executor: owns the control clock and the safety fallback. It forwards each command to
//! the plant, checks every state the plant sends back (dimension, finite numbers) before the
//! synchroniser sees it, and holds the plant when no command comes by the deadline.
use crate::error::Result;
use crate::scenario::ClockMode;
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use std::time::Duration;

/// What the executor makes of a state the bridge sent: usable, or refused with a reason.
pub fn check_state(state: &Vector, dim: usize) -> std::result::Result<(), String> {
    state.check(dim).map_err(|why| format!("the bridge sent an unusable state: {why}"))
}

/// The executor process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    let dim = ctx.scenario.scene.start.len();
    let realtime = ctx.scenario.file.clock == ClockMode::Realtime;
    let wall_per_s = ctx.scenario.wall_per_plant_second();
    let commands = ctx.bus.inbox::<Command>(&names::COMMAND)?;
    let plant = ctx.bus.inbox::<PlantState>(&names::PLANT_STATE)?;
    let actuate = ctx.bus.outbox::<Actuation>(&names::ACTUATION)?;
    let observe = ctx.bus.outbox::<Observation>(&names::OBSERVATION)?;
    let waitset = service::waitset()?;
    let _g1 = waitset.attach_notification(commands.listener());
    let _g2 = waitset.attach_notification(plant.listener());
    let _g3 = waitset.attach_notification(ctx.control_listener());
    ctx.heartbeat(0);

    let mut cycle = 0u64;
    let mut deadline_ns = 0u64;
    let hold = |cycle: u64, why: &str| -> Result<()> {
        tracing::warn!(cycle, "safe hold: {why}");
        actuate.send(Actuation {
            header: ctx.bus.header(cycle),
            mode: MODE_HOLD,
            _pad: 0,
            control: Vector::default(),
            duration_s: 0.0,
            end_ns: 0,
        })?;
        ctx.report(Report {
            header: ctx.bus.header(cycle),
            unit: UNIT_NANOSECONDS,
            what: WHAT_WORK,
            start_ns: monotonic_ns(),
            end_ns: monotonic_ns(),
            flags: FLAG_SAFE_HOLD,
            ..Report::default()
        });
        Ok(())
    };
    loop {
        let timeout = if deadline_ns > 0 {
            Duration::from_nanos(deadline_ns.saturating_sub(monotonic_ns()))
        } else {
            service::HEARTBEAT_PERIOD
        };
        if let Some(exit) = service::sleep(&waitset, timeout)? {
            return Ok(exit);
        }
        if ctx.stop_requested() {
            return Ok(Exit::Stopped);
        }
        commands.take_events();
        while let Some(c) = commands.receive()? {
            let received = monotonic_ns();
            if let Err(why) = c.header.check(ctx.bus.run_id) {
                tracing::warn!("ignoring a command: {why}");
                continue;
            }
            cycle = c.header.cycle;
            let _span = tracing::info_span!("cycle", module = "executor", cycle).entered();
            ctx.report_hop(cycle, HOP_COMMAND, c.header.stamp_ns, received);
            let end_ns = if realtime { received + (c.duration_s * wall_per_s * 1e9) as u64 } else { 0 };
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
        plant.take_events();
        while let Some(p) = plant.receive()? {
            let received = monotonic_ns();
            if let Err(why) = p.header.check(ctx.bus.run_id) {
                tracing::warn!("ignoring a plant state: {why}");
                continue;
            }
            let _span = tracing::info_span!("cycle", module = "executor", cycle = p.header.cycle).entered();
            ctx.report_hop(p.header.cycle, HOP_PLANT_STATE, p.header.stamp_ns, received);
            let status = match check_state(&p.state, dim) {
                Ok(()) => OBS_OK,
                Err(why) => {
                    tracing::error!(cycle = p.header.cycle, "{why}");
                    hold(p.header.cycle, &why)?;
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
            hold(cycle + 1, "no command by the deadline")?;
            deadline_ns = 0;
        }
        ctx.heartbeat(cycle);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_and_wrong_dimension_are_refused_with_the_reason() {
        let mut v = Vector::from_slice(&[0.0, 1.0, 2.0]);
        assert!(check_state(&v, 3).is_ok());
        assert!(check_state(&v, 6).unwrap_err().contains("expected 6 numbers, got dimension 3"));
        v.v[2] = f64::NAN;
        assert!(check_state(&v, 3).unwrap_err().contains("component 2 is NaN"));
    }
}
