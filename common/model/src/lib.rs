//! The problem side of AURA: what a robot is (its nominal one-interval transition Γ and
//! its Jacobians, control bounds, state metric), where it moves (a scene: workspace,
//! obstacles, start, goal) and how a motion is checked for validity.
//!
//! Planners, the recovery optimiser and the runtime services are generic over
//! [`System`], so a new robot is one new file implementing that trait and
//! [`scene::SceneModel`], and one line in [`registry`].

pub mod angle;
pub mod car;
pub mod collision;
pub mod double_integrator;
pub mod number;
pub mod open;
pub mod planar;
pub mod pushing;
pub mod registry;
pub mod rng;
pub mod scene;
pub mod system;

pub use car::KinematicCar;
pub use collision::{CollisionWorld, Obstacle};
pub use double_integrator::DoubleIntegrator;
pub use pushing::Pushing;
pub use registry::{SpecVisitor, SystemInfo, SystemSpec, SYSTEMS};
pub use scene::{Scene, SceneError, SstParams, SystemVisitor};
pub use system::{Control, Jacobian, State, System};
