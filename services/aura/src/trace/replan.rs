//! The replanner's cycles in `aura trace`: re-root time, search time and the search's
//! iteration rate, per way the tree was obtained (re-root cycles apart from restart and
//! offline plans), to set against `aura plan`'s rate on the same scene.
use super::{parse, Csv};
use anyhow::{bail, Result};
use aura_stats::{quantile, sorted};
use std::collections::BTreeMap;

/// The groups in print order; cycle 0 (offline plan and its retries) is its own.
const ORDER: [&str; 5] = ["offline", "reroot", "restart", "continue", "fresh"];

/// One replanner work span's split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Split {
    pub iterations: f64,
    pub reroot_us: f64,
    pub search_us: f64,
}

impl Split {
    /// Iterations per second of search (none when the search took no measurable time).
    fn rate(&self) -> Option<f64> {
        (self.search_us > 0.0).then(|| self.iterations * 1e6 / self.search_us)
    }
}

/// The replanner's splits by group; empty for a run written before cycles.csv had them.
pub fn splits(csv: &str) -> Result<BTreeMap<&'static str, Vec<Split>>> {
    let csv = Csv::parse(csv)?;
    let mut out: BTreeMap<&'static str, Vec<Split>> = BTreeMap::new();
    let Ok(kind) = csv.col("replan") else { return Ok(out) };
    let (c, m, w, d) = (csv.col("cycle")?, csv.col("module")?, csv.col("what")?, csv.col("done")?);
    let (r, s) = (csv.col("reroot_ns")?, csv.col("search_ns")?);
    for (i, f) in csv.rows.iter().enumerate() {
        if &f[m] != "replanner" || &f[w] != "work" || f[kind].is_empty() {
            continue;
        }
        let group = if &f[c] == "0" { Some("offline") } else { ORDER.into_iter().find(|g| *g == &f[kind]) };
        let Some(group) = group else { bail!("cycles.csv line {}: replan `{}`", i + 2, &f[kind]) };
        out.entry(group).or_default().push(Split {
            iterations: parse(i, "done", &f[d])?,
            reroot_us: parse::<f64>(i, "reroot_ns", &f[r])? * 1e-3,
            search_us: parse::<f64>(i, "search_ns", &f[s])? * 1e-3,
        });
    }
    Ok(out)
}

/// p50 and the given tail of `f` over `v` to `digits` decimals, "-" when there is nothing to rank.
fn pair(v: &[Split], f: impl Fn(&Split) -> Option<f64>, tail: f64, digits: usize) -> (String, String) {
    let x = sorted(&v.iter().filter_map(f).collect::<Vec<f64>>());
    if x.is_empty() {
        return ("-".into(), "-".into());
    }
    (format!("{:.digits$}", quantile(&x, 0.5)), format!("{:.digits$}", quantile(&x, tail)))
}

/// The replanner's table; the rate's tail is its slow one (p5), the times' their p95.
pub fn table(groups: &BTreeMap<&'static str, Vec<Split>>) -> String {
    let mut s = format!(
        "{:<10} {:>6} {:>10} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} {:>10} {:>10}\n",
        "replanner",
        "count",
        "iter p50",
        "reroot p50",
        "reroot p95",
        "search p50",
        "search p95",
        "total p50",
        "total p95",
        "it/s p50",
        "it/s p5"
    );
    for g in ORDER {
        let Some(v) = groups.get(g) else { continue };
        let iterations = pair(v, |x| Some(x.iterations), 0.5, 0).0;
        let reroot = pair(v, |x| Some(x.reroot_us), 0.95, 1);
        let search = pair(v, |x| Some(x.search_us), 0.95, 1);
        let total = pair(v, |x| Some(x.reroot_us + x.search_us), 0.95, 1);
        let rate = pair(v, Split::rate, 0.05, 0);
        s += &format!(
            "{g:<10} {:>6} {iterations:>10} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} {:>10} {:>10}\n",
            v.len(),
            reroot.0,
            reroot.1,
            search.0,
            search.1,
            total.0,
            total.1,
            rate.0,
            rate.1
        );
    }
    s + "(times in µs: reroot = find the target and re-root or restart, search = the planner's run; it/s = iterations / search)\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_by_group_and_rates_of_search() {
        let mut csv = String::from("cycle,module,what,duration_us,done,replan,reroot_ns,search_ns,tree_nodes\n");
        csv += "0,replanner,work,0,20000,restart,5000,200000000,100\n";
        csv += "0,replanner,hop:target,0,0,,,,\n";
        for k in 1..=10 {
            csv += &format!("{k},replanner,work,0,300,reroot,{},3000000,100\n", k * 1000);
        }
        csv += "11,optimiser,work,0,25,,,,\n";
        let g = splits(&csv).unwrap();
        assert_eq!(g.len(), 2);
        assert_eq!(g["offline"][0].rate(), Some(100_000.0));
        assert_eq!(g["reroot"].len(), 10);
        let t = table(&g);
        assert!(t.lines().nth(1).unwrap().starts_with("offline"), "{t}");
        assert!(t.contains(" 100000 ") && t.contains(" 5.0 ") && t.contains(" 300 "), "{t}");
        assert!(splits("cycle,module,what\n1,a,b\n").unwrap().is_empty(), "an older cycles.csv has no split");
    }
}
