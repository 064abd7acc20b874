//! `hgb train`: a collection phase, then a training run, written to a run directory;
//! checkpointed every few episodes, resumable, and stoppable by a signal.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use hgb_core::agent::AgentKind;
use hgb_core::edits::Edit;
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{EpisodeRecord, Phase, Runner};
use hgb_core::graph_file::GraphFile;
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::backends::{BackendJob, run_on};
use crate::error::{Error, Result};
use crate::live::state::Live;
use crate::picture::snapshot::{self, Snapshot};
use crate::run::config::RunConfig;
use crate::run::dir::{EDITS, EVALS, RunDir, read_config};

/// The checkpoint's file name in a run directory.
pub const CHECKPOINT: &str = "checkpoint.safetensors";

/// Where a training run writes, and how it reports progress and learns to stop.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// The run directory.
    pub out: PathBuf,
    /// Overwrite a non-empty run directory.
    pub force: bool,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// Set to a signal number (by the binary's signal handler) to stop after the current
    /// episode, with a checkpoint.
    pub stop: Option<Arc<AtomicUsize>>,
    /// Hand edits to apply, each before its episode (`--edits`; a fresh run only).
    pub edits: Vec<Edit>,
    /// The live view's shared state (`--serve`): each episode is published to it, and its
    /// queued edits and pause are taken at each episode boundary.
    pub live: Option<Arc<Live>>,
}

/// How long a paused run waits for the page before it looks at its stop flag again.
const PAUSE_PATIENCE: Duration = Duration::from_millis(200);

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
    /// Seconds from the start of the run to the end of its last episode.
    pub wall_seconds: f64,
    /// DDPG updates run in training.
    pub updates: usize,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Every episode ran; every file is written.
    Finished(Summary),
    /// A signal stopped the run after `episodes` episodes; the checkpoint and the files so
    /// far are written, and `hgb train --resume` continues it.
    Interrupted { signal: usize, episodes: usize },
}

/// Validates `config`, then runs it and writes every file of the run into `opts.out`.
/// Nothing is written when the config, env or backend is refused.
pub fn train(config: &RunConfig, opts: &TrainOptions) -> Result<Outcome> {
    config.validate()?;
    let env = PointEnv::new(config.run.env_config()?)?;
    let collection = PointEnv::new(config.run.collection_config()?)?;
    fresh(config, opts, env, Some(collection))
}

/// [`train`] on `env`, an env the caller built (a Gymnasium env, from Python): its
/// collection phase runs on `env` itself, and `config.run.gym` records what it is.
pub fn train_on<E: GoalEnv>(config: &RunConfig, opts: &TrainOptions, env: E) -> Result<Outcome> {
    config.validate()?;
    check_recorded(config, &env)?;
    fresh(config, opts, env, None)
}

/// Refuses to train `env` under a config that records another env's sizes (or none).
fn check_recorded<E: GoalEnv>(config: &RunConfig, env: &E) -> Result<()> {
    match &config.run.gym {
        Some(gym) if gym.spec() == env.spec() => Ok(()),
        Some(gym) => Err(Error::Config(format!(
            "the env's spaces are {:?}, but the run's config.toml records {:?} for `{}`",
            env.spec(),
            gym.spec(),
            gym.id
        ))),
        None => Err(Error::Config(
            "a run on an env of its own needs `run.gym` in its config, which records it".into(),
        )),
    }
}

/// A fresh run of `config` on `env`, collecting on `collection` (or on `env`).
fn fresh<E: GoalEnv>(
    config: &RunConfig,
    opts: &TrainOptions,
    env: E,
    collection: Option<PointEnv>,
) -> Result<Outcome> {
    if !opts.edits.is_empty() && config.algorithm.agent != AgentKind::Hgb {
        return Err(Error::Config(
            "--edits edits the graph, and only HGB-DDPG has one (--agent hgb)".into(),
        ));
    }
    let episodes = config.algorithm.experiment.episodes;
    for e in &opts.edits {
        e.edit.validate(env.spec().node_dim())?;
        if e.episode >= episodes {
            return Err(Error::Config(format!(
                "--edits: an edit for episode {}, but the run's episodes are 0 to {}: it would \
                 never be applied",
                e.episode,
                episodes - 1
            )));
        }
    }
    let dir = RunDir::create(&opts.out, opts.force)?;
    snapshot::clear(dir.path())?;
    remove_if_present(&dir.path().join(EDITS))?;
    remove_if_present(&dir.path().join(EVALS))?;
    dir.write("config.toml", config.to_toml()?.as_bytes())?;
    start(
        config,
        opts,
        env,
        collection,
        StartFrom::Scratch(Box::new(dir)),
    )
}

fn remove_if_present(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(path)(e)),
        _ => Ok(()),
    }
}

/// Continues the run in `dir` from its checkpoint, with the run's own `config.toml`. The
/// hand edits the run had written to `edits.jsonl` after that checkpoint are applied again
/// at their episodes.
pub fn resume(dir: &Path, opts: &TrainOptions) -> Result<Outcome> {
    let config = read_config(dir)?;
    let env = PointEnv::new(config.run.env_config()?)?;
    let collection = PointEnv::new(config.run.collection_config()?)?;
    resume_from(dir, opts, &config, env, Some(collection))
}

