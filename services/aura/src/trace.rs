//! `aura trace RUN_DIR...`: percentiles of every module's work, the synchroniser's decision
//! and every bus hop, and the replanner's re-root/search split, from the runs' cycles.csv
//! (several runs are pooled). `aura trace --rebuild RUN_DIR` first rebuilds summary.json and
//! picture.svg of a run whose supervisor died, from the records on disk (by
//! `aura-supervisor --rebuild`, beside this executable).
mod replan;

use anyhow::{bail, Context, Result};
use aura_stats::{quantile, sorted};
use clap::Args;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct TraceArgs {
    /// Run directories written by `aura launch` (their spans are pooled).
    #[arg(required = true)]
    pub run_dirs: Vec<PathBuf>,
    /// For runs whose supervisor died (killed outright): rebuild summary.json and
    /// picture.svg from trajectory.csv, cycles.csv and processes.csv on disk (outcome
    /// "supervisor died (rebuilt from disk)", cycles counted from trajectory.csv), then
    /// print the trace. A run directory that has a summary.json is left alone (an error).
    #[arg(long)]
    pub rebuild: bool,
}

/// Runs `aura-supervisor --rebuild DIR` (the runtime lives in the supervisor's crate).
fn rebuild(dir: &std::path::Path) -> Result<()> {
    let supervisor = crate::launch::sibling("aura-supervisor", None)?;
    let status = std::process::Command::new(&supervisor).arg("--rebuild").arg(dir).status().with_context(|| {
        format!("cannot start {} (build it with `cargo build -p aura-supervisor`)", supervisor.display())
    })?;
    if !status.success() {
        bail!("rebuilding {} failed ({status})", dir.display());
    }
    Ok(())
}

/// cycles.csv as its header and rows, every row as long as the header.
struct Csv {
    header: csv::StringRecord,
    rows: Vec<csv::StringRecord>,
}

impl Csv {
    fn parse(text: &str) -> Result<Csv> {
        // A live run's file may end in a row still being written: only complete lines count.
        let mut reader = aura_runtime::supervisor::journal::csv_reader(text);
        let header = reader.headers().context("cycles.csv")?.clone();
        if header.is_empty() {
            bail!("cycles.csv is empty");
        }
        let mut rows = Vec::new();
        for (i, row) in reader.records().enumerate() {
            let f = row.with_context(|| format!("cycles.csv line {}", i + 2))?;
            if f.len() != header.len() {
                bail!("cycles.csv line {}: {} fields, expected {}", i + 2, f.len(), header.len());
            }
            rows.push(f);
        }
        Ok(Csv { header, rows })
    }

    fn col(&self, name: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).with_context(|| format!("cycles.csv has no `{name}` column"))
    }
}

/// A field as a number, naming the line and column when it is not one.
fn parse<T: std::str::FromStr>(row: usize, name: &str, field: &str) -> Result<T> {
    field.parse().ok().with_context(|| format!("cycles.csv line {}: {name} `{field}`", row + 2))
}

/// Durations in µs per (module, what) from cycles.csv text.
fn durations(csv: &str) -> Result<BTreeMap<(String, String), Vec<f64>>> {
    let csv = Csv::parse(csv)?;
    let (m, w, d) = (csv.col("module")?, csv.col("what")?, csv.col("duration_us")?);
    let mut out: BTreeMap<(String, String), Vec<f64>> = BTreeMap::new();
    for (i, f) in csv.rows.iter().enumerate() {
        if &f[w] == "answer" {
            // Not a span: the bridge's answer against its due time (`answers`).
            continue;
        }
        let v: f64 = parse(i, "duration", &f[d])?;
        // A hop is named by its message; the receiver is in the module column.
        let key = if f[w].starts_with("hop:") {
            ("bus".to_string(), format!("{} → {}", &f[w], &f[m]))
        } else {
            (f[m].to_string(), f[w].to_string())
        };
        out.entry(key).or_default().push(v);
    }
    Ok(out)
}

/// cycles.csv's late bit on an answer row (`aura_bus::FLAG_LATE`).
const FLAG_LATE: u32 = 2;

/// The bridge's answers from cycles.csv text: each one's time past its due time, ms
/// (negative: early), and whether the executor flagged it late.
fn answers(csv: &str) -> Result<Vec<(f64, bool)>> {
    let csv = Csv::parse(csv)?;
    let (w, start, end, flags) = (csv.col("what")?, csv.col("start_s")?, csv.col("end_s")?, csv.col("flags")?);
    let mut out = Vec::new();
    for (i, f) in csv.rows.iter().enumerate().filter(|(_, f)| &f[w] == "answer") {
        let (due, came): (f64, f64) = (parse(i, "start_s", &f[start])?, parse(i, "end_s", &f[end])?);
        let bits: u32 = parse(i, "flags", &f[flags])?;
        out.push(((came - due) * 1e3, bits & FLAG_LATE != 0));
    }
    Ok(out)
}

