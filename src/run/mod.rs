//! A run: its configuration, the training that writes it, and its files.
//!
//! - [`config`]: the resolved configuration of a run (algorithm + env + backend);
//! - [`train`]: a whole run (collection, training) written to a run directory;
//! - [`ood`]: a finished run continued on another env (the out-of-distribution protocol);
//! - [`dir`]: the files of a run, written atomically and read back;
//! - [`tensorboard`]: the run's TensorBoard event file, a scalar event per episode;
//! - [`agent`]: the trained agent of a run directory, rebuilt from its config and weights.

pub mod agent;
pub mod config;
pub mod dir;
pub mod ood;
pub mod tensorboard;
pub mod train;
