//! The experiment's files: per-step and per-trial CSV, summary JSON and markdown, a plot.
use super::{TrackingError, TrackingSummary, Trial};
use crate::csv_text;
use aura_model::System;
use aura_plot::{LineChart, Series};
use aura_stats::mean;
use std::fmt::Write;
use std::path::Path;

pub(crate) fn write_all<const NX: usize, const NU: usize, S: System<NX, NU>>(
    dir: &Path,
    _system: &S,
    trials: &[Trial<NX, NU>],
    summary: &TrackingSummary,
) -> Result<(), TrackingError> {
    std::fs::create_dir_all(dir).map_err(|source| TrackingError::Io { path: dir.to_path_buf(), source })?;
    let json = serde_json::to_string_pretty(summary).expect("a summary always serialises") + "\n";
    write(dir, "steps.csv", &steps_csv(trials))?;
    write(dir, "trials.csv", &trials_csv(trials))?;
    write(dir, "summary.json", &json)?;
    write(dir, "summary.md", &markdown(summary))?;
    write(dir, "error_per_step.svg", &plot(summary))
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), TrackingError> {
    let path = dir.join(name);
    std::fs::write(&path, text).map_err(|source| TrackingError::Io { path, source })
}

/// Fixed decimals: the files are compared byte for byte across runs.
fn num(v: f64) -> String {
    format!("{v:.9}")
}

fn cols(prefix: &str, n: usize) -> impl Iterator<Item = String> + '_ {
    (0..n).map(move |i| format!("{prefix}{i}"))
}

fn vals(v: &[f64]) -> impl Iterator<Item = String> + '_ {
    v.iter().map(|x| num(*x))
}

/// One row per (trial, step): both errors, where AURA's control came from, every state and
/// control. Step k's controls are the ones that led to it.
fn steps_csv<const NX: usize, const NU: usize>(trials: &[Trial<NX, NU>]) -> String {
    let names = [
        "trial",
        "step",
        "open_loop_error",
        "aura_error",
        "open_loop_error_euclidean",
        "aura_error_euclidean",
        "oracle_error",
        "aura_control",
    ];
    let header: Vec<String> = names
        .map(String::from)
        .into_iter()
        .chain(cols("ref_x", NX))
        .chain(cols("open_loop_x", NX))
        .chain(cols("aura_x", NX))
        .chain(cols("nominal_u", NU))
        .chain(cols("aura_u", NU))
        .collect();
    let mut rows = vec![header];
    for (t, tr) in trials.iter().enumerate() {
        for k in 0..tr.aura.len() {
            let source = match k {
                0 => "nominal",
                _ if tr.optimised[k - 1] => "optimised",
                _ => "nominal",
            };
            let row = [
                t.to_string(),
                (k + 1).to_string(),
                num(tr.open_loop_error[k]),
                num(tr.aura_error[k]),
                num(tr.open_loop_error_euclidean[k]),
                num(tr.aura_error_euclidean[k]),
                num(tr.oracle_error[k]),
                source.to_string(),
            ];
            rows.push(
                row.into_iter()
                    .chain(vals(tr.reference[k + 1].as_slice()))
                    .chain(vals(tr.open_loop[k].as_slice()))
                    .chain(vals(tr.aura[k].as_slice()))
                    .chain(vals(tr.nominal[k].as_slice()))
                    .chain(vals(tr.aura_controls[k].as_slice()))
                    .collect(),
            );
        }
    }
    csv_text(&rows)
}

fn trials_csv<const NX: usize, const NU: usize>(trials: &[Trial<NX, NU>]) -> String {
    let names = ["trial", "open_loop_mean_error", "aura_mean_error", "optimised_choices"];
    let mut rows: Vec<Vec<String>> = vec![names.map(String::from).into_iter().chain(cols("start_x", NX)).collect()];
    for (t, tr) in trials.iter().enumerate() {
        let row = [
            t.to_string(),
            num(mean(&tr.open_loop_error)),
            num(mean(&tr.aura_error)),
            tr.optimised.iter().filter(|o| **o).count().to_string(),
        ];
        rows.push(row.into_iter().chain(vals(tr.reference[0].as_slice())).collect());
    }
    csv_text(&rows)
}

fn markdown(s: &TrackingSummary) -> String {
    let st = &s.settings;
    let mut m = format!("# Tracking error: {} ({})\n\n", s.system, s.scene);
    m += "| method | mean step error | std across trials | Euclidean norm |\n|---|---|---|---|\n";
    let _ = writeln!(
        m,
        "| AURA | {:.4} | {:.4} | {:.4} |",
        s.aura_mean_error, s.aura_std_error, s.aura_mean_error_euclidean
    );
    let _ = writeln!(
        m,
        "| open loop | {:.4} | {:.4} | {:.4} |",
        s.open_loop_mean_error, s.open_loop_std_error, s.open_loop_mean_error_euclidean
    );
    let _ = writeln!(
        m,
        "| reduction | {:.1}% | {:.1}% (per trial) | {:.1}% |",
        s.reduction_percent, s.reduction_percent_std, s.reduction_percent_euclidean
    );
    if let Some(p) = s.paper {
        let _ = writeln!(
            m,
            "\nPaper (same row): AURA {:.4}, open loop {:.4}, reduction {:.1}%.",
            p.aura_mean_error, p.open_loop_mean_error, p.reduction_percent
        );
    }
    let _ = writeln!(
        m,
        "\nDiagnostic bound (not a method): controls optimised from the observed state itself, after it is known: {:.4}.",
        s.oracle_mean_error
    );
    let _ = writeln!(m, "\nError norm: {}.", s.error_norm);
    let _ = writeln!(m, "AURA used an optimised control in {:.1}% of its decisions.", 100.0 * s.optimised_fraction);
    let _ = writeln!(
        m,
        "\nSettings: {} trials (seed {}), {} steps of Δt = {} s, noise σ {:?}, sampling σ {:?}, b = {}, c = {}, {} Adam steps, lr {} (β₁ {}, β₂ {}, ε {}).",
        st.trials,
        st.seed,
        st.steps,
        st.control_duration,
        st.noise_sigma,
        st.sample_sigma,
        st.samples,
        st.children,
        st.iterations,
        st.learning_rate,
        st.beta1,
        st.beta2,
        st.epsilon
    );
    m += "\n| step | AURA | open loop |\n|---|---|---|\n";
    for (k, step) in s.per_step.step.iter().enumerate() {
        let _ = writeln!(
            m,
            "| {step} | {:.4} | {:.4} |",
            s.per_step.aura_mean_error[k], s.per_step.open_loop_mean_error[k]
        );
    }
    m
}

fn plot(s: &TrackingSummary) -> String {
    let pts = |v: &[f64]| s.per_step.step.iter().zip(v).map(|(k, e)| (*k as f64, *e)).collect::<Vec<_>>();
    let mut chart = LineChart::new(
        format!("Mean tracking error per step: {} ({} trials)", s.system, s.settings.trials),
        "step",
        "mean step error",
    )
    .with_series(Series::new("AURA", pts(&s.per_step.aura_mean_error)))
    .with_series(Series::new("open loop", pts(&s.per_step.open_loop_mean_error)).dashed("6 3"))
    .with_series(
        Series::new("bound: optimised after observing", pts(&s.per_step.oracle_mean_error))
            .dashed("2 3")
            .without_markers(),
    );
    if let Some(p) = s.paper {
        chart = chart
            .with_reference(p.aura_mean_error, "paper AURA (mean)")
            .with_reference(p.open_loop_mean_error, "paper open loop (mean)");
    }
    chart.to_svg(860.0, 460.0)
}
