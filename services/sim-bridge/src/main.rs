//! The built-in sim bridge process (started by aura-supervisor): see aura_runtime::bridge.
use aura_bus::Module;
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_runtime::service::main_of(Module::Bridge, aura_runtime::bridge::run)
}
