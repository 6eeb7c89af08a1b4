//! From trials.csv to summary rows (one per cell, and the vanilla planner's rows of the
//! cost experiment) and to the paper's claims, each checked on those rows.
use super::record::TrialRow;
use aura_stats::{mean, median, median_ci95};
use serde::Serialize;

/// One reported cell: the machine-readable row of summary.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    pub system: String,
    pub scenario: String,
    pub planner: String,
    /// `aura`, a baseline, or `vanilla` (the planner's solution after T_init, not executed).
    pub strategy: String,
    pub t_init_s: f64,
    pub dt_s: f64,
    pub trials: usize,
    /// Trials that reached the goal (vanilla: that found a plan within T_init).
    pub successes: usize,
    /// Over the successful trials.
    pub median_cost: Option<f64>,
    pub ci95_cost: Option<(f64, f64)>,
    /// Task wall time in plant seconds over all trials, a failed one ranking last (null
    /// when at least half failed; a null high bound: the interval reaches a failure).
    pub median_wall_time_s: Option<f64>,
    pub ci95_wall_time_s: Option<(Option<f64>, Option<f64>)>,
    pub mean_tracking_error: Option<f64>,
    pub median_cycles: Option<f64>,
    pub mean_fallbacks: Option<f64>,
}

/// A claim of the paper, checked on the rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub claim: String,
    pub holds: bool,
    pub detail: String,
}

fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

/// The rows of each cell, in the order cells first appear in the file.
fn by_cell(rows: &[TrialRow]) -> Vec<Vec<&TrialRow>> {
    let mut groups: Vec<Vec<&TrialRow>> = Vec::new();
    for r in rows {
        match groups.iter_mut().find(|g| g[0].cell == r.cell) {
            Some(g) => g.push(r),
            None => groups.push(vec![r]),
        }
    }
    groups
}

pub fn rows(trials: &[TrialRow]) -> Vec<SummaryRow> {
    let mut out = Vec::new();
    for g in by_cell(trials) {
        let ok: Vec<&TrialRow> = g.iter().copied().filter(|r| r.reached_goal).collect();
        let costs: Vec<f64> = ok.iter().map(|r| r.cost).filter(|c| c.is_finite()).collect();
        let times: Vec<f64> = g.iter().map(|r| if r.reached_goal { r.task_time_s } else { f64::INFINITY }).collect();
        let tracking: Vec<f64> = ok.iter().map(|r| r.mean_tracking_error).filter(|e| e.is_finite()).collect();
        let r0 = g[0];
        let base = SummaryRow {
            system: r0.system.clone(),
            scenario: r0.scenario.clone(),
            planner: r0.planner.clone(),
            strategy: r0.strategy.clone(),
            t_init_s: r0.t_init_s,
            dt_s: r0.dt_s,
            trials: g.len(),
            successes: ok.len(),
            median_cost: finite(median(&costs)),
            ci95_cost: median_ci95(&costs),
            median_wall_time_s: finite(median(&times)),
            ci95_wall_time_s: median_ci95(&times).map(|(l, h)| (finite(Some(l)), finite(Some(h)))),
            mean_tracking_error: (!tracking.is_empty()).then(|| mean(&tracking)),
            median_cycles: finite(median(&ok.iter().map(|r| r.cycles as f64).collect::<Vec<_>>())),
            mean_fallbacks: (!ok.is_empty()).then(|| mean(&ok.iter().map(|r| r.fallbacks as f64).collect::<Vec<_>>())),
        };
        if r0.experiment == "cost" {
            out.push(vanilla(&g, &base));
        }
        out.push(base);
    }
    out
}

/// The vanilla planner of a cost cell: its first solution's cost and the offline time it
/// took (plant seconds), from the same trials as AURA's row.
fn vanilla(g: &[&TrialRow], aura: &SummaryRow) -> SummaryRow {
    let found: Vec<&TrialRow> = g.iter().copied().filter(|r| r.first_plan_cost.is_finite()).collect();
    let costs: Vec<f64> = found.iter().map(|r| r.first_plan_cost).collect();
    let times: Vec<f64> = found.iter().map(|r| r.offline_s / r.time_scale).collect();
    SummaryRow {
        strategy: "vanilla".into(),
        successes: found.len(),
        median_cost: finite(median(&costs)),
        ci95_cost: median_ci95(&costs),
        median_wall_time_s: finite(median(&times)),
        ci95_wall_time_s: median_ci95(&times).map(|(l, h)| (Some(l), Some(h))),
        mean_tracking_error: None,
        median_cycles: None,
        mean_fallbacks: None,
        ..aura.clone()
    }
}

