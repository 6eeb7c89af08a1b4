//! The conformance suite every planner passes on both shipped scenes (OMPL PlannerTest
//! style): it solves within an iteration budget, its best cost never increases, the same
//! seed gives the same tree and path, re-rooting keeps only descendants with consistent
//! costs and the search continues to the goal, and clear() forgets everything.
use crate::planner::{build, AnytimePlanner, Budget, PlannerKind, PlannerSettings};
use crate::problem::Problem;
use aura_model::{Scene, System, SystemVisitor};
use std::path::PathBuf;

fn scene(name: &str) -> Scene {
    Scene::load(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../config/scenes/{name}.toml"))).unwrap()
}

/// Iterations within which every planner must find a first solution.
const SOLVE_BUDGET: u64 = 300_000;

fn planner<const NX: usize, const NU: usize, S: System<NX, NU>>(
    kind: PlannerKind,
    system: &S,
    scene: &Scene,
    settings: PlannerSettings,
) -> Box<dyn AnytimePlanner<NX, NU, S>> {
    build(kind, Problem::from_scene(system, scene), settings)
}

/// Slices of search after the first solution over which the best cost must never rise.
const SLICES_PAST_SOLUTION: usize = 15;

/// Runs `budget` iterations in slices until solved, then [`SLICES_PAST_SOLUTION`] slices
/// more: the best cost never rises from slice to slice, and the planner's improvements are
/// strictly decreasing costs at increasing iterations, ending at the best cost.
fn solve<const NX: usize, const NU: usize, S: System<NX, NU>>(
    p: &mut dyn AnytimePlanner<NX, NU, S>,
    budget: u64,
) -> bool {
    let mut last = f64::INFINITY;
    let (mut done, mut past_solution) = (0, 0);
    while done < budget && past_solution < SLICES_PAST_SOLUTION {
        p.run(Budget::iterations(2_000));
        done += 2_000;
        let c = p.best().map_or(f64::INFINITY, |b| b.cost);
        assert!(c <= last, "{}: best cost rose from {last} to {c}", p.kind());
        last = c;
        past_solution += usize::from(c.is_finite());
    }
    let imp = p.improvements();
    assert!(
        imp.windows(2).all(|w| w[1].cost < w[0].cost && w[1].iteration >= w[0].iteration),
        "{}: improvements not strictly decreasing: {:?}",
        p.kind(),
        imp.iter().map(|i| (i.iteration, i.cost)).collect::<Vec<_>>()
    );
    if last.is_finite() {
        assert_eq!(imp.last().map(|i| i.cost), Some(last), "{}: the last improvement is the best cost", p.kind());
    }
    last.is_finite()
}

/// Checks that every node descends from the root and that costs equal a recomputation.
fn check_tree<const NX: usize, const NU: usize, S: System<NX, NU>>(p: &dyn AnytimePlanner<NX, NU, S>) {
    let t = p.tree();
    let sys = &p.problem().system;
    assert_eq!(t.node(t.root()).parent, None);
    assert_eq!(t.cost(t.root()), 0.0);
    for id in t.ids() {
        assert!(t.descends_from(id, t.root()), "{}: node {id} is not below the root", p.kind());
        if let Some(parent) = t.node(id).parent {
            let expect = t.cost(parent) + sys.distance(t.state(parent), t.state(id));
            assert!((t.cost(id) - expect).abs() < 1e-9, "{}: cost of {id} is {} not {expect}", p.kind(), t.cost(id));
            // The stored control really drives the parent to the child.
            let end = sys.propagate(t.state(parent), &t.node(id).control, p.problem().control_duration);
            assert!(sys.distance(&end, t.state(id)) < 1e-9);
        }
    }
}

struct Suite(PlannerKind);

impl SystemVisitor for Suite {
    type Output = ();
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
        let kind = self.0;
        let settings = PlannerSettings { seed: 5, ..Default::default() };

        // Solves, with monotone costs, and the solution is a valid path.
        let mut p = planner(kind, sys, scene, settings);
        assert!(
            solve(p.as_mut(), SOLVE_BUDGET),
            "{kind} found no solution on {} in {SOLVE_BUDGET} iterations",
            scene.name
        );
        let best = p.best().unwrap();
        let problem = p.problem().clone();
        assert!(problem.in_goal(best.states.last().unwrap()));
        for (i, u) in best.controls.iter().enumerate() {
            let end = problem.propagate_valid(&best.states[i], u).expect("every edge of the solution is valid");
            assert!(sys.distance(&end, &best.states[i + 1]) < 1e-9);
        }
        let j: f64 = best.states.windows(2).map(|w| sys.distance(&w[0], &w[1])).sum();
        assert!((j - best.cost).abs() < 1e-9);
        let pi = p.solutions(5);
        assert_eq!(pi[0].cost, best.cost);
        assert!(pi.windows(2).all(|w| w[0].cost <= w[1].cost));
        check_tree(p.as_ref());

        // Determinism: the same seed gives the same tree and path.
        let mut q = planner(kind, sys, scene, settings);
        q.run(Budget::iterations(p.iterations()));
        assert_eq!(q.tree().len(), p.tree().len());
        assert_eq!(q.best(), p.best());
        let states = |a: &dyn AnytimePlanner<NX, NU, S>| a.tree().ids().map(|i| *a.tree().state(i)).collect::<Vec<_>>();
        assert_eq!(states(q.as_ref()), states(p.as_ref()));

        // Re-rooting at the second state of the best path, then continuing.
        let next = best.nodes[1];
        let before_cost = best.cost;
        let edge = sys.distance(&best.states[0], &best.states[1]);
        p.reroot(next).unwrap();
        check_tree(p.as_ref());
        assert_eq!(p.tree().state(p.tree().root()), &best.states[1]);
        let after = p.best().expect("the rest of the best path survives re-rooting");
        assert!((after.cost - (before_cost - edge)).abs() < 1e-9);
        p.run(Budget::iterations(5_000));
        check_tree(p.as_ref());
        let cont = p.best().expect("the search continues from the new root");
        assert!(cont.cost <= after.cost + 1e-12);
        assert_eq!(cont.states[0], best.states[1]);

        // Re-rooting repeatedly along the plan, as the replanner does every cycle.
        for _ in 0..3 {
            let Some(b) = p.best() else { break };
            if b.nodes.len() < 2 {
                break;
            }
            p.reroot(b.nodes[1]).unwrap();
            p.run(Budget::iterations(1_000));
            check_tree(p.as_ref());
        }

        // clear() forgets everything.
        p.clear();
        assert_eq!(p.tree().len(), 1);
        assert!(p.best().is_none() && p.solutions(3).is_empty() && p.improvements().is_empty());
        assert_eq!(p.iterations(), 0);
        assert_eq!(p.tree().state(0), &scene.start_state::<NX>());
    }
}

