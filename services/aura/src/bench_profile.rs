//! `aura bench profile`: where a serial planner iteration's time goes, by phase, at tree
//! sizes up to 10⁶ nodes, beside the floor (one edge propagated and checked alone). The
//! measurement is `aura_planning::profile`; this file runs it over scenes and planners and
//! writes the results.
use crate::bench_planners::{fmt, SHIPPED_SCENES};
use anyhow::{Context, Result};
use aura_model::{Scene, System, SystemVisitor};
use aura_planning::probe::Phase;
use aura_planning::profile::{profile, ProfilePlan, SizeProfile};
use aura_planning::{PlannerKind, PlannerSettings, Problem};
use aura_stats::median;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// The shipped scenes and their 4×-area versions.
const PROFILE_SCENES: [&str; 2] = ["config/scenes/car_wide.toml", "config/scenes/di_wide.toml"];

/// The long `--help` of `aura bench profile` (set on its subcommand in bench.rs).
pub const LONG_ABOUT: &str = "Where a serial planner iteration's time goes, at tree sizes up to 10⁶ nodes.\n\n\
    For every scene and planner, one serial planner (batch 1) is grown until its tree holds \
    each of --sizes nodes (or --max-seconds of growth have passed: that size is measured at \
    the size reached and the larger ones are skipped). At each size, copies of the planner \
    run the same batch of iterations (a tenth of the tree, 100 to 5 000; every copy does the \
    same work): unprobed, timed as a whole, and with a phase timer, timed as a whole and by \
    phase (sample, select: BestNear or the density pick, nearest-node queries, the edge: \
    propagation with its collision checks, SST's witness queries, pruning, insertion with \
    index upkeep), alternating for --round-seconds (at least 3 rounds); then the batch's \
    edges are replayed alone (the floor): each edge propagated and checked, the propagation \
    without the checks, the checks without the propagation.\n\n\
    Writes OUT/raw.jsonl (every round and replay), OUT/profile.csv and OUT/table.md (medians \
    over the rounds, µs per iteration; `other` is the probed total less its phases: the \
    driver loop and the probe's own clock readings).";

#[derive(Debug, Args)]
pub struct ProfileBenchArgs {
    /// Scenes (default: car_two_routes, di_boxes and their 4×-area versions car_wide, di_wide).
    #[arg(long, num_args = 1..)]
    pub scenes: Vec<PathBuf>,
    /// Which planners (default: all): sst, ao-rrt, ao-est.
    #[arg(long, num_args = 1..)]
    pub planners: Vec<PlannerKind>,
    /// Tree sizes (`1e3,1e5,1e6` or `1000 100000`).
    #[arg(long, num_args = 1.., value_delimiter = ',', default_values_t = [1_000, 100_000, 1_000_000],
        value_parser = tree_size)]
    pub sizes: Vec<usize>,
    /// Growth cap of one planner on one scene, all sizes together (s).
    #[arg(long, default_value_t = 60.0, value_parser = crate::flags::seconds)]
    pub max_seconds: f64,
    /// Measuring time at each size (s); at least 3 rounds.
    #[arg(long, default_value_t = 2.0, value_parser = crate::flags::seconds)]
    pub round_seconds: f64,
    #[arg(long, default_value_t = 1, value_parser = crate::flags::seed())]
    pub seed: u64,
    /// Where the raw results, the CSV and the table go.
    #[arg(long, default_value = "results/planner_profile")]
    pub out: PathBuf,
}

/// A tree size: a whole number of nodes, `1e6` notation allowed, up to the memory budget.
fn tree_size(s: &str) -> Result<usize, String> {
    let v: f64 = s.trim().replace('_', "").parse().map_err(|e| format!("not a number of nodes ({e})"))?;
    let max = aura_model::scene::MAX_TREE_NODES as f64;
    if !((1.0..=max).contains(&v) && v.fract() == 0.0) {
        return Err(format!("a tree size is a whole number from 1 to {max}"));
    }
    Ok(v as usize)
}

