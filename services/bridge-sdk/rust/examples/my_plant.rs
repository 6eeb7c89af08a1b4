//! A user's own plant behind AURA (docs/bridges.md): a kinematic car integrated with 100
//! Euler steps per interval, its own code, not the built-in model.
//!
//!     cargo build -p aura-bridge --example my_plant
//!     aura bridge check -- target/debug/examples/my_plant
//!     # scenario: bridge = ["/abs/path/target/debug/examples/my_plant"]
use aura_bridge::{Plant, PlantError, Start};
use aura_model::SystemSpec;

#[derive(Debug, Default)]
struct Car {
    wheelbase: f64,
    x: [f64; 3],
}

impl Plant for Car {
    fn start(&mut self, run: &Start<'_>) -> Result<Vec<f64>, PlantError> {
        let SystemSpec::KinematicCar(car) = &run.scene.system else {
            return Err("this plant is a kinematic car".into());
        };
        self.wheelbase = car.wheelbase;
        self.x.copy_from_slice(&run.scene.start);
        Ok(self.x.to_vec())
    }

    fn step(&mut self, control: &[f64], dt: f64) -> Result<Vec<f64>, PlantError> {
        let (v, delta, h) = (control[0], control[1], dt / 100.0);
        let [x, y, th] = &mut self.x;
        for _ in 0..100 {
            (*x, *y, *th) = (*x + v * th.cos() * h, *y + v * th.sin() * h, *th + v * delta.tan() / self.wheelbase * h);
        }
        *th = th.sin().atan2(th.cos());
        Ok(self.x.to_vec())
    }
}

fn main() -> std::process::ExitCode {
    aura_bridge::run(Car::default())
}