fn run_suite(kind: PlannerKind) {
    for name in ["car_two_routes", "di_boxes"] {
        let s = scene(name);
        s.visit(Suite(kind));
    }
}

#[test]
fn sst_conforms() {
    run_suite(PlannerKind::Sst);
}

#[test]
fn ao_rrt_conforms() {
    run_suite(PlannerKind::AoRrt);
}

#[test]
fn ao_est_conforms() {
    run_suite(PlannerKind::AoEst);
}

/// Batched proposal gives the same tree whether it runs on the calling thread or on a
/// pool of 1, 2 or 4 threads.
#[test]
fn parallel_batches_do_not_depend_on_threads() {
    let s = scene("car_two_routes");
    struct Check;
    impl SystemVisitor for Check {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            for kind in PlannerKind::ALL {
                let serial = PlannerSettings { seed: 9, batch: 64, parallel: false, ..Default::default() };
                let mut a = planner(kind, sys, scene, serial);
                a.run(Budget::iterations(20_000));
                for threads in [1, 2, 4] {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                    let mut b = planner(kind, sys, scene, PlannerSettings { parallel: true, ..serial });
                    pool.install(|| b.run(Budget::iterations(20_000)));
                    assert_eq!(a.tree().len(), b.tree().len(), "{kind}, {threads} threads");
                    assert_eq!(a.best(), b.best(), "{kind}, {threads} threads");
                }
            }
        }
    }
    s.visit(Check);
}

