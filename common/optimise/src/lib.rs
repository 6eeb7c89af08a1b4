//! The local optimisation module of AURA (paper Alg. 3).
//!
//! While a control executes, [`RecoveryOptimiser::optimise`] samples `b` states around the
//! state the plant is predicted to reach (row 0 is the prediction itself), pairs every sample
//! with every child of the next planned node, and runs Adam on each pair's control so that
//! Γ(sample, u) lands on the child. Once the plant's state is observed,
//! [`choose_control`] forward-propagates the optimised controls for the chosen child from
//! that state and keeps the one that lands closest, or the planner's own edge control.
//!
//! Everything is generic over [`aura_model::System`] and a [`TerminalLoss`]: the gradient
//! of a row is Jᵤᵀ·∂L/∂x_end with Jᵤ from [`aura_model::System::jacobian_u`], so any model
//! that provides ∂Γ/∂u (analytic or learned) plugs in unchanged.
//!
//! Inputs and outputs are plain data ([`Child`], [`Candidates`]: vectors of states,
//! controls and errors) so that an optimiser process and a synchroniser process can
//! exchange them as messages.

mod adam;
mod batch;
mod choose;
mod error;
mod loss;
mod sampling;
mod settings;
mod system_loss;

pub use batch::{Candidates, Child, RecoveryOptimiser, Until};
pub use choose::{choose_control, edge_valid, Choice, ChoiceSource};
pub use error::OptimiseError;
pub use loss::{CarLoss, SquaredEuclidean, TerminalLoss};
pub use settings::{AdamSettings, OptimiserSettings};
pub use system_loss::SystemLoss;
