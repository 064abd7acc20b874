//! hgb-core's integration tests, as one crate: a module per file of this folder, built and
//! linked once (`cargo test -p hgb-core --test integration MODULE::`).

mod common;

mod checkpoint_layout;
mod cleanup;
mod evaluation;
mod kept_nodes;
mod memory;
mod memory_options;
mod non_finite;
mod normalize;
mod observation_nodes;
mod sgm_bound;
mod waypoints;
