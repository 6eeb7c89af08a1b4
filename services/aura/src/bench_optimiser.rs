//! `aura bench optimiser`: the recovery optimiser's wall time for the system of a scene
//! (the car's by default; c = 1, 25 Adam steps) against b, on 1 and 2 threads (separate
//! rayon pools), median of repetitions.
use anyhow::{bail, Context, Result};
use aura_model::{Scene, State, System, SystemVisitor};
use aura_optimise::{AdamSettings, Child, OptimiserSettings, RecoveryOptimiser, SystemLoss};
use aura_plot::{LineChart, Series};
use clap::Args;
use std::fmt::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct OptimiserBenchArgs {
    /// Where optimiser_raw.csv, optimiser.csv, optimiser.svg and optimiser.md go.
    #[arg(long, default_value = "runs/bench_optimiser")]
    pub out: PathBuf,
    /// Batch sizes b.
    #[arg(long, value_delimiter = ',', default_value = "1000,5000,20000,40000",
        value_parser = crate::flags::count(1, 1_000_000))]
    pub samples: Vec<usize>,
    /// Thread counts, each its own rayon pool.
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = crate::flags::count(1, 1024))]
    pub threads: Vec<usize>,
    /// Timed repetitions per (b, threads); the median is reported.
    #[arg(long, default_value_t = 21, value_parser = crate::flags::count(1, 10_000))]
    pub repetitions: usize,
    /// Adam steps per row.
    #[arg(long, default_value_t = 25, value_parser = crate::flags::count(1, 100_000))]
    pub iterations: usize,
    /// Scene giving the system, its parameters and the sampling σ (its noise σ); any
    /// registered system.
    #[arg(long)]
    pub scene: Option<PathBuf>,
}

/// The goal of the issue: b = 5000 × 25 steps within 10 ms on this machine.
const GOAL_MS: f64 = 10.0;

pub fn run(a: OptimiserBenchArgs) -> Result<ExitCode> {
    if a.repetitions == 0 || a.samples.is_empty() || a.threads.contains(&0) {
        bail!("need at least one repetition, one b and thread counts >= 1");
    }
    let car = <aura_model::KinematicCar as aura_model::scene::SceneModel>::EXAMPLE_SCENE;
    let scene = crate::experiment::resolve_scene(a.scene.as_deref(), car)?;
    let pools = a
        .threads
        .iter()
        .map(|&n| rayon::ThreadPoolBuilder::new().num_threads(n).build().map(|p| (n, p)))
        .collect::<Result<Vec<_>, _>>()?;
    let load_before = load_average();
    let raw = scene.visit(Timing { a: &a, pools: &pools })?;
    let system = scene.system.name();

    let mut table = Vec::new();
    for b in &a.samples {
        for (n, _) in &pools {
            let cell = || raw.iter().filter(|r| r.0 == *b && r.1 == *n);
            let t = aura_stats::sorted(&cell().map(|r| r.3).collect::<Vec<f64>>());
            let cpu: Vec<f64> = cell().map(|r| r.4).collect();
            let median = |v: &[f64]| aura_stats::median(v).expect("at least one repetition");
            table.push(Cell {
                b: *b,
                threads: *n,
                median_ms: median(&t) * 1e3,
                min_ms: t[0] * 1e3,
                max_ms: t[t.len() - 1] * 1e3,
                cpu_ms: median(&cpu) * 1e3,
            });
        }
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let write = |name: &str, text: &str| {
        let p = a.out.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))
    };
    let raw_rows = raw.iter().map(|(b, n, r, s, c)| {
        [b.to_string(), n.to_string(), r.to_string(), format!("{s:.9}"), format!("{c:.9}")].to_vec()
    });
    let header = ["b", "threads", "repetition", "seconds", "cpu_seconds"];
    crate::csv_file::write(&a.out.join("optimiser_raw.csv"), &header, raw_rows)?;
    let rows = table.iter().map(|c| {
        let rate = (c.b * a.iterations) as f64 / (c.median_ms / 1e3);
        let ms = |v: f64| format!("{v:.4}");
        [
            c.b.to_string(),
            c.threads.to_string(),
            ms(c.median_ms),
            ms(c.min_ms),
            ms(c.max_ms),
            ms(c.cpu_ms),
            format!("{rate:.0}"),
        ]
        .to_vec()
    });
    let header = ["b", "threads", "median_ms", "min_ms", "max_ms", "cpu_median_ms", "row_steps_per_second"];
    crate::csv_file::write(&a.out.join("optimiser.csv"), &header, rows)?;
    let md = markdown(&a, &table, &load_before);
    write("optimiser.md", &md)?;
    let mut chart = LineChart::new(
        format!("Recovery optimiser, {system}, c = 1, {} Adam steps", a.iterations),
        "b (samples)",
        "median wall time (ms)",
    )
    .log_log()
    .with_reference(GOAL_MS, "car goal: b = 5000 in 10 ms");
    for (n, _) in &pools {
        let pts = table.iter().filter(|c| c.threads == *n).map(|c| (c.b as f64, c.median_ms)).collect();
        chart = chart.with_series(Series::new(format!("{n} thread{}", if *n == 1 { "" } else { "s" }), pts));
    }
    write("optimiser.svg", &chart.to_svg(760.0, 440.0))?;
    print!("{md}");
    println!("files in {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

/// (b, threads, repetition, wall seconds, CPU seconds of the whole process)
type Raw = Vec<(usize, usize, usize, f64, f64)>;

/// The timed calls, generic over the scene's system.
struct Timing<'a> {
    a: &'a OptimiserBenchArgs,
    pools: &'a [(usize, rayon::ThreadPool)],
}

