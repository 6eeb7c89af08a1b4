//! Recovery controls computed from the observed state itself, by the same batched descent
//! the optimiser runs (one start state; initial guesses: a given control, standing still,
//! and a few controls sampled from the bounds, since a system's trust region may keep the
//! descent near its guess: pushing moves its distance by at most 1 cm). Two uses:
//!
//! - The final approach: every plan is finished (rooted in the goal region) but the robot
//!   landed just outside it; a control straight towards the goal state. Why not a restart
//!   plan: from a state this close to the goal, SST rarely finds any solution in a restart
//!   budget. Its root's witness covers the pruning radius, so the short edges that would
//!   reach the nearby goal are pruned (tried: 2 of 3 seeds unsolved in 0.5 s from 0.01
//!   outside the car's goal), and each failed restart holds the robot.
//! - A repair: the chosen plan's control collides from the observed state and no candidate
//!   of the optimiser is valid either (noise put the robot close to a wall, e.g. in a narrow
//!   gap); a valid control towards a plan's next state. Without it the cycle asks for a
//!   restart plan, which holds the robot for a cycle and replaces the improved tree by a
//!   short fresh search (on the car's main job, seeds 1 and 7 ended above their first plan
//!   that way: the restart plan from inside the gap took a longer way).
use aura_model::System;
use aura_model::{Control, State};
use aura_optimise::{edge_valid, AdamSettings, Child, OptimiserSettings, RecoveryOptimiser, TerminalLoss};
use aura_planning::Problem;
use rand::Rng;

/// Adam steps of the descent (a few rows: well under a millisecond).
const STEPS: usize = 200;
/// Sampled initial guesses besides the given control and standing still.
const SAMPLED_GUESSES: usize = 8;
/// Shots around each descended control, at most this far towards a random control.
const SHOTS_NEAR: usize = 16;
const NEAR_STEP: f64 = 1.0 / 3.0;
/// Shots drawn from the whole control bounds.
const SHOTS_UNIFORM: usize = 128;

/// Valid controls from `observed` towards `target` (whose edge passes the collision check
/// from there), each with its nominal end: the descended ones and shots around them and
/// over the bounds; none when the descent cannot run.
fn descend<const NX: usize, const NU: usize, S, L>(
    problem: &Problem<NX, NU, S>,
    loss: &L,
    guess: &Control<NU>,
    observed: &State<NX>,
    target: &State<NX>,
) -> Vec<(Control<NU>, State<NX>)>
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
    let Ok(optimiser) = RecoveryOptimiser::new(problem.system.clone(), loss.clone(), settings) else {
        return Vec::new();
    };
    // Seeded by the observed state, so that a run repeats (lockstep) whatever else happens.
    let seed = observed.iter().fold(0u64, |h, v| h.rotate_left(7) ^ v.to_bits());
    let mut rng = aura_model::rng::stream(seed, 0);
    let guesses: Vec<Child<NX, NU>> = [*guess, Control::<NU>::zeros()]
        .into_iter()
        .chain((0..SAMPLED_GUESSES).map(|_| problem.system.sample_control(&mut rng)))
        .map(|control| Child { state: *target, control: problem.system.clamp_control(&control) })
        .collect();
    let Ok(candidates) = optimiser.optimise_samples(vec![*observed], &guesses, None) else {
        return Vec::new();
    };
    // The loss knows no obstacles: where the descent's optimum collides (the robot beside a
    // wall), a valid control is usually close by. Shots around each descended control (a
    // step of up to a third of the way to a random control) and over the whole bounds.
    let system = &problem.system;
    let mut shots = candidates.controls.clone();
    for u in &candidates.controls {
        for _ in 0..SHOTS_NEAR {
            let s = rng.random_range(0.0..NEAR_STEP);
            shots.push(system.clamp_control(&(u + (system.sample_control(&mut rng) - u) * s)));
        }
    }
    shots.extend((0..SHOTS_UNIFORM).map(|_| system.sample_control(&mut rng)));
    shots
        .into_iter()
        .map(|u| (u, system.propagate(observed, &u, dt)))
        .filter(|(u, _)| edge_valid(system, &problem.world, observed, u, dt, problem.collision_step))
        .collect()
}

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
    descend(problem, loss, last_control, observed, &problem.goal)
        .into_iter()
        .filter(|(_, end)| problem.in_goal(end))
        .min_by(|a, b| problem.goal_distance(&a.1).total_cmp(&problem.goal_distance(&b.1)))
}

/// A valid control from `observed` towards `next` (guess: the plan's own control) whose
/// nominal end lies within `reach` of it in the scene metric, the closest such, with that end.
pub fn repair_towards<const NX: usize, const NU: usize, S, L>(
    problem: &Problem<NX, NU, S>,
    loss: &L,
    planned: &Control<NU>,
    observed: &State<NX>,
    next: &State<NX>,
    reach: f64,
) -> Option<(Control<NU>, State<NX>)>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX> + Clone,
{
    let miss = |end: &State<NX>| problem.system.distance(end, next);
    descend(problem, loss, planned, observed, next)
        .into_iter()
        .filter(|(_, end)| miss(end) <= reach)
        .min_by(|a, b| miss(&a.1).total_cmp(&miss(&b.1)))
}
