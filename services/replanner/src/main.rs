//! The replanner process (started by aura-supervisor): see aura_runtime::replanner.
use aura_bus::Module;
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_runtime::service::main_of(Module::Replanner, aura_runtime::replanner::run)
}
