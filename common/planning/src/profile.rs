//! The per-iteration profile behind `aura bench profile`: where a serial iteration's time
//! goes at a given tree size, and the floor, what one edge costs alone.
//!
//! One unprobed planner is grown until its tree holds each asked size (or a time cap
//! passes). At each size, copies of it run the same batch of iterations (the iteration
//! streams depend only on the seed and the iteration index, so every copy does the same
//! work and ends with the same tree): an unprobed copy timed as a whole, a copy with a
//! [`PhaseTimer`] timed as a whole and by phase, alternating for a few rounds; then a copy
//! with an [`EdgeRecorder`] keeps the batch's edges, and those edges are replayed alone
//! (`Problem::propagate_valid` on each, then the propagation without the checks, then the
//! checks without the propagation), from a flat array with nothing else running: the floor.
use crate::ao_est::AoEst;
use crate::ao_rrt::AoRrt;
use crate::planner::{AnytimePlanner, Budget, PlannerKind, PlannerSettings};
use crate::probe::{EdgeRecorder, Phase, PhaseTimer, RecordedEdge, Reprobe};
use crate::problem::Problem;
use crate::sst::Sst;
use aura_model::{Control, State, System};
use serde::Serialize;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// Iterations per growth step: the time cap is checked between steps.
const GROW_CHUNK: u64 = 20_000;
/// Rounds of (unprobed, probed) batches at each size: at least, at most.
const MIN_ROUNDS: usize = 3;
const MAX_ROUNDS: usize = 200;
/// Repetitions of each floor replay.
const FLOOR_REPS: usize = 5;

/// What to measure.
#[derive(Debug, Clone)]
pub struct ProfilePlan {
    /// Tree sizes, ascending.
    pub sizes: Vec<usize>,
    /// Wall-time cap of the growth (all sizes together); a size not reached by then is
    /// measured at the size reached, and the larger ones are skipped.
    pub max_seconds: f64,
    /// Rounds continue at one size until this much wall time has passed (at least
    /// `MIN_ROUNDS` of them).
    pub round_seconds: f64,
}

/// One round at one size: the same batch run unprobed and probed.
#[derive(Debug, Clone, Serialize)]
pub struct Round {
    /// Wall time of the unprobed batch (s).
    pub plain_s: f64,
    /// Wall time of the probed batch (s).
    pub probed_s: f64,
    /// Nanoseconds per phase in [`Phase::ALL`] order, of the probed batch.
    pub phase_ns: [u64; Phase::COUNT],
    /// Laps per phase.
    pub phase_laps: [u64; Phase::COUNT],
}

/// The batch's edges replayed alone; seconds per repetition for all of them.
#[derive(Debug, Clone, Serialize)]
pub struct Floor {
    pub edges: usize,
    /// Edges valid along their whole length.
    pub valid: usize,
    /// Collision steps the checks walk in all (an invalid edge stops at its first invalid
    /// point).
    pub steps: u64,
    /// `Problem::propagate_valid` on every edge.
    pub edge_s: Vec<f64>,
    /// The same propagation steps without the checks.
    pub propagate_s: Vec<f64>,
    /// The same checks (`Problem::state_valid`) on stored states without the propagation.
    pub collide_s: Vec<f64>,
}

/// The profile at one tree size.
#[derive(Debug, Clone, Serialize)]
pub struct SizeProfile {
    /// The size asked for.
    pub size: usize,
    /// The tree's size when measured.
    pub nodes: usize,
    /// Whether the tree reached `size` within the cap.
    pub reached: bool,
    /// Iterations and wall time the planner had grown for when measured.
    pub grow_iterations: u64,
    pub grow_seconds: f64,
    /// Iterations per batch.
    pub batch: u64,
    /// The tree's size after the batch.
    pub nodes_after: usize,
    pub rounds: Vec<Round>,
    pub floor: Floor,
}

