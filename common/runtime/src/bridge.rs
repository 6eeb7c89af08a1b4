//! The bridge side of the protocol around any plant ([`Plant`], the contract of the
//! `aura-bridge` SDK crate), and the built-in sim bridge as one such plant: the nominal
//! model plus seeded Gaussian noise with the scene's σ (Γ(x, u) + w, w ~ N(0, diag σ²)),
//! answered at the end of each interval.
use crate::convert::from_bus;
use crate::error::{other, Result};
use crate::node::Step;
use crate::scenario::Scenario;
use crate::service::{Ctx, Exit};
use aura_bus::{
    monotonic_ns, names, Actuation, Module, PlantState, Vector, MODE_HOLD, MODE_SAFE_HOLD, UNIT_NANOSECONDS, WHAT_WORK,
};
use aura_model::{rng, Control, Scene, State, System, SystemVisitor};
use rand_distr::{Distribution, Normal};
use std::collections::VecDeque;

/// Random streams of the plant noise start here (one stream per cycle, so a result never
/// depends on what happened before, not even on a bridge restart).
const NOISE_STREAM_BASE: u64 = 1 << 40;

/// What a plant's hook may fail with: any error; the bridge exits non-zero naming it.
pub type PlantError = Box<dyn std::error::Error + Send + Sync>;

/// What a plant is told when the run starts.
#[derive(Debug, Clone, Copy)]
pub struct Start<'a> {
    /// The run's scene (`RUN_DIR/scene.json`): system, start state, bounds, obstacles, goal.
    pub scene: &'a Scene,
    /// The resolved scenario (`RUN_DIR/scenario.toml`): seed, Δt, clock, noise, …
    pub scenario: &'a Scenario,
}

