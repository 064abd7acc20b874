//! The CLI's and the library's integration tests, as one crate: a module per file of this
//! folder, built and linked once (`cargo test --release --test integration MODULE::`).

mod common;

mod bad_input;
mod broken_pipe;
mod cli;
mod cross_backend;
mod determinism;
mod graph_edit;
mod graph_edits_run;
mod learned_distance_cli;
mod learning;
mod live_browser;
mod live_server;
mod ood;
mod presets;
mod readme;
mod resume;
mod resume_learned;
mod saved_memory;
mod train_edits;
mod viewer_browser;