/// Batched runs give the same tree however the budget is split into runs, and wherever
/// a deadline falls (a run stops only between whole batches), on both systems: the
/// replanner's runs end at cycle deadlines.
#[test]
fn batched_runs_do_not_depend_on_budget_splits() {
    struct Check;
    impl SystemVisitor for Check {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            for kind in PlannerKind::ALL {
                let settings = PlannerSettings { seed: 4, batch: 64, parallel: true, ..Default::default() };
                let total = 12_288;
                let mut whole = planner(kind, sys, scene, settings);
                whole.run(Budget::iterations(total));
                let mut split = planner(kind, sys, scene, settings);
                let mut runs = 0;
                while split.iterations() < total {
                    let left = total - split.iterations();
                    let deadline = std::time::Instant::now() + std::time::Duration::from_micros(300);
                    split.run(Budget { iterations: Some(left), deadline: Some(deadline) });
                    runs += 1;
                }
                assert!(runs > 1, "{kind}: the deadlines should have split the budget");
                assert_eq!(whole.iterations(), split.iterations(), "{kind}");
                assert_eq!(whole.tree().len(), split.tree().len(), "{kind}");
                assert_eq!(whole.best(), split.best(), "{kind}");
            }
        }
    }
    scene("car_two_routes").visit(Check);
    scene("di_boxes").visit(Check);
}

/// AO-RRT on the double integrator: seeds 0 and 9 once extended a node at rest near the
/// goal (distance 0.273, radius 0.2) thousands of times without a solution in 100 000
/// iterations, as every control from it lands farther away (see `RrtIndex::random_near_goal`).
/// Every one of 16 seeds now solves within 25 000 (median 3 000; before, median 6 600
/// with those two unsolved at 40 000).
#[test]
fn ao_rrt_is_not_held_by_a_dead_end_near_the_goal() {
    struct Check;
    impl SystemVisitor for Check {
        type Output = Vec<u64>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) -> Vec<u64> {
            (0..16)
                .filter(|&seed| {
                    let settings = PlannerSettings { seed, ..Default::default() };
                    !solve(planner(PlannerKind::AoRrt, sys, scene, settings).as_mut(), 40_000)
                })
                .collect()
        }
    }
    let unsolved = scene("di_boxes").visit(Check);
    assert!(unsolved.is_empty(), "AO-RRT found no solution within 40 000 iterations for seeds {unsolved:?}");
}

/// `reset` turns a planner that has searched, re-rooted and solved into what `build` makes
/// for the new start, goal and seed: the same tree and best path after the same runs.
#[test]
fn reset_equals_a_new_planner() {
    struct Check;
    impl SystemVisitor for Check {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            for kind in PlannerKind::ALL {
                let mut used = planner(kind, sys, scene, PlannerSettings { seed: 3, ..Default::default() });
                used.run(Budget::iterations(8_000));
                if let Some(b) = used.best().filter(|b| b.nodes.len() > 1) {
                    used.reroot(b.nodes[1]).unwrap();
                }
                used.run(Budget::iterations(2_000));
                // The way back: from the goal to the start, as a lap's next leg.
                let (start, goal) = (scene.goal_state::<NX>(), scene.start_state::<NX>());
                used.reset(start, goal, 11);
                let problem = Problem { start, goal, ..Problem::from_scene(sys, scene) };
                let mut fresh = build(kind, problem, PlannerSettings { seed: 11, ..Default::default() });
                for p in [&mut used, &mut fresh] {
                    p.run(Budget::iterations(6_000));
                }
                assert_eq!(used.iterations(), fresh.iterations(), "{kind}");
                assert_eq!(used.witness_count(), fresh.witness_count(), "{kind}");
                let states =
                    |a: &dyn AnytimePlanner<NX, NU, S>| a.tree().ids().map(|i| *a.tree().state(i)).collect::<Vec<_>>();
                assert_eq!(states(used.as_ref()), states(fresh.as_ref()), "{kind}: the same tree");
                assert_eq!(used.best(), fresh.best(), "{kind}");
                used.clear();
                assert_eq!(used.tree().state(0), &start, "{kind}: clear returns to the reset's start");
            }
        }
    }
    scene("car_two_routes").visit(Check);
    scene("di_boxes").visit(Check);
}

