//! `hgb eval`: the trained agent of a run directory, networks frozen and acting without
//! noise, on the run's final graph or a given (say, hand-edited) one.
//!
//! Evaluation plans on the graph and never grows or rebuilds it (nothing is stored); cleanup
//! still removes an edge the agent fails to travel, as in training (SPEC §3), unless
//! `cleanup` is off, which keeps the graph fixed. Starts and goals come from generators
//! seeded with the seed alone, so two evaluations with the same seed and env face the same
//! episodes: the difference between two graphs is measured on the same starts and goals.

use std::fmt;
use std::path::PathBuf;

use hgb_core::agent::{Agent, AgentKind, EpisodeOptions, EpisodeRngs, Policy};
use hgb_core::env::GoalEnv;
use hgb_core::graph::Graph;
use hgb_core::graph_file::GraphFile;
use hgb_core::rng_for;
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;
use serde::Serialize;

use crate::backends::{BackendJob, run_on};
use crate::error::{Error, Result};
use crate::run::agent::Weights;
use crate::run::config::RunConfig;
use crate::run::dir::read_config;

/// What to evaluate.
#[derive(Debug, Clone, clap::Args)]
pub struct EvalOptions {
    /// The run directory (its config.toml, weights and graph.json).
    pub run_dir: PathBuf,
    /// The env variant or map file (.toml); the run's env by default.
    #[arg(long, value_name = "VARIANT")]
    pub env: Option<String>,
    /// A graph file to plan on, or a snapshot file (its graph: the graph after that episode)
    /// (the run's graph.json by default; none for an H-DDPG run).
    #[arg(long, value_name = "FILE")]
    pub graph: Option<PathBuf>,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the starts and goals (the run's seed by default): the same seed gives the
    /// same episodes for every graph.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Remove the edges the agent fails to travel (SPEC §3); `--no-cleanup` keeps the graph
    /// fixed (a waypoint missed for `max_tries` steps is then given up for the episode, and
    /// the agent heads for the goal).
    #[arg(long = "no-cleanup", action = clap::ArgAction::SetFalse)]
    pub cleanup: bool,
    /// The backend (the run's by default).
    #[arg(long)]
    pub backend: Option<String>,
    /// Write the graph as it is after the episodes (cleanup's removals gone) to this file.
    #[arg(long, value_name = "FILE")]
    pub graph_out: Option<PathBuf>,
}

/// What an evaluation measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    pub agent: String,
    pub env: String,
    pub backend: String,
    pub seed: u64,
    /// The graph file used, if any.
    pub graph: Option<PathBuf>,
    pub episodes: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// Mean episode length in steps.
    pub mean_steps: f64,
    pub cleanup: bool,
    pub graph_nodes: usize,
    pub graph_edges_before: usize,
    pub graph_edges_after: usize,
    /// Edges cleanup removed, over all episodes.
    pub removed_edges: usize,
}

impl fmt::Display for EvalReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} on {} ({} backend, seed {}): success rate {:.3} over {} episodes ({} successes, mean {:.1} steps)",
            self.agent,
            self.env,
            self.backend,
            self.seed,
            self.success_rate,
            self.episodes,
            self.successes,
            self.mean_steps
        )?;
        match &self.graph {
            Some(path) => write!(
                f,
                "; graph {}: {} nodes, {} edges, {}",
                path.display(),
                self.graph_nodes,
                self.graph_edges_before,
                if self.cleanup {
                    format!(
                        "cleanup removed {} ({} left)",
                        self.removed_edges, self.graph_edges_after
                    )
                } else {
                    "kept fixed (--no-cleanup)".to_string()
                }
            ),
            None => write!(f, "; no graph (H-DDPG)"),
        }
    }
}

