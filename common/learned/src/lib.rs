//! Learned dynamics: the pushing model's multilayer perceptron (paper: 3→32→64→64→32→32→3,
//! LeakyReLU 0.01), with batched forward and backward passes over nalgebra matrices (one
//! column per sample), so that the optimiser gets ∂output/∂input for thousands of samples
//! at once; its training with Adam on a CSV of pushes; and its weight file.
//!
//! Why by hand and not candle or burn: the network is 9 635 parameters, and the measured
//! batched pass over nalgebra matrices is faster than either framework's here, at no extra
//! build time (`../shared` notes: 18 ms against 16–175 ms for 512 × 20 gradient steps).

pub mod dataset;
pub mod mlp;
pub mod train;

pub use dataset::{Dataset, Push};
pub use mlp::{Mlp, MlpError, Normaliser};
pub use train::{train, TrainReport, TrainSettings};
