//! Instrumentation: where a planner iteration's time goes.
//!
//! Every planner is generic over a [`Probe`] that is told, at each boundary of an
//! iteration's work, which [`Phase`] the time since the previous boundary belongs to. The
//! default, [`NoProbe`], does nothing and has `()` for its mark: monomorphised, its calls
//! vanish, so the planners `build` makes are the uninstrumented code. [`PhaseTimer`] reads
//! the clock at each boundary and adds the lap to its phase; [`EdgeRecorder`] keeps the
//! start state and control of every edge proposed (the profile replays them alone for the
//! floor). A probe only observes: it draws no random numbers and changes no decision, so a
//! probed planner grows the same tree as an unprobed one
//! (`probed_and_unprobed_planners_grow_identical_trees`).
use crate::planner::{AnytimePlanner, PlannerKind, PlannerSettings};
use crate::problem::Problem;
use aura_model::{Control, State, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// A part of an iteration's work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    /// The iteration's random stream, the target state (and AO-RRT's target cost), the
    /// control.
    Sample,
    /// The planner's own selection query: SST's BestNear among active nodes within δ_BN,
    /// AO-EST's density-cell pick.
    Select,
    /// A nearest-node query: SST's fallback when no active node lies within δ_BN and its
    /// goal-biased nearest node, AO-RRT's whole selection (state-cost or position nearest,
    /// the stalled-goal draw), AO-EST's goal-biased nearest node.
    Nearest,
    /// Propagating the control along the edge with the validity check at every collision
    /// step (`Problem::propagate_valid`): propagation and collision checking together.
    Edge,
    /// SST's witness queries (the proposal's nearest witness, the newer witnesses in apply,
    /// a new witness) and the locally-best test.
    Witness,
    /// Removing nodes: SST's cascade of inactive leaves, AO-X's prune by the bound with the
    /// index removals it needs.
    Prune,
    /// Acceptance and insertion: the parent's generation, the edge cost, AO-X's bound test,
    /// the tree insert, the goal check, and index upkeep (SST's active index in and out, the
    /// AO-X indices in).
    Insert,
}

impl Phase {
    pub const COUNT: usize = 7;
    pub const ALL: [Phase; Phase::COUNT] =
        [Phase::Sample, Phase::Select, Phase::Nearest, Phase::Edge, Phase::Witness, Phase::Prune, Phase::Insert];

    pub fn name(self) -> &'static str {
        match self {
            Phase::Sample => "sample",
            Phase::Select => "select",
            Phase::Nearest => "nearest",
            Phase::Edge => "edge",
            Phase::Witness => "witness",
            Phase::Prune => "prune",
            Phase::Insert => "insert",
        }
    }
}

/// What a planner tells about its own work. Every method has to be cheap and must not
/// change anything the planner reads.
pub trait Probe: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// The state a probe carries from one boundary to the next (a clock reading).
    type Mark: Copy;
    /// A boundary without a phase: the start of an iteration's proposal or apply.
    fn mark(&self) -> Self::Mark;
    /// A boundary: the work since `mark` was `phase`; `mark` becomes now.
    fn lap(&self, phase: Phase, mark: &mut Self::Mark);
    /// An edge is about to be propagated from `from` with `control`.
    #[inline(always)]
    fn edge<const NX: usize, const NU: usize>(&self, _from: &State<NX>, _control: &Control<NU>) {}
}

/// The probe of every planner that is not being profiled: nothing at all.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoProbe;

impl Probe for NoProbe {
    type Mark = ();
    #[inline(always)]
    fn mark(&self) {}
    #[inline(always)]
    fn lap(&self, _phase: Phase, _mark: &mut ()) {}
}

#[derive(Debug, Default)]
struct Counters {
    ns: [AtomicU64; Phase::COUNT],
    laps: [AtomicU64; Phase::COUNT],
}

/// Wall time per phase, read at every boundary (`Instant::now`, about 20–30 ns on a TSC
/// clock; each lap's reading is charged to the phase it ends). Clones share the counters,
/// so the profile keeps one handle and gives the planner another.
#[derive(Debug, Clone, Default)]
pub struct PhaseTimer(Arc<Counters>);

/// What a [`PhaseTimer`] counted since its last reset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PhaseTotals {
    /// Nanoseconds per phase, in [`Phase::ALL`] order.
    pub ns: [u64; Phase::COUNT],
    /// Laps per phase (how often the phase ended).
    pub laps: [u64; Phase::COUNT],
}

impl PhaseTotals {
    /// Seconds spent in `phase`.
    pub fn seconds(&self, phase: Phase) -> f64 {
        self.ns[phase as usize] as f64 * 1e-9
    }

