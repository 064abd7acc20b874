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

use std::path::Path;
use std::sync::Arc;

use hgb_core::agent::AgentKind;

use crate::error::Result;
use crate::run::config::RunConfig;
use server::{Listen, Server};
use state::Live;

/// Starts the live view of a run of `config` into `out` on `listen`, before it trains: the
/// page over the run's env (a PointEnv's walls, a Gymnasium maze's, a goal space) and the
/// state the training publishes to ([`crate::run::train::TrainOptions::live`]). Call
/// [`Live::end`] when the run is over; the page is served until the [`Server`] is dropped.
pub fn start(listen: &Listen, config: &RunConfig, out: &Path) -> Result<(Server, Arc<Live>)> {
    listen.check()?;
    config.validate()?;
    let live = Live::new(
        config.algorithm.experiment.episodes,
        crate::run::dir::spec_of(config)?.node_dim(),
        config.algorithm.agent == AgentKind::Hgb,
    );
    let server = server::live(
        listen,
        out,
        crate::run::dir::picture_of(config)?,
        live.clone(),
    )?;
    Ok((server, live))
}