fn fmt(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.2}"))
}

/// The paper's claims that the experiment's rows can test.
pub fn checks(experiment: &str, rows: &[SummaryRow]) -> Vec<Check> {
    match experiment {
        "cost" => cost_checks(rows),
        "wall-time" => wall_time_checks(rows),
        "hyperparameters" => hyper_checks(rows),
        _ => Vec::new(),
    }
}

fn find<'a>(rows: &'a [SummaryRow], like: &SummaryRow, strategy: &str) -> Option<&'a SummaryRow> {
    rows.iter().find(|r| {
        r.strategy == strategy
            && r.scenario == like.scenario
            && r.planner == like.planner
            && r.t_init_s == like.t_init_s
            && r.dt_s == like.dt_s
    })
}

fn cost_checks(rows: &[SummaryRow]) -> Vec<Check> {
    let mut out = Vec::new();
    let mut pairs: Vec<(String, String)> = Vec::new();
    for r in rows.iter().filter(|r| r.strategy == "aura") {
        let v = find(rows, r, "vanilla");
        let (a, b) = (r.median_cost, v.and_then(|v| v.median_cost));
        out.push(Check {
            claim: format!("{} {} T_init {} s: AURA's executed cost below vanilla's", r.system, r.planner, r.t_init_s),
            holds: matches!((a, b), (Some(a), Some(b)) if a < b),
            detail: format!("AURA {} vs vanilla {}", fmt(a), fmt(b)),
        });
        if !pairs.contains(&(r.scenario.clone(), r.planner.clone())) {
            pairs.push((r.scenario.clone(), r.planner.clone()));
        }
    }
    // Where the paper claims it (the car): AURA at the smallest T_init no worse than
    // vanilla at the largest.
    for (scenario, planner) in pairs {
        let of = |s: &str| -> Vec<&SummaryRow> {
            rows.iter().filter(|r| r.scenario == scenario && r.planner == planner && r.strategy == s).collect()
        };
        let (aura, vanilla) = (of("aura"), of("vanilla"));
        let lo = aura.iter().min_by(|a, b| a.t_init_s.total_cmp(&b.t_init_s));
        let hi = vanilla.iter().max_by(|a, b| a.t_init_s.total_cmp(&b.t_init_s));
        if let (Some(lo), Some(hi)) = (lo, hi) {
            let claimed = super::cells::setup_of(&lo.system).is_some_and(|s| s.small_t_init_claim);
            if claimed && lo.t_init_s < hi.t_init_s {
                out.push(Check {
                    claim: format!(
                        "{} {}: AURA at T_init {} s no worse than vanilla at {} s",
                        lo.system, planner, lo.t_init_s, hi.t_init_s
                    ),
                    holds: matches!((lo.median_cost, hi.median_cost), (Some(a), Some(b)) if a <= b),
                    detail: format!("AURA {} vs vanilla {}", fmt(lo.median_cost), fmt(hi.median_cost)),
                });
            }
        }
    }
    out
}

fn wall_time_checks(rows: &[SummaryRow]) -> Vec<Check> {
    let mut out = Vec::new();
    for a in rows.iter().filter(|r| r.strategy == "aura") {
        for other in ["restart", "mppi"] {
            let Some(o) = rows.iter().find(|r| r.strategy == other && r.scenario == a.scenario && r.dt_s == a.dt_s)
            else {
                continue;
            };
            let ratio = match (a.median_wall_time_s, o.median_wall_time_s) {
                (Some(x), Some(y)) => format!("ratio {:.2}", x / y),
                (Some(_), None) => "the other failed in at least half its trials".into(),
                _ => "AURA failed in at least half its trials".into(),
            };
            out.push(Check {
                claim: format!("{}: AURA's median task wall time below {other}'s", a.system),
                holds: match (a.median_wall_time_s, o.median_wall_time_s) {
                    (Some(x), Some(y)) => x < y,
                    (Some(_), None) => true,
                    _ => false,
                },
                detail: format!(
                    "AURA {} s ({}/{} reached) vs {other} {} s ({}/{}); {ratio}",
                    fmt(a.median_wall_time_s),
                    a.successes,
                    a.trials,
                    fmt(o.median_wall_time_s),
                    o.successes,
                    o.trials
                ),
            });
        }
    }
    out
}

