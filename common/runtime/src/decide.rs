//! The synchroniser's decision, free of any bus: re-cost the stored solutions from the
//! observed state, pick π* and its next state, choose the recovery control, or ask for a
//! restart plan when the observed state has left every plan.
use crate::approach::{approach_goal, repair_towards};
use crate::plans::Plan;
use aura_bus::NODE_NONE;
use aura_model::{Control, State, System};
use aura_optimise::{choose_control, edge_valid, Candidates, Child, ChoiceSource, TerminalLoss};
use aura_planning::Problem;

/// Where the control of a decision comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// An optimised candidate (row of the candidate batch).
    Optimised,
    /// The planner's own edge control.
    Planner,
    /// A recovery control computed from the observed state itself, because the plan's
    /// control and every candidate collided from there (see [`repair_towards`]).
    Repair,
    /// The final approach into the goal region (see [`Decision::Approach`]).
    Approach,
}

/// What to do next.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision<const NX: usize, const NU: usize> {
    /// Follow `plans[plan]`: execute `control` towards `next`.
    Follow { plan: usize, control: Control<NU>, next: State<NX>, source: Source },
    /// Every plan is finished but the robot is outside the goal: execute `control`, which
    /// takes it from the observed state to `landing` in the goal region.
    Approach { control: Control<NU>, landing: State<NX> },
    /// Plan afresh from the observed state.
    Restart { reason: String },
}

/// A plan's cost when the robot stands at `observed` instead of the plan's root: the first
/// edge is replaced by the metric distance from `observed` to the plan's next state.
pub fn recost<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    plan: &Plan<NX, NU>,
    observed: &State<NX>,
) -> f64 {
    if plan.states.len() < 2 {
        return f64::INFINITY;
    }
    let first = system.distance(&plan.states[0], &plan.states[1]);
    plan.cost - first + system.distance(observed, &plan.states[1])
}

/// The metric distance from `observed` to the nearest state of any plan.
pub fn distance_to_plans<const NX: usize, const NU: usize, S: System<NX, NU>>(
    system: &S,
    plans: &[Plan<NX, NU>],
    observed: &State<NX>,
) -> f64 {
    plans.iter().flat_map(|p| p.states.iter()).map(|s| system.distance(observed, s)).fold(f64::INFINITY, f64::min)
}

/// A repair from `observed`: π* (`best`) first, then the other usable plans in recost
/// order, each distinct next state once; the plan and the control.
fn repair<const NX: usize, const NU: usize, S, L>(
    problem: &Problem<NX, NU, S>,
    loss: &L,
    plans: &[Plan<NX, NU>],
    usable: &[usize],
    best: usize,
    observed: &State<NX>,
    reach: f64,
) -> Option<(usize, Control<NU>)>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX> + Clone,
{
    let from_here = |i: usize| recost(&problem.system, &plans[i], observed);
    let mut others: Vec<usize> = usable.iter().copied().filter(|&i| i != best).collect();
    others.sort_by(|&a, &b| from_here(a).total_cmp(&from_here(b)));
    let mut tried: Vec<State<NX>> = Vec::new();
    for i in std::iter::once(best).chain(others) {
        let (next, planned) = (plans[i].states[1], plans[i].controls[0]);
        if tried.contains(&next) {
            continue;
        }
        tried.push(next);
        if let Some((control, _)) = repair_towards(problem, loss, &planned, observed, &next, reach) {
            return Some((i, control));
        }
    }
    None
}

/// The synchroniser's rules beyond the plans and candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// The observed state this far (scene metric) from every plan state → a restart plan.
    pub restart_threshold: f64,
    /// Whether controls found by descent through the dynamics may be executed: the
    /// optimiser's candidates, the repair of a cycle whose controls all collide
    /// ([`repair_towards`]) and the final approach ([`approach_goal`]). Off, only the
    /// planner's controls are followed, and where they do not serve a restart plan is asked
    /// for: the replan-only ablation executes nothing else.
    pub optimiser: bool,
}

