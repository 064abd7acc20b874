//! Out-of-distribution runs (SPEC §5, the thesis's Table 7): a finished training run,
//! continued on another env from its checkpoint — its networks, optimiser moments, replay
//! buffer, graph and random generators — for a number of episodes, either `frozen` (no
//! training, no noise: the thesis text's zero-shot) or `finetune` (noise and training as in a
//! training run: what the reference code's scripts ran). The run may continue as the other
//! agent: the thesis pretrains one low-level controller, an H-DDPG run, and deploys it as
//! both H-DDPG and HGB-DDPG. The graph is rebuilt from the replay buffer at the start (and
//! on the run's schedule) and cleaned up in both modes.
//!
//! The result is a run directory like `hgb train`'s: `config.toml` (the pretraining config
//! with `run.env` set to the new env), `episodes.csv` (the new episodes, numbered from 0,
//! wall time from their start), `summary.json` (over the new episodes) and `ood.json`
//! (where the weights came from and the mode).

use std::path::{Path, PathBuf};
use std::time::Instant;

use hgb_core::agent::AgentKind;
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{EpisodeRecord, Phase, Runner};
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;
use serde::{Deserialize, Serialize};

use crate::backends::{BackendJob, run_on};
use crate::error::{Error, Result};
use crate::run::config::RunConfig;
use crate::run::dir::{RunDir, read_config};
use crate::run::train::{CHECKPOINT, Summary};

/// How the episodes on the new env run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OodMode {
    /// Networks frozen, acting without noise (zero-shot).
    Frozen,
    /// Noise and DDPG updates after every episode, as in training.
    Finetune,
}

impl OodMode {
    /// `frozen` or `finetune`.
    pub fn name(self) -> &'static str {
        match self {
            OodMode::Frozen => "frozen",
            OodMode::Finetune => "finetune",
        }
    }

    fn phase(self) -> Phase {
        match self {
            OodMode::Frozen => Phase::Frozen,
            OodMode::Finetune => Phase::Train,
        }
    }
}

/// An out-of-distribution run: which trained run, on which env, how, and where it writes.
#[derive(Debug, Clone)]
pub struct OodOptions {
    /// A finished run directory with `config.toml`, `checkpoint.safetensors` and a
    /// `summary.json` of every episode of its config (a run stopped by a signal is refused).
    pub pretrained: PathBuf,
    /// The new env: a variant name or a custom map file (`.toml`).
    pub env: String,
    /// The agent on the new env; `None`: the pretrained run's.
    pub agent: Option<AgentKind>,
    pub mode: OodMode,
    /// Episodes on the new env.
    pub episodes: usize,
    /// The output run directory.
    pub out: PathBuf,
    /// Overwrite a non-empty output directory.
    pub force: bool,
}

/// `ood.json`: where an out-of-distribution run's weights came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OodRecord {
    /// The pretraining run directory.
    pub pretrained: PathBuf,
    /// The env the weights were trained on.
    pub pretrained_env: String,
    /// The agent the weights were trained as.
    pub pretrained_agent: AgentKind,
    /// Training episodes of the pretraining run.
    pub pretrained_episodes: usize,
    /// The new env.
    pub env: String,
    /// The agent on the new env.
    pub agent: AgentKind,
    pub mode: OodMode,
    pub episodes: usize,
}

/// Continues the finished run in `opts.pretrained` on `opts.env` for `opts.episodes`
/// episodes in `opts.mode`, on the pretraining run's backend, and writes the run directory
/// `opts.out`. Nothing is written when the pretrained run or the env is refused.
pub fn continue_on(opts: &OodOptions) -> Result<Summary> {
    let pretrained = read_config(&opts.pretrained)?;
    trained_to_the_end(&opts.pretrained, &pretrained)?;
    if opts.episodes == 0 {
        return Err(Error::Config("ood episodes = 0: must be >= 1".into()));
    }
    let env_config = crate::run::config::env_config(&opts.env)?;
    env_config.validate()?;
    let env = PointEnv::new(env_config.clone())?;
    let checkpoint_path = opts.pretrained.join(CHECKPOINT);
    let checkpoint = std::fs::read(&checkpoint_path).map_err(Error::io(&checkpoint_path))?;

    let mut config = pretrained.clone();
    if let Some(agent) = opts.agent {
        config.algorithm.agent = agent;
    }
    if opts.env.ends_with(".toml") {
        config.run.map = Some(env_config);
    } else {
        config.run.map = None;
        config.run.env = opts.env.clone();
    }
    let dir = RunDir::create(&opts.out, opts.force)?;
    dir.write("config.toml", config.to_toml()?.as_bytes())?;
    dir.write_json(
        "ood.json",
        &OodRecord {
            pretrained: opts.pretrained.clone(),
            pretrained_env: pretrained.run.env_name().into(),
            pretrained_agent: pretrained.algorithm.agent,
            pretrained_episodes: pretrained.algorithm.experiment.episodes,
            env: config.run.env_name().into(),
            agent: config.algorithm.agent,
            mode: opts.mode,
            episodes: opts.episodes,
        },
    )?;
    hgb_core::fpu::set_flush_denormals(config.run.flush_denormals);
    run_on(
        &config.run.backend,
        OodJob {
            pretrained: &pretrained,
            config: &config,
            opts,
            env,
            dir,
            checkpoint,
        },
    )?
}

