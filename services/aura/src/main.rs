//! `aura`: the command-line entry point. Each subcommand lives in its own module; this file
//! only parses arguments and dispatches.
use clap::{Parser, Subcommand};
use std::io::Write as _;
use std::process::ExitCode;

mod bench;
mod bench_bridge;
mod bench_optimiser;
mod bench_planners;
mod bench_profile;
mod bench_pushing;
mod bench_replan;
mod bench_tree_sizes;
mod bridge_check;
mod csv_file;
mod experiment;
mod experiment_harness;
mod flags;
mod launch;
mod plan;
mod plan_svg;
mod trace;
mod train;

/// AURA: asymptotically optimal, uncertainty-robust replanning for kinodynamic robots.
#[derive(Debug, Parser)]
#[command(name = "aura", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Plan on a scene with SST, AO-RRT or AO-EST; write plan.json and plan.svg.
    Plan(plan::PlanArgs),
    /// Run an experiment of the paper: cost, wall time, hyperparameters, tracking error.
    Experiment {
        #[command(subcommand)]
        command: experiment::ExperimentCommand,
    },
    /// Benchmarks: the planners, iteration cost against tree size, a replanning session, the
    /// recovery optimiser, a bridge's round trip.
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
    },
    /// Run a scenario as the multi-process runtime (supervisor, executor, replanner,
    /// optimiser, synchroniser, bridge); write the run directory.
    Launch(launch::LaunchArgs),
    /// Percentiles of each module's work and each bus hop of a run directory.
    Trace(trace::TraceArgs),
    /// Check a bridge program against the bus protocol: `aura bridge check -- PROGRAM [ARGS…]`.
    Bridge(bridge_check::BridgeArgs),
    /// Train a learned model: the planar-pushing MLP from a CSV of pushes.
    Train {
        #[command(subcommand)]
        command: train::TrainCommand,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plan(args) => plan::run(args),
        Command::Experiment { command } => experiment::run(command),
        Command::Bench { command } => bench::run(command),
        Command::Launch(args) => launch::run(args),
        Command::Trace(args) => trace::run(args),
        Command::Train { command } => train::run(command),
        Command::Bridge(args) => bridge_check::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            // Not eprintln!: a closed stderr must not turn a failure into a panic.
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
