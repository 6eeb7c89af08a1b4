//! `aura-supervisor SCENARIO.toml [--out DIR] [--replace]`: runs a scenario as a group of
//! processes and exits with a code that says how it ended (0 goal reached, 2 bad scenario,
//! 3 goal not reached, 4 a service failed, 5 bridge fault, 6 run directory refused (it
//! holds an earlier run and no --replace, or another launch holds it), 7 the run's records
//! could not be written (a full disk), 130 interrupted, 1 internal error).
//!
//! `aura-supervisor --rebuild DIR`: summary.json and picture.svg of a run whose supervisor
//! died, from the records on disk (exit 0, or 1 with the reason).
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Runs a scenario as a group of processes (or rebuilds a dead run's summary); the exit
/// code says how it ended.
#[derive(Debug, Parser)]
#[command(
    name = "aura-supervisor",
    version,
    after_help = "Exit codes: 0 goal reached, 1 internal error, 2 bad scenario or usage, 3 goal not reached, \
                  4 a service failed, 5 bridge fault, 6 run directory refused, 7 the run's records could not \
                  be written, 130 interrupted."
)]
struct Args {
    /// The scenario file (TOML).
    #[arg(required_unless_present = "rebuild", conflicts_with = "rebuild")]
    scenario: Option<PathBuf>,
    /// The run directory (default runs/<scenario name>-<run id>).
    #[arg(long, value_name = "DIR", conflicts_with = "rebuild")]
    out: Option<PathBuf>,
    /// Empty a run directory that holds an earlier run first.
    #[arg(long, conflicts_with = "rebuild")]
    replace: bool,
    /// Write summary.json and picture.svg of a run whose supervisor died, from its records.
    #[arg(long, value_name = "RUN_DIR")]
    rebuild: Option<PathBuf>,
}

fn main() -> ExitCode {
    // Before anything exists: a SIGINT, SIGTERM or SIGHUP from here on is an interruption
    // that ends the run cleanly, never the default death.
    aura_runtime::signals::install();
    aura_runtime::telemetry::init();
    // Paths are taken as the OS gives them (any bytes); a usage error exits 2.
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    if let Some(dir) = args.rebuild {
        return match aura_runtime::supervisor::rebuild::rebuild(&dir) {
            Ok(r) => {
                aura_runtime::telemetry::say(format_args!(
                    "aura: rebuilt {}: {} cycles on disk{}, cost {:.3}, goal {}",
                    dir.display(),
                    r.cycles,
                    if r.contiguous { " (1 to the last, none missing)" } else { " (with gaps)" },
                    r.cost,
                    if r.reached_goal { "reached" } else { "not reached" }
                ));
                ExitCode::SUCCESS
            }
            Err(e) => {
                aura_runtime::telemetry::say(format_args!("error: cannot rebuild: {e}"));
                ExitCode::FAILURE
            }
        };
    }
    let scenario = args.scenario.expect("required unless --rebuild");
    let outcome = aura_runtime::supervisor::launch_with(&scenario, args.out.as_deref(), args.replace);
    let code = outcome.exit_code();
    if code == 0 {
        aura_runtime::telemetry::say(format_args!("aura: {}", outcome.describe()));
    } else {
        aura_runtime::telemetry::say(format_args!("error: {}", outcome.describe()));
    }
    ExitCode::from(code)
}
