//! `aura launch SCENARIO.toml [--out DIR]`: runs a scenario as the multi-process runtime.
//! The `aura` process becomes `aura-supervisor` (exec), so signals, the exit code and the
//! process tree are exactly the supervisor's: 0 goal reached, 2 bad scenario, 3 goal not
//! reached, 4 a service failed, 5 bridge fault, 6 run directory refused, 7 records could not be written, 130 interrupted,
//! 1 internal error. While the run goes on, its progress (cycle, cost so far, fallbacks) is
//! on stderr: one line redrawn on a terminal, a line every 100 cycles elsewhere.
use anyhow::{Context, Result};
use clap::Args;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct LaunchArgs {
    /// The scenario (config/scenarios/*.toml).
    pub scenario: PathBuf,
    /// The run directory (default: runs/NAME-RUNID). One run per directory: a directory that
    /// holds an earlier run is refused (exit 6) unless --replace; a directory another launch
    /// is using is always refused (exit 6).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Remove the earlier run's files from --out first (scenario.toml, scene.json, logs/,
    /// processes.csv, trajectory.csv, cycles.csv, summary.json, picture.svg).
    #[arg(long)]
    pub replace: bool,
}

pub fn run(args: LaunchArgs) -> Result<ExitCode> {
    // SIGINT, SIGTERM and SIGHUP stay pending across the exec until the supervisor's handler
    // is in place: no moment of the launch dies of one.
    let termination = termination_signals();
    let _ = termination.thread_block();
    let exe = std::env::current_exe().context("cannot find the aura executable")?;
    let supervisor = exe.with_file_name("aura-supervisor");
    let mut cmd = std::process::Command::new(&supervisor);
    // As an absolute path: a scenario named like a flag (`aura launch -- --help`) stays a
    // path for the supervisor, whose own parser has no `--`.
    cmd.arg(std::path::absolute(&args.scenario).unwrap_or_else(|_| Path::new(".").join(&args.scenario)));
    if let Some(out) = &args.out {
        cmd.arg("--out").arg(out);
    }
    if args.replace {
        cmd.arg("--replace");
    }
    // exec only returns on failure.
    let e = cmd.exec();
    let _ = termination.thread_unblock();
    Err(e).with_context(|| {
        format!(
            "cannot start {} (build it with `cargo build -p aura-supervisor -p aura-executor -p aura-replanner -p aura-optimiser -p aura-synchroniser -p aura-sim-bridge`)",
            supervisor.display()
        )
    })
}

fn termination_signals() -> nix::sys::signal::SigSet {
    use nix::sys::signal::{SigSet, Signal};
    let mut set = SigSet::empty();
    for s in [Signal::SIGINT, Signal::SIGTERM, Signal::SIGHUP] {
        set.add(s);
    }
    set
}