/// Profiles planner `kind` on `problem` at every size of `plan`, calling `on_size` as each
/// size is done.
pub fn profile<const NX: usize, const NU: usize, S: System<NX, NU>>(
    kind: PlannerKind,
    problem: Problem<NX, NU, S>,
    settings: PlannerSettings,
    plan: &ProfilePlan,
    on_size: impl FnMut(&SizeProfile),
) -> Vec<SizeProfile> {
    let settings = PlannerSettings { batch: 1, parallel: false, ..settings };
    match kind {
        PlannerKind::Sst => grow_and_measure(Sst::new(problem, settings), plan, on_size),
        PlannerKind::AoRrt => grow_and_measure(AoRrt::new(problem, settings), plan, on_size),
        PlannerKind::AoEst => grow_and_measure(AoEst::new(problem, settings), plan, on_size),
    }
}

fn grow_and_measure<const NX: usize, const NU: usize, S: System<NX, NU>, P: Reprobe<NX, NU, S>>(
    mut planner: P,
    plan: &ProfilePlan,
    mut on_size: impl FnMut(&SizeProfile),
) -> Vec<SizeProfile> {
    let start = Instant::now();
    let cap = Duration::try_from_secs_f64(plan.max_seconds.max(0.0)).unwrap_or(Duration::MAX);
    let mut out = Vec::new();
    for &size in &plan.sizes {
        while planner.tree().len() < size && start.elapsed() < cap {
            let chunk = ((size - planner.tree().len()) as u64 / 2).clamp(1, GROW_CHUNK);
            planner.run(Budget::iterations(chunk));
        }
        let reached = planner.tree().len() >= size;
        let grown = start.elapsed().as_secs_f64();
        let p = measure(&planner, size, reached, grown, plan);
        on_size(&p);
        out.push(p);
        if !reached {
            break;
        }
    }
    out
}

/// Iterations per measured batch at a tree of `nodes`: a tenth of the tree (so that the
/// batch leaves the size nearly as it was), 100 to 5 000.
fn batch_for(nodes: usize) -> u64 {
    (nodes as u64 / 10).clamp(100, 5_000)
}

fn measure<const NX: usize, const NU: usize, S: System<NX, NU>, P: Reprobe<NX, NU, S>>(
    snapshot: &P,
    size: usize,
    reached: bool,
    grow_seconds: f64,
    plan: &ProfilePlan,
) -> SizeProfile {
    let nodes = snapshot.tree().len();
    let batch = batch_for(nodes);
    let budget = Budget::iterations(batch);
    let (mut rounds, mut nodes_after) = (Vec::new(), nodes);
    let began = Instant::now();
    while rounds.len() < MIN_ROUNDS || (rounds.len() < MAX_ROUNDS && began.elapsed().as_secs_f64() < plan.round_seconds)
    {
        let mut plain = snapshot.clone();
        let t0 = Instant::now();
        plain.run(budget);
        let plain_s = t0.elapsed().as_secs_f64();
        nodes_after = plain.tree().len();
        drop(plain);
        let timer = PhaseTimer::new();
        let mut probed = snapshot.clone().with_probe(timer.clone());
        let t0 = Instant::now();
        probed.run(budget);
        let probed_s = t0.elapsed().as_secs_f64();
        let totals = timer.totals();
        rounds.push(Round { plain_s, probed_s, phase_ns: totals.ns, phase_laps: totals.laps });
    }
    let recorder = EdgeRecorder::new(batch as usize);
    let mut recording = snapshot.clone().with_probe(recorder.clone());
    recording.run(budget);
    let floor = replay(recording.problem(), &recorder.take());
    SizeProfile {
        size,
        nodes,
        reached,
        grow_iterations: snapshot.iterations(),
        grow_seconds,
        batch,
        nodes_after,
        rounds,
        floor,
    }
}

