//! The optimiser's settings: plain, serialisable data so that they can live in a config file.
use crate::error::OptimiseError;
use aura_model::State;
use serde::{Deserialize, Serialize};

/// Adam's hyper-parameters (the reference uses PyTorch's defaults with lr = 0.05).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamSettings {
    pub learning_rate: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub epsilon: f64,
}

impl Default for AdamSettings {
    fn default() -> Self {
        AdamSettings { learning_rate: 0.05, beta1: 0.9, beta2: 0.999, epsilon: 1e-8 }
    }
}

/// What one optimisation does: how many samples, how far they spread, how many steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimiserSettings {
    /// b: states sampled around the prediction; row 0 is the prediction itself.
    pub samples: usize,
    /// Standard deviation of the sampling, one per state component (zero is allowed).
    pub sigma: Vec<f64>,
    /// Adam steps per row; a deadline passed to the call may stop earlier.
    pub iterations: usize,
    pub adam: AdamSettings,
    /// Δt: how long every control is held (s).
    pub control_duration: f64,
}

impl OptimiserSettings {
    /// The paper's tracking settings (b = 5000, 25 Adam steps, lr 0.05) with σ given.
    pub fn paper(sigma: Vec<f64>, control_duration: f64) -> Self {
        OptimiserSettings { samples: 5000, sigma, iterations: 25, adam: AdamSettings::default(), control_duration }
    }

    /// Checks every setting; returns σ as a state vector.
    pub(crate) fn validate<const NX: usize>(&self) -> Result<State<NX>, OptimiseError> {
        if self.samples == 0 {
            return Err(OptimiseError::NoSamples);
        }
        if self.sigma.len() != NX {
            return Err(OptimiseError::SigmaDimension { expected: NX, got: self.sigma.len() });
        }
        if let Some(index) = self.sigma.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(OptimiseError::BadSigma { index, value: self.sigma[index] });
        }
        let a = &self.adam;
        if !(a.learning_rate.is_finite() && a.learning_rate > 0.0) {
            return Err(OptimiseError::BadLearningRate(a.learning_rate));
        }
        for (name, value) in [("beta1", a.beta1), ("beta2", a.beta2)] {
            if !(0.0..1.0).contains(&value) {
                return Err(OptimiseError::BadBeta { name, value });
            }
        }
        if !(a.epsilon.is_finite() && a.epsilon > 0.0) {
            return Err(OptimiseError::BadEpsilon(a.epsilon));
        }
        if !(self.control_duration.is_finite() && self.control_duration > 0.0) {
            return Err(OptimiseError::BadDuration(self.control_duration));
        }
        Ok(State::<NX>::from_column_slice(&self.sigma))
    }
}