/// [`resume`] of a run made by [`train_on`], on `env`, which must have the spaces its
/// `config.toml` records.
pub fn resume_on<E: GoalEnv>(dir: &Path, opts: &TrainOptions, env: E) -> Result<Outcome> {
    let config = read_config(dir)?;
    check_recorded(&config, &env)?;
    resume_from(dir, opts, &config, env, None)
}

fn resume_from<E: GoalEnv>(
    dir: &Path,
    opts: &TrainOptions,
    config: &RunConfig,
    env: E,
    collection: Option<PointEnv>,
) -> Result<Outcome> {
    if !opts.edits.is_empty() {
        return Err(Error::Config(
            "edits are scheduled into a fresh run; a resumed run keeps its own".into(),
        ));
    }
    let path = dir.join(CHECKPOINT);
    let checkpoint = std::fs::read(&path).map_err(Error::io(&path))?;
    let opts = TrainOptions {
        out: dir.to_path_buf(),
        ..opts.clone()
    };
    let from = StartFrom::Checkpoint {
        dir: dir.to_path_buf(),
        bytes: checkpoint,
    };
    start(config, &opts, env, collection, from)
}

/// Where a run starts: a fresh run directory, or the checkpoint of the run in `dir`.
enum StartFrom {
    Scratch(Box<RunDir>),
    Checkpoint { dir: PathBuf, bytes: Vec<u8> },
}

fn start<E: GoalEnv>(
    config: &RunConfig,
    opts: &TrainOptions,
    env: E,
    collection: Option<PointEnv>,
    from: StartFrom,
) -> Result<Outcome> {
    hgb_core::fpu::set_flush_denormals(config.run.flush_denormals);
    run_on(
        &config.run.backend,
        TrainJob {
            config,
            opts,
            env,
            collection,
            from,
        },
    )?
}

struct TrainJob<'a, E> {
    config: &'a RunConfig,
    opts: &'a TrainOptions,
    env: E,
    /// The collection phase's env (PointEnv's collection variant); `None`: `env` itself.
    collection: Option<PointEnv>,
    from: StartFrom,
}