/// The recorded edges replayed alone.
pub fn replay<const NX: usize, const NU: usize, S: System<NX, NU>>(
    problem: &Problem<NX, NU, S>,
    recorded: &[RecordedEdge],
) -> Floor {
    let edges: Vec<(State<NX>, Control<NU>)> = recorded
        .iter()
        .map(|(x, u)| (State::<NX>::from_column_slice(x), Control::<NU>::from_column_slice(u)))
        .collect();
    let (sys, duration) = (&problem.system, problem.control_duration);
    // As `Problem::propagate_valid` counts them.
    let steps = (duration / problem.collision_step - 1e-9).ceil().max(1.0) as usize;
    // Where each edge's check stops (`usize::MAX`: valid to its end), and the checked states.
    let (mut stops, mut checked, mut valid) = (Vec::with_capacity(edges.len()), Vec::new(), 0);
    for (x, u) in &edges {
        let mut k = 0;
        let ok = sys.walk_edge(x, u, duration, steps, |p| {
            k += 1;
            checked.push(*p);
            problem.state_valid(p)
        });
        debug_assert_eq!(ok, problem.propagate_valid(x, u).is_some());
        valid += usize::from(ok);
        stops.push(if ok { usize::MAX } else { k });
    }
    let time = |f: &mut dyn FnMut()| {
        let t0 = Instant::now();
        f();
        t0.elapsed().as_secs_f64()
    };
    let (mut edge_s, mut propagate_s, mut collide_s) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..FLOOR_REPS {
        edge_s.push(time(&mut || {
            for (x, u) in &edges {
                black_box(problem.propagate_valid(black_box(x), black_box(u)));
            }
        }));
        propagate_s.push(time(&mut || {
            for ((x, u), &stop) in edges.iter().zip(&stops) {
                let mut k = 0;
                black_box(sys.walk_edge(black_box(x), black_box(u), duration, steps, |p| {
                    black_box(p);
                    k += 1;
                    k < stop
                }));
            }
        }));
        collide_s.push(time(&mut || {
            for p in &checked {
                black_box(problem.state_valid(black_box(p)));
            }
        }));
    }
    Floor { edges: edges.len(), valid, steps: checked.len() as u64, edge_s, propagate_s, collide_s }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::{Scene, SystemVisitor};
    use std::path::PathBuf;

    struct Small(PlannerKind);
    impl SystemVisitor for Small {
        type Output = Vec<SizeProfile>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) -> Self::Output {
            let plan = ProfilePlan { sizes: vec![50, 300], max_seconds: 60.0, round_seconds: 0.0 };
            let settings = PlannerSettings { seed: 2, ..PlannerSettings::default() };
            profile(self.0, Problem::from_scene(sys, scene), settings, &plan, |_| {})
        }
    }

    #[test]
    fn a_profile_measures_every_size_with_its_floor() {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/scenes/car_two_routes.toml");
        let scene = Scene::load(path).unwrap();
        for kind in PlannerKind::ALL {
            let sizes = scene.visit(Small(kind));
            assert_eq!(sizes.len(), 2, "{kind}");
            for s in &sizes {
                assert!(s.reached && s.nodes >= s.size, "{kind}: {s:?}");
                assert_eq!(s.rounds.len(), MIN_ROUNDS);
                for r in &s.rounds {
                    // Every iteration walks one edge.
                    assert_eq!(r.phase_laps[Phase::Edge as usize], s.batch, "{kind}");
                }
                let f = &s.floor;
                assert_eq!(f.edges as u64, s.batch, "{kind}: one edge per iteration");
                assert!(f.valid <= f.edges && f.steps >= f.edges as u64, "{kind}: {f:?}");
                assert_eq!(f.edge_s.len(), FLOOR_REPS);
            }
        }
    }

    /// The replay walks what the planner's check walks: as many valid edges.
    #[test]
    fn the_replay_checks_what_the_planner_checks() {
        struct Check;
        impl SystemVisitor for Check {
            type Output = ();
            fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
                let problem = Problem::from_scene(sys, scene);
                let mut rng = aura_model::rng::stream(4, 0);
                let (lo, hi) = problem.bounds();
                let edges: Vec<RecordedEdge> = (0..300)
                    .map(|_| {
                        let x = problem.system.sample_state(&mut rng, lo, hi);
                        let u = problem.system.sample_control(&mut rng);
                        (x.as_slice().to_vec(), u.as_slice().to_vec())
                    })
                    .collect();
                let f = replay(&problem, &edges);
                let valid = edges
                    .iter()
                    .filter(|(x, u)| {
                        let x = State::<NX>::from_column_slice(x);
                        problem.propagate_valid(&x, &Control::<NU>::from_column_slice(u)).is_some()
                    })
                    .count();
                assert_eq!(f.valid, valid);
                assert!(f.valid > 0 && f.valid < f.edges, "{}: {f:?}", scene.name);
            }
        }
        for name in ["car_two_routes", "di_boxes"] {
            let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenes/{name}.toml"));
            Scene::load(path).unwrap().visit(Check);
        }
    }
}