    /// Seconds over every phase.
    pub fn total_seconds(&self) -> f64 {
        self.ns.iter().sum::<u64>() as f64 * 1e-9
    }
}

impl PhaseTimer {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn reset(&self) {
        for c in self.0.ns.iter().chain(&self.0.laps) {
            c.store(0, Ordering::Relaxed);
        }
    }

    pub fn totals(&self) -> PhaseTotals {
        let read = |a: &[AtomicU64; Phase::COUNT]| -> [u64; Phase::COUNT] {
            std::array::from_fn(|i| a[i].load(Ordering::Relaxed))
        };
        PhaseTotals { ns: read(&self.0.ns), laps: read(&self.0.laps) }
    }
}

impl Probe for PhaseTimer {
    type Mark = Instant;
    #[inline]
    fn mark(&self) -> Instant {
        Instant::now()
    }
    #[inline]
    fn lap(&self, phase: Phase, mark: &mut Instant) {
        let now = Instant::now();
        let ns = now.saturating_duration_since(*mark).as_nanos() as u64;
        self.0.ns[phase as usize].fetch_add(ns, Ordering::Relaxed);
        self.0.laps[phase as usize].fetch_add(1, Ordering::Relaxed);
        *mark = now;
    }
}

/// One recorded edge: the start state's and the control's coordinates.
pub type RecordedEdge = (Vec<f64>, Vec<f64>);

/// Keeps the start state and control of every edge a planner proposes (up to `limit`).
#[derive(Debug, Clone)]
pub struct EdgeRecorder {
    edges: Arc<Mutex<Vec<RecordedEdge>>>,
    limit: usize,
}

impl EdgeRecorder {
    pub fn new(limit: usize) -> Self {
        EdgeRecorder { edges: Arc::default(), limit }
    }

    /// The edges recorded so far, in order.
    pub fn take(&self) -> Vec<RecordedEdge> {
        std::mem::take(&mut *self.edges.lock().expect("the edge recorder"))
    }
}

impl Probe for EdgeRecorder {
    type Mark = ();
    #[inline]
    fn mark(&self) {}
    #[inline]
    fn lap(&self, _phase: Phase, _mark: &mut ()) {}
    fn edge<const NX: usize, const NU: usize>(&self, from: &State<NX>, control: &Control<NU>) {
        let mut edges = self.edges.lock().expect("the edge recorder");
        if edges.len() < self.limit {
            edges.push((from.as_slice().to_vec(), control.as_slice().to_vec()));
        }
    }
}

/// A planner that can be given another probe, keeping its whole state (tree, indices,
/// iteration count): the profile grows one unprobed planner and measures copies of it.
pub trait Reprobe<const NX: usize, const NU: usize, S: System<NX, NU>>: AnytimePlanner<NX, NU, S> + Clone {
    type With<Q: Probe>: AnytimePlanner<NX, NU, S>;
    fn with_probe<Q: Probe>(self, probe: Q) -> Self::With<Q>;
}