/// Paper Alg. 1, synchronisation: decides from the observed state.
///
/// `child_nodes` are the tree nodes of the children the optimiser was given this cycle (the
/// order of its candidate batch); `candidates` is its batch if it came in time. A plan's
/// next state takes the candidates of the child that is the same tree node.
pub fn decide<const NX: usize, const NU: usize, S, L>(
    problem: &Problem<NX, NU, S>,
    loss: &L,
    plans: &[Plan<NX, NU>],
    child_nodes: &[u64],
    candidates: Option<&Candidates<NX, NU>>,
    observed: &State<NX>,
    rules: Rules,
) -> Decision<NX, NU>
where
    S: System<NX, NU>,
    L: TerminalLoss<NX> + Clone,
{
    let system = &problem.system;
    let restart_threshold = rules.restart_threshold;
    // A plan rooted in the goal region is finished: its edges only wander inside the
    // region (near-zero controls on a path-length cost). When the robot has nevertheless
    // landed outside, following it would hold the robot just outside the boundary.
    let finished = |p: &Plan<NX, NU>| problem.in_goal(&p.states[0]) && !problem.in_goal(observed);
    let usable: Vec<usize> = (0..plans.len()).filter(|&i| plans[i].states.len() >= 2 && !finished(&plans[i])).collect();
    if usable.is_empty() {
        let last = plans.iter().find(|p| !p.states.is_empty() && finished(p));
        return match last {
            Some(_) if !rules.optimiser => Decision::Restart {
                reason: "every plan ends in the goal region and the robot is outside it (the final approach is the optimiser's)"
                    .into(),
            },
            Some(p) => {
                let u = p.controls.first().copied().unwrap_or_else(Control::<NU>::zeros);
                match approach_goal(problem, loss, &u, observed) {
                    Some((control, landing)) => Decision::Approach { control, landing },
                    None => Decision::Restart {
                        reason: "the plan ended in the goal region, the robot is outside it, and no control reaches it"
                            .into(),
                    },
                }
            }
            None => Decision::Restart { reason: "no stored plan has a next state".into() },
        };
    }
    let off = distance_to_plans(system, plans, observed);
    if off > restart_threshold {
        return Decision::Restart {
            reason: format!("observed state is {off:.4} from every plan (threshold {restart_threshold})"),
        };
    }
    // π*: the cheapest from here; ties go to the lower index (the planner's order).
    let best = usable
        .iter()
        .copied()
        .min_by(|&a, &b| {
            recost(system, &plans[a], observed).total_cmp(&recost(system, &plans[b], observed)).then(a.cmp(&b))
        })
        .expect("usable is not empty");
    let plan = &plans[best];
    let next = plan.states[1];
    let dt = problem.control_duration;
    let valid = |x: &State<NX>, u: &Control<NU>| edge_valid(system, &problem.world, x, u, dt, problem.collision_step);
    let planner_choice = |reason: &str| {
        let control = plan.controls[0];
        if valid(observed, &control) {
            return Decision::Follow { plan: best, control, next, source: Source::Planner };
        }
        // Before giving up the tree: a control from the observed state itself towards a
        // plan's next state. Its end must stay within the restart threshold, or the next
        // cycle would be off every plan anyway.
        if rules.optimiser {
            if let Some((i, control)) = repair(problem, loss, plans, &usable, best, observed, restart_threshold) {
                return Decision::Follow { plan: i, control, next: plans[i].states[1], source: Source::Repair };
            }
        }
        let unrepaired = match rules.optimiser {
            true => format!(", and no control from there reaches within {restart_threshold} of a plan's next state"),
            false => String::new(),
        };
        Decision::Restart {
            reason: format!("the planner's control collides from the observed state ({reason}){unrepaired}"),
        }
    };
    let child = child_nodes.iter().position(|&n| n != NODE_NONE && n == plan.node(1));
    match (candidates.filter(|_| rules.optimiser), child) {
        (Some(c), Some(j)) if j < c.children => {
            // The child's own edge control is the nominal choice inside choose_control.
            let edge = Child { state: next, control: plan.controls[0] };
            match choose_control(system, loss, dt, c, j, &edge, observed, valid) {
                Ok(choice) => match choice.source {
                    ChoiceSource::Optimised { .. } => {
                        Decision::Follow { plan: best, control: choice.control, next, source: Source::Optimised }
                    }
                    ChoiceSource::Nominal => planner_choice("no better candidate"),
                },
                Err(e) => planner_choice(&e.to_string()),
            }
        }
        _ => planner_choice("no candidates for this child"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_model::{CollisionWorld, DoubleIntegrator, SstParams};
    use aura_optimise::SquaredEuclidean;

    const RULES: Rules = Rules { restart_threshold: 0.5, optimiser: true };
    const NO_CHILDREN: &[u64] = &[];

    fn problem() -> Problem<6, 3, DoubleIntegrator> {
        let system = DoubleIntegrator {
            velocity: [-0.5, 0.5],
            acceleration: [-0.2, 0.2],
            position_weight: 1.0,
            velocity_weight: 1.0,
        };
        Problem {
            system,
            world: CollisionWorld {
                min: [-3.0, -3.0, 0.0],
                max: [3.0, 3.0, 3.0],
                dims: 3,
                robot_radius: 0.05,
                obstacles: vec![],
            },
            start: State::<6>::from_column_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            goal: State::<6>::from_column_slice(&[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
            goal_radius: 0.2,
            control_duration: 1.0,
            collision_step: 0.1,
            goal_bias: 0.05,
            sst: SstParams { selection_radius: 0.3, pruning_radius: 0.1, goal_bias: 0.05 },
            stop_margin: None,
        }
    }

    fn straight(p: &Problem<6, 3, DoubleIntegrator>, a: f64, n: usize) -> Plan<6, 3> {
        let u = Control::<3>::new(a, 0.0, 0.0);
        let mut states = vec![p.start];
        for _ in 0..n {
            states.push(p.system.propagate(states.last().unwrap(), &u, 1.0));
        }
        let cost = states.windows(2).map(|w| p.system.distance(&w[0], &w[1])).sum();
        // Keys 0, 1, …: the plan's next state is tree node 1.
        let nodes = (0..states.len() as u64).collect();
        Plan { states, controls: vec![u; n], cost, next_children: vec![], nodes, next_child_nodes: vec![] }
    }

    /// A plan from the start whose next state lies `step` away, with the given cost (zero
    /// controls: decide reads costs, states and whether the first control collides).
    fn plan_via(p: &Problem<6, 3, DoubleIntegrator>, step: [f64; 3], cost: f64, marker: f64) -> Plan<6, 3> {
        let mut next = p.start;
        for i in 0..3 {
            next[i] += step[i];
        }
        let mut last = next;
        last[2] += 0.1;
        Plan::loose(vec![p.start, next, last], vec![Control::<3>::new(marker, 0.0, 0.0); 2], cost)
    }

    #[test]
    fn the_observed_state_reorders_two_plans_and_the_cheaper_from_there_is_followed() {
        let p = problem();
        // A: cost 1.0, next state 0.5 ahead in x. B: cost 1.2, next state 0.5 aside in y.
        let plans = vec![plan_via(&p, [0.5, 0.0, 0.0], 1.0, 0.01), plan_via(&p, [0.0, 0.5, 0.0], 1.2, 0.02)];
        let follows =
            |observed: &State<6>| match decide(&p, &SquaredEuclidean, &plans, NO_CHILDREN, None, observed, RULES) {
                Decision::Follow { plan, control, source: Source::Planner, .. } => (plan, control[0]),
                other => panic!("expected to follow the planner's control, got {other:?}"),
            };
        // At the root: A recosts to 1.0 − 0.5 + 0.5 = 1.0, B to 1.2: A.
        assert_eq!(follows(&p.start), (0, 0.01));
        // 0.3 aside in y: A recosts to 1.0 − 0.5 + √(0.5² + 0.3²) ≈ 1.083, B to 1.2 − 0.5 + 0.2 = 0.9: B.
        let mut aside = p.start;
        aside[1] += 0.3;
        assert_eq!(follows(&aside), (1, 0.02));
        // Equal recosts go to the lower index (the planner's order): at 45°, both ≈ 0.5 − 0.5 + d.
        let tied = vec![plan_via(&p, [0.5, 0.0, 0.0], 1.0, 0.01), plan_via(&p, [0.0, 0.5, 0.0], 1.0, 0.02)];
        match decide(&p, &SquaredEuclidean, &tied, NO_CHILDREN, None, &p.start, RULES) {
            Decision::Follow { plan, .. } => assert_eq!(plan, 0),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_observed_state_off_every_plan_asks_for_a_restart() {
        let p = problem();
        let plans = vec![straight(&p, 0.2, 3)];
        let mut far = p.start;
        far[1] += 1.0;
        assert!(matches!(
            decide(&p, &SquaredEuclidean, &plans, NO_CHILDREN, None, &far, RULES),
            Decision::Restart { .. }
        ));
    }

    /// The robot observed slower than planned, one candidate towards the plan's next state
    /// (tree node 1) given as the child of tree node `child_node`: the decision under
    /// `rules`, the plan's own control and the candidate's.
    fn with_one_candidate(rules: Rules, child_node: u64) -> (Decision<6, 3>, Control<3>, Control<3>) {
        let p = problem();
        let plans = vec![straight(&p, 0.1, 2)];
        // The nominal control now falls short in position and velocity; a = 0.124
        // minimises the squared end error from there.
        let mut observed = p.start;
        observed[3] -= 0.02;
        let u = Control::<3>::new(0.124, 0.0, 0.0);
        let cands =
            Candidates { children: 1, samples: vec![observed], controls: vec![u], errors: vec![0.0], iterations: 1 };
        let d = decide(&p, &SquaredEuclidean, &plans, &[child_node], Some(&cands), &observed, rules);
        (d, plans[0].controls[0], u)
    }

    #[test]
    fn an_optimised_candidate_that_lands_closer_is_chosen() {
        match with_one_candidate(RULES, 1) {
            (Decision::Follow { control, source: Source::Optimised, .. }, _, u) => assert_eq!(control, u),
            other => panic!("expected the optimised candidate, got {other:?}"),
        }
    }

    #[test]
    fn candidates_are_matched_to_the_next_state_by_tree_node_not_by_state() {
        // The same state, another node: not π*'s next state, so its candidates are not used.
        match with_one_candidate(RULES, 2) {
            (Decision::Follow { control, source: Source::Planner, .. }, planned, _) => assert_eq!(control, planned),
            other => panic!("expected the planner's control, got {other:?}"),
        }
    }

    #[test]
    fn without_the_optimiser_its_candidates_are_never_executed() {
        match with_one_candidate(Rules { optimiser: false, ..RULES }, 1) {
            (Decision::Follow { control, source: Source::Planner, .. }, planned, _) => assert_eq!(control, planned),
            other => panic!("expected the planner's control, got {other:?}"),
        }
    }

    /// A plan rooted just inside the goal region that stays there, and a state just
    /// outside it, moving towards it (braking lands inside).
    fn finished_plan_and_outside(p: &Problem<6, 3, DoubleIntegrator>) -> (Plan<6, 3>, State<6>) {
        let mut plan = straight(p, 0.0, 2);
        for s in &mut plan.states {
            s[0] = p.goal[0] - 0.15;
        }
        let mut outside = plan.states[0];
        outside[0] = p.goal[0] - 0.2;
        outside[3] = 0.1;
        (plan, outside)
    }

    #[test]
    fn without_the_optimiser_a_finished_plan_asks_for_a_restart_plan_not_an_approach() {
        let p = problem();
        let (plan, outside) = finished_plan_and_outside(&p);
        let off = Rules { optimiser: false, ..RULES };
        let d = decide(&p, &SquaredEuclidean, std::slice::from_ref(&plan), NO_CHILDREN, None, &outside, off);
        assert!(matches!(&d, Decision::Restart { reason } if reason.contains("final approach")), "{d:?}");
    }

    #[test]
    fn a_plan_rooted_in_the_goal_is_finished_and_the_robot_outside_approaches_the_goal() {
        let p = problem();
        let (plan, outside) = finished_plan_and_outside(&p);
        match decide(&p, &SquaredEuclidean, std::slice::from_ref(&plan), NO_CHILDREN, None, &outside, RULES) {
            Decision::Approach { control, landing } => {
                assert!(p.in_goal(&landing), "{landing:?}");
                assert_eq!(p.system.propagate(&outside, &control, 1.0), landing);
            }
            other => panic!("expected the final approach, got {other:?}"),
        }
        // From inside, or for a plan that still leads into the goal, it is followed.
        let lead_in = straight(&p, 0.2, 3);
        assert!(matches!(
            decide(&p, &SquaredEuclidean, &[lead_in], NO_CHILDREN, None, &p.start, RULES),
            Decision::Follow { .. }
        ));
    }

    /// Drifting towards a wall at 0.1 m/s: the plan's control (no sideways push) would
    /// touch the wall; braking sideways clears it and lands about 0.05 from the plan's next
    /// state in the scene metric (a_y = −0.1: 5 cm aside, at rest sideways).
    fn drifting_at_a_wall() -> (Problem<6, 3, DoubleIntegrator>, Plan<6, 3>, State<6>) {
        let mut p = problem();
        p.world.obstacles.push(aura_model::Obstacle::Box { min: [-1.0, 0.12, 0.0], max: [1.0, 1.0, 3.0] });
        let plan = straight(&p, 0.2, 3);
        let mut observed = p.start;
        observed[4] = 0.1;
        let valid = |u: &Control<3>| edge_valid(&p.system, &p.world, &observed, u, 1.0, p.collision_step);
        assert!(!valid(&plan.controls[0]) && valid(&Control::<3>::new(0.2, -0.2, 0.0)));
        (p, plan, observed)
    }

    #[test]
    fn when_every_control_collides_a_repair_from_the_observed_state_reaches_the_next_state() {
        let (p, plan, observed) = drifting_at_a_wall();
        let next = plan.states[1];
        match decide(&p, &SquaredEuclidean, std::slice::from_ref(&plan), NO_CHILDREN, None, &observed, RULES) {
            Decision::Follow { plan: 0, control, next: n, source: Source::Repair } => {
                assert_eq!(n, next);
                assert!(edge_valid(&p.system, &p.world, &observed, &control, 1.0, p.collision_step));
                let end = p.system.propagate(&observed, &control, 1.0);
                assert!(p.system.distance(&end, &next) <= RULES.restart_threshold, "{end:?}");
            }
            other => panic!("expected a repair, got {other:?}"),
        }
    }

    #[test]
    fn without_repair_a_colliding_cycle_asks_for_a_restart() {
        let (p, plan, observed) = drifting_at_a_wall();
        let off = Rules { optimiser: false, ..RULES };
        let d = decide(&p, &SquaredEuclidean, std::slice::from_ref(&plan), NO_CHILDREN, None, &observed, off);
        assert!(matches!(d, Decision::Restart { .. }), "{d:?}");
    }
}
