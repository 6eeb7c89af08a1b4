//! The optimiser process (started by aura-supervisor): see aura_runtime::optimiser.
use aura_bus::Module;
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_runtime::service::main_of(Module::Optimiser, aura_runtime::optimiser::run)
}
