//! The synchroniser process (started by aura-supervisor): see aura_runtime::synchroniser.
use aura_bus::Module;
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_runtime::service::main_of(Module::Synchroniser, aura_runtime::synchroniser::run)
}
