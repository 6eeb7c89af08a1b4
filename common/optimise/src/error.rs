//! Why an optimiser cannot be built or a request cannot be served.

/// A bad setting or a bad input, with the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptimiseError {
    #[error("samples (b) must be at least 1 (row 0 is the predicted state itself), got 0")]
    NoSamples,
    #[error("sigma has {got} components but the state has {expected}")]
    SigmaDimension { expected: usize, got: usize },
    #[error("sigma[{index}] = {value}: a sampling standard deviation must be finite and >= 0")]
    BadSigma { index: usize, value: f64 },
    #[error("learning rate = {0}: it must be finite and > 0")]
    BadLearningRate(f64),
    #[error("{name} = {value}: Adam's decay rates must lie in [0, 1)")]
    BadBeta { name: &'static str, value: f64 },
    #[error("epsilon = {0}: Adam's epsilon must be finite and > 0")]
    BadEpsilon(f64),
    #[error("control duration = {0} s: it must be finite and > 0")]
    BadDuration(f64),
    #[error("no children: at least one (child state, edge control) pair is needed")]
    NoChildren,
    #[error("{what} has a non-finite component {index} = {value}")]
    NonFinite { what: String, index: usize, value: f64 },
    #[error("child index {index} is out of range: there are {children} children")]
    ChildOutOfRange { index: usize, children: usize },
}

/// Refuses a vector with a NaN or infinite component, naming it.
pub(crate) fn check_finite(what: impl FnOnce() -> String, v: &[f64]) -> Result<(), OptimiseError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(index) => Err(OptimiseError::NonFinite { what: what(), index, value: v[index] }),
    }
}