pub fn run(mut args: ProfileBenchArgs) -> Result<ExitCode> {
    args.sizes.sort_unstable();
    args.sizes.dedup();
    if args.scenes.is_empty() {
        args.scenes = SHIPPED_SCENES.iter().chain(&PROFILE_SCENES).map(PathBuf::from).collect();
    }
    if args.planners.is_empty() {
        args.planners = PlannerKind::ALL.to_vec();
    }
    let runs = (args.scenes.len() * args.planners.len()) as u64;
    crate::flags::fits_one_command("--max-seconds", args.max_seconds + 3.0 * args.round_seconds, runs)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let raw_path = args.out.join("raw.jsonl");
    let mut raw = std::fs::File::create(&raw_path).with_context(|| format!("cannot write {}", raw_path.display()))?;
    let load_before = load_average();
    let plan =
        ProfilePlan { sizes: args.sizes.clone(), max_seconds: args.max_seconds, round_seconds: args.round_seconds };
    let mut rows = Vec::new();
    for path in &args.scenes {
        let scene = Scene::load(path)?;
        for &kind in &args.planners {
            let sizes = scene.visit(OneProfile { kind, seed: args.seed, plan: &plan, scene_name: &scene.name });
            for s in sizes {
                let line = serde_json::json!({"scene": scene.name, "planner": kind.name(), "seed": args.seed,
                    "max_seconds": args.max_seconds, "profile": s});
                writeln!(raw, "{line}")?;
                rows.push(Row::new(&scene.name, kind, &s));
            }
        }
    }
    let header = Header {
        machine: machine(),
        build: if cfg!(debug_assertions) { "debug" } else { "release" },
        date: utc_date(),
        load: format!("{load_before} at the start, {} at the end", load_average()),
        seed: args.seed,
        max_seconds: args.max_seconds,
    };
    let table = render(&rows, &header);
    print!("{table}");
    std::fs::write(args.out.join("table.md"), &table)?;
    std::fs::write(args.out.join("profile.csv"), csv(&rows))?;
    println!("raw results: {}", raw_path.display());
    Ok(ExitCode::SUCCESS)
}

struct OneProfile<'a> {
    kind: PlannerKind,
    seed: u64,
    plan: &'a ProfilePlan,
    scene_name: &'a str,
}

impl SystemVisitor for OneProfile<'_> {
    type Output = Vec<SizeProfile>;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Self::Output {
        let settings = PlannerSettings { seed: self.seed, ..Default::default() };
        let (name, kind) = (self.scene_name, self.kind);
        profile(kind, Problem::from_scene(system, scene), settings, self.plan, |s| {
            let reached = if s.reached { String::new() } else { " (not reached: growth capped)".into() };
            eprintln!(
                "{name} {kind}: {} nodes{reached} after {} iterations, {:.1} s; {} rounds of {} iterations",
                s.nodes,
                s.grow_iterations,
                s.grow_seconds,
                s.rounds.len(),
                s.batch
            );
        })
    }
}

/// One size of one planner on one scene, in µs per iteration (medians over the rounds).
struct Row {
    scene: String,
    kind: PlannerKind,
    size: usize,
    nodes: usize,
    reached: bool,
    grow_iterations: u64,
    grow_seconds: f64,
    rounds: usize,
    batch: u64,
    plain: Option<f64>,
    probed: Option<f64>,
    /// Per phase; `None` for a phase the planner never enters.
    phases: [Option<f64>; Phase::COUNT],
    other: Option<f64>,
    /// Floor, µs per edge: the edge, the propagation alone, the checks alone.
    floor: [Option<f64>; 3],
    valid_share: f64,
    steps_per_edge: f64,
}

impl Row {
    fn new(scene: &str, kind: PlannerKind, s: &SizeProfile) -> Row {
        let per_it = |v: Vec<f64>| median(&v).map(|x| x * 1e6 / s.batch as f64);
        let plain = per_it(s.rounds.iter().map(|r| r.plain_s).collect());
        let probed = per_it(s.rounds.iter().map(|r| r.probed_s).collect());
        let phases: [Option<f64>; Phase::COUNT] = std::array::from_fn(|i| {
            let entered = s.rounds.iter().any(|r| r.phase_laps[i] > 0);
            entered.then(|| per_it(s.rounds.iter().map(|r| r.phase_ns[i] as f64 * 1e-9).collect())).flatten()
        });
        // Per round, so that a preempted round's excess stays in the phase it hit.
        let other =
            per_it(s.rounds.iter().map(|r| r.probed_s - r.phase_ns.iter().sum::<u64>() as f64 * 1e-9).collect());
        let f = &s.floor;
        let per_edge = |v: &[f64]| median(v).map(|x| x * 1e6 / f.edges.max(1) as f64);
        Row {
            scene: scene.to_string(),
            kind,
            size: s.size,
            nodes: s.nodes,
            reached: s.reached,
            grow_iterations: s.grow_iterations,
            grow_seconds: s.grow_seconds,
            rounds: s.rounds.len(),
            batch: s.batch,
            plain,
            probed,
            phases,
            other,
            floor: [per_edge(&f.edge_s), per_edge(&f.propagate_s), per_edge(&f.collide_s)],
            valid_share: f.valid as f64 / f.edges.max(1) as f64,
            steps_per_edge: f.steps as f64 / f.edges.max(1) as f64,
        }
    }

