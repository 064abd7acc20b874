//! hgb: graph-based planning over goal-conditioned deep RL, as a library and a command.
//!
//! - [`config`]: the resolved configuration of a run (algorithm + env + backend);
//! - [`backends`]: the backends compiled into this build, chosen by name;
//! - [`train`]: a whole run (collection, training) written to a run directory;
//! - [`run_dir`]: the files of a run, written atomically and read back;
//! - [`tensorboard`]: the run's TensorBoard event file, a scalar event per episode;
//! - [`snapshot`]: what an episode looked like every few episodes (graph, trajectory, plan);
//! - [`graph_cmd`]: `hgb graph`: statistics and hand edits of graph files;
//! - [`eval`]: `hgb eval`: the trained agent, networks frozen, on a given graph;
//! - [`render`]: `hgb render`: the four panels of the thesis's figure 23 as SVG or PNG;
//! - [`live`] and [`server`]: the live view of a training run (`hgb train --serve`) and the
//!   page server of `hgb serve`: pushed updates, edits and pause, guarded by a token;
//! - [`view`]: `hgb view`: one self-contained HTML page to browse snapshots and edit the graph;
//! - [`distance_quality`]: how well a distance orders random pairs of points against the
//!   exact geodesic (Spearman's rank correlation);
//! - [`distance_map`]: a heat map of a distance to one goal over the arena, PNG and SVG;
//! - [`env_picture`]: the env as `render` and `view` both draw it (walls, start and goal disks,
//!   their colours).
//!
//! The algorithms live in [`hgb_core`], the environments in [`hgb_envs`].

pub mod backends;
pub mod config;
pub mod diagnose;
pub mod distance_cmd;
pub mod distance_map;
pub mod distance_quality;
pub mod env_picture;
pub mod error;
pub mod eval;
pub mod graph_cmd;
pub mod live;
pub mod ood;
pub mod render;
pub mod run_agent;
pub mod run_dir;
pub mod server;
pub mod snapshot;
pub mod tensorboard;
pub mod train;
pub mod view;

pub use error::{Error, Result};

/// The README's Rust example, compiled and run by `cargo test --doc`.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The Rust examples of the guide's library page, compiled and run by `cargo test --doc`.
#[cfg(doctest)]
#[doc = include_str!("../docs/guide/library.md")]
pub struct GuideLibraryDoctests;
