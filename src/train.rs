//! `hgb train`: a collection phase, then a training run, written to a run directory.

use std::path::PathBuf;
use std::time::Instant;

use hgb_core::env::GoalEnv;
use hgb_core::experiment::{CollectStats, Phase, Runner};
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::backends::{BackendJob, run_on};
use crate::config::RunConfig;
use crate::error::Result;
use crate::run_dir::RunDir;

/// Where a training run writes, and how it reports progress.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The run directory.
    pub out: PathBuf,
    /// Overwrite a non-empty run directory.
    pub force: bool,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
}

/// `summary.json`: what a run achieved and how long it took.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub agent: String,
    pub env: String,
    pub backend: String,
    pub seed: u64,
    pub episodes: usize,
    /// Successes over all training episodes.
    pub success_rate: f64,
    /// Successes over the last 50 training episodes (all of them if fewer).
    pub success_rate_last_50: f64,
    pub collect_episodes: usize,
    pub collect_steps: usize,
    pub collect_successes: usize,
    pub collect_seconds: f64,
    pub train_seconds: f64,
    pub wall_seconds: f64,
    /// DDPG updates run in training.
    pub updates: usize,
}

/// Validates `config`, then runs it and writes every file of the run into `opts.out`.
/// Nothing is written when the config, env or backend is refused.
pub fn train(config: &RunConfig, opts: &TrainOptions) -> Result<Summary> {
    config.validate()?;
    let env = PointEnv::new(config.run.env_config()?)?;
    let dir = RunDir::create(&opts.out, opts.force)?;
    dir.write("config.toml", config.to_toml()?.as_bytes())?;
    hgb_core::fpu::set_flush_denormals(config.run.flush_denormals);
    run_on(
        &config.run.backend,
        TrainJob {
            config,
            opts,
            env,
            dir,
        },
    )?
}

struct TrainJob<'a> {
    config: &'a RunConfig,
    opts: &'a TrainOptions,
    env: PointEnv,
    dir: RunDir,
}

fn progress_bar(opts: &TrainOptions, len: u64, what: &str) -> ProgressBar {
    if !opts.progress {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template(&format!(
        "{what} [{{bar:30}}] {{pos}}/{{len}} {{msg}} ({{elapsed}}, eta {{eta}})"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    bar
}

impl BackendJob for TrainJob<'_> {
    type Output = Result<Summary>;

    fn run<B: Backend>(self, backend: B) -> Result<Summary> {
        let TrainJob {
            config,
            opts,
            mut env,
            mut dir,
        } = self;
        let started = Instant::now();
        let a = &config.algorithm;
        let mut runner = Runner::new(backend, a.clone(), env.spec())?;

        tracing::info!(episodes = a.experiment.collect_episodes, "collection phase");
        let bar = progress_bar(opts, 1, "collecting");
        bar.set_message(format!(
            "{} episodes of the collection variant",
            a.experiment.collect_episodes
        ));
        let mut collect_env = PointEnv::collection();
        let collected: CollectStats = runner.collect(&mut collect_env)?;
        bar.finish_and_clear();
        let collect_seconds = started.elapsed().as_secs_f64();

        let bar = progress_bar(opts, a.experiment.episodes as u64, "training");
        let mut successes = Vec::with_capacity(a.experiment.episodes);
        for _ in 0..a.experiment.episodes {
            let (record, _) = runner.episode(&mut env, Phase::Train)?;
            dir.append_episode(&record)?;
            successes.push(record.success);
            bar.inc(1);
            bar.set_message(format!("success {:.2}", rate(&successes)));
        }
        bar.finish_and_clear();

        let updates = runner.updates();
        let agent = runner.agent();
        let b = agent.ddpg().backend();
        dir.write(
            "actor.safetensors",
            &agent.ddpg().actor().to_safetensors(b, "actor")?,
        )?;
        dir.write(
            "critic.safetensors",
            &agent.ddpg().critic().to_safetensors(b, "critic")?,
        )?;
        let graph = agent
            .memory()
            .map(|m| m.sgm.graph().clone())
            .unwrap_or_default();
        dir.write_json("graph.json", &graph.to_file(config.run.env_name(), "true"))?;
        let last = &successes[successes.len().saturating_sub(50)..];
        let wall_seconds = started.elapsed().as_secs_f64();
        let summary = Summary {
            agent: a.agent.name().into(),
            env: config.run.env_name().into(),
            backend: config.run.backend.clone(),
            seed: a.experiment.seed,
            episodes: successes.len(),
            success_rate: rate(&successes),
            success_rate_last_50: rate(last),
            collect_episodes: collected.episodes,
            collect_steps: collected.steps,
            collect_successes: collected.successes,
            collect_seconds,
            train_seconds: wall_seconds - collect_seconds,
            wall_seconds,
            updates,
        };
        dir.write_json("summary.json", &summary)?;
        tracing::info!(dir = %dir.path().display(), success_rate = summary.success_rate, "run finished");
        Ok(summary)
    }
}

fn rate(successes: &[u8]) -> f64 {
    if successes.is_empty() {
        return 0.0;
    }
    successes.iter().map(|&s| s as f64).sum::<f64>() / successes.len() as f64
}

/// The default run directory for a config: `runs/{agent}-{env}-seed{seed}`.
pub fn default_out(config: &RunConfig) -> PathBuf {
    PathBuf::from("runs").join(format!(
        "{}-{}-seed{}",
        config.algorithm.agent.name(),
        config.run.env_name(),
        config.algorithm.experiment.seed
    ))
}
