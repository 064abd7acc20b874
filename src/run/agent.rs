//! The trained agent of a run directory, rebuilt on a backend from its `config.toml` and
//! weights: what `hgb eval` plans with, and the learned distance that `hgb distance` and
//! `hgb graph add-edge --run` measure with.

use std::path::{Path, PathBuf};

use hgb_core::agent::{Agent, GraphDistance};
use hgb_core::distance::Distance;
use hgb_core::env::GoalEnv;
use hgb_core::normalizer::Normalizer;
use hgb_core::planner::PlannerConfig;
use hgb_core::rng_for;
use hgb_core::sgm::SgmConfig;
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;

use crate::backends::{BackendJob, run_on};
use crate::error::{Error, Result};
use crate::run::config::RunConfig;
use crate::run::dir::{read_config, read_file};

/// The file of a run's input statistics (`ddpg.normalize`), beside its weights.
pub const NORMALIZER: &str = "normalizer.json";

/// A run's weights, read from its directory.
#[derive(Debug, Clone)]
pub struct Weights {
    pub run_dir: PathBuf,
    pub actor: Vec<u8>,
    pub critic: Vec<u8>,
    /// `normalizer.json`, the inputs' statistics of a run with `ddpg.normalize`.
    pub normalizer: Option<Normalizer>,
}

impl Weights {
    /// Reads `actor.safetensors` and `critic.safetensors` of `run_dir`, and its
    /// `normalizer.json` where there is one.
    pub fn read(run_dir: &Path) -> Result<Self> {
        let path = run_dir.join(NORMALIZER);
        let normalizer = match std::fs::read(&path) {
            Ok(bytes) => Some(serde_json::from_slice(&bytes).map_err(|e| Error::Run {
                path: run_dir.to_path_buf(),
                reason: format!("its {NORMALIZER}: {e}"),
            })?),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(Error::io(path)(e)),
        };
        Ok(Weights {
            run_dir: run_dir.to_path_buf(),
            actor: read_file(run_dir, "actor.safetensors")?,
            critic: read_file(run_dir, "critic.safetensors")?,
            normalizer,
        })
    }

    /// The agent of `config` for an env with `spec`, on `backend`, with these weights (the
    /// targets copies of them) and `memory` (`Some`: a graph memory, empty).
    pub fn agent<B: Backend>(
        &self,
        backend: B,
        config: &RunConfig,
        spec: hgb_core::env::EnvSpec,
        memory: Option<(SgmConfig, PlannerConfig)>,
        seed: u64,
    ) -> Result<Agent<B>> {
        let a = &config.algorithm;
        let mut agent = Agent::new(
            backend,
            spec,
            a.ddpg.clone(),
            a.noise,
            memory,
            a.distance,
            &mut rng_for(seed, 0),
        )?;
        agent
            .ddpg_mut()
            .load_weights(&self.actor, &self.critic)
            .map_err(|e| Error::Run {
                path: self.run_dir.clone(),
                reason: format!("its weights (actor.safetensors, critic.safetensors): {e}"),
            })?;
        match (&self.normalizer, agent.ddpg().normalizer().is_some()) {
            (Some(n), _) => agent
                .ddpg_mut()
                .set_normalizer(n.clone())
                .map_err(|e| Error::Run {
                    path: self.run_dir.clone(),
                    reason: format!("its {NORMALIZER}: {e}"),
                })?,
            (None, true) => {
                return Err(Error::Run {
                    path: self.run_dir.clone(),
                    reason: format!("its config normalises inputs, but it has no {NORMALIZER}"),
                });
            }
            (None, false) => {}
        }
        Ok(agent)
    }
}

/// Calls `f` with the distance of the run in `run_dir` (its config's kind, evaluated with
/// its weights on `backend`, the run's by default) and the env it trained on.
pub fn with_run_distance<T>(
    run_dir: &Path,
    backend: Option<&str>,
    f: impl FnOnce(&dyn Distance, &PointEnv) -> Result<T>,
) -> Result<T> {
    run_distance(run_dir, backend, None, false, f)
}

/// [`with_run_distance`] with the distance its critics learned, also for a run that planned
/// with the true distance (its critic's steps to go, the `critic` kind), on `env` (a variant
/// name or map file, as `hgb eval --env` takes) in place of the run's own env when given:
/// a distance out of the distribution it was trained on.
pub fn with_learned_distance<T>(
    run_dir: &Path,
    backend: Option<&str>,
    env: Option<&str>,
    f: impl FnOnce(&dyn Distance, &PointEnv) -> Result<T>,
) -> Result<T> {
    run_distance(run_dir, backend, env, true, f)
}

fn run_distance<T>(
    run_dir: &Path,
    backend: Option<&str>,
    env: Option<&str>,
    learned: bool,
    f: impl FnOnce(&dyn Distance, &PointEnv) -> Result<T>,
) -> Result<T> {
    let config = read_config(run_dir)?;
    let env = PointEnv::new(config.run.env_config_or(env)?)?;
    let weights = Weights::read(run_dir)?;
    let backend = backend.map_or_else(|| config.run.backend.clone(), str::to_string);
    hgb_core::fpu::set_flush_denormals(config.run.flush_denormals);
    run_on(
        &backend,
        DistanceJob {
            config: &config,
            env: &env,
            weights: &weights,
            learned,
            f: Box::new(f),
        },
    )?
}

type DistanceFn<'a, T> = Box<dyn FnOnce(&dyn Distance, &PointEnv) -> Result<T> + 'a>;

struct DistanceJob<'a, T> {
    config: &'a RunConfig,
    env: &'a PointEnv,
    weights: &'a Weights,
    learned: bool,
    f: DistanceFn<'a, T>,
}

impl<T> BackendJob for DistanceJob<'_, T> {
    type Output = Result<T>;

    fn run<B: Backend>(self, backend: B) -> Result<T> {
        let seed = self.config.algorithm.experiment.seed;
        let agent = self
            .weights
            .agent(backend, self.config, self.env.spec(), None, seed)?;
        if self.learned {
            (self.f)(
                &GraphDistance::<B, PointEnv>::Learned(agent.ddpg()),
                self.env,
            )
        } else {
            (self.f)(&agent.distance(self.env), self.env)
        }
    }
}