impl SystemVisitor for Timing<'_> {
    type Output = Result<Raw>;

    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Result<Raw> {
        let a = self.a;
        // A typical cycle: one child from the start, the prediction one σ of noise off the
        // planned state (a fixed state offset where the scene is noise-free).
        let planned = scene.start_state::<NX>();
        let u = system.sample_control(&mut aura_model::rng::stream(7, 0));
        let child = Child { state: system.propagate(&planned, &u, scene.control_duration), control: u };
        let sigma = scene.noise_sigma_state::<NX>();
        let offset = if sigma.iter().all(|s| *s == 0.0) { State::<NX>::repeat(0.003) } else { sigma };
        let predicted = system.normalize(planned + offset);
        let optimisers = a
            .samples
            .iter()
            .map(|&b| {
                let settings = OptimiserSettings {
                    samples: b,
                    sigma: scene.noise_sigma.clone(),
                    iterations: a.iterations,
                    adam: AdamSettings::default(),
                    control_duration: scene.control_duration,
                };
                RecoveryOptimiser::new(system.clone(), SystemLoss::for_system(system), settings).map(|o| (b, o))
            })
            .collect::<Result<Vec<_>, _>>()?;
        // Warm up every pool and size, then interleave the repetitions so that load from
        // other processes spreads over all configurations alike.
        let mut raw = Raw::new();
        for rep in 0..a.repetitions + 2 {
            for (b, opt) in &optimisers {
                for (n, pool) in self.pools {
                    let cpu0 = process_cpu_ns();
                    let t0 = Instant::now();
                    let c = pool.install(|| opt.optimise(&predicted, &[child], rep as u64, None))?;
                    let dt = t0.elapsed().as_secs_f64();
                    let cpu = (process_cpu_ns() - cpu0) as f64 * 1e-9;
                    std::hint::black_box(&c);
                    if rep >= 2 {
                        raw.push((*b, *n, rep - 2, dt, cpu));
                    }
                }
            }
        }
        Ok(raw)
    }
}

/// One (b, threads) cell of the benchmark.
#[derive(Debug, Clone, Copy)]
struct Cell {
    b: usize,
    threads: usize,
    median_ms: f64,
    min_ms: f64,
    max_ms: f64,
    /// Median CPU time the process used per call (all threads): unlike wall time it does
    /// not grow when other processes take the cores.
    cpu_ms: f64,
}

/// The table with the machine and the command, as committed evidence.
fn markdown(a: &OptimiserBenchArgs, table: &[Cell], load_before: &str) -> String {
    let mut m = String::from(
        "| b | threads | median (ms) | min (ms) | max (ms) | CPU per call (ms) | row-steps/s |\n|---|---|---|---|---|---|---|\n",
    );
    for c in table {
        let rate = (c.b * a.iterations) as f64 / (c.median_ms / 1e3);
        let _ = writeln!(
            m,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} M |",
            c.b,
            c.threads,
            c.median_ms,
            c.min_ms,
            c.max_ms,
            c.cpu_ms,
            rate / 1e6
        );
    }
    let _ = writeln!(
        m,
        "\nMachine: {} ({} logical CPUs, shared with other work), load average before: {load_before}, after: {}.",
        cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load_average()
    );
    if let Some(best) = table.iter().filter(|c| c.b == 5000).map(|c| c.median_ms).min_by(f64::total_cmp) {
        let verdict = if best <= GOAL_MS { "met" } else { "missed" };
        let _ = writeln!(m, "Goal b = 5000 within {GOAL_MS} ms: {verdict} (best median {best:.2} ms).");
    }
    let _ = writeln!(
        m,
        "Command: `{}`",
        std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect::<Vec<_>>().join(" ")
    );
    let _ = writeln!(
        m,
        "{} timed repetitions per cell after 2 warm-up rounds, interleaved; one call = sampling + optimisation.",
        a.repetitions
    );
    m
}

/// CPU time used so far by every thread of this process (ns), from the scheduler's
/// per-thread statistics.
fn process_cpu_ns() -> u64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else { return 0 };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

/// The 1, 5 and 15 minute load averages, as the kernel reports them.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}
