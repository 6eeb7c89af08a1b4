//! `aura plan`: plan on a scene and write plan.json and plan.svg.
use anyhow::{Context, Result};
use aura_model::scene::{BYTES_PER_TREE_NODE, INDEX_GRID_BYTES, MAGNITUDE, MEMORY_BUDGET};
use aura_model::{Scene, System, SystemVisitor};
use aura_planning::planner::build;
use aura_planning::record::{run_recorded_capped, Limit, RunRecord};
use aura_planning::{AnytimePlanner, PlannerKind, PlannerSettings, Problem};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
/// The budget: `--time`, `--iterations`, or both (whichever ends first).
#[command(group = clap::ArgGroup::new("limit").required(true).multiple(true).args(["time", "iterations"]))]
pub struct PlanArgs {
    /// Scene file: the project's TOML (config/scenes/*.toml) or the neutral JSON format.
    #[arg(long)]
    pub scene: PathBuf,
    /// Planner: sst, ao-rrt or ao-est.
    #[arg(long, default_value = "sst")]
    pub planner: PlannerKind,
    /// Plan for this many seconds (wall clock).
    #[arg(long)]
    pub time: Option<f64>,
    /// Plan for this many iterations (one iteration = one propagated control).
    #[arg(long)]
    pub iterations: Option<u64>,
    /// Seed of every random choice; the same seed and iteration budget give the same plan.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Iterations proposed together; with --parallel they are proposed on all cores.
    #[arg(long, default_value_t = 1)]
    pub batch: usize,
    /// Propose each batch in parallel (rayon; threads from RAYON_NUM_THREADS or all cores).
    #[arg(long)]
    pub parallel: bool,
    /// A braking margin, metres: every planned state must be able to brake to a stop this
    /// far clear of the obstacles (as a scenario's `[replan] stop_margin`).
    #[arg(long)]
    pub stop_margin: Option<f64>,
    /// Hide the progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The largest batch: 64 is best on 2 cores; a billion would allocate tens of gigabytes.
const MAX_BATCH: usize = 1 << 16;

/// The longest `--time`: about 11.6 days (as a scenario's longest time).
const MAX_SECONDS: f64 = 1e6;

/// The most `--iterations`: hours at the planners' rates.
const MAX_ITERATIONS: u64 = 1_000_000_000;

/// Most work in one batch, in obstacle tests (≈ 11 ns each with the propagation step they
/// come with): a batch is proposed whole before a deadline is looked at, so this bounds how
/// far `--time` can be overrun (≈ 0.1–0.2 s).
const MAX_BATCH_OBSTACLE_TESTS: f64 = 1.6e7;

/// The rest of an iteration (sampling, the nearest-node and witness queries, the apply) in
/// the same unit: ≈ 10 µs, SST's cost per iteration on the shipped scenes.
const ITERATION_BASE_TESTS: f64 = 1000.0;

/// The most tree nodes a run may grow: the run stops there, within the memory budget.
const MAX_TREE_NODES: usize = aura_model::scene::MAX_TREE_NODES as usize;

pub fn run(args: PlanArgs) -> Result<ExitCode> {
    if let Some(t) = args.time {
        anyhow::ensure!(
            t.is_finite() && t > 0.0 && t <= MAX_SECONDS,
            "--time must be a positive number of seconds, at most {MAX_SECONDS:e}, got {t}"
        );
    }
    if let Some(n) = args.iterations {
        anyhow::ensure!(
            (1..=MAX_ITERATIONS).contains(&n),
            "--iterations must be at least 1 and at most {MAX_ITERATIONS:e}, got {n}"
        );
    }
    anyhow::ensure!(
        (1..=MAX_BATCH).contains(&args.batch),
        "--batch must be between 1 and {MAX_BATCH} (a batch holds that many proposals at once), got {}",
        args.batch
    );
    if let Some(m) = args.stop_margin {
        anyhow::ensure!(
            (0.0..=MAGNITUDE).contains(&m),
            "--stop-margin must be a number of metres in [0, {MAGNITUDE:e}], got {m}"
        );
    }
    let scene = Scene::load(&args.scene)?;
    let per_edge = (scene.control_duration / scene.collision_step).ceil() * scene.world.obstacles.len().max(1) as f64;
    let per_iteration = per_edge + ITERATION_BASE_TESTS;
    let per_batch = per_iteration * args.batch as f64;
    anyhow::ensure!(
        args.batch == 1 || per_batch <= MAX_BATCH_OBSTACLE_TESTS,
        "--batch {} with {}: {per_edge:e} obstacle tests per edge (and {ITERATION_BASE_TESTS:e} for the rest of an \
         iteration) make {per_batch:e} per batch, and a batch is not interrupted by --time; at most \
         {MAX_BATCH_OBSTACLE_TESTS:e} (here --batch {} or less)",
        args.batch,
        args.scene.display(),
        ((MAX_BATCH_OBSTACLE_TESTS / per_iteration).floor() as usize).max(1)
    );
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let solved = scene.visit(PlanJob { args: &args })?;
    Ok(if solved { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

struct PlanJob<'a> {
    args: &'a PlanArgs,
}

impl SystemVisitor for PlanJob<'_> {
    type Output = Result<bool>;

    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Result<bool> {
        let a = self.args;
        let settings = PlannerSettings { seed: a.seed, batch: a.batch, parallel: a.parallel, ..Default::default() };
        let mut planner =
            build(a.planner, Problem::from_scene(system, scene).with_stop_margin(a.stop_margin), settings);
        let bar = progress_bar(a);
        let limit = Limit { seconds: a.time, iterations: a.iterations };
        let record = run_recorded_capped(planner.as_mut(), limit, MAX_TREE_NODES, |t, it, cost| {
            bar.set_position(a.time.map_or(it, |_| (t * 1000.0) as u64));
            bar.set_message(match cost {
                Some(c) => format!("{it} iterations, cost {c:.3}"),
                None => format!("{it} iterations, no solution yet"),
            });
        });
        bar.finish_and_clear();
        if record.tree_nodes >= MAX_TREE_NODES {
            eprintln!(
                "note: stopped at {} tree nodes, the memory budget ({} MiB: {BYTES_PER_TREE_NODE} B per node, {} MiB \
                 for the index grids)",
                record.tree_nodes,
                MEMORY_BUDGET >> 20,
                INDEX_GRID_BYTES >> 20
            );
        }
        let json = plan_json(a, scene, planner.as_ref(), &record);
        let path = a.out.join("plan.json");
        std::fs::write(&path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let svg = a.out.join("plan.svg");
        std::fs::write(&svg, crate::plan_svg::draw(scene, planner.as_ref()))
            .with_context(|| format!("cannot write {}", svg.display()))?;
        match record.cost {
            Some(c) => println!(
                "{}: solved, cost {c:.3} (first solution after {:.2} s), {} iterations in {:.2} s ({:.0}/s)",
                a.planner,
                record.first_solution_s.unwrap_or(0.0),
                record.iterations,
                record.seconds,
                record.iterations_per_second
            ),
            None => {
                println!("{}: no solution after {} iterations in {:.2} s", a.planner, record.iterations, record.seconds)
            }
        }
        println!("wrote {} and {}", path.display(), svg.display());
        Ok(record.cost.is_some())
    }
}

fn progress_bar(a: &PlanArgs) -> ProgressBar {
    if a.quiet {
        return ProgressBar::hidden();
    }
    let (len, unit) = match (a.time, a.iterations) {
        (Some(t), _) => ((t * 1000.0) as u64, "ms"),
        (None, Some(n)) => (n, "it"),
        (None, None) => (0, ""),
    };
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {unit} {{msg}}"))
            .expect("a valid progress template"),
    );
    bar
}

fn plan_json<const NX: usize, const NU: usize, S: System<NX, NU>>(
    a: &PlanArgs,
    scene: &Scene,
    planner: &dyn AnytimePlanner<NX, NU, S>,
    r: &RunRecord,
) -> serde_json::Value {
    let best = planner.best();
    let cost_at: serde_json::Map<String, serde_json::Value> =
        r.cost_at.iter().map(|(t, c)| (format!("{t}"), json!(c))).collect();
    json!({
        "solved": best.is_some(),
        "planner": a.planner.name(),
        "scene": scene.name,
        "scene_file": scene.source.display().to_string(),
        "system": system_name(scene),
        "seed": a.seed,
        "batch": a.batch,
        "parallel": a.parallel,
        "stop_margin": a.stop_margin,
        "iterations": r.iterations,
        "seconds": r.seconds,
        "iterations_per_second": r.iterations_per_second,
        "first_solution_s": r.first_solution_s,
        "first_solution_iterations": r.first_solution_iterations,
        "cost": r.cost,
        "cost_at": cost_at,
        "improvements": r.improvements,
        "tree_nodes": r.tree_nodes,
        "control_duration": scene.control_duration,
        "states": best.as_ref().map(|b| b.states.iter().map(|s| s.as_slice().to_vec()).collect::<Vec<_>>()),
        "controls": best.as_ref().map(|b| b.controls.iter().map(|u| u.as_slice().to_vec()).collect::<Vec<_>>()),
    })
}

fn system_name(scene: &Scene) -> &'static str {
    scene.system.name()
}
