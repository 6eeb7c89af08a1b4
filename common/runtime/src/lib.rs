//! The AURA runtime as a library. Each service binary is a thin `main` over one of the
//! module bodies here, and every decision is a plain function a test can drive without a
//! bus (dora style): [`decide`], [`plans`], [`bridge::SimPlant`], [`executor::check_state`].
//!
//! - [`scenario`]: the scenario file (TOML) and its checks;
//! - [`bridge`], [`executor`], [`replanner`], [`optimiser`], [`synchroniser`]: the module
//!   processes' bodies;
//! - [`supervisor`]: starts, watches, restarts, stops and records a running group;
//! - [`service`]: what every module shares (arguments, heartbeats, reports, waiting);
//! - [`node`]: the one event loop every module runs, long work that keeps the heartbeats
//!   going, and the admission of every received message;
//! - [`inprocess`]: the same modules composed in one process (lockstep, no bus), with the
//!   multi-process system's trajectory for the same seeds.

pub mod approach;
pub mod bridge;
pub mod convert;
pub mod decide;
pub mod error;
pub mod executor;
pub mod heap;
pub mod inprocess;
pub mod mppi;
pub mod node;
pub mod optimiser;
pub mod plans;
pub mod records;
pub mod replanner;
pub mod scenario;
pub mod service;
pub mod signals;
pub mod supervisor;
pub mod synchroniser;
pub mod telemetry;

pub use error::{Result, RuntimeError};
pub use scenario::{ClockMode, Scenario, ScenarioError};
