//! `aura bench planners`: the planner benchmark of the README.
use anyhow::{Context, Result};
use aura_model::{Scene, System, SystemVisitor};
use aura_planning::planner::build;
use aura_planning::record::{run_recorded, Limit, RunRecord};
use aura_planning::{PlannerKind, PlannerSettings, Problem};
use aura_stats::median_with_failures;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct PlannerBenchArgs {
    /// Scenes to run (default: the two shipped scenes).
    #[arg(long, num_args = 1..)]
    pub scenes: Vec<PathBuf>,
    /// Seeds per planner and scene (seeds 1..=N).
    #[arg(long, default_value_t = 8, value_parser = crate::flags::count_u64(1, 10_000))]
    pub seeds: u64,
    /// Seconds per run.
    #[arg(long, default_value_t = 20.0, value_parser = crate::flags::seconds)]
    pub time: f64,
    /// Batch size of the parallel SST variant (64 measured best on 2 cores, both scenes).
    #[arg(long, default_value_t = 64, value_parser = crate::flags::count(1, 100_000))]
    pub batch: usize,
    /// Which of our planners to run (default: all): sst, sst-parallel, ao-rrt, ao-est.
    #[arg(long, num_args = 1.., value_parser = ["sst", "sst-parallel", "ao-rrt", "ao-est"])]
    pub planners: Vec<String>,
    /// Also run OMPL's control::SST on the same scenes and seeds, side by side, with this
    /// anchor binary (build it with common/planning/benches/ompl/build.sh).
    #[arg(long)]
    pub ompl: Option<PathBuf>,
    /// Where the raw results (one JSON line per run) and the table go.
    #[arg(long, default_value = "results/bench_planners")]
    pub out: PathBuf,
}

/// One benchmarked configuration.
#[derive(Debug, Clone, Copy)]
struct Variant {
    label: &'static str,
    kind: PlannerKind,
    batch: usize,
    parallel: bool,
}

/// OMPL 1.5.2 control::SST on these scenes, single thread, 20 s runs, 8 seeds, measured on
/// this machine type by the author: (iterations/s, first solution s, cost at 5,
/// 10, 20 s), medians.
const OMPL_SST: [(&str, f64, f64, [f64; 3]); 2] =
    [("car_two_routes", 10_800.0, 1.33, [17.8, 17.5, 15.8]), ("di_boxes", 7_500.0, 1.23, [9.2, 8.6, 7.6])];

/// The two shipped benchmark scenes.
pub(crate) const SHIPPED_SCENES: [&str; 2] = ["config/scenes/car_two_routes.toml", "config/scenes/di_boxes.toml"];

/// A progress bar over `total` benchmark runs (the message names the current one).
pub(crate) fn runs_bar(total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {msg} (eta {eta})").expect("template"));
    bar
}

pub fn run(args: PlannerBenchArgs) -> Result<ExitCode> {
    anyhow::ensure!(args.seeds >= 1 && args.time > 0.0, "--seeds and --time must be positive");
    let scenes =
        if args.scenes.is_empty() { SHIPPED_SCENES.iter().map(PathBuf::from).collect() } else { args.scenes.clone() };
    let variants: Vec<Variant> = [
        Variant { label: "sst", kind: PlannerKind::Sst, batch: 1, parallel: false },
        Variant { label: "sst-parallel", kind: PlannerKind::Sst, batch: args.batch, parallel: true },
        Variant { label: "ao-rrt", kind: PlannerKind::AoRrt, batch: 1, parallel: false },
        Variant { label: "ao-est", kind: PlannerKind::AoEst, batch: 1, parallel: false },
    ]
    .into_iter()
    .filter(|v| args.planners.is_empty() || args.planners.iter().any(|p| p == v.label))
    .collect();
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let raw_path = args.out.join("raw.jsonl");
    let mut raw = std::fs::File::create(&raw_path).with_context(|| format!("cannot write {}", raw_path.display()))?;
    let per_scene = variants.len() as u64 + u64::from(args.ompl.is_some());
    let total = scenes.len() as u64 * per_scene * args.seeds;
    crate::flags::fits_one_command("--time", args.time, total)?;
    let bar = runs_bar(total);
    let mut rows = Vec::new();
    for path in &scenes {
        let scene = Scene::load(path)?;
        // OMPL reads the neutral JSON: write the scene exactly as we parsed it.
        let json = args.out.join(format!("{}.json", scene.name));
        if args.ompl.is_some() {
            std::fs::write(&json, scene.to_json())?;
        }
        // Seed by seed, every planner in turn: a machine whose speed drifts during the
        // benchmark then affects every planner alike.
        let mut records: Vec<Vec<RunRecord>> = vec![Vec::new(); per_scene as usize];
        for seed in 1..=args.seeds {
            for (i, v) in variants.iter().enumerate() {
                bar.set_message(format!("{} {} seed {seed}", scene.name, v.label));
                let r = scene.visit(OneRun { v: *v, seed, seconds: args.time });
                let line = serde_json::json!({"scene": scene.name, "planner": v.label, "seed": seed, "batch": v.batch,
                    "parallel": v.parallel, "seconds_limit": args.time, "record": r});
                writeln!(raw, "{line}")?;
                records[i].push(r);
                bar.inc(1);
            }
            if let Some(anchor) = &args.ompl {
                bar.set_message(format!("{} ompl-sst seed {seed}", scene.name));
                let r = run_ompl(anchor, &json, args.time, seed)?;
                let line = serde_json::json!({"scene": scene.name, "planner": OMPL_LABEL, "seed": seed,
                    "seconds_limit": args.time, "record": r});
                writeln!(raw, "{line}")?;
                records[variants.len()].push(r);
                bar.inc(1);
            }
        }
        let labels = variants.iter().map(|v| v.label).chain(args.ompl.as_ref().map(|_| OMPL_LABEL));
        for (label, recs) in labels.zip(&records) {
            rows.push(Row::from_records(&scene.name, label, recs));
        }
    }
    bar.finish_and_clear();
    let table = render(&rows, args.seeds, args.time);
    print!("{table}");
    std::fs::write(args.out.join("table.md"), &table)?;
    println!("raw results: {}", raw_path.display());
    Ok(ExitCode::SUCCESS)
}

