//! Watching and correcting a run: the live view of a training run (`hgb train --serve`), the
//! page server of `hgb serve`, and the self-contained page of `hgb view`.
//!
//! - [`state`]: what the live view shows and takes while a run trains (pushed updates,
//!   edits, pause);
//! - [`server`]: the HTTP server of both, guarded by a token;
//! - [`view`]: `hgb view`: one HTML page to browse snapshots and edit the graph.

pub mod server;
pub mod state;
pub mod view;
