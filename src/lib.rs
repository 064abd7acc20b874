//! hgb: graph-based planning over goal-conditioned deep RL, as a library and a command.
//!
//! The folders follow the data: a run is configured, trained and written ([`run`]); the
//! subcommands read what it wrote ([`commands`]); it is drawn ([`picture`]) and watched or
//! corrected while it trains ([`live`]). Beside them:
//!
//! - [`backends`]: the backends compiled into this build, chosen by name;
//! - [`error`]: the library's error type.
//!
//! The algorithms live in [`hgb_core`], the environments in [`hgb_envs`]; `main.rs` is the
//! command line over this library.

pub mod backends;
pub mod commands;
pub mod error;
pub mod live;
pub mod picture;
pub mod run;

pub use error::{Error, Result};

/// The README's Rust example, compiled and run by `cargo test --doc`.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The Rust examples of the guide's library page, compiled and run by `cargo test --doc`.
#[cfg(doctest)]
#[doc = include_str!("../docs/guide/library.md")]
pub struct GuideLibraryDoctests;
