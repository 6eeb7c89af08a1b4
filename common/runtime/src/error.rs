//! Why a runtime process stops with an error.
use crate::scenario::ScenarioError;
use aura_bus::{BusError, GroupError};

#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Group(#[from] GroupError),
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
    #[error("{0}")]
    Other(String),
}

pub type Result<T> = std::result::Result<T, RuntimeError>;

pub(crate) fn other(msg: impl Into<String>) -> RuntimeError {
    RuntimeError::Other(msg.into())
}
