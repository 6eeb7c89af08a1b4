//! `aura bench replan`: one in-process replanning session per scene and planner, cycle by
//! cycle as the replanner runs it (find the next root, re-root, search for the cycle's
//! budget), beside a fresh planner's steady rate over the same number of iterations.
use crate::bench_planners::{fmt, runs_bar, SHIPPED_SCENES};
use anyhow::{Context, Result};
use aura_model::rng::{self, Rng};
use aura_model::{Scene, System, SystemVisitor};
use aura_planning::record::{run_recorded, Limit};
use aura_planning::{build, AnytimePlanner, Budget, NodeId, PlannerKind, PlannerSettings, Problem};
use aura_stats::quantile_of;
use clap::Args;
use indicatif::ProgressBar;
use rand::Rng as _;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Goal: a cycle's search runs at least this share of the fresh planner's rate.
const GOAL_RATE: f64 = 0.8;
/// Goal: SST keeps at most this many witnesses per live tree node.
const GOAL_WITNESSES: f64 = 3.0;
/// The RNG stream of the largest-child tie breaks (far from the planner's per-iteration streams).
const CHILD_STREAM: u64 = 1 << 41;

/// The long `--help` of `aura bench replan` (set on its subcommand in bench.rs).
pub const LONG_ABOUT: &str = "One in-process replanning session per scene and planner, as the \
    replanner cycles in lockstep: the offline budget first, then --reroots cycles of: find the next \
    root (the best solution's second node when its path has more than 2 nodes, else a child of the \
    root drawn from a seeded stream, else none: that cycle only searches), planner.reroot(next), \
    planner.run(--iterations). Serial planners (batch 1), PlannerSettings { seed }. Before each \
    session a fresh planner runs the same total number of iterations (offline + reroots × \
    iterations) from scratch, as `aura plan --iterations` does: its iterations/s is the reference \
    rate.\n\n\
    Writes OUT/SCENE-PLANNER.csv, one row per cycle: cycle, rerooted, via (best-path, largest-child \
    or none), find_us (choosing the next root), reroot_us (the reroot call alone, 0 when none), \
    search_us, iterations, search_it_per_s, tree_nodes and witnesses (SST's witness count, empty \
    for other planners) after the search, best_cost, rss_kb (VmRSS of the whole process, read \
    after every cycle; the process also ran the earlier sessions and references, whose freed \
    memory the allocator may keep).\n\n\
    OUT/table.md, one row per scene × planner (also printed):\n  \
    re-roots: cycles that re-rooted / cycles; on best path: how many of them re-rooted at the \
    best solution's second node (the others took the root child holding most of the tree: no solution yet, or the root \
    reached the goal; a cycle whose root has no child does not re-root, and a tree that lost \
    every node but a root that cannot grow stays so);\n  \
    reference it/s: the fresh planner's rate over the whole total;\n  \
    cycle search it/s: median over the cycles of iterations / search time;\n  \
    × reference: that median over the reference rate, goal ≥ 0.8 (the cycle continues at the \
    planner's own speed);\n  \
    re-root µs p50 / p95: over the cycles that re-rooted;\n  \
    re-root share: median over those cycles of reroot / (find + reroot + search);\n  \
    tree nodes median / last: the live tree after each cycle's search, median over the cycles, \
    and after the last cycle;\n  \
    witnesses / nodes: SST's witnesses per live node after the last cycle, and the maximum over \
    all cycles, goal ≤ 3;\n  \
    RSS at cycle K and at the last cycle (kB) and last / K, flat = ≈ 1, where K = min(100, \
    reroots / 5): with the default 500 re-roots, memory over the last 400 of them.\n\
    Values that miss a goal are in bold.";

