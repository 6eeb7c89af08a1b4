//! The same module logic composed in one process, lockstep, without a bus: for experiments
//! that run many trials across cores. Each message the processes would exchange is built
//! and consumed exactly as on the bus, so with the same seeds the trajectory equals the
//! multi-process system's (a test in tests/ checks it byte for byte).
use crate::bridge::SimPlant;
use crate::convert::{from_bus, to_bus};
use crate::error::{other, Result};
use crate::executor::check_state;
use crate::optimiser::{children_of, OptimiserCore};
use crate::replanner::ReplannerCore;
use crate::scenario::{BridgeSpec, ClockMode, Scenario};
use crate::synchroniser::{LockstepSync, SyncPorts};
use aura_bus::*;
use aura_model::{Scene, State, System, SystemVisitor};
use std::cell::RefCell;
use std::collections::BTreeMap;

/// What an in-process run produced.
#[derive(Debug, Default)]
pub struct InProcessRun {
    /// One record per cycle, as the supervisor would have received them.
    pub records: BTreeMap<u64, CycleRecord>,
    pub summary: Option<RunSummary>,
}

/// Runs a lockstep scenario with the built-in sim bridge to its end in this process.
pub fn run_lockstep(scenario: &Scenario) -> Result<InProcessRun> {
    if scenario.file.clock != ClockMode::Lockstep {
        return Err(other("an in-process run needs clock = \"lockstep\""));
    }
    if !matches!(scenario.file.bridge, BridgeSpec::Builtin(_)) {
        return Err(other("an in-process run needs the built-in bridge"));
    }
    if scenario.file.strategy == crate::scenario::Strategy::Mppi {
        return Err(other("an in-process run composes AURA's modules: strategy \"mppi\" runs only as processes"));
    }
    scenario.scene.visit(Job { scenario })
}

struct Job<'a> {
    scenario: &'a Scenario,
}

/// The synchroniser's outbox, as queues.
#[derive(Debug, Default)]
struct Queues {
    commands: RefCell<Vec<Command>>,
    targets: RefCell<Vec<(TargetHeader, Vec<Edge>)>>,
    records: RefCell<BTreeMap<u64, CycleRecord>>,
    summary: RefCell<Option<RunSummary>>,
    max_children: usize,
}

impl SyncPorts for &Queues {
    fn header(&self, cycle: u64) -> Header {
        Header::now(Module::Synchroniser, 0, cycle)
    }
    fn command(&self, c: Command) -> Result<()> {
        self.commands.borrow_mut().push(c);
        Ok(())
    }
    fn target(&self, mut h: TargetHeader, edges: &[Edge]) -> Result<usize> {
        let n = edges.len().min(self.max_children);
        h.children = h.children.min(n as u32);
        self.targets.borrow_mut().push((h, edges[..n].to_vec()));
        Ok(n)
    }
    fn record(&self, r: CycleRecord) -> Result<()> {
        let mut records = self.records.borrow_mut();
        let seq = records.len() as u32 + 1;
        records.insert(r.header.cycle, CycleRecord { seq, ..r });
        Ok(())
    }
    fn summary(&self, s: RunSummary) -> Result<()> {
        let records = self.records.borrow().len() as u32;
        *self.summary.borrow_mut() = Some(RunSummary { records, ..s });
        Ok(())
    }
    fn report(&self, _r: Report) {}
}

impl SystemVisitor for Job<'_> {
    type Output = Result<InProcessRun>;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(
        self,
        system: &S,
        scene: &Scene,
    ) -> Result<InProcessRun> {
        let scenario = self.scenario;
        let queues = Queues { max_children: scenario.file.limits.max_children, ..Queues::default() };
        let mut plant = SimPlant {
            system: system.clone(),
            state: scene.start_state::<NX>(),
            sigma: State::<NX>::from_column_slice(&scenario.noise_sigma()),
            seed: scenario.file.seed,
        };
        let mut replanner = ReplannerCore::<NX, NU, S>::new(system, scenario);
        let optimiser = OptimiserCore::<NX, NU, S>::new(system, scenario)?;
        let (mut sync, first) = LockstepSync::<NX, NU, S, &Queues>::start(scenario, system, &queues)?;
        let mut cycle = Some(first);
        while let Some(mut c) = cycle {
            for cmd in queues.commands.take() {
                // Executor → bridge → executor, as the processes do it.
                let x =
                    plant.step(cmd.header.cycle, cmd.mode == MODE_HOLD, &from_bus::<NU>(&cmd.control), cmd.duration_s);
                let state = to_bus(&x);
                let status = if check_state(&state, NX).is_ok() { OBS_OK } else { OBS_REJECTED };
                let o = Observation {
                    header: Header::now(Module::Executor, 0, cmd.header.cycle),
                    status,
                    _pad: 0,
                    state,
                    bridge_stamp_ns: 0,
                    received_ns: 0,
                };
                c.accept_observation(o, monotonic_ns());
            }
            for (t, edges) in queues.targets.take() {
                if t.kind == TARGET_FINISH {
                    continue;
                }
                // As the replanner process in lockstep: a refused target is answered empty.
                let a = match replanner.refusal(&t) {
                    Some(why) => {
                        tracing::warn!(cycle = t.header.cycle, "refused a target: {why}");
                        replanner.empty_answer(&t)
                    }
                    None => replanner.answer(&t)?,
                };
                let h = PlanSetHeader {
                    header: Header::now(Module::Replanner, 0, t.header.cycle),
                    plans: a.plans,
                    fresh: a.fresh,
                    root: a.root,
                    iterations: a.iterations,
                    tree_nodes: a.tree_nodes,
                    target_received_ns: 0,
                    work_start_ns: 0,
                    epoch: a.epoch,
                    root_node: a.root_node,
                };
                c.accept_plan_set(h, &a.entries, monotonic_ns());
                let children = children_of::<NX, NU>(&t, &edges);
                let b = optimiser.answer(&t, &children);
                let h = CandidateHeader {
                    header: Header::now(Module::Optimiser, 0, t.header.cycle),
                    samples: b.samples,
                    children: children.len() as u32,
                    steps: b.steps,
                    target_received_ns: 0,
                    work_start_ns: 0,
                };
                c.accept_candidates(h, &b.records, monotonic_ns());
            }
            cycle = sync.step(c)?;
        }
        Ok(InProcessRun { records: queues.records.take(), summary: queues.summary.take() })
    }
}
