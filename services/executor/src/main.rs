//! The executor process (started by aura-supervisor): see aura_runtime::executor.
use aura_bus::Module;
use std::process::ExitCode;

fn main() -> ExitCode {
    aura_runtime::service::main_of(Module::Executor, aura_runtime::executor::run)
}
