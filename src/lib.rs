//! hgb: graph-based planning over goal-conditioned deep RL, as a library and a command.
//!
//! - [`config`]: the resolved configuration of a run (algorithm + env + backend);
//! - [`backends`]: the backends compiled into this build, chosen by name;
//! - [`train`]: a whole run (collection, training) written to a run directory;
//! - [`run_dir`]: the files of a run, written atomically.
//!
//! The algorithms live in [`hgb_core`], the environments in [`hgb_envs`].

pub mod backends;
pub mod config;
pub mod error;
pub mod run_dir;
pub mod train;

pub use error::{Error, Result};
