//! The final approach: when every plan is finished (rooted in the goal region) but the
//! robot landed just outside it, a recovery control from the observed state straight
//! towards the goal state, by the same batched descent the optimiser runs (one start
//! state; initial guesses: the plan's last control, standing still, and a few controls
//! sampled from the bounds, since a system's trust region may keep the descent near its
//! guess: pushing moves its distance by at most 1 cm).
//!
//! Why not a restart plan: from a state this close to the goal, SST rarely finds any
//! solution in a restart budget. Its root's witness covers the pruning radius, so the
//! short edges that would reach the nearby goal are pruned (tried: 2 of 3 seeds unsolved in
//! 0.5 s from 0.01 outside the car's goal), and each failed restart holds the robot.
use aura_model::System;
use aura_model::{Control, State};
use aura_optimise::{edge_valid, AdamSettings, Child, OptimiserSettings, RecoveryOptimiser, TerminalLoss};
use aura_planning::Problem;

/// Adam steps of the approach's descent (a few rows: well under a millisecond).
const STEPS: usize = 200;
/// Sampled initial guesses besides the last control and standing still.
const SAMPLED_GUESSES: usize = 8;

/// A valid control from `observed` whose nominal end lies in the goal region, with that end.
pub fn approach_goal<const NX: usize, const NU: usize, S, L>(
    problem: &Problem<NX, NU, S>,
    loss: &L,
    last_control: &Control<NU>,
    observed: &State<NX>,
) -> Option<(Control<NU>, State<NX>)>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX> + Clone,
{
    let dt = problem.control_duration;
    let settings = OptimiserSettings {
        samples: 1,
        sigma: vec![0.0; NX],
        iterations: STEPS,
        adam: AdamSettings::default(),
        control_duration: dt,
    };
    let optimiser = RecoveryOptimiser::new(problem.system.clone(), loss.clone(), settings).ok()?;
    // Seeded by the observed state, so that a run repeats (lockstep) whatever else happens.
    let seed = observed.iter().fold(0u64, |h, v| h.rotate_left(7) ^ v.to_bits());
    let mut rng = aura_model::rng::stream(seed, 0);
    let guesses: Vec<Child<NX, NU>> = [*last_control, Control::<NU>::zeros()]
        .into_iter()
        .chain((0..SAMPLED_GUESSES).map(|_| problem.system.sample_control(&mut rng)))
        .map(|control| Child { state: problem.goal, control: problem.system.clamp_control(&control) })
        .collect();
    let candidates = optimiser.optimise_samples(vec![*observed], &guesses, None).ok()?;
    candidates
        .controls
        .iter()
        .map(|u| (*u, problem.system.propagate(observed, u, dt)))
        .filter(|(u, end)| {
            problem.in_goal(end) && edge_valid(&problem.system, &problem.world, observed, u, dt, problem.collision_step)
        })
        .min_by(|a, b| problem.goal_distance(&a.1).total_cmp(&problem.goal_distance(&b.1)))
}
