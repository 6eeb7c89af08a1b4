//! One lockstep run of a scenario in this process (aura_runtime::inprocess, the same module
//! logic as the process group, byte for byte), and one line of what it took: outcome,
//! cycles, executed cost, restart plans and repairs. Lockstep is repeatable whatever the
//! machine's load, so two builds can be compared seed by seed:
//!
//! `for s in $(seq 1 20); do cargo run -q --release -p aura-runtime --example fallbacks -- config/scenarios/car_two_routes.toml $s; done`
//!
//! One seed per process: the synchroniser's thread pool is built once per process.
use aura_bus::{FALLBACK_RESTART_PLAN, SOURCE_REPAIR};
use aura_runtime::inprocess::run_lockstep;
use aura_runtime::{ClockMode, Scenario};
use std::process::ExitCode;

#[derive(Debug, clap::Parser)]
struct Args {
    /// The scenario file.
    scenario: std::path::PathBuf,
    /// The run's seed.
    seed: u64,
}

fn main() -> ExitCode {
    let Args { scenario: path, seed } = clap::Parser::parse();
    let mut scenario = match Scenario::load(&path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("fallbacks: {e}");
            return ExitCode::FAILURE;
        }
    };
    scenario.file.clock = ClockMode::Lockstep;
    scenario.file.seed = seed;
    let run = match run_lockstep(&scenario) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("fallbacks: {e}");
            return ExitCode::FAILURE;
        }
    };
    let Some(s) = run.summary else {
        eprintln!("fallbacks: the run ended without a summary");
        return ExitCode::FAILURE;
    };
    let restarts = run.records.values().filter(|r| r.fallbacks & FALLBACK_RESTART_PLAN != 0).count();
    let repairs = run.records.values().filter(|r| r.source == SOURCE_REPAIR).count();
    println!(
        "seed {seed}: outcome {} cycles {} cost {:.3} restart plans {restarts} repairs {repairs}",
        s.outcome, s.cycles, s.cost
    );
    ExitCode::SUCCESS
}
