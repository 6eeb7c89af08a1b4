//! `aura bench bridge [--cycles N] [--label NAME] [-- PROGRAM [ARGS…]]`: the cost of one
//! actuation → plant-state round trip over the real bus, measured from the executor's side
//! of the scripted group of `aura bridge check` (bridge_check.rs).
use crate::bridge_check::{show, Harness};
use anyhow::{Context, Result};
use clap::Args;
use std::ffi::OsString;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Goals of issue 28 for the SDKs' own cost per round trip.
const GOAL_P50_US: f64 = 500.0;
const GOAL_P99_US: f64 = 2000.0;

/// The long `--help` of `aura bench bridge` (set on its subcommand in bench.rs).
pub const LONG_ABOUT: &str = "The cost of one actuation → plant-state round trip over the real \
    bus. This process plays supervisor and executor of a fresh group (as `aura bridge check` \
    does) and starts the bridge with the group's arguments; after the first heartbeat it sends \
    --warmup + --cycles lockstep actuations (zero control, end_ns = 0), one at a time, each \
    answered before the next is sent, and times each from before the send to the receipt of \
    the checked answer, asleep on the plant-state listener as the executor is. With a plant that \
    returns at once that is the bridge SDK's own cost: the Python SDK's \
    services/bridge-sdk/python/examples/instant_plant.py, the Rust SDK's example instant_plant \
    (cargo build --release -p aura-bridge --example instant_plant). Without a program: the \
    built-in bridge, aura-sim-bridge beside aura (its plant integrates the scene's model and \
    adds noise).\n\n\
    Writes OUT/LABEL.csv (cycle, round_trip_us: the measured round trips) and the row LABEL of \
    OUT/summary.csv (label, profile of aura, cycles, p50_us, p95_us, p99_us, max_us, mean_us, \
    load_1min at the start), and prints the percentiles against the goals p50 ≤ 0.5 ms and \
    p99 ≤ 2 ms.";

#[derive(Debug, Args)]
pub struct BridgeBenchArgs {
    /// The scene the bridge's plant starts in.
    #[arg(long, default_value = "config/scenes/car_two_routes.toml")]
    scene: PathBuf,
    /// Measured round trips.
    #[arg(long, default_value_t = 5000, value_parser = crate::flags::count_u64(1, 1_000_000))]
    cycles: u64,
    /// Round trips before the measured ones (not counted).
    #[arg(long, default_value_t = 200, value_parser = crate::flags::count_u64(0, 1_000_000))]
    warmup: u64,
    /// Seconds the bridge may take to join and send its first heartbeat.
    #[arg(long, default_value_t = 30.0, value_parser = crate::flags::seconds)]
    join_timeout_s: f64,
    /// Seconds a round trip may take before the bench stops with the bridge's fault.
    #[arg(long, default_value_t = 1.0, value_parser = crate::flags::seconds)]
    deadline_s: f64,
    /// The bridge's name in the files (letters, digits, `.`, `_`, `-`; default: `builtin`,
    /// or the file stem of the program's last word).
    #[arg(long)]
    label: Option<String>,
    /// Where LABEL.csv and summary.csv go.
    #[arg(long, default_value = "results/bridge_roundtrip")]
    out: PathBuf,
    /// The bridge: program and arguments, as in a scenario's `bridge = [...]` (default: the
    /// built-in aura-sim-bridge).
    #[arg(last = true, num_args = 0..)]
    program: Vec<OsString>,
}

pub fn run(a: BridgeBenchArgs) -> Result<ExitCode> {
    let program = if a.program.is_empty() {
        vec![crate::launch::sibling("aura-sim-bridge", None)?.into_os_string()]
    } else {
        a.program.clone()
    };
    let label = a.label.clone().unwrap_or_else(|| default_label(&a.program));
    anyhow::ensure!(
        !label.is_empty() && label.chars().all(|c| c.is_ascii_alphanumeric() || "._-".contains(c)),
        "--label {label:?}: use letters, digits, `.`, `_` and `-` only (it names a file)"
    );
    let load = std::fs::read_to_string("/proc/loadavg").ok().and_then(|l| l.split(' ').next().map(str::to_string));
    let total = a.warmup + a.cycles;
    let deadline = Duration::from_secs_f64(a.deadline_s);
    let mut h = Harness::start(&program, &a.scene, total + 1, deadline, false)?;
    let fault = |h: &Harness, b: crate::bridge_check::Broken| {
        anyhow::anyhow!("{}: {b}\nits output:\n{}", show(&program), tail(&h.output()))
    };
    h.join(Duration::from_secs_f64(a.join_timeout_s)).map_err(|b| fault(&h, b))?;
    let mut ns = Vec::with_capacity(a.cycles as usize);
    for cycle in 1..=total {
        let t = h.round_trip(cycle).map_err(|b| fault(&h, b))?;
        if cycle > a.warmup {
            ns.push(t);
        }
    }
    let stopped = h.stop();
    h.finish(stopped).map_err(|b| fault(&h, b))?;
    drop(h);

    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut csv = String::from("cycle,round_trip_us\n");
    for (i, t) in ns.iter().enumerate() {
        let _ = writeln!(csv, "{},{:.3}", a.warmup + 1 + i as u64, *t as f64 / 1e3);
    }
    let path = a.out.join(format!("{label}.csv"));
    std::fs::write(&path, csv).with_context(|| format!("cannot write {}", path.display()))?;

    let us = Percentiles::of(&ns);
    let profile = if cfg!(debug_assertions) { "dev" } else { "release" };
    let cells = us.values().map(|v| format!("{v:.1}"));
    let row = format!("{label},{profile},{},{},{}", ns.len(), cells.join(","), load.as_deref().unwrap_or(""));
    update_summary(&a.out.join("summary.csv"), &label, &row)?;
    let met = us.p50 <= GOAL_P50_US && us.p99 <= GOAL_P99_US;
    let named: Vec<String> =
        ["p50", "p95", "p99", "max", "mean"].iter().zip(cells).map(|(n, v)| format!("{n} {v}")).collect();
    println!(
        "bridge round trip, {label} ({}): n = {}, µs {} (aura {profile}, load {}); goal p50 ≤ {GOAL_P50_US:.0} µs \
         and p99 ≤ {GOAL_P99_US:.0} µs: {}",
        show(&program),
        ns.len(),
        named.join(", "),
        load.as_deref().unwrap_or("?"),
        if met { "met" } else { "missed" }
    );
    println!("rows: {}; summary: {}", path.display(), a.out.join("summary.csv").display());
    Ok(ExitCode::SUCCESS)
}