fn hyper_checks(rows: &[SummaryRow]) -> Vec<Check> {
    let mut out = Vec::new();
    let mut dts: Vec<f64> = rows.iter().map(|r| r.dt_s).collect();
    dts.sort_by(f64::total_cmp);
    dts.dedup();
    for &dt in &dts {
        let mut col: Vec<&SummaryRow> = rows.iter().filter(|r| r.dt_s == dt).collect();
        col.sort_by(|a, b| a.t_init_s.total_cmp(&b.t_init_s));
        if let (Some(lo), Some(hi)) = (col.first(), col.last()) {
            if lo.t_init_s < hi.t_init_s {
                out.push(Check {
                    claim: format!("Δt {dt} s: wall time grows with T_init"),
                    holds: matches!((lo.median_wall_time_s, hi.median_wall_time_s), (Some(a), Some(b)) if a < b),
                    detail: format!(
                        "T_init {} s: {} s, T_init {} s: {} s",
                        lo.t_init_s,
                        fmt(lo.median_wall_time_s),
                        hi.t_init_s,
                        fmt(hi.median_wall_time_s)
                    ),
                });
            }
        }
    }
    // The best Δt: the lowest median wall time, averaged over the T_init values it has.
    let score = |dt: f64| -> Option<f64> {
        let v: Vec<f64> = rows.iter().filter(|r| r.dt_s == dt).map(|r| r.median_wall_time_s).collect::<Option<_>>()?;
        (!v.is_empty()).then(|| mean(&v))
    };
    let best = dts.iter().filter_map(|&dt| score(dt).map(|s| (dt, s))).min_by(|a, b| a.1.total_cmp(&b.1));
    if let Some((dt, s)) = best {
        out.push(Check {
            claim: "the best Δt is 1 s".into(),
            holds: dt == 1.0,
            detail: format!(
                "best Δt {dt} s (mean of medians {s:.2} s); {}",
                dts.iter().map(|&d| format!("Δt {d}: {}", fmt(score(d)))).collect::<Vec<_>>().join(", ")
            ),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::record::sample_row;
    use super::*;

    #[test]
    fn failures_rank_last_in_wall_time_and_are_left_out_of_cost() {
        let trials = vec![
            sample_row("a", "aura", 0, 10.0, 30.0, true),
            sample_row("a", "aura", 1, 12.0, 40.0, true),
            sample_row("a", "aura", 2, 99.0, 5.0, false),
            sample_row("m", "mppi", 0, 20.0, 60.0, true),
            sample_row("m", "mppi", 1, 20.0, 60.0, false),
        ];
        let rows = rows(&trials);
        assert_eq!(rows.len(), 2);
        let a = &rows[0];
        assert_eq!((a.trials, a.successes), (3, 2));
        assert_eq!(a.median_cost, Some(11.0));
        assert_eq!(a.median_wall_time_s, Some(40.0), "30, 40, ∞");
        assert_eq!(a.ci95_wall_time_s, Some((Some(30.0), None)));
        assert_eq!(rows[1].median_wall_time_s, None, "half of MPPI's trials failed");
        let checks = checks("wall-time", &rows);
        assert_eq!(checks.len(), 1);
        assert!(checks[0].holds, "{checks:?}");
    }

    #[test]
    fn cost_rows_pair_aura_with_the_vanilla_first_solution() {
        let mut trials: Vec<TrialRow> =
            (0..3).map(|i| sample_row("c", "aura", i, 10.0 + i as f64, 30.0, true)).collect();
        for t in &mut trials {
            t.experiment = "cost".into();
        }
        let rows = rows(&trials);
        assert_eq!(rows.iter().map(|r| r.strategy.as_str()).collect::<Vec<_>>(), ["vanilla", "aura"]);
        assert_eq!(rows[0].median_cost, Some(12.0), "first plans cost 1 more");
        assert_eq!(rows[1].median_cost, Some(11.0));
        let c = checks("cost", &rows);
        assert!(c.iter().all(|c| c.holds), "{c:?}");
    }
}
