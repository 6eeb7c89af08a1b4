//! The experiment's summary files, all from trials.csv: summary.json (rows and checks),
//! summary.md (the table, the settings, the paper's figures beside ours) and the pictures.
use super::cells::{SystemSetup, SYSTEMS};
use super::record::TrialRow;
use super::summarise::{Check, SummaryRow};
use super::{Experiment, HarnessError};
use aura_plot::{BarChart, Bars, HeatMap, LineChart, Series, PALETTE};
use std::fmt::Write;
use std::path::Path;

/// What the paper reports for each experiment (aura-reference.md, Experiments), with the
/// per-system settings from [`SYSTEMS`].
fn paper_claim(e: Experiment) -> String {
    let each = |f: &dyn Fn(&SystemSetup) -> String| -> String {
        SYSTEMS.iter().map(|s| format!("{} {}", s.label, f(s))).collect::<Vec<_>>().join(", ")
    };
    let secs = |t: f64| format!("{t} s");
    match e {
        Experiment::Cost => format!(
            "AURA's executed cost is lower than the vanilla planner's at every T_init (sweeps {}); on the car, AURA with 5 s ≈ vanilla with 30 s (noise-free, path-length cost, 50–100 trials).",
            each(&|s| {
                let p = s.t_init_sweep_paper;
                format!("[{}…{}] s", p[0], p[p.len() - 1])
            })
        ),
        Experiment::WallTime => format!(
            "AURA has the lowest task wall time against restart replanning and MPPI, up to 50% less (T_init {}; 1 s of replanning per control; restart thresholds {}; ≤ 200 steps, ≤ 300 s).",
            each(&|s| secs(s.t_init_wall_time)),
            each(&|s| s.tracking_threshold.to_string())
        ),
        Experiment::Hyperparameters => "Wall time grows with T_init; the best Δt is about 1 s (car, AO-RRT, 10 trials, a short narrow passage and a longer wide route).".into(),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> HarnessError + '_ {
    move |e| HarnessError::Io { path: path.to_path_buf(), source: e }
}

pub(super) fn write_all(
    dir: &Path,
    e: Experiment,
    trials: &[TrialRow],
    rows: &[SummaryRow],
    checks: &[Check],
) -> Result<(), HarnessError> {
    let settings = settings_of(dir, trials);
    let mut commits: Vec<&str> = trials.iter().map(|t| t.commit.as_str()).collect();
    commits.dedup();
    let mut machines: Vec<&str> = trials.iter().map(|t| t.machine.as_str()).collect();
    machines.dedup();
    let json = serde_json::json!({
        "experiment": e.name(),
        "clock": "realtime",
        "time_scale": trials.first().map(|t| t.time_scale),
        "times": "plant seconds: wall seconds / time_scale",
        "settings": settings,
        "trials": trials.len(),
        "commits": commits,
        "machines": machines,
        "paper": paper_claim(e),
        "rows": rows,
        "checks": checks,
    });
    let path = dir.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json).expect("serialisable") + "\n").map_err(io(&path))?;
    let path = dir.join("summary.md");
    std::fs::write(&path, markdown(e, trials, rows, checks, &settings)).map_err(io(&path))?;
    for (name, svg) in pictures(e, rows) {
        let path = dir.join(name);
        std::fs::write(&path, svg).map_err(io(&path))?;
    }
    Ok(())
}

/// The budgets of each base scenario, as the runtime read them in its first trial (the
/// restart baseline's own threshold and one-Δt budget are in its cells, not here). Where
/// that trial's run directory is gone (results/ commits no run directories), the settings
/// the directory's summary.json already records for the scenario are kept: they are the
/// configuration the trials ran with, not something computed from them.
fn settings_of(dir: &Path, trials: &[TrialRow]) -> serde_json::Value {
    let recorded = recorded_settings(dir);
    let mut by_scenario = serde_json::Map::new();
    for t in trials {
        if !by_scenario.contains_key(&t.scenario) {
            let settings = scenario_settings(dir, t)
                .or_else(|| recorded.get(&t.scenario).cloned())
                .unwrap_or(serde_json::Value::Null);
            by_scenario.insert(t.scenario.clone(), settings);
        }
    }
    serde_json::Value::Object(by_scenario)
}