/// `builtin` without a program; else the file stem of its last word, made a file name.
fn default_label(program: &[OsString]) -> String {
    let Some(last) = program.last() else { return "builtin".into() };
    let stem = Path::new(last).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name: String =
        stem.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
    if name.is_empty() {
        "bridge".into()
    } else {
        name
    }
}

/// Round-trip percentiles in µs (nearest rank).
#[derive(Debug, PartialEq)]
struct Percentiles {
    p50: f64,
    p95: f64,
    p99: f64,
    max: f64,
    mean: f64,
}

impl Percentiles {
    fn of(ns: &[u64]) -> Percentiles {
        let mut v = ns.to_vec();
        v.sort_unstable();
        let rank = |q: f64| {
            let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len().max(1)) - 1;
            v.get(i).map_or(0.0, |&t| t as f64 / 1e3)
        };
        let mean = if v.is_empty() { 0.0 } else { v.iter().sum::<u64>() as f64 / v.len() as f64 / 1e3 };
        Percentiles { p50: rank(0.5), p95: rank(0.95), p99: rank(0.99), max: rank(1.0), mean }
    }

    /// p50, p95, p99, max, mean: the order of the summary's columns.
    fn values(&self) -> [f64; 5] {
        [self.p50, self.p95, self.p99, self.max, self.mean]
    }
}

const SUMMARY_HEADER: &str = "label,profile,cycles,p50_us,p95_us,p99_us,max_us,mean_us,load_1min";

/// Writes `row` as the row of `label` in the summary CSV at `path` (the other rows kept, in
/// their order; a new label goes last).
fn update_summary(path: &Path, label: &str, row: &str) -> Result<()> {
    let old = std::fs::read_to_string(path).unwrap_or_default();
    let mut rows: Vec<String> = old.lines().skip(1).filter(|l| !l.is_empty()).map(str::to_string).collect();
    match rows.iter_mut().find(|r| r.split(',').next() == Some(label)) {
        Some(r) => *r = row.to_string(),
        None => rows.push(row.to_string()),
    }
    let text = std::iter::once(SUMMARY_HEADER.to_string()).chain(rows).collect::<Vec<_>>().join("\n") + "\n";
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// The last lines of a bridge's output, indented.
fn tail(output: &str) -> String {
    let lines: Vec<&str> = output.lines().collect();
    lines[lines.len().saturating_sub(8)..].iter().map(|l| format!("  | {l}\n")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank_in_microseconds() {
        let ns: Vec<u64> = (1..=100).rev().map(|i| i * 1000).collect();
        let p = Percentiles::of(&ns);
        assert_eq!((p.p50, p.p95, p.p99, p.max, p.mean), (50.0, 95.0, 99.0, 100.0, 50.5));
        assert_eq!(Percentiles::of(&[7000]).p99, 7.0);
    }

    #[test]
    fn a_label_comes_from_the_program_and_replaces_its_own_row() {
        assert_eq!(default_label(&[]), "builtin");
        let py = [OsString::from("/v/bin/python"), OsString::from("examples/instant plant.py")];
        assert_eq!(default_label(&py), "instant_plant");
        let dir = std::env::temp_dir().join(format!("aura-bench-bridge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("summary.csv");
        update_summary(&path, "a", "a,dev,1").expect("write");
        update_summary(&path, "b", "b,dev,2").expect("write");
        update_summary(&path, "a", "a,release,3").expect("write");
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text, format!("{SUMMARY_HEADER}\na,release,3\nb,dev,2\n"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