const OMPL_LABEL: &str = "ompl-sst (same run)";

/// One run of the OMPL anchor binary, read back from the JSON line it prints.
fn run_ompl(anchor: &std::path::Path, scene: &std::path::Path, seconds: f64, seed: u64) -> Result<RunRecord> {
    let out = std::process::Command::new(anchor)
        .arg(scene)
        .arg(seconds.to_string())
        .arg(seed.to_string())
        .output()
        .with_context(|| format!("cannot run the OMPL anchor {}", anchor.display()))?;
    anyhow::ensure!(out.status.success(), "{} failed: {}", anchor.display(), String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).context("the OMPL anchor printed no JSON")?;
    let num = |k: &str| v[k].as_f64();
    Ok(RunRecord {
        iterations: v["iterations"].as_u64().unwrap_or(0),
        seconds: num("seconds").unwrap_or(0.0),
        iterations_per_second: num("iterations_per_second").unwrap_or(0.0),
        first_solution_s: num("first_solution_s"),
        first_solution_iterations: v["first_solution_iterations"].as_u64(),
        cost: num("cost"),
        cost_at: v["cost_at"]
            .as_array()
            .map(|a| a.iter().filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()))).collect())
            .unwrap_or_default(),
        improvements: Vec::new(),
        tree_nodes: 0,
    })
}

struct OneRun {
    v: Variant,
    seed: u64,
    seconds: f64,
}

impl SystemVisitor for OneRun {
    type Output = RunRecord;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> RunRecord {
        let settings =
            PlannerSettings { seed: self.seed, batch: self.v.batch, parallel: self.v.parallel, ..Default::default() };
        let mut p = build(self.v.kind, Problem::from_scene(system, scene), settings);
        run_recorded(p.as_mut(), Limit { seconds: Some(self.seconds), iterations: None }, |_, _, _| {})
    }
}

struct Row {
    scene: String,
    planner: &'static str,
    rate: f64,
    first: Option<f64>,
    solved: usize,
    runs: usize,
    cost_at: [Option<f64>; 4],
}

impl Row {
    fn from_records(scene: &str, planner: &'static str, rs: &[RunRecord]) -> Row {
        let cost_at = |t: f64| {
            median_with_failures(
                &rs.iter().map(|r| r.cost_at.iter().find(|(c, _)| *c == t).and_then(|(_, v)| *v)).collect::<Vec<_>>(),
            )
        };
        Row {
            scene: scene.to_string(),
            planner,
            rate: median_with_failures(&rs.iter().map(|r| Some(r.iterations_per_second)).collect::<Vec<_>>())
                .unwrap_or(0.0),
            first: median_with_failures(&rs.iter().map(|r| r.first_solution_s).collect::<Vec<_>>()),
            solved: rs.iter().filter(|r| r.cost.is_some()).count(),
            runs: rs.len(),
            cost_at: [cost_at(1.0), cost_at(5.0), cost_at(10.0), cost_at(20.0)],
        }
    }
}

pub(crate) fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |x| format!("{x:.digits$}"))
}

fn render(rows: &[Row], seeds: u64, time: f64) -> String {
    let mut s = format!(
        "Medians over {seeds} seeds, {time} s per run (an unsolved run counts as ∞).\n\n\
         | scene | planner | iterations/s | × OMPL rate | first solution (s) | solved | cost at 1 s | cost at 5 s | cost at 10 s | cost at 20 s | OMPL cost at 5 / 10 / 20 s |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let ompl = OMPL_SST.iter().find(|o| o.0 == r.scene);
        let same_run = rows.iter().find(|o| o.scene == r.scene && o.planner == OMPL_LABEL);
        s += &format!(
            "| {} | {} | {:.0} | {} | {} | {}/{} | {} | {} | {} | {} | {} |\n",
            r.scene,
            r.planner,
            r.rate,
            match (same_run, ompl) {
                (Some(o), _) => format!("{:.1}×", r.rate / o.rate),
                (None, Some(o)) => format!("{:.1}× (issue anchor)", r.rate / o.1),
                (None, None) => "—".into(),
            },
            fmt(r.first, 2),
            r.solved,
            r.runs,
            fmt(r.cost_at[0], 2),
            fmt(r.cost_at[1], 2),
            fmt(r.cost_at[2], 2),
            fmt(r.cost_at[3], 2),
            ompl.map_or("—".into(), |o| format!("{} / {} / {} (first {} s)", o.3[0], o.3[1], o.3[2], o.2)),
        );
    }
    s
}