#[derive(Debug, Args)]
pub struct ReplanBenchArgs {
    /// Scenes to run (default: the two shipped scenes, car_two_routes and di_boxes).
    #[arg(long, num_args = 1..)]
    pub scenes: Vec<PathBuf>,
    /// Which planners to run: sst, ao-rrt, ao-est.
    #[arg(long, num_args = 1.., default_values_t = [PlannerKind::Sst])]
    pub planners: Vec<PlannerKind>,
    /// Seed of every planner and of the largest-child tie breaks.
    #[arg(long, default_value_t = 1, value_parser = crate::flags::seed())]
    pub seed: u64,
    /// Replanning cycles in the session (each re-roots where the tree has a next root).
    #[arg(long, default_value_t = 500, value_parser = crate::flags::count_u64(1, 1_000_000))]
    pub reroots: u64,
    /// Search iterations per cycle (the shipped scenario's lockstep budget, replan.iterations).
    #[arg(long, default_value_t = 300, value_parser = crate::flags::count_u64(1, crate::flags::MAX_COUNT))]
    pub iterations: u64,
    /// Iterations of the offline phase before the first cycle (offline.iterations).
    #[arg(long, default_value_t = 20_000, value_parser = crate::flags::count_u64(1, crate::flags::MAX_COUNT))]
    pub offline: u64,
    /// Where the per-cycle CSVs and the table go.
    #[arg(long, default_value = "results/bench_replan")]
    pub out: PathBuf,
}