/// The `settings` of an existing summary.json in `dir` (empty when there is none).
fn recorded_settings(dir: &Path) -> serde_json::Map<String, serde_json::Value> {
    let path = dir.join("summary.json");
    aura_model::open::read_text(&path, aura_model::open::MAX_RECORD_BYTES)
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .and_then(|v| v.get("settings").and_then(|s| s.as_object()).cloned())
        .unwrap_or_default()
}

fn scenario_settings(dir: &Path, t: &TrialRow) -> Option<serde_json::Value> {
    let scenario = dir.join(&t.run_dir).join("scenario.toml");
    let text = aura_model::open::read_text(&scenario, aura_model::open::MAX_CONFIG_BYTES);
    let table = text.ok().and_then(|s| s.parse::<toml::Table>().ok())?;
    let get = |a: &str, b: &str| table.get(a).and_then(|v| v.get(b)).cloned();
    Some(serde_json::json!({
        "clock": table.get("clock").and_then(|v| v.as_str()),
        "replan_fraction_of_dt": get("replan", "fraction").and_then(|v| v.as_float()),
        "plans_published": get("replan", "plans").and_then(|v| v.as_integer()),
        "aura_restart_threshold": get("replan", "restart_threshold").and_then(|v| v.as_float()),
        "aura_restart_plan_s": get("replan", "restart_seconds").and_then(|v| v.as_float()),
        "optimiser_samples_b": get("optimise", "samples").and_then(|v| v.as_integer()),
        "optimiser_steps_cap": get("optimise", "steps").and_then(|v| v.as_integer()),
        "optimiser_fraction_of_dt": get("optimise", "fraction").and_then(|v| v.as_float()),
        "max_cycles": table.get("max_cycles").and_then(|v| v.as_integer()),
    }))
}

fn f2(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.2}"))
}

fn ci(x: Option<(Option<f64>, Option<f64>)>) -> String {
    match x {
        Some((lo, hi)) => format!("[{}, {}]", f2(lo), hi.map_or("∞".into(), |h| format!("{h:.2}"))),
        None => String::new(),
    }
}

fn markdown(
    e: Experiment,
    trials: &[TrialRow],
    rows: &[SummaryRow],
    checks: &[Check],
    settings: &serde_json::Value,
) -> String {
    let mut s = format!("# Experiment `{}`\n\n", e.name());
    let ts = trials.first().map_or(f64::NAN, |t| t.time_scale);
    let _ = writeln!(
        s,
        "{} trials, realtime clock at time_scale {ts} (wall seconds per plant second); every time below is in plant seconds.\n",
        trials.len()
    );
    let _ = writeln!(s, "Settings of the trials' scenarios: `{settings}`\n");
    let _ = writeln!(s, "**Paper:** {}\n", paper_claim(e));
    s.push_str("| system | planner | strategy | T_init s | Δt s | reached | median cost [95% CI] | median task time s [95% CI] | mean tracking error | median cycles |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let cost_ci = r.ci95_cost.map(|(l, h)| (Some(l), Some(h)));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {}/{} | {} {} | {} {} | {} | {} |",
            r.system,
            r.planner,
            r.strategy,
            r.t_init_s,
            r.dt_s,
            r.successes,
            r.trials,
            f2(r.median_cost),
            ci(cost_ci),
            f2(r.median_wall_time_s),
            ci(r.ci95_wall_time_s),
            r.mean_tracking_error.map_or("–".into(), |v| format!("{v:.4}")),
            f2(r.median_cycles),
        );
    }
    s.push_str("\nTask time counts a trial that did not reach the goal as infinite (it ranks last); cost is over the trials that reached it. Intervals are distribution-free intervals of the median from order statistics ([min, max] for 5 trials or fewer).\n\n## The paper's claims, checked on these rows\n\n");
    for c in checks {
        let _ = writeln!(s, "- {} **{}**: {}", if c.holds { "✔" } else { "✘" }, c.claim, c.detail);
    }
    s
}

fn pictures(e: Experiment, rows: &[SummaryRow]) -> Vec<(String, String)> {
    match e {
        Experiment::Cost => cost_pictures(rows),
        Experiment::WallTime => vec![("wall_time.svg".into(), wall_time_picture(rows))],
        Experiment::Hyperparameters => vec![("wall_time_heatmap.svg".into(), heat_picture(rows))],
    }
}

