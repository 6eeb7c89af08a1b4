//! `aura train pushing`: fits the learned pushing model to a CSV of pushes (generated in
//! MuJoCo by services/mujoco/generate_pushes.py) and writes its weights, the training report
//! and the validation curve.
use anyhow::{bail, Context, Result};
use aura_learned::{train, Dataset, TrainSettings};
use aura_plot::{LineChart, Series};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, Subcommand)]
pub enum TrainCommand {
    /// The planar-pushing MLP (3→32→64→64→32→32→3, LeakyReLU 0.01, Adam), the paper's
    /// loss mean ‖Δp‖ + 0.2·|Δθ|; the epoch with the lowest held-out error is kept.
    Pushing(PushingArgs),
}

#[derive(Debug, Args)]
pub struct PushingArgs {
    /// The pushes: `face,side,distance,dx,dy,dtheta` per line.
    #[arg(long, default_value = "config/models/pushing/pushes.csv")]
    data: PathBuf,
    /// Where the weights go; the report (`training.json`) and the curve
    /// (`training_curve.svg`) are written beside them.
    #[arg(long, default_value = "config/models/pushing/mlp.json")]
    out: PathBuf,
    #[arg(long, default_value_t = TrainSettings::default().epochs, value_parser = crate::flags::count(1, 1_000_000))]
    epochs: usize,
    #[arg(long, default_value_t = TrainSettings::default().batch, value_parser = crate::flags::count(1, 1_000_000))]
    batch: usize,
    #[arg(long, default_value_t = TrainSettings::default().learning_rate, value_parser = crate::flags::factor)]
    lr: f64,
    /// The share of pushes held out for validation.
    #[arg(long, default_value_t = TrainSettings::default().validation_fraction)]
    validation: f64,
    /// Seeds the split, the initial weights and the minibatch order.
    #[arg(long, default_value_t = 0, value_parser = crate::flags::seed())]
    seed: u64,
}

pub fn run(command: TrainCommand) -> Result<ExitCode> {
    match command {
        TrainCommand::Pushing(a) => pushing(a),
    }
}

fn pushing(a: PushingArgs) -> Result<ExitCode> {
    // Checked first: the loader would hang on a FIFO and read a /dev/zero link without end.
    aura_model::open::open(&a.data, aura_model::open::MAX_CONFIG_BYTES)?;
    let data = Dataset::load(&a.data).map_err(anyhow::Error::msg)?;
    if !(0.0 < a.validation && a.validation < 1.0) {
        bail!("--validation must be in (0, 1), got {}", a.validation);
    }
    let settings = TrainSettings {
        epochs: a.epochs,
        batch: a.batch,
        learning_rate: a.lr,
        validation_fraction: a.validation,
        seed: a.seed,
        ..TrainSettings::default()
    };
    let bar = ProgressBar::new(a.epochs as u64).with_style(
        ProgressStyle::with_template("training [{bar:40}] {pos}/{len} epochs, {msg}, {elapsed} (eta {eta})")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    let start = Instant::now();
    let (net, report) = train(&data, &settings, &|_, e| {
        bar.set_message(format!("validation error {e:.5}"));
        bar.inc(1);
    })
    .map_err(anyhow::Error::msg)?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    net.save(&a.out)?;
    let dir = a.out.parent().map(PathBuf::from).unwrap_or_default();
    let json = serde_json::json!({
        "data": a.data,
        "weights": a.out,
        "seconds": seconds,
        "report": report,
    });
    let report_path = dir.join("training.json");
    std::fs::write(&report_path, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("writing {}", report_path.display()))?;
    let curve: Vec<(f64, f64)> = report.curve.iter().enumerate().map(|(i, e)| ((i + 1) as f64, *e)).collect();
    let chart = LineChart::new("pushing model: held-out error per epoch", "epoch", "mean ‖Δp‖ + 0.2·|Δθ|")
        .with_series(Series::new("validation", curve))
        .with_reference(report.mean_displacement / 5.0, "mean displacement / 5");
    std::fs::write(dir.join("training_curve.svg"), chart.to_svg(720.0, 420.0))?;
    println!(
        "pushing model: {} training and {} validation pushes, {} epochs in {:.1} s",
        report.training_pushes, report.validation_pushes, a.epochs, seconds
    );
    println!(
        "  validation error {:.5} (untrained {:.5}, best epoch {}), training error {:.5}",
        report.validation_error, report.initial_validation_error, report.best_epoch, report.training_error
    );
    println!(
        "  mean push displacement {:.4} m: {:.1}× the validation error (goal ≥ 5×)",
        report.mean_displacement, report.displacement_over_error
    );
    println!("  wrote {}, {} and training_curve.svg", a.out.display(), report_path.display());
    Ok(ExitCode::SUCCESS)
}
