//! An env step that produces NaN stops the episode with an error naming it, and the bad
//! transition is never stored.

use hgb_core::Error;
use hgb_core::agent::{Agent, EpisodeOptions, EpisodeRngs};
use hgb_core::ddpg::DdpgConfig;
use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
use hgb_core::native::NativeBackend;
use hgb_core::noise::NoiseConfig;
use hgb_core::{Rng, rng_for};

/// Walks right by 0.1 per step; its third step returns a NaN position.
struct BreaksAtStep3 {
    steps: usize,
}

impl GoalEnv for BreaksAtStep3 {
    fn name(&self) -> &str {
        "breaks"
    }
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
            action_bound: 1.0,
        }
    }
    fn reset(&mut self, _rng: &mut Rng) -> Obs {
        self.steps = 0;
        self.obs()
    }
    fn step(&mut self, _action: &[f32]) -> Result<Step, EnvError> {
        self.steps += 1;
        Ok(Step {
            obs: self.obs(),
            reward: -1.0,
            terminated: false,
            truncated: self.steps == 50,
        })
    }
    fn compute_reward(&self, _a: &[f32], _d: &[f32]) -> f32 {
        -1.0
    }
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        hgb_core::graph::euclidean(a, b)
    }
    fn random_action(&self, _rng: &mut Rng) -> Vec<f32> {
        vec![0.1, 0.0]
    }
}

impl BreaksAtStep3 {
    fn obs(&self) -> Obs {
        let x = if self.steps == 3 {
            f32::NAN
        } else {
            0.1 * self.steps as f32
        };
        Obs {
            observation: vec![x, 0.0],
            achieved_goal: vec![x, 0.0],
            desired_goal: vec![5.0, 0.0],
        }
    }
}

#[test]
fn a_nan_from_the_env_stops_the_episode_and_is_not_stored() {
    let mut env = BreaksAtStep3 { steps: 0 };
    let config = DdpgConfig {
        hidden: vec![8],
        ..DdpgConfig::default()
    };
    let mut agent = Agent::new(
        NativeBackend,
        env.spec(),
        config,
        NoiseConfig::default(),
        None,
        &mut rng_for(0, 0),
    )
    .unwrap();
    let (mut a, mut b, mut c) = (rng_for(1, 1), rng_for(1, 2), rng_for(1, 3));
    let mut rngs = EpisodeRngs {
        env: &mut a,
        noise: &mut b,
        policy: &mut c,
    };
    let err = agent
        .run_episode(&mut env, EpisodeOptions::TRAIN, &mut rngs)
        .expect_err("a NaN observation must stop the episode");
    assert!(matches!(err, Error::NonFinite { .. }), "{err:?}");
    assert!(err.to_string().contains("the env's step"), "{err}");
    assert_eq!(env.steps, 3, "the episode went on after the NaN");
    assert_eq!(
        agent.replay().len(),
        2,
        "only the two good transitions are stored"
    );
}