/// The answers' table: how many, how many late, and the percentiles of answer − due.
fn answers_table(answers: &[(f64, bool)]) -> String {
    let v = sorted(&answers.iter().map(|a| a.0).collect::<Vec<f64>>());
    let late = answers.iter().filter(|a| a.1).count();
    format!(
        "bridge answer − due time (ms; negative = early)\n{:>7} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9}\n{:>7} {:>7} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2}\n",
        "answers",
        "late",
        "min",
        "p50",
        "p95",
        "p99",
        "max",
        v.len(),
        late,
        v[0],
        quantile(&v, 0.50),
        quantile(&v, 0.95),
        quantile(&v, 0.99),
        v[v.len() - 1]
    )
}

/// The table `aura trace` prints.
fn table(groups: &BTreeMap<(String, String), Vec<f64>>) -> String {
    let mut s = format!(
        "{:<14} {:<36} {:>7} {:>11} {:>11} {:>11} {:>11}\n",
        "module", "span", "count", "p50 µs", "p95 µs", "p99 µs", "max µs"
    );
    for ((module, what), v) in groups {
        let v = sorted(v);
        s += &format!(
            "{:<14} {:<36} {:>7} {:>11.1} {:>11.1} {:>11.1} {:>11.1}\n",
            module,
            what,
            v.len(),
            quantile(&v, 0.50),
            quantile(&v, 0.95),
            quantile(&v, 0.99),
            v[v.len() - 1]
        );
    }
    s
}

pub fn run(args: TraceArgs) -> Result<ExitCode> {
    let mut groups: BTreeMap<(String, String), Vec<f64>> = BTreeMap::new();
    let mut splits: BTreeMap<&'static str, Vec<replan::Split>> = BTreeMap::new();
    let mut answered = Vec::new();
    if args.rebuild {
        for dir in &args.run_dirs {
            rebuild(dir)?;
        }
    }
    for dir in &args.run_dirs {
        let path = dir.join("cycles.csv");
        let csv = aura_model::open::read_text(&path, aura_model::open::MAX_RECORD_BYTES)?;
        for (k, v) in durations(&csv).with_context(|| path.display().to_string())? {
            groups.entry(k).or_default().extend(v);
        }
        answered.extend(answers(&csv).with_context(|| path.display().to_string())?);
        for (k, v) in replan::splits(&csv).with_context(|| path.display().to_string())? {
            splits.entry(k).or_default().extend(v);
        }
    }
    if groups.is_empty() {
        bail!("no spans recorded in {} run(s)", args.run_dirs.len());
    }
    print!("{}", table(&groups));
    if !answered.is_empty() {
        print!("\n{}", answers_table(&answered));
    }
    if !splits.is_empty() {
        print!("\n{}", replan::table(&splits));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_module_and_hop() {
        let mut csv = String::from("cycle,module,what,start_s,end_s,duration_us,budget,unit,done,flags\n");
        for i in 1..=100 {
            csv += &format!("{i},synchroniser,decision,0,0,{i}.0,0,ns,0,0\n");
            csv += &format!("{i},executor,hop:command,0,0,5.0,0,ns,0,0\n");
        }
        let g = durations(&csv).unwrap();
        let d = sorted(&g[&("synchroniser".to_string(), "decision".to_string())]);
        assert_eq!((quantile(&d, 0.5), quantile(&d, 0.99), quantile(&d, 1.0)), (50.0, 99.0, 100.0));
        assert!(g.contains_key(&("bus".to_string(), "hop:command → executor".to_string())));
        assert!(table(&g).contains("decision"));
        assert!(durations("cycle,module\n1,x\n").is_err());
        // A row still being written (a live run) is not read.
        let live = format!("{csv}7,executor,hop:comm");
        assert_eq!(durations(&live).unwrap()[&("synchroniser".to_string(), "decision".to_string())].len(), 100);
    }

    #[test]
    fn answers_are_measured_against_their_due_time_not_pooled_with_spans() {
        let mut csv = String::from("cycle,module,what,start_s,end_s,duration_us,budget,unit,done,flags\n");
        for i in 1..=10 {
            // Cycles 1–8 early by 0.5 ms, 9 and 10 late by 150 ms.
            let (end, flags) = if i > 8 { (1.150, 2) } else { (0.9995, 0) };
            csv += &format!("{i},executor,answer,1.0,{end},0,10000000,ns,0,{flags}\n");
        }
        assert!(durations(&csv).unwrap().is_empty());
        let a = answers(&csv).unwrap();
        assert_eq!(a.iter().filter(|x| x.1).count(), 2);
        let t = answers_table(&a);
        assert!(t.contains("answer − due"), "{t}");
        let row = t.lines().nth(2).unwrap();
        let cols: Vec<f64> = row.split_whitespace().map(|x| x.parse().unwrap()).collect();
        assert_eq!(cols[..2], [10.0, 2.0]);
        assert!((cols[2] + 0.5).abs() < 1e-6 && (cols[6] - 150.0).abs() < 1e-6, "{row}");
    }
}