pub fn run(mut args: ReplanBenchArgs) -> Result<ExitCode> {
    anyhow::ensure!(args.reroots >= 1, "--reroots must be at least 1");
    anyhow::ensure!(args.iterations >= 1, "--iterations must be at least 1");
    if args.scenes.is_empty() {
        args.scenes = SHIPPED_SCENES.iter().map(PathBuf::from).collect();
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let bar = runs_bar(args.scenes.len() as u64 * args.planners.len() as u64);
    let mut rows = Vec::new();
    for path in &args.scenes {
        let scene = Scene::load(path)?;
        for &kind in &args.planners {
            let label = format!("{} {kind}", scene.name);
            let session = scene.visit(OneSession { kind, args: &args, bar: &bar, label: &label });
            let csv = args.out.join(format!("{}-{kind}.csv", scene.name));
            crate::csv_file::write(&csv, &Session::HEADER, session.rows())?;
            rows.push(Row { scene: scene.name.clone(), kind, session });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let table = render(&rows, &args);
    print!("{table}");
    std::fs::write(args.out.join("table.md"), &table)?;
    println!("per-cycle rows: {}/SCENE-PLANNER.csv", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// How a cycle found its next root.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Via {
    BestPath,
    LargestChild,
    None,
}

impl Via {
    fn name(self) -> &'static str {
        match self {
            Via::BestPath => "best-path",
            Via::LargestChild => "largest-child",
            Via::None => "none",
        }
    }
}

/// What one cycle measured.
#[derive(Debug, Clone)]
struct Cycle {
    cycle: u64,
    via: Via,
    find_ns: u64,
    reroot_ns: u64,
    search_ns: u64,
    iterations: u64,
    tree_nodes: usize,
    witnesses: Option<usize>,
    best_cost: Option<f64>,
    rss_kb: Option<u64>,
}

impl Cycle {
    fn rerooted(&self) -> bool {
        self.via != Via::None
    }
    fn search_rate(&self) -> f64 {
        self.iterations as f64 / (self.search_ns.max(1) as f64 * 1e-9)
    }
    fn reroot_share(&self) -> f64 {
        self.reroot_ns as f64 / (self.find_ns + self.reroot_ns + self.search_ns).max(1) as f64
    }
    fn witness_ratio(&self) -> Option<f64> {
        Some(self.witnesses? as f64 / self.tree_nodes.max(1) as f64)
    }
}

/// One scene and planner: the reference run, then the session's cycles.
#[derive(Debug)]
struct Session {
    reference_rate: f64,
    cycles: Vec<Cycle>,
}

impl Session {
    /// The columns of SCENE-PLANNER.csv.
    const HEADER: [&str; 12] = [
        "cycle",
        "rerooted",
        "via",
        "find_us",
        "reroot_us",
        "search_us",
        "iterations",
        "search_it_per_s",
        "tree_nodes",
        "witnesses",
        "best_cost",
        "rss_kb",
    ];

    /// One row per cycle, in [`Session::HEADER`]'s order.
    fn rows(&self) -> impl Iterator<Item = Vec<String>> + '_ {
        let opt = |v: Option<String>| v.unwrap_or_default();
        let us = |ns: u64| format!("{:.3}", ns as f64 / 1e3);
        self.cycles.iter().map(move |c| {
            vec![
                c.cycle.to_string(),
                c.rerooted().to_string(),
                c.via.name().to_string(),
                us(c.find_ns),
                us(c.reroot_ns),
                us(c.search_ns),
                c.iterations.to_string(),
                format!("{:.0}", c.search_rate()),
                c.tree_nodes.to_string(),
                opt(c.witnesses.map(|w| w.to_string())),
                opt(c.best_cost.map(|b| format!("{b:.6}"))),
                opt(c.rss_kb.map(|r| r.to_string())),
            ]
        })
    }
}

/// The resident set of this process (kB), from /proc/self/status; `None` off Linux.
fn rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The node to re-root at: the best path's second node when the path has more than 2 nodes,
/// else the root child holding the most of the tree, else none.
fn next_root<const NX: usize, const NU: usize, S: System<NX, NU>>(
    p: &dyn AnytimePlanner<NX, NU, S>,
    rng: &mut Rng,
) -> Option<(NodeId, Via)> {
    if let Some(best) = p.best().filter(|b| b.nodes.len() > 2) {
        return Some((best.nodes[1], Via::BestPath));
    }
    // Without a plan to follow (none yet, or the goal reached), keep moving into the
    // root child that holds the most of the tree, ties broken at random: a session of
    // hundreds of re-roots then keeps a live tree instead of walking into a leaf.
    let tree = p.tree();
    let size = |c: NodeId| {
        let mut stack = vec![c];
        let mut n = 0usize;
        while let Some(x) = stack.pop() {
            n += 1;
            stack.extend(tree.children(x).map(|(k, _, _)| k));
        }
        n
    };
    let children: Vec<(NodeId, usize)> = tree.children(tree.root()).map(|(c, _, _)| (c, size(c))).collect();
    let most = children.iter().map(|&(_, n)| n).max()?;
    let largest: Vec<NodeId> = children.iter().filter(|&&(_, n)| n == most).map(|&(c, _)| c).collect();
    Some((largest[rng.random_range(0..largest.len())], Via::LargestChild))
}

fn ns_since(t: Instant) -> u64 {
    t.elapsed().as_nanos() as u64
}

struct OneSession<'a> {
    kind: PlannerKind,
    args: &'a ReplanBenchArgs,
    bar: &'a ProgressBar,
    label: &'a str,
}

impl SystemVisitor for OneSession<'_> {
    type Output = Session;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Session {
        let a = self.args;
        let settings = PlannerSettings { seed: a.seed, ..Default::default() };
        let total = a.offline + a.reroots * a.iterations;

        let mut reference = build(self.kind, Problem::from_scene(system, scene), settings);
        let record = run_recorded(reference.as_mut(), Limit { seconds: None, iterations: Some(total) }, |_, it, _| {
            self.bar.set_message(format!("{}: reference, {it}/{total} iterations", self.label));
        });
        drop(reference);

        let mut p = build(self.kind, Problem::from_scene(system, scene), settings);
        self.bar.set_message(format!("{}: offline, {} iterations", self.label, a.offline));
        p.run(Budget::iterations(a.offline));
        let mut rng = rng::stream(a.seed, CHILD_STREAM);
        let mut cycles = Vec::with_capacity(a.reroots as usize);
        for cycle in 1..=a.reroots {
            let t = Instant::now();
            let next = next_root(p.as_ref(), &mut rng);
            let find_ns = ns_since(t);
            let t = Instant::now();
            if let Some((id, _)) = next {
                p.reroot(id).expect("the next root is a node of the tree");
            }
            let reroot_ns = if next.is_some() { ns_since(t) } else { 0 };
            let before = p.iterations();
            let t = Instant::now();
            p.run(Budget::iterations(a.iterations));
            let search_ns = ns_since(t);
            cycles.push(Cycle {
                cycle,
                via: next.map_or(Via::None, |(_, via)| via),
                find_ns,
                reroot_ns,
                search_ns,
                iterations: p.iterations() - before,
                tree_nodes: p.tree().len(),
                witnesses: p.witness_count(),
                best_cost: p.best().map(|b| b.cost),
                rss_kb: rss_kb(),
            });
            if cycle % 10 == 0 {
                self.bar.set_message(format!("{}: cycle {cycle}/{}, {} nodes", self.label, a.reroots, p.tree().len()));
            }
        }
        Session { reference_rate: record.iterations_per_second, cycles }
    }
}