/// A plant behind the bus: a simulator or a robot. [`serve`] does everything else (ports,
/// heartbeats, checks of each actuation, answers at their due time, stop, signals).
pub trait Plant {
    /// The state at the start of the run (the scene's `start` for a simulator; measured for
    /// a robot): the system's state dimension, finite numbers.
    fn start(&mut self, run: &Start<'_>) -> std::result::Result<Vec<f64>, PlantError>;

    /// Apply `control` (the system's control dimension) for `dt` seconds of plant time;
    /// the state at the end of the interval.
    fn step(&mut self, control: &[f64], dt: f64) -> std::result::Result<Vec<f64>, PlantError>;

    /// The synchroniser's hold: do not drive the plant for `dt`; the state at the end, or
    /// `None` for "where it was" (the default: a simulator stays exactly where it is).
    fn hold(&mut self, dt: f64) -> std::result::Result<Option<Vec<f64>>, PlantError> {
        let _ = dt;
        Ok(None)
    }

    /// The executor's hold: stop now (brake, e-stop); never answered. Default: nothing.
    fn safe_hold(&mut self) -> std::result::Result<(), PlantError> {
        Ok(())
    }

    /// Called with each admitted actuation's cycle before `step`, `hold` or `safe_hold`
    /// (a simulator's per-cycle random stream, a robot's log). Default: nothing.
    fn begin_cycle(&mut self, cycle: u64) {
        let _ = cycle;
    }
}

impl<P: Plant + ?Sized> Plant for Box<P> {
    fn start(&mut self, run: &Start<'_>) -> std::result::Result<Vec<f64>, PlantError> {
        (**self).start(run)
    }
    fn step(&mut self, control: &[f64], dt: f64) -> std::result::Result<Vec<f64>, PlantError> {
        (**self).step(control, dt)
    }
    fn hold(&mut self, dt: f64) -> std::result::Result<Option<Vec<f64>>, PlantError> {
        (**self).hold(dt)
    }
    fn safe_hold(&mut self) -> std::result::Result<(), PlantError> {
        (**self).safe_hold()
    }
    fn begin_cycle(&mut self, cycle: u64) {
        (**self).begin_cycle(cycle)
    }
}

/// `what`'s state as a bus vector, if it has `nx` finite numbers; otherwise the reason.
fn checked(what: &str, state: std::result::Result<Vec<f64>, PlantError>, nx: usize) -> Result<Vector> {
    let x = state.map_err(|e| other(format!("{what}: {e}")))?;
    if x.len() != nx {
        return Err(other(format!("{what} returned {} numbers; the scene's state has {nx}", x.len())));
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(other(format!("{what} returned a state with component {i} = {}", x[i])));
    }
    Ok(Vector::from_slice(&x))
}

/// Runs the bridge protocol around `plant` until the supervisor's stop or a signal; a
/// plant error or a state that cannot be sent ends it with the reason.
pub fn serve<P: Plant>(ctx: Ctx, mut plant: P) -> Result<Exit> {
    let nx = ctx.limits.nx;
    let mut last = checked("start", plant.start(&Start { scene: &ctx.scenario.scene, scenario: &ctx.scenario }), nx)?;
    let actuation = ctx.bus.inbox::<Actuation>(&names::ACTUATION)?;
    let out = ctx.bus.outbox::<PlantState>(&names::PLANT_STATE)?;
    let ctx = &ctx;
    // Answers not yet due (realtime), in the order they fall due: a second actuation
    // within one interval must not overwrite the first one's answer.
    let mut pending: VecDeque<(u64, PlantState)> = VecDeque::new();
    ctx.serve(&[actuation.listener()], || {
        while let Some(a) = actuation.receive()? {
            let received = monotonic_ns();
            if !ctx.admit_valid("an actuation", &a.header, &[Module::Executor], &a) {
                continue;
            }
            let cycle = a.header.cycle;
            ctx.report_hop(cycle, aura_bus::HOP_ACTUATION, a.header.stamp_ns, received);
            let _span = tracing::info_span!("cycle", module = "bridge", cycle).entered();
            plant.begin_cycle(cycle);
            if a.mode == MODE_SAFE_HOLD {
                // The plant stops where it is; the executor waits for no answer.
                tracing::warn!("safe hold");
                plant.safe_hold().map_err(|e| other(format!("cycle {cycle}: safe_hold: {e}")))?;
                continue;
            }
            let hold = a.mode == MODE_HOLD;
            if hold {
                if let Some(x) = plant.hold(a.duration_s).transpose() {
                    last = checked(&format!("cycle {cycle}: hold"), x, nx)?;
                }
            } else {
                let u = a.control.as_slice();
                last = checked(&format!("cycle {cycle}: step"), plant.step(u, a.duration_s), nx)?;
            }
            ctx.report_span(cycle, WHAT_WORK, received, monotonic_ns(), 0, UNIT_NANOSECONDS, 1);
            tracing::debug!(hold, state = ?last.as_slice(), "stepped");
            let msg = PlantState { header: ctx.bus.header(cycle), state: last };
            let at = pending.partition_point(|(due, _)| *due <= a.end_ns);
            pending.insert(at, (a.end_ns, msg));
        }
        while pending.front().is_some_and(|(due, _)| monotonic_ns() >= *due) {
            let (_, mut msg) = pending.pop_front().expect("front exists");
            msg.header = ctx.bus.header(msg.header.cycle);
            out.send(msg)?;
        }
        Ok(match pending.front() {
            Some((due, m)) => Step::by((*due).max(1), m.header.cycle),
            None => Step::idle(0),
        })
    })
}

/// The simulated plant.
#[derive(Debug, Clone)]
pub struct SimPlant<const NX: usize, const NU: usize, S: System<NX, NU>> {
    pub system: S,
    pub state: State<NX>,
    pub sigma: State<NX>,
    pub seed: u64,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> SimPlant<NX, NU, S> {
    /// Applies `u` for `dt` in cycle `cycle` (or holds), returns the new state.
    pub fn step(&mut self, cycle: u64, hold: bool, u: &Control<NU>, dt: f64) -> State<NX> {
        if hold {
            return self.state;
        }
        let mut x = self.system.propagate(&self.state, u, dt);
        let mut r = rng::stream(self.seed, NOISE_STREAM_BASE + cycle);
        for i in 0..NX {
            if self.sigma[i] > 0.0 {
                x[i] += Normal::new(0.0, self.sigma[i]).expect("σ is finite and positive").sample(&mut r);
            }
        }
        self.state = self.system.normalize(x);
        self.state
    }
}

/// [`SimPlant`] as a [`Plant`]: the cycle of the actuation picks the noise stream.
#[derive(Debug)]
struct Sim<const NX: usize, const NU: usize, S: System<NX, NU>> {
    plant: SimPlant<NX, NU, S>,
    cycle: u64,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> Plant for Sim<NX, NU, S> {
    fn start(&mut self, _: &Start<'_>) -> std::result::Result<Vec<f64>, PlantError> {
        Ok(self.plant.state.as_slice().to_vec())
    }
    fn step(&mut self, control: &[f64], dt: f64) -> std::result::Result<Vec<f64>, PlantError> {
        let mut v = Vector::default();
        v.v[..control.len()].copy_from_slice(control);
        Ok(self.plant.step(self.cycle, false, &from_bus::<NU>(&v), dt).as_slice().to_vec())
    }
    fn begin_cycle(&mut self, cycle: u64) {
        self.cycle = cycle;
    }
}

/// The built-in plant for whatever system the run's scene has (chosen in `start`).
#[derive(Debug, Default)]
pub struct BuiltinPlant {
    sim: Option<Box<dyn Plant>>,
}

impl std::fmt::Debug for dyn Plant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Plant")
    }
}

impl Plant for BuiltinPlant {
    fn start(&mut self, run: &Start<'_>) -> std::result::Result<Vec<f64>, PlantError> {
        struct Make<'a>(&'a Scenario);
        impl SystemVisitor for Make<'_> {
            type Output = Box<dyn Plant>;
            fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, scene: &Scene) -> Self::Output {
                let sigma = State::<NX>::from_column_slice(&self.0.noise_sigma());
                let plant =
                    SimPlant { system: s.clone(), state: scene.start_state::<NX>(), sigma, seed: self.0.file.seed };
                Box::new(Sim { plant, cycle: 0 })
            }
        }
        let sim = self.sim.insert(run.scene.visit(Make(run.scenario)));
        sim.start(run)
    }
    fn step(&mut self, control: &[f64], dt: f64) -> std::result::Result<Vec<f64>, PlantError> {
        self.sim.as_mut().ok_or("step before start")?.step(control, dt)
    }
    fn begin_cycle(&mut self, cycle: u64) {
        if let Some(s) = self.sim.as_mut() {
            s.begin_cycle(cycle);
        }
    }
}

