//! `aura launch SCENARIO.toml [--out DIR]`: runs a scenario as the multi-process runtime.
//! The `aura` process becomes `aura-supervisor` (exec), so signals, the exit code and the
//! process tree are exactly the supervisor's: 0 goal reached, 2 bad scenario, 3 goal not
//! reached, 4 a service failed, 5 bridge fault, 6 run directory refused, 7 records could not be written, 130 interrupted,
//! 1 internal error. While the run goes on, its progress (cycle, cost so far, fallbacks) is
//! on stderr: one line redrawn on a terminal, a line every 100 cycles elsewhere. The
//! runtime's binaries are found in `--bin-dir`, else `$AURA_BIN_DIR`, else beside `aura`.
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
    /// Where aura-supervisor and the module binaries are (default: $AURA_BIN_DIR, else
    /// beside this executable). The supervisor gets it as AURA_BIN_DIR.
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
}

/// The environment variable naming the directory of the runtime's binaries.
pub const BIN_DIR_ENV: &str = "AURA_BIN_DIR";

/// The directory of the runtime's binaries: `given`, else $AURA_BIN_DIR, else this
/// executable's own.
pub fn bin_dir(given: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = given.map(Path::to_path_buf).or_else(|| std::env::var_os(BIN_DIR_ENV).map(PathBuf::from)) {
        return std::path::absolute(&d).with_context(|| format!("cannot resolve {}", d.display()));
    }
    let exe = std::env::current_exe().context("cannot find the aura executable")?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(".")))
}

/// A sibling binary of the runtime (`aura-supervisor`, …) in [`bin_dir`].
pub fn sibling(name: &str, given: Option<&Path>) -> Result<PathBuf> {
    Ok(bin_dir(given)?.join(name))
}

pub fn run(args: LaunchArgs) -> Result<ExitCode> {
    // SIGINT, SIGTERM and SIGHUP stay pending across the exec until the supervisor's handler
    // is in place: no moment of the launch dies of one.
    let termination = termination_signals();
    let _ = termination.thread_block();
    let dir = bin_dir(args.bin_dir.as_deref())?;
    let supervisor = dir.join("aura-supervisor");
    let mut cmd = std::process::Command::new(&supervisor);
    // The supervisor finds the modules there too.
    cmd.env(BIN_DIR_ENV, &dir);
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
            "cannot start {} (build it with `cargo build -p aura-supervisor -p aura-executor -p aura-replanner -p aura-optimiser -p aura-synchroniser -p aura-sim-bridge`, or name the directory of the binaries with --bin-dir or {BIN_DIR_ENV})",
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