    /// The unprobed iteration over its floor.
    fn over_floor(&self) -> Option<f64> {
        Some(self.plain? / self.floor[0]?)
    }
}

struct Header {
    machine: String,
    build: &'static str,
    date: String,
    load: String,
    seed: u64,
    max_seconds: f64,
}

fn render(rows: &[Row], h: &Header) -> String {
    let mut s = format!(
        "µs per serial iteration, median over the rounds (one seed, {}); {} build, {}, {}; load average {}. \
         `nodes`: the tree when measured (* = the size asked was not reached within {} s of growth). \
         `probed`: the same batch with the phase timer; the phases are its parts, `other` the rest \
         (driver loop, clock readings). Floor: the batch's edges replayed alone, µs per edge: \
         propagated and checked (propagation alone + checks alone); `÷ floor`: the unprobed \
         iteration over the edge floor.\n\n\
         | scene | planner | nodes | µs/it | probed | sample | select (best-near / pick) | nearest | edge | witness | prune | insert + index | other | floor: edge (prop + coll) | ÷ floor |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        h.seed, h.build, h.machine, h.date, h.load, h.max_seconds
    );
    for r in rows {
        let star = if r.reached { "" } else { "*" };
        s += &format!("| {} | {} | {}{star} | {} | {} |", r.scene, r.kind, r.nodes, fmt(r.plain, 2), fmt(r.probed, 2));
        for p in Phase::ALL {
            s += &format!(" {} |", fmt(r.phases[p as usize], 2));
        }
        s += &format!(
            " {} | {} ({} + {}) | {} |\n",
            fmt(r.other, 2),
            fmt(r.floor[0], 2),
            fmt(r.floor[1], 2),
            fmt(r.floor[2], 2),
            fmt(r.over_floor(), 1)
        );
    }
    s
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "scene,planner,size,nodes,reached,grow_iterations,grow_seconds,rounds,batch,us_per_iteration,us_probed",
    );
    for p in Phase::ALL {
        s += &format!(",us_{}", p.name());
    }
    s += ",us_other,floor_us_edge,floor_us_propagate,floor_us_collide,floor_valid_share,floor_steps_per_edge\n";
    let num = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
    for r in rows {
        s += &format!(
            "{},{},{},{},{},{},{:.2},{},{},{},{}",
            r.scene,
            r.kind,
            r.size,
            r.nodes,
            r.reached,
            r.grow_iterations,
            r.grow_seconds,
            r.rounds,
            r.batch,
            num(r.plain),
            num(r.probed)
        );
        for v in r.phases {
            s += &format!(",{}", num(v));
        }
        s += &format!(
            ",{},{},{},{},{:.4},{:.2}\n",
            num(r.other),
            num(r.floor[0]),
            num(r.floor[1]),
            num(r.floor[2]),
            r.valid_share,
            r.steps_per_edge
        );
    }
    s
}

/// The CPU model and core count, from /proc/cpuinfo.
fn machine() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find_map(|l| l.strip_prefix("model name").and_then(|r| r.split_once(':')).map(|(_, m)| m.trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{model}, {cores} cores")
}

/// The 1-minute load average.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// Today's date (UTC), YYYY-MM-DD.
fn utc_date() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    // Days since 1970-01-01 to a civil date (H. Hinnant's algorithm).
    let z = (secs / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_take_powers_of_ten() {
        assert_eq!(tree_size("1e3"), Ok(1_000));
        assert_eq!(tree_size("1e6"), Ok(1_000_000));
        assert_eq!(tree_size("100_000"), Ok(100_000));
        for bad in ["0", "1.5", "1e9", "-3", "x", "nan"] {
            assert!(tree_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_date_is_a_civil_date() {
        let d = utc_date();
        assert_eq!(d.len(), 10);
        assert!(d.starts_with("20"), "{d}");
    }
}
