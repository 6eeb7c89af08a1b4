//! `aura-supervisor SCENARIO.toml [--out DIR] [--replace]`: runs a scenario as a group of
//! processes and exits with a code that says how it ended (0 goal reached, 2 bad scenario,
//! 3 goal not reached, 4 a service failed, 5 bridge fault, 6 run directory refused (it
//! holds an earlier run and no --replace, or another launch holds it), 130 interrupted,
//! 1 internal error).
//!
//! `aura-supervisor --rebuild DIR`: summary.json and picture.svg of a run whose supervisor
//! died, from the records on disk (exit 0, or 1 with the reason).
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str =
    "usage: aura-supervisor SCENARIO.toml [--out DIR] [--replace]\n       aura-supervisor --rebuild RUN_DIR";

fn main() -> ExitCode {
    // Before anything exists: a SIGINT, SIGTERM or SIGHUP from here on is an interruption
    // that ends the run cleanly, never the default death.
    aura_runtime::signals::install();
    aura_runtime::telemetry::init();
    let mut args = std::env::args().skip(1);
    let (mut scenario, mut out, mut replace, mut rebuild) = (None, None, false, None);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => match args.next() {
                Some(o) => out = Some(PathBuf::from(o)),
                None => {
                    aura_runtime::telemetry::say(format_args!("error: --out needs a directory\n{USAGE}"));
                    return ExitCode::from(2);
                }
            },
            "--replace" => replace = true,
            "--rebuild" => match args.next() {
                Some(d) => rebuild = Some(PathBuf::from(d)),
                None => {
                    aura_runtime::telemetry::say(format_args!("error: --rebuild needs a run directory\n{USAGE}"));
                    return ExitCode::from(2);
                }
            },
            "-h" | "--help" => {
                aura_runtime::telemetry::answer(format_args!("{USAGE}"));
                return ExitCode::SUCCESS;
            }
            _ if scenario.is_none() && !a.starts_with('-') => scenario = Some(PathBuf::from(a)),
            _ => {
                aura_runtime::telemetry::say(format_args!("error: unexpected argument `{a}`\n{USAGE}"));
                return ExitCode::from(2);
            }
        }
    }
    if let Some(dir) = rebuild {
        if scenario.is_some() || out.is_some() || replace {
            aura_runtime::telemetry::say(format_args!("error: --rebuild takes only a run directory\n{USAGE}"));
            return ExitCode::from(2);
        }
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
    let Some(scenario) = scenario else {
        aura_runtime::telemetry::say(format_args!("{USAGE}"));
        return ExitCode::from(2);
    };
    if let Ok(s) = aura_runtime::Scenario::load(&scenario) {
        aura_runtime::telemetry::set_log_cap((s.file.supervision.log_cap_mib * (1u64 << 20) as f64) as u64);
        if let Err(why) = aura_runtime::signals::shm_room(&s) {
            aura_runtime::telemetry::say(format_args!("error: {why}"));
            return ExitCode::from(4);
        }
    }
    let outcome = aura_runtime::supervisor::launch_with(&scenario, out.as_deref(), replace);
    let code = outcome.exit_code();
    if code == 0 {
        aura_runtime::telemetry::say(format_args!("aura: {}", outcome.describe()));
    } else {
        aura_runtime::telemetry::say(format_args!("error: {}", outcome.describe()));
    }
    ExitCode::from(code)
}