/// As [`crate::build`], with `probe` watching the planner.
pub fn build_probed<const NX: usize, const NU: usize, S: System<NX, NU>, P: Probe>(
    kind: PlannerKind,
    problem: Problem<NX, NU, S>,
    settings: PlannerSettings,
    probe: P,
) -> Box<dyn AnytimePlanner<NX, NU, S>> {
    match kind {
        PlannerKind::Sst => Box::new(crate::sst::Sst::new(problem, settings).with_probe(probe)),
        PlannerKind::AoRrt => Box::new(crate::ao_rrt::AoRrt::new(problem, settings).with_probe(probe)),
        PlannerKind::AoEst => Box::new(crate::ao_est::AoEst::new(problem, settings).with_probe(probe)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::{build, Budget};
    use aura_model::{Scene, SystemVisitor};
    use std::path::PathBuf;

    fn scene(name: &str) -> Scene {
        Scene::load(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenes/{name}.toml"))).unwrap()
    }

    /// The same tree, node by node and bit by bit, the same solutions and improvements.
    fn assert_same<const NX: usize, const NU: usize, S: System<NX, NU>>(
        a: &dyn AnytimePlanner<NX, NU, S>,
        b: &dyn AnytimePlanner<NX, NU, S>,
        what: &str,
    ) {
        let (ta, tb) = (a.tree(), b.tree());
        assert_eq!(ta.len(), tb.len(), "{what}: tree sizes");
        assert_eq!(ta.slots(), tb.slots(), "{what}: arena slots");
        assert_eq!(ta.ids().collect::<Vec<_>>(), tb.ids().collect::<Vec<_>>(), "{what}: live ids");
        for id in ta.ids() {
            let (na, nb) = (ta.node(id), tb.node(id));
            assert_eq!(na.state, nb.state, "{what}: state of {id}");
            assert_eq!(na.control, nb.control, "{what}: control of {id}");
            assert_eq!(na.cost.to_bits(), nb.cost.to_bits(), "{what}: cost of {id}");
            assert_eq!(
                (na.parent, &na.children, na.generation, na.key),
                (nb.parent, &nb.children, nb.generation, nb.key)
            );
        }
        assert_eq!(a.iterations(), b.iterations(), "{what}: iterations");
        assert_eq!(a.witness_count(), b.witness_count(), "{what}: witnesses");
        assert_eq!(a.best(), b.best(), "{what}: best solution");
        let imp = |p: &dyn AnytimePlanner<NX, NU, S>| {
            p.improvements().iter().map(|i| (i.iteration, i.cost.to_bits())).collect::<Vec<_>>()
        };
        assert_eq!(imp(a), imp(b), "{what}: improvements");
    }

    struct Identical(PlannerKind);
    impl SystemVisitor for Identical {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            let settings = PlannerSettings { seed: 7, ..PlannerSettings::default() };
            let problem = || Problem::from_scene(sys, scene);
            let mut plain = build(self.0, problem(), settings);
            let mut timed = build_probed(self.0, problem(), settings, PhaseTimer::new());
            let recorder = EdgeRecorder::new(usize::MAX);
            let mut recorded = build_probed(self.0, problem(), settings, recorder.clone());
            for p in [&mut plain, &mut timed, &mut recorded] {
                // In slices, with a re-root in between: the probe follows every path.
                p.run(Budget::iterations(3_000));
                let child = p.tree().children(p.tree().root()).map(|(c, _, _)| c).max();
                if let Some(c) = child {
                    p.reroot(c).unwrap();
                }
                p.run(Budget::iterations(3_000));
            }
            let what = format!("{} on {}", self.0, scene.name);
            assert_same(plain.as_ref(), timed.as_ref(), &format!("{what}, timed"));
            assert_same(plain.as_ref(), recorded.as_ref(), &format!("{what}, recorded"));
            // Every iteration proposes exactly one edge.
            assert_eq!(recorder.take().len(), 6_000, "{what}: edges recorded");
        }
    }

    #[test]
    fn probed_and_unprobed_planners_grow_identical_trees() {
        for name in ["car_two_routes", "di_boxes"] {
            for kind in PlannerKind::ALL {
                scene(name).visit(Identical(kind));
            }
        }
    }

    /// Grows a tree, then times a batch of iterations as a whole and by phase.
    struct AddUp(PlannerKind);
    impl SystemVisitor for AddUp {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            let settings = PlannerSettings { seed: 3, ..PlannerSettings::default() };
            let timer = PhaseTimer::new();
            let mut p = build_probed(self.0, Problem::from_scene(sys, scene), settings, timer.clone());
            p.run(Budget::iterations(2_000));
            // Five rounds, summed: a preemption by another process lands in one phase and in
            // the total alike.
            let (mut total, mut phases) = (0.0, PhaseTotals::default());
            for _ in 0..5 {
                timer.reset();
                let t0 = Instant::now();
                p.run(Budget::iterations(500));
                total += t0.elapsed().as_secs_f64();
                let t = timer.totals();
                for i in 0..Phase::COUNT {
                    phases.ns[i] += t.ns[i];
                    phases.laps[i] += t.laps[i];
                }
            }
            let share = phases.total_seconds() / total;
            let what = format!("{} on {}", self.0, scene.name);
            // The laps lie inside the iterations; what they leave out is the driver's loop.
            assert!(share <= 1.0, "{what}: phases {share} of the total");
            assert!(share >= 0.6, "{what}: phases only {share} of the total: {phases:?}");
            // Every iteration samples twice or more and walks one edge.
            assert_eq!(phases.laps[Phase::Edge as usize], 2_500, "{what}: {phases:?}");
            assert!(phases.laps[Phase::Sample as usize] >= 5_000, "{what}: {phases:?}");
            let selected = phases.laps[Phase::Select as usize] + phases.laps[Phase::Nearest as usize];
            assert!(selected >= 2_500, "{what}: {phases:?}");
        }
    }

    #[test]
    fn the_phases_add_up_to_the_iteration_time() {
        for name in ["car_two_routes", "di_boxes"] {
            for kind in PlannerKind::ALL {
                scene(name).visit(AddUp(kind));
            }
        }
    }
}