struct OodJob<'a> {
    pretrained: &'a RunConfig,
    config: &'a RunConfig,
    opts: &'a OodOptions,
    env: PointEnv,
    dir: RunDir,
    checkpoint: Vec<u8>,
}

impl BackendJob for OodJob<'_> {
    type Output = Result<Summary>;

    fn run<B: Backend>(self, backend: B) -> Result<Summary> {
        let OodJob {
            pretrained,
            config,
            opts,
            mut env,
            mut dir,
            checkpoint,
        } = self;
        let mut runner = Runner::resume(
            backend,
            pretrained.algorithm.clone(),
            env.spec(),
            &checkpoint,
        )
        .map_err(|source| Error::RunCheckpoint {
            path: opts.pretrained.clone(),
            source,
        })?;
        if runner.collected().is_none() {
            return Err(Error::Run {
                path: opts.pretrained.clone(),
                reason: "the checkpoint was taken before the collection phase ended".into(),
            });
        }
        runner.switch_agent(config.algorithm.agent);
        runner.rebuild_graph(&env)?;
        let first = runner.next_episode();
        let updates_before = runner.updates();
        let started = Instant::now();
        let mut records: Vec<EpisodeRecord> = Vec::with_capacity(opts.episodes);
        for i in 0..opts.episodes {
            let (mut record, _) =
                runner
                    .episode(&mut env, opts.mode.phase())
                    .map_err(|e| Error::Run {
                        path: opts.out.clone(),
                        reason: format!("ood episode {i}: {e}"),
                    })?;
            record.episode = i;
            record.wall_seconds = started.elapsed().as_secs_f64();
            dir.append_episode(&record)?;
            records.push(record);
        }
        debug_assert_eq!(runner.next_episode(), first + opts.episodes);
        let collected = runner.collected().unwrap_or_default();
        let rate = |r: &[EpisodeRecord]| {
            r.iter().map(|r| r.success as f64).sum::<f64>() / r.len().max(1) as f64
        };
        let summary = Summary {
            agent: config.algorithm.agent.name().into(),
            env: config.run.env_name().into(),
            backend: config.run.backend.clone(),
            seed: config.algorithm.experiment.seed,
            episodes: records.len(),
            success_rate: rate(&records),
            success_rate_last_50: rate(&records[records.len().saturating_sub(50)..]),
            collect_episodes: collected.episodes,
            collect_steps: collected.steps,
            collect_successes: collected.successes,
            wall_seconds: records.last().map_or(0.0, |r| r.wall_seconds),
            updates: runner.updates() - updates_before,
        };
        dir.write_json("summary.json", &summary)?;
        Ok(summary)
    }
}

/// Whether `dir` holds a finished run that [`continue_on`] can start from.
pub fn is_pretrained(dir: &Path) -> bool {
    dir.join(CHECKPOINT).is_file()
        && read_config(dir).is_ok_and(|c| trained_to_the_end(dir, &c).is_ok())
}

/// Refuses a run that did not train every episode of its config: one stopped by a signal
/// (its `summary.json` counts the episodes run so far) or killed (none written).
fn trained_to_the_end(dir: &Path, config: &RunConfig) -> Result<()> {
    #[derive(Deserialize)]
    struct Trained {
        episodes: usize,
    }
    let planned = config.algorithm.experiment.episodes;
    let resume = format!(
        "finish it first with `hgb train --resume {}`",
        dir.display()
    );
    let path = dir.join("summary.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Err(Error::Run {
            path: dir.into(),
            reason: format!("no summary.json: its training did not finish; {resume}"),
        });
    };
    let trained: Trained = serde_json::from_str(&text).map_err(|e| Error::Run {
        path: dir.into(),
        reason: format!("summary.json: {e}"),
    })?;
    if trained.episodes < planned {
        return Err(Error::Run {
            path: dir.into(),
            reason: format!(
                "its training stopped after {} of its {planned} episodes; {resume}",
                trained.episodes
            ),
        });
    }
    Ok(())
}
