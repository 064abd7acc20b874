//! Envs for the agent's tests: a scripted one that ignores the actions and moves along the x
//! axis by a fixed step, optionally producing a NaN position at one step; and a sled whose
//! observations (position and velocity) are not its goals (position).

use hgb_core::agent::{Agent, EpisodeOptions, EpisodeOutcome};
use hgb_core::ddpg::DdpgConfig;
use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
use hgb_core::experiment::{EpisodeRecord, Phase, Rngs, Runner};
use hgb_core::graph::euclidean;
use hgb_core::native::NativeBackend;
use hgb_core::noise::NoiseConfig;
use hgb_core::planner::PlannerConfig;
use hgb_core::sgm::SgmConfig;
use hgb_core::{Rng, rng_for};
use rand::RngExt;

/// Starts at the origin and moves right by `speed` each step, whatever the action; the goal
/// is at `(goal_x, 0)` and is never reached; the episode is truncated after `limit` steps.
#[allow(dead_code)]
pub struct Scripted {
    pub speed: f32,
    pub goal_x: f32,
    pub limit: usize,
    /// The step whose observation is NaN.
    pub nan_at: Option<usize>,
    /// Steps taken in this episode.
    pub steps: usize,
}

impl GoalEnv for Scripted {
    fn name(&self) -> &str {
        "scripted"
    }
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
            action_bound: 1.0,
            max_episode_steps: self.limit,
        }
    }
    fn reset(&mut self, _rng: &mut Rng) -> Result<Obs, EnvError> {
        self.steps = 0;
        Ok(self.obs())
    }
    fn step(&mut self, _action: &[f32]) -> Result<Step, EnvError> {
        self.steps += 1;
        Ok(Step {
            obs: self.obs(),
            reward: -1.0,
            terminated: false,
            truncated: self.steps == self.limit,
        })
    }
    fn compute_reward(&self, _a: &[f32], _d: &[f32]) -> f32 {
        -1.0
    }
    fn compute_terminated(&self, _a: &[f32], _d: &[f32]) -> bool {
        false
    }
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        hgb_core::graph::euclidean(a, b)
    }
    fn random_action(&self, _rng: &mut Rng) -> Vec<f32> {
        vec![self.speed, 0.0]
    }
}

#[allow(dead_code)]
impl Scripted {
    /// At the origin, moving `speed` a step, the goal at `(goal_x, 0)`, `limit` steps, no NaN.
    pub fn new(speed: f32, goal_x: f32, limit: usize) -> Scripted {
        Scripted {
            speed,
            goal_x,
            limit,
            nan_at: None,
            steps: 0,
        }
    }

    fn obs(&self) -> Obs {
        let x = if self.nan_at == Some(self.steps) {
            f32::NAN
        } else {
            self.speed * self.steps as f32
        };
        Obs {
            observation: vec![x, 0.0],
            achieved_goal: vec![x, 0.0],
            desired_goal: vec![self.goal_x, 0.0],
        }
    }
}

/// A sled on `[0, 10]^2`: the action accelerates it, its velocity halves each step; the
/// observation is `(x, y, vx, vy)`, the goal `(x, y)`; success within 0.5 of the goal.
pub struct Sled {
    pos: [f32; 2],
    vel: [f32; 2],
    goal: [f32; 2],
    steps: usize,
}

#[allow(dead_code)]
impl Sled {
    pub fn new() -> Self {
        Sled {
            pos: [0.0; 2],
            vel: [0.0; 2],
            goal: [0.0; 2],
            steps: 0,
        }
    }

    fn obs(&self) -> Obs {
        Obs {
            observation: vec![self.pos[0], self.pos[1], self.vel[0], self.vel[1]],
            achieved_goal: self.pos.to_vec(),
            desired_goal: self.goal.to_vec(),
        }
    }
}

impl GoalEnv for Sled {
    fn name(&self) -> &str {
        "sled"
    }
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            obs_dim: 4,
            goal_dim: 2,
            action_dim: 2,
            action_bound: 1.0,
            max_episode_steps: 30,
        }
    }
    fn reset(&mut self, rng: &mut Rng) -> Result<Obs, EnvError> {
        self.pos = [rng.random_range(0.0..3.0), rng.random_range(0.0..3.0)];
        self.goal = [rng.random_range(0.0..3.0), rng.random_range(0.0..3.0)];
        self.vel = [0.0; 2];
        self.steps = 0;
        Ok(self.obs())
    }
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        for ((v, p), a) in self.vel.iter_mut().zip(&mut self.pos).zip(action) {
            *v = 0.5 * *v + a;
            *p = (*p + *v).clamp(0.0, 10.0);
        }
        self.steps += 1;
        let terminated = self.compute_terminated(&self.pos, &self.goal);
        Ok(Step {
            obs: self.obs(),
            reward: self.compute_reward(&self.pos, &self.goal),
            terminated,
            truncated: self.steps == self.spec().max_episode_steps,
        })
    }
    fn compute_reward(&self, a: &[f32], d: &[f32]) -> f32 {
        if self.compute_terminated(a, d) {
            0.0
        } else {
            -1.0
        }
    }
    fn compute_terminated(&self, a: &[f32], d: &[f32]) -> bool {
        euclidean(a, d) <= 0.5
    }
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        euclidean(a, b)
    }
    fn random_action(&self, rng: &mut Rng) -> Vec<f32> {
        vec![rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]
    }
}

/// A native agent with one hidden layer of 8 for `env`, with a graph memory (SGM and planner
/// defaults) when `graph` is set. (`checkpoint_layout` runs a whole `Runner` instead.)
#[allow(dead_code)]
pub fn small_agent(env: &impl GoalEnv, graph: bool) -> Agent<NativeBackend> {
    let memory = graph.then(|| (SgmConfig::default(), PlannerConfig::default()));
    agent_with(env, memory, DdpgConfig::default().buffer_capacity)
}

/// [`small_agent`] with the memory `memory` and a replay buffer of `buffer_capacity`.
#[allow(dead_code)]
pub fn agent_with(
    env: &impl GoalEnv,
    memory: Option<(SgmConfig, PlannerConfig)>,
    buffer_capacity: usize,
) -> Agent<NativeBackend> {
    let config = DdpgConfig {
        hidden: vec![8],
        buffer_capacity,
        ..DdpgConfig::default()
    };
    Agent::new(
        NativeBackend,
        env.spec(),
        config,
        NoiseConfig::default(),
        memory,
        hgb_core::distance::DistanceConfig::default(),
        &mut rng_for(0, 0),
    )
    .unwrap()
}

/// One training episode of `agent` on `env` on the graph as it is (planning, storing and
/// cleanup on, no growth), with the episode randomness of seed 1.
#[allow(dead_code)]
pub fn episode_on_the_graph(
    agent: &mut Agent<NativeBackend>,
    env: &mut impl GoalEnv,
) -> EpisodeOutcome {
    let opts = EpisodeOptions {
        grow_graph: false,
        ..EpisodeOptions::TRAIN
    };
    agent
        .run_episode(env, opts, &mut Rngs::new(1).episode())
        .unwrap()
}

/// `n` training episodes of `runner` on `env`: their records, less the wall time (which no
/// two runs share).
#[allow(dead_code)]
pub fn train_records(
    runner: &mut Runner<NativeBackend>,
    env: &mut impl GoalEnv,
    n: usize,
) -> Vec<EpisodeRecord> {
    (0..n)
        .map(|_| EpisodeRecord {
            wall_seconds: 0.0,
            ..runner.episode(env, Phase::Train).unwrap().0
        })
        .collect()
}
