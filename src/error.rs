//! The errors of the `hgb` application.

use std::path::PathBuf;

/// What a command can refuse or fail at.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Core(#[from] hgb_core::Error),
    /// An env config the env refuses; its message names what was wrong.
    #[error(transparent)]
    Env(#[from] hgb_envs::ConfigError),
    #[error("unknown backend `{name}`; compiled in: {compiled}")]
    UnknownBackend { name: String, compiled: String },
    #[error("backend `{name}` is not compiled in; rebuild with `--features {feature}`")]
    BackendNotCompiled { name: String, feature: String },
    /// A config that hgb refuses (an override that is not `key=value`, a value out of range).
    #[error("config: {0}")]
    Config(String),
    /// A config file or override that is not TOML, or does not fit the config's fields (an
    /// unknown key, a value of the wrong type); `source` names the key.
    #[error("config: {what}")]
    ConfigToml {
        what: String,
        #[source]
        source: toml::de::Error,
    },
    /// A config that cannot be written as TOML.
    #[error("config: writing it as TOML")]
    ConfigWrite(#[source] toml::ser::Error),
    /// A file's content that cannot be serialised as JSON.
    #[error("writing {what} as JSON")]
    JsonWrite {
        what: String,
        #[source]
        source: serde_json::Error,
    },
    /// The process or a thread could not be readied for the backends' thread pools.
    #[error("thread pools")]
    Threads(#[source] Box<dyn std::error::Error + Send + Sync>),
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("output directory {} already exists and is not empty; choose another --out, pass --force, or --resume it", .0.display())]
    OutputExists(PathBuf),
    /// A graph file that cannot be read or is invalid; `source` names the problem.
    #[error("{}", path.display())]
    GraphFile {
        path: PathBuf,
        #[source]
        source: hgb_core::Error,
    },
    /// A graph edit that cannot be made (an edge that is not there, an output that would
    /// overwrite the input, ...).
    #[error("graph edit: {0}")]
    Edit(String),
    /// An edits file (`edits.jsonl`) that cannot be read or is invalid; `source` says why.
    #[error("edits {}", path.display())]
    EditsFile {
        path: PathBuf,
        #[source]
        source: hgb_core::Error,
    },
    /// A TensorBoard event file that cannot be read back; `reason` says where it is damaged.
    #[error("event file {}: {reason}", path.display())]
    EventFile { path: PathBuf, reason: String },
    /// A snapshot file that cannot be read or does not fit its graph.
    #[error("snapshot {}: {reason}", path.display())]
    Snapshot {
        path: PathBuf,
        reason: String,
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    /// A run directory that lacks what a command needs, or does not fit it.
    #[error("run {}: {reason}", path.display())]
    Run { path: PathBuf, reason: String },
    /// A run directory whose checkpoint cannot be continued from; `source` says why.
    #[error("run {}: its checkpoint", path.display())]
    RunCheckpoint {
        path: PathBuf,
        #[source]
        source: hgb_core::Error,
    },
    /// An address the page server may not or cannot listen on.
    #[error("serving on {addr}: {reason}")]
    Serve {
        addr: String,
        reason: String,
        #[source]
        source: Option<std::io::Error>,
    },
    /// Drawing a picture failed.
    #[error("render: {0}")]
    Render(String),
    /// Options that do not go together, or one missing (for library callers: the command
    /// line's parser refuses them first).
    #[error("{0}")]
    Usage(String),
    /// Training failed part way; what was written before stays as it was, and `source` says
    /// what failed.
    #[error("training stopped in episode {episode} (the last good checkpoint is {}; continue with `hgb train --resume {}`)", checkpoint.display(), checkpoint.parent().unwrap_or(checkpoint).display())]
    Stopped {
        episode: usize,
        #[source]
        source: Box<Error>,
        checkpoint: PathBuf,
    },
}

impl Error {
    /// A JSON serialisation error writing `what`.
    pub fn json_write(what: impl Into<String>) -> impl FnOnce(serde_json::Error) -> Error {
        let what = what.into();
        move |source| Error::JsonWrite { what, source }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Error {
        let path = path.into();
        move |source| Error::Io { path, source }
    }
}

/// Shorthand for results of the application.
pub type Result<T, E = Error> = std::result::Result<T, E>;
