//! The subcommands that read a run: one module each (`main.rs` parses their arguments).
//!
//! - [`graph`]: `hgb graph`: statistics and hand edits of graph files;
//! - [`eval`]: `hgb eval`: the trained agent, networks frozen, on a given graph;
//! - [`distance`]: `hgb distance`: a learned distance against the exact one, with
//!   [`distance_quality`] (Spearman's rank correlation over random pairs of points);
//! - [`diagnose`]: `hgb diagnose`: where a run's episodes fail, from its snapshots.

pub mod diagnose;
pub mod distance;
pub mod distance_quality;
pub mod eval;
pub mod graph;