fn unique<T: PartialEq + Clone>(v: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// Per system: median cost against T_init, AURA solid and vanilla dashed, per planner.
fn cost_pictures(rows: &[SummaryRow]) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for system in unique(rows.iter().map(|r| r.system.clone())) {
        let mut chart =
            LineChart::new(format!("{system}: executed cost vs T_init (median, 95% CI)"), "T_init (s)", "path length");
        chart.y_from_zero = false;
        for (i, planner) in
            unique(rows.iter().filter(|r| r.system == system).map(|r| r.planner.clone())).iter().enumerate()
        {
            let color = PALETTE[i % PALETTE.len()];
            for strategy in ["aura", "vanilla"] {
                let pts: Vec<&SummaryRow> = rows
                    .iter()
                    .filter(|r| {
                        r.system == system && &r.planner == planner && r.strategy == strategy && r.median_cost.is_some()
                    })
                    .collect();
                let series = Series::new(
                    format!("{planner} {}", if strategy == "aura" { "AURA" } else { "vanilla" }),
                    pts.iter().map(|r| (r.t_init_s, r.median_cost.unwrap_or(f64::NAN))).collect(),
                )
                .with_color(color)
                .with_intervals(pts.iter().map(|r| r.ci95_cost).collect());
                chart = chart.with_series(if strategy == "vanilla" { series.dashed("6 4") } else { series });
            }
        }
        out.push((format!("cost_{system}.svg"), chart.to_svg(820.0, 480.0)));
    }
    out
}

/// Median task time per strategy, grouped by system, with 95% CI whiskers.
fn wall_time_picture(rows: &[SummaryRow]) -> String {
    let groups = unique(rows.iter().map(|r| r.system.clone()));
    let mut chart = BarChart::new("Task wall time (median, 95% CI)", "plant seconds", groups.clone());
    for strategy in unique(rows.iter().map(|r| r.strategy.clone())) {
        let pick = |g: &String| rows.iter().find(|r| &r.system == g && r.strategy == strategy);
        let values = groups.iter().map(|g| pick(g).and_then(|r| r.median_wall_time_s)).collect();
        let intervals = groups
            .iter()
            .map(|g| pick(g).and_then(|r| r.ci95_wall_time_s).and_then(|(l, h)| Some((l?, h.unwrap_or(f64::INFINITY)))))
            .collect();
        chart = chart.with_bars(Bars::new(strategy, values).with_intervals(intervals));
    }
    chart.to_svg(820.0, 480.0)
}

/// Median task time over the T_init × Δt grid.
fn heat_picture(rows: &[SummaryRow]) -> String {
    let mut t_inits = unique(rows.iter().map(|r| r.t_init_s.to_bits()));
    t_inits.sort_by(|a, b| f64::from_bits(*a).total_cmp(&f64::from_bits(*b)));
    let mut dts = unique(rows.iter().map(|r| r.dt_s.to_bits()));
    dts.sort_by(|a, b| f64::from_bits(*a).total_cmp(&f64::from_bits(*b)));
    let values = t_inits
        .iter()
        .map(|&t| {
            dts.iter()
                .map(|&d| {
                    rows.iter()
                        .find(|r| r.t_init_s.to_bits() == t && r.dt_s.to_bits() == d)
                        .and_then(|r| r.median_wall_time_s)
                })
                .collect()
        })
        .collect();
    HeatMap::new(
        "Task wall time, car, AO-RRT (median, plant s)",
        "Δt (s)",
        "T_init (s)",
        dts.iter().map(|d| format!("{}", f64::from_bits(*d))).collect(),
        t_inits.iter().map(|t| format!("{}", f64::from_bits(*t))).collect(),
        values,
    )
    .with_value_label("plant s")
    .to_svg(720.0, 480.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harness::record::sample_row;
    use crate::harness::summarise;

    #[test]
    fn costs_at_zero_and_the_smallest_subnormal_are_drawn() {
        let dir = std::env::temp_dir().join(format!("aura-harness-tiny-costs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for e in [Experiment::Cost, Experiment::WallTime, Experiment::Hyperparameters] {
            let mut trials = Vec::new();
            for (i, (cost, time)) in [(0.0, 0.0), (5e-324, 5e-324), (0.0, 5e-324)].into_iter().enumerate() {
                let mut r = sample_row("c", "aura", i, cost, time, true);
                r.experiment = e.name().into();
                r.first_plan_cost = cost;
                trials.push(r);
            }
            let rows = summarise::rows(&trials);
            let checks = summarise::checks(e.name(), &rows);
            write_all(&dir, e, &trials, &rows, &checks).unwrap();
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
