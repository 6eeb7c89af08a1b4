//! The noise-free AURA loop reduced to its planner, in one process: plan offline for a time,
//! then execute the best path's first edge, re-root at its end and plan for one cycle's
//! time, until the goal; beside a vanilla planner given one longer budget. Prints, per seed,
//! the vanilla cost, the first plan's cost and the executed cost (the cost experiment's three
//! numbers without the processes, the bus or the optimiser). With TRACE set, each cycle's
//! executed + best remaining cost goes to stderr.
//!
//! `cargo run --release -p aura-planning --example reroot_cost -- SCENE PLANNER SEEDS OFFLINE_S CYCLE_S VANILLA_S`
use aura_model::{Scene, System, SystemVisitor};
use aura_planning::{build, Budget, PlannerKind, PlannerSettings, Problem};

struct Session {
    kind: PlannerKind,
    seed: u64,
    offline_s: f64,
    cycle_s: f64,
    vanilla_s: f64,
}

/// One seed's vanilla cost, first plan's cost and executed cost (NaN: no plan).
type Costs = [f64; 3];

impl SystemVisitor for Session {
    type Output = Costs;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Costs {
        let settings = PlannerSettings { seed: self.seed, ..Default::default() };
        let cost = |p: &dyn aura_planning::AnytimePlanner<NX, NU, S>| p.best().map_or(f64::NAN, |b| b.cost);
        let mut vanilla = build(self.kind, Problem::from_scene(system, scene), settings);
        vanilla.run(Budget::seconds(self.vanilla_s));
        let vanilla_cost = cost(vanilla.as_ref());
        drop(vanilla);

        let mut p = build(self.kind, Problem::from_scene(system, scene), settings);
        p.run(Budget::seconds(self.offline_s));
        let first = cost(p.as_ref());
        let mut executed = 0.0;
        let mut cycle = 0;
        while let Some(best) = p.best() {
            executed += system.distance(&best.states[0], &best.states[1]);
            cycle += 1;
            if best.nodes.len() <= 2 {
                return [vanilla_cost, first, executed];
            }
            p.reroot(best.nodes[1]).expect("the best path's node is in the tree");
            p.run(Budget::seconds(self.cycle_s));
            if std::env::var_os("TRACE").is_some() {
                let left = cost(p.as_ref());
                eprintln!("  cycle {cycle}: executed {executed:.3} + best {left:.3} = {:.3}", executed + left);
            }
        }
        [vanilla_cost, first, f64::NAN]
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: reroot_cost SCENE PLANNER SEEDS OFFLINE_S CYCLE_S VANILLA_S";
    assert!(args.len() == 6, "{usage}");
    let scene = Scene::load(&args[0]).unwrap_or_else(|e| panic!("{}: {e}", args[0]));
    let kind: PlannerKind = args[1].parse().unwrap_or_else(|e| panic!("PLANNER: {e}"));
    let number = |i: usize| -> f64 { args[i].parse().unwrap_or_else(|e| panic!("{usage}: {}: {e}", args[i])) };
    let (seeds, offline_s, cycle_s, vanilla_s) = (number(2) as u64, number(3), number(4), number(5));
    let mut rows = Vec::new();
    for seed in 0..seeds {
        let [vanilla, first, executed] = scene.visit(Session { kind, seed, offline_s, cycle_s, vanilla_s });
        println!("{kind} seed {seed}: vanilla {vanilla:.3}, first plan {first:.3}, executed {executed:.3}");
        rows.push([vanilla, first, executed]);
    }
    let column = |i: usize| median(rows.iter().map(|r| r[i]).collect());
    println!(
        "{kind} median of {seeds}: vanilla {:.3}, first plan {:.3}, executed {:.3}",
        column(0),
        column(1),
        column(2)
    );
}
