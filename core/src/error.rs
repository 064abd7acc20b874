//! The errors of the core.

use crate::env::EnvError;
use crate::tensor::BackendError;

/// Everything the core can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A tensor operation the backend could not carry out.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// Something the env refused or failed at.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A config value out of its range; `field` is its dotted path (`ddpg.gamma`).
    #[error("config field `{field}` = {value}: {allowed}")]
    Config {
        /// The field's dotted path.
        field: String,
        /// The value refused, as written.
        value: String,
        /// What the field allows (`must be in [0, 1]`).
        allowed: String,
    },
    /// A network, loss or env produced NaN or infinity.
    #[error("{what} is not finite ({value})")]
    NonFinite {
        /// The quantity (`the actor's action`, the env's step).
        what: String,
        /// Its value: NaN or an infinity.
        value: f32,
    },
    /// A weights file that does not fit the network (a tensor missing, of another shape or
    /// dtype, non-finite) or whose checksum does not match.
    #[error("weights: {0}")]
    Weights(String),
    /// Bytes the safetensors format refuses, or tensors it cannot write.
    #[error("weights: {what}")]
    Safetensors {
        /// What was being read or written.
        what: &'static str,
        /// The format's error.
        #[source]
        source: safetensors::SafeTensorError,
    },
    /// A transition that does not fit the replay buffer (its vectors of other lengths than
    /// the buffer's).
    #[error("replay buffer: {0}")]
    Replay(String),
    /// A checkpoint that does not fit the run.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A checkpoint whose tensors or state cannot be read or restored; `source` says why.
    #[error("checkpoint: {what}")]
    CheckpointPart {
        /// The part of the checkpoint.
        what: &'static str,
        /// The error met reading it.
        #[source]
        source: Box<Error>,
    },
    /// JSON that cannot be written or read (a checkpoint's run state).
    #[error("{what}")]
    Json {
        /// What was being written or read.
        what: &'static str,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// A distance that answered something unusable: another number of distances than pairs
    /// asked, NaN or a negative one, or an error of its own (a Python distance's exception).
    #[error("distance: {0}")]
    Distance(String),
    /// A graph file or graph edit that is invalid.
    #[error("graph: {0}")]
    Graph(String),
    /// Text that is not a graph file's JSON; `hint` explains a common cause (NaN or infinity,
    /// which JSON cannot hold), and `source` says where the parser stopped.
    #[error("graph: not a valid graph file{hint}")]
    GraphJson {
        /// A likely cause in parentheses, after a space (NaN or infinity in the text), or empty.
        hint: String,
        /// Where and why the parser stopped.
        #[source]
        source: serde_json::Error,
    },
}

impl Error {
    /// Wraps `source`, an error met reading part `what` of a checkpoint.
    pub fn in_checkpoint(what: &'static str) -> impl FnOnce(Error) -> Error {
        move |source| Error::CheckpointPart {
            what,
            source: Box::new(source),
        }
    }

    /// Wraps a JSON error met doing `what`.
    pub fn json(what: &'static str) -> impl FnOnce(serde_json::Error) -> Error {
        move |source| Error::Json { what, source }
    }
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
