//! `aura bench pushing-model`: the learned pushing model's batched passes at the
//! optimiser's size, against the paper's budget of one control interval (1 s): b samples ×
//! Adam steps, each a forward and a backward pass for f(u) and ∂f/∂u.
use anyhow::{Context, Result};
use aura_learned::Mlp;
use aura_model::{Control, Pushing};
use clap::Args;
use rand::Rng;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct PushingBenchArgs {
    /// The weights.
    #[arg(long, default_value = "config/models/pushing/mlp.json")]
    model: PathBuf,
    /// Samples per step (b).
    #[arg(long, default_value_t = 5000, value_parser = crate::flags::count(1, 1_000_000))]
    samples: usize,
    /// Adam steps per interval.
    #[arg(long, default_value_t = 25, value_parser = crate::flags::count(1, 100_000))]
    steps: usize,
    /// Repeats; the median is reported.
    #[arg(long, default_value_t = 5, value_parser = crate::flags::count(1, 10_000))]
    repeats: usize,
}

pub fn run(a: PushingBenchArgs) -> Result<ExitCode> {
    // Checked first: the loader would hang on a FIFO and read a /dev/zero link without end.
    aura_model::open::open(&a.model, aura_model::open::MAX_CONFIG_BYTES)?;
    let mlp = Mlp::load(&a.model).with_context(|| "loading the pushing model")?;
    let system = Pushing::new(Arc::new(mlp), 1.0);
    let mut rng = aura_model::rng::stream(1, 0);
    let us: Vec<Control<3>> = (0..a.samples)
        .map(|_| {
            Control::<3>::new(
                [0.0, 0.25, 0.5, 0.75][rng.random_range(0..4)],
                rng.random_range(-0.4..0.4),
                rng.random_range(0.0..0.13),
            )
        })
        .collect();
    let upstream = vec![[1.0, -0.5, 0.25]; a.samples];
    let mut checksum = 0.0;
    // A descent step needs the loss gradient only (one backward pass); the full Jacobian
    // (three backward passes) is what a per-sample Jacobian API would cost.
    let vjp = time(a.repeats, || {
        for _ in 0..a.steps {
            checksum += system.push_vjp(&us, &upstream).1[0][1];
        }
    });
    let full = time(a.repeats, || {
        for _ in 0..a.steps {
            checksum += system.push_jacobians(&us)[0].1[(0, 1)];
        }
    });
    for (what, t) in [
        ("f(u) and the loss gradient (one backward pass)", vjp),
        ("f(u) and the full ∂f/∂u (three backward passes)", full),
    ] {
        let median = aura_stats::median(&t).expect("at least one repeat");
        println!(
            "pushing model, b = {} × {} steps, {what}: {:.3} s (median of {}; min {:.3}, max {:.3}), {:.2} µs per sample-step; one 1 s interval: {}",
            a.samples,
            a.steps,
            median,
            t.len(),
            t[0],
            t[t.len() - 1],
            1e6 * median / (a.samples * a.steps) as f64,
            if median <= 1.0 { "fits" } else { "does not fit" }
        );
    }
    std::hint::black_box(checksum);
    Ok(ExitCode::SUCCESS)
}

/// Sorted wall times of `repeats` runs of `f`.
fn time(repeats: usize, mut f: impl FnMut()) -> Vec<f64> {
    let t: Vec<f64> = (0..repeats.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    aura_stats::sorted(&t)
}
