//! `aura-supervisor SCENARIO.toml [--out DIR]`: runs a scenario as a group of processes and
//! exits with a code that says how it ended (0 goal reached, 2 bad scenario, 3 goal not
//! reached, 4 a service failed, 5 bridge fault, 130 interrupted, 1 internal error).
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_runtime::telemetry::init();
    let mut args = std::env::args().skip(1);
    let (mut scenario, mut out) = (None, None);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = args.next().map(PathBuf::from),
            "-h" | "--help" => {
                println!("usage: aura-supervisor SCENARIO.toml [--out DIR]");
                return ExitCode::SUCCESS;
            }
            _ if scenario.is_none() => scenario = Some(PathBuf::from(a)),
            _ => {
                eprintln!("error: unexpected argument `{a}`");
                return ExitCode::from(2);
            }
        }
    }
    let Some(scenario) = scenario else {
        eprintln!("usage: aura-supervisor SCENARIO.toml [--out DIR]");
        return ExitCode::from(2);
    };
    let outcome = aura_runtime::supervisor::launch(&scenario, out.as_deref());
    let code = outcome.exit_code();
    if code == 0 {
        eprintln!("aura: {}", outcome.describe());
    } else {
        eprintln!("error: {}", outcome.describe());
    }
    ExitCode::from(code)
}