fn progress_bar(opts: &TrainOptions, len: u64, what: &str) -> ProgressBar {
    if !opts.progress {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    let template =
        format!("{what} [{{bar:30}}] {{pos}}/{{len}} {{msg}} ({{elapsed}}, eta {{eta}})");
    let style = ProgressStyle::with_template(&template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar
}

impl<E: GoalEnv> BackendJob for TrainJob<'_, E> {
    type Output = Result<Outcome>;

    fn run<B: Backend>(self, backend: B) -> Result<Outcome> {
        let TrainJob {
            config,
            opts,
            mut env,
            collection,
            from,
        } = self;
        let a = &config.algorithm;
        let (mut runner, mut dir) = match from {
            StartFrom::Checkpoint { dir, bytes } => {
                let mut runner = Runner::resume(backend, a.clone(), env.spec(), &bytes)?;
                let dir = RunDir::resume(&dir, runner.records())?;
                let edits = dir.path().join(EDITS);
                let written = edits.exists();
                if written {
                    runner.recover_edits(crate::run::dir::read_edits(&edits)?)?;
                }
                if written || !runner.edits().is_empty() {
                    dir.write(EDITS, hgb_core::edits::to_jsonl(runner.edits())?.as_bytes())?;
                }
                if !runner.evals().is_empty() || dir.path().join(EVALS).exists() {
                    dir.write_evals(runner.evals())?;
                }
                tracing::info!(episode = runner.next_episode(), "resuming");
                (runner, dir)
            }
            StartFrom::Scratch(dir) => {
                let mut runner = Runner::new(backend, a.clone(), env.spec())?;
                runner.schedule(opts.edits.clone())?;
                (runner, *dir)
            }
        };
        let mut edits_written = runner.edits().len();
        let save = |runner: &Runner<B>, dir: &RunDir| -> Result<()> {
            dir.write(CHECKPOINT, &runner.checkpoint()?)
        };
        if runner.collected().is_none() {
            tracing::info!(episodes = a.experiment.collect_episodes, "collection phase");
            let bar = progress_bar(opts, 1, "collecting");
            bar.set_message(format!(
                "{} episodes of the collection variant",
                a.experiment.collect_episodes
            ));
            match collection {
                Some(mut c) => runner.collect(&mut c)?,
                None => runner.collect(&mut env)?,
            };
            bar.finish_and_clear();
            save(&runner, &dir)?;
        }

        let total = a.experiment.episodes;
        let bar = progress_bar(opts, total as u64, "training");
        bar.set_position(runner.next_episode() as u64);
        let every = config.run.checkpoint_every;
        let live = opts.live.as_deref();
        if let Some(live) = live {
            live.begin(runner.next_episode(), runner.records());
        }
        let signalled = || {
            opts.stop
                .as_ref()
                .map(|s| s.load(Ordering::SeqCst))
                .filter(|&s| s != 0)
        };
        while !runner.finished() {
            let episode = runner.next_episode();
            let stopped = |e: hgb_core::Error| Error::Stopped {
                episode,
                source: Box::new(e.into()),
                checkpoint: dir.path().join(CHECKPOINT),
            };
            // the edits due now are on disk before the episode runs, so that a resume
            // after a crash in it applies them again; a paused run takes the page's edits
            // as they come, and shows each
            runner.apply_due_edits(&env).map_err(stopped)?;
            loop {
                let asked = live.map(Live::take_edits).unwrap_or_default();
                let any = !asked.is_empty();
                for edit in asked {
                    runner.edit(edit, &env).map_err(stopped)?;
                }
                dir.append_edits(&runner.edits()[edits_written..])?;
                edits_written = runner.edits().len();
                if let (true, Some(live), Some(memory)) = (any, live, runner.agent().memory()) {
                    let agent = runner.agent();
                    live.graph(GraphFile::from_graph(
                        memory.graph(),
                        config.run.env_name(),
                        agent.distance_kind(),
                    ));
                }
                if signalled().is_some() {
                    break;
                }
                // a pause is waiting, not training: left out of wall_seconds
                let holding = std::time::Instant::now();
                let paused = live.is_some_and(|l| l.hold(PAUSE_PATIENCE));
                runner.idle(holding.elapsed());
                if !paused {
                    break;
                }
            }
            if let Some(signal) = signalled() {
                bar.finish_and_clear();
                save(&runner, &dir)?;
                write_results(config, &runner, &dir)?;
                return Ok(Outcome::Interrupted {
                    signal,
                    episodes: runner.next_episode(),
                });
            }
            let evals = runner.evals().len();
            let (record, outcome) = runner.episode(&mut env, Phase::Train).map_err(stopped)?;
            dir.append_episode(&record)?;
            if runner.evals().len() > evals {
                dir.write_evals(runner.evals())?;
            }
            let due = snapshot::is_due(episode, config.run.snapshot_every, total);
            let watched = live.is_some_and(Live::watched);
            let picture = (due || watched).then(|| {
                let agent = runner.agent();
                Snapshot::new(
                    episode,
                    config.run.env_name(),
                    &outcome,
                    agent.memory().map(|m| (m.graph(), agent.distance_kind())),
                    agent.replay(),
                )
            });
            if let (true, Some(picture)) = (due, &picture) {
                picture.write(dir.path())?;
            }
            if let Some(live) = live {
                live.episode(&record, runner.next_episode(), picture.filter(|_| watched));
            }
            if runner.next_episode() % every == 0 {
                save(&runner, &dir)?;
            }
            bar.inc(1);
            bar.set_message(format!("success {:.2}", rate(runner.records())));
        }
        bar.finish_and_clear();
        save(&runner, &dir)?;
        let summary = write_results(config, &runner, &dir)?;
        tracing::info!(dir = %dir.path().display(), success_rate = summary.success_rate, "run finished");
        Ok(Outcome::Finished(summary))
    }
}

/// Writes the weights, the graph and `summary.json` for the episodes run so far.
fn write_results<B: Backend>(
    config: &RunConfig,
    runner: &Runner<B>,
    dir: &RunDir,
) -> Result<Summary> {
    let a = &config.algorithm;
    let agent = runner.agent();
    let b = agent.ddpg().backend();
    dir.write(
        "actor.safetensors",
        &agent.ddpg().actor().to_safetensors(b, "actor")?,
    )?;
    dir.write(
        "critic.safetensors",
        &agent.ddpg().critics_to_safetensors()?,
    )?;
    if let Some(n) = agent.ddpg().normalizer() {
        dir.write_json(crate::run::agent::NORMALIZER, n)?;
    }
    let graph = agent
        .memory()
        .map(|m| m.graph().clone())
        .unwrap_or_default();
    dir.write_json(
        "graph.json",
        &GraphFile::from_graph(&graph, config.run.env_name(), agent.distance_kind()),
    )?;
    let records = runner.records();
    let collected = runner.collected().unwrap_or_default();
    let summary = Summary {
        agent: a.agent.name().into(),
        env: config.run.env_name().into(),
        backend: config.run.backend.clone(),
        seed: a.experiment.seed,
        episodes: records.len(),
        success_rate: rate(records),
        success_rate_last_50: rate(&records[records.len().saturating_sub(50)..]),
        collect_episodes: collected.episodes,
        collect_steps: collected.steps,
        collect_successes: collected.successes,
        wall_seconds: records.last().map_or(0.0, |r| r.wall_seconds),
        updates: runner.updates(),
    };
    dir.write_json("summary.json", &summary)?;
    Ok(summary)
}

fn rate(records: &[EpisodeRecord]) -> f64 {
    if records.is_empty() {
        return 0.0;
    }
    records.iter().map(|r| r.success as f64).sum::<f64>() / records.len() as f64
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