/// A braking margin: every state a planner adds can brake to a stop that far clear of the
/// obstacles, and every planner still solves both scenes. Without it, some double-integrator
/// states cannot: the check is what keeps them out.
#[test]
fn a_stop_margin_keeps_every_planned_state_able_to_stop() {
    const MARGIN: f64 = 0.02;
    struct Check;
    impl SystemVisitor for Check {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            let unable = |p: &dyn AnytimePlanner<NX, NU, S>| {
                let t = p.tree();
                t.ids().filter(|&id| id != t.root() && !p.problem().can_stop(t.state(id), MARGIN)).count()
            };
            for kind in PlannerKind::ALL {
                let settings = PlannerSettings { seed: 5, ..Default::default() };
                let problem = Problem::from_scene(sys, scene).with_stop_margin(Some(MARGIN));
                let mut p = build(kind, problem, settings);
                assert!(solve(p.as_mut(), SOLVE_BUDGET), "{kind} with a stop margin: no solution on {}", scene.name);
                p.run(Budget::iterations(10_000));
                assert_eq!(unable(p.as_ref()), 0, "{kind} on {}", scene.name);
                check_tree(p.as_ref());
                if scene.name == "di_boxes" {
                    let mut free = planner(kind, sys, scene, settings);
                    free.run(Budget::iterations(p.iterations()));
                    assert!(unable(free.as_ref()) > 0, "{kind}: without the margin every state could stop anyway");
                }
            }
        }
    }
    scene("car_two_routes").visit(Check);
    scene("di_boxes").visit(Check);
}

/// Noise can carry the observed robot within its radius of an obstacle: the car of a
/// hyperparameter trial (seed 6, T_init 2.5 s, Δt 1.5 s) stopped at this state, 2.3 mm
/// inside its radius of the left wall's end, in the gap. Every edge from it was invalid, so
/// every restart plan found nothing and it held there for 180 cycles. Every planner must now
/// plan from it, on a path whose first edge leads out and never goes deeper than the start.
#[test]
fn every_planner_plans_out_of_a_state_within_the_radius_of_a_wall() {
    struct Check;
    impl SystemVisitor for Check {
        type Output = ();
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, sys: &S, scene: &Scene) {
            let stuck = aura_model::State::<NX>::from_column_slice(&[
                2.697702149472068,
                0.03732345457875382,
                1.6865489619622138,
            ]);
            let problem = Problem::from_scene(sys, scene).with_start(stuck);
            let world = &problem.world;
            let at = |x: &aura_model::State<NX>| {
                let p = sys.position(x);
                world.box_spare(&p, &p)
            };
            let depth = at(&stuck);
            assert!(!problem.state_valid(&stuck) && depth > -0.003 && depth < 0.0, "spare {depth}");
            // Built from that start, and restarted there as the replanner's restart plan does.
            let planners = PlannerKind::ALL.into_iter().flat_map(|kind| {
                let settings = PlannerSettings { seed: 2, ..Default::default() };
                let mut restarted = build(kind, Problem::from_scene(sys, scene), settings);
                restarted.run(Budget::iterations(2_000));
                restarted.restart(stuck);
                [build(kind, problem.clone(), settings), restarted]
            });
            for mut p in planners {
                let kind = p.kind();
                assert!(solve(p.as_mut(), SOLVE_BUDGET), "{kind}: no plan out of the radius band");
                let best = p.best().unwrap();
                let steps = 40;
                let edge = |t: f64| sys.propagate(&best.states[0], &best.controls[0], t);
                let spares: Vec<f64> =
                    (1..=steps).map(|k| at(&edge(problem.control_duration * k as f64 / steps as f64))).collect();
                assert!(spares.iter().all(|s| *s >= depth), "{kind}: the first edge goes deeper: {spares:?}");
                assert!(best.states[1..].iter().all(|x| at(x) >= depth), "{kind}: a node deeper than the start");
                assert!(best.states.last().is_some_and(|x| problem.state_valid(x)), "{kind}: ends in collision");
            }
        }
    }
    scene("car_two_routes").visit(Check);
}
