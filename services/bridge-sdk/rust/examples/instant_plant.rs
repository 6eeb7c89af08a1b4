//! A plant that returns at once: what `aura bench bridge` times is then the Rust SDK's own
//! cost per round trip (docs/bridges.md, results/bridge_roundtrip/).
//!
//!     cargo build --release -p aura-bridge --example instant_plant
//!     target/release/aura bench bridge --label rust-sdk -- target/release/examples/instant_plant
use aura_bridge::{Plant, PlantError, Start};

#[derive(Debug, Default)]
struct Instant(Vec<f64>);

impl Plant for Instant {
    fn start(&mut self, run: &Start<'_>) -> Result<Vec<f64>, PlantError> {
        self.0 = run.scene.start.clone();
        Ok(self.0.clone())
    }

    fn step(&mut self, _control: &[f64], _dt: f64) -> Result<Vec<f64>, PlantError> {
        Ok(self.0.clone())
    }
}

fn main() -> std::process::ExitCode {
    aura_bridge::run(Instant::default())
}