/// The built-in bridge process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    serve(ctx, BuiltinPlant::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::DoubleIntegrator;

    fn plant(sigma: f64) -> SimPlant<6, 3, DoubleIntegrator> {
        SimPlant {
            system: DoubleIntegrator {
                velocity: [-0.5, 0.5],
                acceleration: [-0.2, 0.2],
                position_weight: 1.0,
                velocity_weight: 1.0,
            },
            state: State::<6>::zeros(),
            sigma: State::<6>::from_column_slice(&[0.0, 0.0, 0.0, sigma, sigma, sigma]),
            seed: 9,
        }
    }

    #[test]
    fn noise_is_seeded_per_cycle_and_hold_keeps_the_state() {
        let u = Control::<3>::new(0.1, 0.0, -0.1);
        let (mut a, mut b) = (plant(0.003), plant(0.003));
        let xa = a.step(5, false, &u, 1.0);
        assert_eq!(xa, b.step(5, false, &u, 1.0), "same seed and cycle, same noise");
        let nominal = plant(0.0).step(5, false, &u, 1.0);
        assert_ne!(xa, nominal, "noise applied");
        assert_eq!(&xa.as_slice()[..3], &nominal.as_slice()[..3], "σ only on velocities");
        assert_eq!(a.step(6, true, &u, 1.0), xa);
    }

    #[test]
    fn the_sim_plant_behind_the_trait_is_the_sim_plant() {
        let u = Control::<3>::new(0.1, 0.0, -0.1);
        let mut sim = Sim { plant: plant(0.003), cycle: 0 };
        sim.begin_cycle(5);
        let x = Plant::step(&mut sim, u.as_slice(), 1.0).expect("steps");
        assert_eq!(x, plant(0.003).step(5, false, &u, 1.0).as_slice(), "same noise stream, same state");
        assert_eq!(sim.hold(1.0).expect("holds"), None, "a hold keeps the state");
    }

    #[test]
    fn a_state_that_cannot_be_sent_is_an_error_naming_it() {
        let e = checked("cycle 3: step", Ok(vec![0.0, f64::NAN, 0.0]), 3).unwrap_err().to_string();
        assert!(e.contains("cycle 3: step returned a state with component 1 = NaN"), "{e}");
        let e = checked("start", Ok(vec![0.0; 2]), 3).unwrap_err().to_string();
        assert!(e.contains("start returned 2 numbers; the scene's state has 3"), "{e}");
    }
}
