//! `aura`: the command-line entry point. Each subcommand lives in its own module; this file
//! only parses arguments and dispatches.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod plan;
mod plan_svg;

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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Plan(args) => plan::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
