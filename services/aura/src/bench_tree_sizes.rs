//! `aura bench tree-sizes`: the cost of one serial iteration against the size of the tree.
//!
//! Each run drives a serial planner one iteration per call and times every call; an
//! iteration belongs to bin N when the tree held N to 2N − 1 nodes as it started.
use crate::bench_planners::{fmt, runs_bar, SHIPPED_SCENES};
use anyhow::{Context, Result};
use aura_model::{number, Scene, System, SystemVisitor};
use aura_planning::{build, Budget, PlannerKind, PlannerSettings, Problem};
use aura_stats::median_with_failures;
use clap::Args;
use indicatif::ProgressBar;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The shipped scenes with 4× the workspace area.
const WIDE_SCENES: [&str; 2] = ["config/scenes/car_wide.toml", "config/scenes/di_wide.toml"];

/// The goal of the issue: an iteration on a small tree costs at most this many times one on
/// the largest tree.
const GOAL_RATIO: f64 = 2.0;

/// The long `--help` of `aura bench tree-sizes` (set on its subcommand in bench.rs).
pub const LONG_ABOUT: &str = "Cost of one serial planner iteration against the size of the tree.\n\n\
    Every run builds the serial planner (batch 1) and calls run(Budget::iterations(1)) again \
    and again, timing each call, until the tree holds 2 × the largest --sizes nodes (the end \
    of that size's bin) or --max-seconds have passed. An iteration counts towards size N when \
    the tree held N to 2N − 1 nodes as it started; its mean includes the fixed cost of one \
    call to run. SST prunes nodes that a cheaper witness dominates, so once its tree is large \
    it grows far slower than its iteration count and may not reach the largest size within \
    --max-seconds; the table says how large the trees got and how many runs were capped.\n\n\
    Writes OUT/raw.jsonl (one line per scene, planner and seed: mean µs and iteration count \
    per size) and OUT/table.md (scene × planner: median over seeds of the mean µs per \
    iteration at each size, and each small size's ratio to the largest; the goal is every \
    ratio ≤ 2). Seed by seed, every planner in turn, so a drifting machine affects all alike.";

#[derive(Debug, Args)]
pub struct TreeSizeBenchArgs {
    /// Scenes to run (default: car_two_routes, di_boxes and their 4×-area versions car_wide,
    /// di_wide).
    #[arg(long, num_args = 1..)]
    pub scenes: Vec<PathBuf>,
    /// Which planners to run (default: all): sst, ao-rrt, ao-est.
    #[arg(long, num_args = 1..)]
    pub planners: Vec<PlannerKind>,
    /// Seeds per planner and scene (seeds 1..=N).
    #[arg(long, default_value_t = 8, value_parser = crate::flags::count_u64(1, 10_000))]
    pub seeds: u64,
    /// Tree sizes N to report; each averages the iterations started at N to 2N − 1 nodes.
    /// The largest is the reference of the ratios.
    #[arg(long, num_args = 1.., default_values_t = [10, 100, 1_000, 100_000],
        value_parser = crate::flags::count(1, aura_model::scene::MAX_TREE_NODES / 2))]
    pub sizes: Vec<usize>,
    /// Time cap of one run (s): it stops there even if the tree is still small.
    #[arg(long, default_value_t = 60.0, value_parser = crate::flags::seconds)]
    pub max_seconds: f64,
    /// Where the raw results and the table go.
    #[arg(long, default_value = "results/bench_tree_sizes")]
    pub out: PathBuf,
}