/// Evaluates as `opts` says. Everything is read and checked (config, env, weights, graph)
/// before the first episode; nothing in the run directory is written.
pub fn eval(opts: &EvalOptions) -> Result<EvalReport> {
    if opts.episodes == 0 {
        return Err(Error::Config("--episodes must be >= 1".into()));
    }
    let config = read_config(&opts.run_dir)?;
    let env = PointEnv::new(config.run.env_config_or(opts.env.as_deref())?)?;
    let graph_path = match (&opts.graph, config.algorithm.agent) {
        (Some(path), _) => Some(path.clone()),
        (None, AgentKind::Hgb) => Some(opts.run_dir.join("graph.json")),
        (None, AgentKind::Hddpg) => None,
    };
    if let Some(out) = &opts.graph_out {
        match &graph_path {
            None => {
                return Err(Error::Config(
                    "--graph-out needs a graph: this is an H-DDPG run; pass --graph FILE".into(),
                ));
            }
            Some(input) if crate::commands::graph::same_file(out, input) => {
                return Err(Error::Edit(format!(
                    "--graph-out {} is the input graph; choose another name",
                    out.display()
                )));
            }
            Some(_) => {}
        }
    }
    let graph = graph_path
        .as_ref()
        .map(|path| crate::commands::graph::read(path).map(|loaded| (path.clone(), loaded)))
        .transpose()?;
    let kind = config.algorithm.distance.kind;
    if let Some((path, loaded)) = &graph
        && loaded.distance != kind
    {
        return Err(Error::Edit(format!(
            "{} was built with the {} distance, but the run plans with the {kind} distance \
             (distance.kind in its config.toml): their thresholds and weights are in other units",
            path.display(),
            loaded.distance
        )));
    }
    let graph = graph.map(|(path, loaded)| (path, loaded.graph));
    let backend = opts
        .backend
        .clone()
        .unwrap_or_else(|| config.run.backend.clone());
    let job = EvalJob {
        seed: opts.seed.unwrap_or(config.algorithm.experiment.seed),
        weights: Weights::read(&opts.run_dir)?,
        config: &config,
        env,
        graph,
        opts,
        backend: backend.clone(),
    };
    hgb_core::fpu::set_flush_denormals(config.run.flush_denormals);
    run_on(&backend, job)?
}

struct EvalJob<'a> {
    config: &'a RunConfig,
    env: PointEnv,
    graph: Option<(PathBuf, Graph)>,
    weights: Weights,
    seed: u64,
    backend: String,
    opts: &'a EvalOptions,
}

impl BackendJob for EvalJob<'_> {
    type Output = Result<EvalReport>;

    fn run<B: Backend>(self, backend: B) -> Result<EvalReport> {
        let EvalJob {
            config,
            mut env,
            graph,
            weights,
            seed,
            backend: backend_name,
            opts,
        } = self;
        let a = &config.algorithm;
        // A graph given to an H-DDPG run's networks plans for them just as for HGB-DDPG's.
        let memory = graph.as_ref().map(|_| (a.sgm, a.planner));
        let mut agent = weights.agent(backend, config, env.spec(), memory, seed)?;
        let graph_path = match graph {
            Some((path, graph)) => {
                agent.set_graph(graph).map_err(|source| Error::GraphFile {
                    path: path.clone(),
                    source,
                })?;
                Some(path)
            }
            None => None,
        };
        let count_edges = |agent: &Agent<B>| agent.memory().map_or(0, |m| m.graph().edge_count());
        let graph_nodes = agent.memory().map_or(0, |m| m.graph().node_count());
        let edges_before = count_edges(&agent);

        let options = EpisodeOptions {
            policy: Policy::Actor { noise: false },
            store: false,
            plan: true,
            grow_graph: false,
            cleanup: opts.cleanup,
        };
        // Streams of their own, apart from the training run's.
        let (mut env_rng, mut noise_rng, mut policy_rng) =
            (rng_for(seed, 10), rng_for(seed, 11), rng_for(seed, 12));
        let (mut successes, mut steps, mut removed) = (0, 0, 0);
        for _ in 0..opts.episodes {
            let out = agent.run_episode(
                &mut env,
                options,
                &mut EpisodeRngs {
                    env: &mut env_rng,
                    noise: &mut noise_rng,
                    policy: &mut policy_rng,
                },
            )?;
            successes += out.success as usize;
            steps += out.steps;
            removed += out.removed_edges;
        }
        if let (Some(out), Some(memory)) = (&opts.graph_out, agent.memory()) {
            let file = GraphFile::from_graph(memory.graph(), env.name(), agent.distance_kind());
            crate::run::dir::write_atomic(out, file.to_json().as_bytes())?;
        }
        Ok(EvalReport {
            agent: a.agent.name().to_string(),
            env: env.name().to_string(),
            backend: backend_name,
            seed,
            graph: graph_path,
            episodes: opts.episodes,
            successes,
            success_rate: successes as f64 / opts.episodes as f64,
            mean_steps: steps as f64 / opts.episodes as f64,
            cleanup: opts.cleanup,
            graph_nodes,
            graph_edges_before: edges_before,
            graph_edges_after: count_edges(&agent),
            removed_edges: removed,
        })
    }
}
