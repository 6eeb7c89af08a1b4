//! The built-in sim bridge process (started by aura-supervisor): the bridge SDK around the
//! built-in plant (aura_runtime::bridge::BuiltinPlant: the nominal model plus seeded noise).
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_bridge::run(aura_runtime::bridge::BuiltinPlant::default())
}
