//! Anytime asymptotically optimal kinodynamic planners over [`aura_model::System`]:
//! SST (Li, Littlefield & Bekris), AO-RRT and AO-EST (Hauser & Zhou's AO-X meta-algorithm),
//! each one implementation of [`AnytimePlanner`], all on a re-rootable [`Tree`].
//!
//! One *iteration* is one sampled control propagated from a selected node, whether or not
//! the new edge is accepted.

pub mod ao_est;
pub mod ao_rrt;
pub mod ao_x;
pub mod cells;
mod core;
mod crew;
pub mod grid;
mod occupancy;
pub mod picture;
pub mod planner;
pub mod probe;
pub mod problem;
pub mod profile;
mod prune;
pub mod record;
mod search;
pub mod sst;
mod state_index;
pub mod tree;

#[cfg(test)]
mod conformance;

pub use planner::{
    build, AnytimePlanner, Budget, Improvement, PlannerKind, PlannerSettings, Progress, RerootError, Solution,
};
pub use problem::Problem;
pub use tree::{Node, NodeId, NodeKey, Tree};