pub fn run(mut args: TreeSizeBenchArgs) -> Result<ExitCode> {
    anyhow::ensure!(args.seeds >= 1, "--seeds must be at least 1");
    let cap = number::named("--max-seconds", number::seconds(args.max_seconds, number::MAX_SECONDS))
        .map_err(anyhow::Error::msg)?;
    anyhow::ensure!(!args.sizes.is_empty() && !args.sizes.contains(&0), "--sizes must be positive");
    args.sizes.sort_unstable();
    args.sizes.dedup();
    if args.scenes.is_empty() {
        args.scenes = SHIPPED_SCENES.iter().chain(&WIDE_SCENES).map(PathBuf::from).collect();
    }
    if args.planners.is_empty() {
        args.planners = PlannerKind::ALL.to_vec();
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let raw_path = args.out.join("raw.jsonl");
    let mut raw = std::fs::File::create(&raw_path).with_context(|| format!("cannot write {}", raw_path.display()))?;
    let runs = args.scenes.len() as u64 * args.planners.len() as u64 * args.seeds;
    crate::flags::fits_one_command("--max-seconds", args.max_seconds, runs)?;
    let bar = runs_bar(runs);
    let mut rows = Vec::new();
    for path in &args.scenes {
        let scene = Scene::load(path)?;
        let mut runs: Vec<Vec<SizedRun>> = vec![Vec::new(); args.planners.len()];
        for seed in 1..=args.seeds {
            for (i, &kind) in args.planners.iter().enumerate() {
                let label = format!("{} {kind} seed {seed}", scene.name);
                let r = scene.visit(OneRun { kind, seed, cap, args: &args, bar: &bar, label: &label });
                let line = serde_json::json!({"scene": scene.name, "planner": kind.name(), "seed": seed,
                    "max_seconds": args.max_seconds, "run": r});
                writeln!(raw, "{line}")?;
                runs[i].push(r);
                bar.inc(1);
            }
        }
        rows.extend(args.planners.iter().zip(runs).map(|(&kind, runs)| Row { scene: scene.name.clone(), kind, runs }));
    }
    bar.finish_and_clear();
    let table = render(&rows, &args);
    print!("{table}");
    std::fs::write(args.out.join("table.md"), &table)?;
    println!("raw results: {}", raw_path.display());
    Ok(ExitCode::SUCCESS)
}

/// The iterations of one run that started with the tree at `size` to 2 · `size` − 1 nodes.
#[derive(Debug, Clone, Serialize)]
struct Bin {
    size: usize,
    iterations: u64,
    /// Mean wall time of those iterations (µs); `None` if the tree never had that size.
    mean_us: Option<f64>,
}

/// What one run measured.
#[derive(Debug, Clone, Serialize)]
struct SizedRun {
    bins: Vec<Bin>,
    iterations: u64,
    seconds: f64,
    /// The tree at the end, and the most nodes it ever held.
    tree_final: usize,
    tree_max: usize,
    /// Stopped by --max-seconds before the largest size's bin was complete.
    capped: bool,
    first_solution_iteration: Option<u64>,
}

struct OneRun<'a> {
    kind: PlannerKind,
    seed: u64,
    /// --max-seconds.
    cap: Duration,
    args: &'a TreeSizeBenchArgs,
    bar: &'a ProgressBar,
    label: &'a str,
}

impl SystemVisitor for OneRun<'_> {
    type Output = SizedRun;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> SizedRun {
        let sizes = &self.args.sizes;
        let settings = PlannerSettings { seed: self.seed, ..Default::default() };
        let mut p = build(self.kind, Problem::from_scene(system, scene), settings);
        let stop_at = 2 * sizes[sizes.len() - 1];
        let cap = self.cap;
        let mut totals = vec![(0u64, Duration::ZERO); sizes.len()];
        let (mut iterations, mut tree_max, mut capped) = (0u64, 0usize, false);
        self.bar.set_message(self.label.to_string());
        let start = Instant::now();
        loop {
            let n = p.tree().len();
            tree_max = tree_max.max(n);
            if n >= stop_at {
                break;
            }
            let t0 = Instant::now();
            if t0 - start >= cap {
                capped = true;
                break;
            }
            p.run(Budget::iterations(1));
            let dt = t0.elapsed();
            for (total, &size) in totals.iter_mut().zip(sizes) {
                if (size..2 * size).contains(&n) {
                    total.0 += 1;
                    total.1 += dt;
                }
            }
            iterations += 1;
            if iterations % 16_384 == 0 {
                self.bar.set_message(format!("{}: {n} nodes after {iterations} iterations", self.label));
            }
        }
        let bins = sizes
            .iter()
            .zip(&totals)
            .map(|(&size, &(count, total))| Bin {
                size,
                iterations: count,
                mean_us: (count > 0).then(|| total.as_secs_f64() * 1e6 / count as f64),
            })
            .collect();
        SizedRun {
            bins,
            iterations,
            seconds: start.elapsed().as_secs_f64(),
            tree_final: p.tree().len(),
            tree_max,
            capped,
            first_solution_iteration: p.improvements().first().map(|i| i.iteration),
        }
    }
}

