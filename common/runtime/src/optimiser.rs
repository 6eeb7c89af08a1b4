//! The optimiser: while a control executes, samples b states around its predicted end
//! state and optimises b×c recovery controls towards the children of x_next (paper Alg. 3,
//! via aura-optimise). A target without children gets an empty batch at once, so the
//! synchroniser never waits for work that cannot be done.
use crate::convert::{from_bus, to_bus};
use crate::error::{other, Result};
use crate::node::Step;
use crate::replanner::instant_of;
use crate::scenario::{ClockMode, Scenario};
use crate::service::{self, Ctx, Exit};
use aura_bus::*;
use aura_model::{Scene, System};
use aura_optimise::{AdamSettings, Child, OptimiserSettings, RecoveryOptimiser, SystemLoss, Until};
use std::sync::atomic::AtomicBool;

/// Seeds of the optimiser's samples: one per cycle, independent of everything else.
pub fn sample_seed(seed: u64, cycle: u64) -> u64 {
    seed ^ 0x0A17_0000_0000_0000 ^ cycle.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The optimiser process's body.
pub fn run(ctx: Ctx) -> Result<Exit> {
    service::run_for_scene::<Job>(ctx)
}

struct Job;

/// The scene's loss, as its system declares it.
pub fn scene_loss<const NX: usize, const NU: usize, S: System<NX, NU>>(system: &S, _scene: &Scene) -> SystemLoss {
    SystemLoss::for_system(system)
}

/// The optimiser's work without any bus: one target in, one candidate batch out.
#[derive(Debug)]
pub struct OptimiserCore<const NX: usize, const NU: usize, S: System<NX, NU>> {
    optimiser: RecoveryOptimiser<NX, NU, S, SystemLoss>,
    seed: u64,
    realtime: bool,
}

/// A candidate batch as it goes on the bus.
#[derive(Debug, Clone, Default)]
pub struct CandidateAnswer {
    pub samples: u32,
    pub steps: u64,
    pub records: Vec<Candidate>,
}

impl<const NX: usize, const NU: usize, S: System<NX, NU>> OptimiserCore<NX, NU, S> {
    pub fn new(system: &S, scenario: &Scenario) -> Result<Self> {
        let f = &scenario.file;
        let settings = OptimiserSettings {
            samples: f.optimise.samples,
            sigma: scenario.noise_sigma(),
            iterations: f.optimise.steps,
            adam: AdamSettings { learning_rate: f.optimise.learning_rate, ..AdamSettings::default() },
            control_duration: f.dt,
        };
        let optimiser = RecoveryOptimiser::new(system.clone(), scene_loss(system, &scenario.scene), settings)
            .map_err(|e| other(format!("optimiser settings: {e}")))?;
        Ok(OptimiserCore { optimiser, seed: f.seed, realtime: f.clock == ClockMode::Realtime })
    }

    /// Candidates for a re-root target with children; an empty batch otherwise.
    pub fn answer(&self, t: &TargetHeader, children: &[Child<NX, NU>]) -> CandidateAnswer {
        self.answer_cancellable(t, children, &AtomicBool::new(false))
    }

    /// As [`OptimiserCore::answer`]; the descent ends early once `cancel` is raised.
    pub fn answer_cancellable(
        &self,
        t: &TargetHeader,
        children: &[Child<NX, NU>],
        cancel: &AtomicBool,
    ) -> CandidateAnswer {
        let mut out = CandidateAnswer::default();
        if t.kind != TARGET_REROOT || children.is_empty() {
            return out;
        }
        let deadline = (self.realtime && t.deadline_ns > 0).then(|| instant_of(t.deadline_ns));
        let predicted = from_bus::<NX>(&t.predicted);
        let until = Until { deadline, cancel: Some(cancel) };
        match self.optimiser.optimise_until(&predicted, children, sample_seed(self.seed, t.header.cycle), until) {
            Ok(c) => {
                out.samples = c.samples.len() as u32;
                out.steps = c.iterations as u64;
                for (row, u) in c.controls.iter().enumerate() {
                    let (s, j) = (row / c.children, row % c.children);
                    out.records.push(Candidate {
                        sample: s as u32,
                        child: j as u32,
                        start: to_bus(&c.samples[s]),
                        control: to_bus(u),
                        end_error: c.errors[row],
                    });
                }
            }
            Err(e) => tracing::warn!("no candidates this cycle: {e}"),
        }
        out
    }
}

/// The children a target carries.
pub fn children_of<const NX: usize, const NU: usize>(t: &TargetHeader, edges: &[Edge]) -> Vec<Child<NX, NU>> {
    edges
        .iter()
        .take(t.children as usize)
        .map(|e| Child { state: from_bus::<NX>(&e.state), control: from_bus::<NU>(&e.control) })
        .collect()
}

impl service::SystemBody for Job {
    fn run<const NX: usize, const NU: usize, S: System<NX, NU>>(ctx: Ctx, system: &S, _scene: &Scene) -> Result<Exit> {
        let f = &ctx.scenario.file;
        let core = OptimiserCore::<NX, NU, S>::new(system, &ctx.scenario)?;
        let targets = ctx.bus.slice_inbox::<TargetHeader, Edge>(&names::TARGET)?;
        let out = ctx.bus.slice_outbox::<CandidateHeader, Candidate>(
            &names::CANDIDATES,
            f.optimise.samples * f.limits.max_children,
        )?;
        let ctx = &ctx;
        ctx.serve(&[targets.listener()], || {
            while let Some(sample) = targets.receive()? {
                let received = monotonic_ns();
                let t = *sample.user_header();
                let admitted = ctx.admit_slice("a target", &t.header, &[Module::Synchroniser], &t, sample.payload());
                let children = children_of::<NX, NU>(&t, sample.payload());
                drop(sample);
                if !admitted {
                    continue;
                }
                if t.kind == TARGET_FINISH || (t.only != 0 && t.only != Module::Optimiser as u32) {
                    continue;
                }
                let cycle = t.header.cycle;
                let _span = tracing::info_span!("cycle", module = "optimiser", cycle).entered();
                ctx.report_hop(cycle, HOP_TARGET, t.header.stamp_ns, received);
                let start = monotonic_ns();
                let a = match ctx.work(cycle, |cancel| core.answer_cancellable(&t, &children, cancel))? {
                    Ok(a) => a,
                    Err(exit) => return Ok(Step::exit(exit)),
                };
                let header = CandidateHeader {
                    header: ctx.bus.header(cycle),
                    samples: a.samples,
                    children: children.len() as u32,
                    steps: a.steps,
                    target_received_ns: received,
                    work_start_ns: start,
                };
                out.send(header, &a.records)?;
                ctx.report_span(
                    cycle,
                    WHAT_WORK,
                    start,
                    monotonic_ns(),
                    f.optimise.steps as u64,
                    UNIT_ITERATIONS,
                    a.steps,
                );
                tracing::debug!(samples = a.samples, children = children.len(), steps = a.steps, "candidates sent");
            }
            Ok(Step::idle(0))
        })
    }
}
