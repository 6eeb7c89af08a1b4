//! AURA bridge SDK: put your own simulator or robot behind an AURA group.
//!
//! Implement [`Plant`] — [`Plant::start`] and [`Plant::step`], optionally the hold hooks —
//! and hand it to [`run`] from `main`. `run` reads the supervisor's arguments and
//! environment, joins the group, sends heartbeats, checks and answers each actuation (at
//! once in lockstep, at its due time in realtime), handles hold, safe hold and the stop
//! order, ends when the supervisor is gone, and returns the process's exit code. The
//! built-in simulated bridge (`aura-sim-bridge`) is this crate around
//! [`aura_runtime::bridge::BuiltinPlant`]; `examples/my_plant.rs` is a user's plant.
//!
//! ```no_run
//! use aura_bridge::{Plant, PlantError, Start};
//!
//! struct Still(Vec<f64>);
//!
//! impl Plant for Still {
//!     fn start(&mut self, run: &Start<'_>) -> Result<Vec<f64>, PlantError> {
//!         self.0 = run.scene.start.clone();
//!         Ok(self.0.clone())
//!     }
//!     fn step(&mut self, _control: &[f64], _dt: f64) -> Result<Vec<f64>, PlantError> {
//!         Ok(self.0.clone())
//!     }
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     aura_bridge::run(Still(Vec::new()))
//! }
//! ```
pub use aura_model::Scene;
pub use aura_runtime::bridge::{Plant, PlantError, Start};
pub use aura_runtime::Scenario;

/// Runs `plant` as the group's bridge until the supervisor's stop, SIGTERM/SIGINT or the
/// supervisor's death: exit code 0 then; 1 with the reason on stderr (which the supervisor
/// keeps in `RUN_DIR/logs/bridge.log`) on a protocol or plant error.
pub fn run<P: Plant>(plant: P) -> std::process::ExitCode {
    aura_runtime::service::main_of(aura_bus::Module::Bridge, move |ctx| aura_runtime::bridge::serve(ctx, plant))
}