/// One line of the table: a planner on a scene, every seed.
struct Row {
    scene: String,
    kind: PlannerKind,
    runs: Vec<SizedRun>,
}

impl Row {
    /// Median over the seeds whose tree reached size index `i`, and how many did.
    fn median_us(&self, i: usize) -> (Option<f64>, usize) {
        let reached: Vec<Option<f64>> = self.runs.iter().filter_map(|r| r.bins[i].mean_us).map(Some).collect();
        let m = if reached.is_empty() { None } else { median_with_failures(&reached) };
        (m, reached.len())
    }
}

fn render(rows: &[Row], args: &TreeSizeBenchArgs) -> String {
    let sizes = &args.sizes;
    let last = sizes.len() - 1;
    let mut s = format!(
        "Mean µs per serial iteration (`run(Budget::iterations(1))`) over the iterations started \
         with N to 2N − 1 nodes in the tree; median over the {} seeds whose tree reached N \
         (`(k/{})` where only k did). Ratio: the median at N over the median at {}; goal ≤ {GOAL_RATIO}. \
         A run stops when its tree holds {} nodes or after {} s (`capped`).\n\n\
         | scene | planner | largest tree (median) | capped |",
        args.seeds,
        args.seeds,
        sizes[last],
        2 * sizes[last],
        args.max_seconds,
    );
    let mut rule = String::from("|---|---|---|---|");
    for n in sizes {
        s += &format!(" µs/it at {n} |");
        rule += "---|";
    }
    for n in &sizes[..last] {
        s += &format!(" {n} / {} |", sizes[last]);
        rule += "---|";
    }
    s += &format!(" all ≤ {GOAL_RATIO} |\n{rule}---|\n");
    for r in rows {
        let tree_max = median_with_failures(&r.runs.iter().map(|x| Some(x.tree_max as f64)).collect::<Vec<_>>());
        let capped = r.runs.iter().filter(|x| x.capped).count();
        s += &format!("| {} | {} | {} | {capped}/{} |", r.scene, r.kind, fmt(tree_max, 0), r.runs.len());
        let medians: Vec<(Option<f64>, usize)> = (0..sizes.len()).map(|i| r.median_us(i)).collect();
        for &(m, k) in &medians {
            let partial = if k > 0 && k < r.runs.len() { format!(" ({k}/{})", r.runs.len()) } else { String::new() };
            s += &format!(" {}{partial} |", fmt(m, 2));
        }
        let ratios: Vec<Option<f64>> = medians[..last].iter().map(|&(m, _)| Some(m? / medians[last].0?)).collect();
        for q in &ratios {
            s += &match q {
                Some(q) if *q > GOAL_RATIO => format!(" **{q:.2}** |"),
                _ => format!(" {} |", fmt(*q, 2)),
            };
        }
        let verdict = if ratios.is_empty() || ratios.iter().any(Option::is_none) {
            "—"
        } else if ratios.iter().all(|q| q.is_some_and(|q| q <= GOAL_RATIO)) {
            "yes"
        } else {
            "**no**"
        };
        s += &format!(" {verdict} |\n");
    }
    s
}
