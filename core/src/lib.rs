//! hgb-core: the backend-neutral core of hgb.
//!
//! Goal-conditioned DDPG (H-DDPG), Sparse Graphical Memory and a Dijkstra planner over it
//! (HGB-DDPG), written once over the small [`tensor::Backend`] trait. The core owns every
//! number that decides a run (initialisation, AdamW, soft updates, sampling, noise), so a seed
//! gives the same run on every backend. [`native`] is the always-built CPU backend.
//!
//! The data flow of one episode: env -> agent (plan on the graph, actor + noise) ->
//! replay / graph -> learner.

#![warn(missing_docs)]

pub mod agent;
pub mod ddpg;
pub mod distance;
pub mod edits;
pub mod env;
pub mod error;
pub mod experiment;
pub mod fpu;
pub mod graph;
pub mod graph_file;
pub mod memory;
pub mod native;
pub mod nn;
pub mod noise;
pub mod normalizer;
pub mod planner;
pub mod replay;
pub mod reservoir;
pub mod sgm;
pub mod sgm_bound;
mod simd;
pub mod tensor;
pub mod tensor_file;

pub use error::{Error, Result};

/// The one random number generator of hgb: seeded, portable across platforms and versions of
/// `rand`, and serialisable.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator for one purpose (`stream`) of a run seeded with `seed`: independent streams
/// keep, say, the env's draws unchanged when the agent draws more noise.
pub fn rng_for(seed: u64, stream: u64) -> Rng {
    use rand::SeedableRng;
    let mut rng = Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