/// One line of the table.
struct Row {
    scene: String,
    kind: PlannerKind,
    session: Session,
}

/// The cycle whose RSS is the base of the memory ratio: min(100, reroots / 5), at least 1.
fn rss_base_cycle(reroots: u64) -> u64 {
    (reroots / 5).clamp(1, 100)
}

/// The value with 2 digits, in bold when it misses its goal.
fn with_goal(v: Option<f64>, met: impl Fn(f64) -> bool) -> String {
    match v {
        Some(x) if !met(x) => format!("**{x:.2}**"),
        _ => fmt(v, 2),
    }
}

fn render(rows: &[Row], args: &ReplanBenchArgs) -> String {
    let k = rss_base_cycle(args.reroots);
    let mut s = format!(
        "One replanning session per scene and planner (serial, seed {}): {} offline iterations, then {} \
         cycles of find next root, re-root, {} iterations. Reference: a fresh planner over the same {} \
         iterations. Goals: × reference ≥ {GOAL_RATE}, witnesses / nodes ≤ {GOAL_WITNESSES}, RSS flat \
         (last / cycle {k} ≈ 1; RSS is the whole process's).\n\n\
         | scene | planner | re-roots | on best path | reference it/s | cycle search it/s (median) | × reference | \
         re-root µs p50 | re-root µs p95 | re-root share p50 | tree nodes median | tree nodes last | \
         witnesses / nodes (last) | witnesses / nodes (max) | RSS kB at cycle {k} | RSS kB last | last / {k} |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        args.seed,
        args.offline,
        args.reroots,
        args.iterations,
        args.offline + args.reroots * args.iterations,
    );
    for r in rows {
        let cs = &r.session.cycles;
        let rerooted: Vec<&Cycle> = cs.iter().filter(|c| c.rerooted()).collect();
        let rate = quantile_of(&cs.iter().map(Cycle::search_rate).collect::<Vec<f64>>(), 0.5);
        let reroot_us: Vec<f64> = rerooted.iter().map(|c| c.reroot_ns as f64 / 1e3).collect();
        let share = quantile_of(&rerooted.iter().map(|c| c.reroot_share()).collect::<Vec<f64>>(), 0.5);
        let last = cs.last().expect("at least one cycle");
        let max_ratio = cs.iter().filter_map(Cycle::witness_ratio).reduce(f64::max);
        let rss_base = cs.iter().find(|c| c.cycle == k).and_then(|c| c.rss_kb);
        let rss_ratio = rss_base.zip(last.rss_kb).map(|(b, l)| l as f64 / b as f64);
        let _ = writeln!(
            s,
            "| {} | {} | {}/{} | {} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.scene,
            r.kind,
            rerooted.len(),
            cs.len(),
            rerooted.iter().filter(|c| c.via == Via::BestPath).count(),
            r.session.reference_rate,
            fmt(rate, 0),
            with_goal(rate.map(|x| x / r.session.reference_rate), |q| q >= GOAL_RATE),
            fmt(quantile_of(&reroot_us, 0.5), 1),
            fmt(quantile_of(&reroot_us, 0.95), 1),
            fmt(share, 3),
            fmt(quantile_of(&cs.iter().map(|c| c.tree_nodes as f64).collect::<Vec<f64>>(), 0.5), 0),
            last.tree_nodes,
            with_goal(last.witness_ratio(), |q| q <= GOAL_WITNESSES),
            with_goal(max_ratio, |q| q <= GOAL_WITNESSES),
            fmt(rss_base.map(|x| x as f64), 0),
            fmt(last.rss_kb.map(|x| x as f64), 0),
            fmt(rss_ratio, 3),
        );
    }
    s
}
