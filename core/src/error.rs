//! The errors of the core.

use crate::env::EnvError;
use crate::tensor::BackendError;

/// Everything the core can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A config value out of its range; `field` is its dotted path (`ddpg.gamma`).
    #[error("config field `{field}` = {value}: {allowed}")]
    Config {
        field: String,
        value: String,
        allowed: String,
    },
    /// A network, loss or env produced NaN or infinity.
    #[error("{what} is not finite ({value})")]
    NonFinite { what: String, value: f32 },
    /// A weights file that cannot be read or does not fit the network.
    #[error("weights: {0}")]
    Weights(String),
    /// A checkpoint that cannot be read or does not fit the run.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A graph file or graph edit that is invalid.
    #[error("graph: {0}")]
    Graph(String),
}

/// Shorthand for results of the core.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Refuses a config value: `check(ok, "ddpg.gamma", gamma, "must be in [0, 1]")`.
pub fn check(ok: bool, field: &str, value: impl std::fmt::Display, allowed: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::Config {
            field: field.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        })
    }
}
