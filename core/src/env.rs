//! The goal-conditioned environment interface the core drives (gymnasium-robotics `GoalEnv`
//! style).

use crate::Rng;

/// What the agent sees: its observation, the goal it has achieved (its state in goal space)
/// and the goal it should reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Obs {
    pub observation: Vec<f32>,
    pub achieved_goal: Vec<f32>,
    pub desired_goal: Vec<f32>,
}

/// The outcome of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub obs: Obs,
    pub reward: f32,
    /// The episode ended in success.
    pub terminated: bool,
    /// The episode hit its step limit.
    pub truncated: bool,
}

/// What an environment refuses.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// An action that is not a finite vector of the right length.
    #[error("invalid action {action:?}: {reason}")]
    InvalidAction { action: Vec<f32>, reason: String },
    /// `step` before `reset`, or after the episode ended.
    #[error("step called on an episode that is not running (call reset first)")]
    NotRunning,
}

/// Sizes and bounds of an environment's spaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvSpec {
    pub obs_dim: usize,
    pub goal_dim: usize,
    pub action_dim: usize,
    /// Actions live in `[-action_bound, action_bound]^action_dim`.
    pub action_bound: f32,
    /// Steps after which an episode is truncated: the horizon of a learned distance.
    pub max_episode_steps: usize,
}

/// A goal-conditioned environment.
pub trait GoalEnv {
    /// The variant's name (`hooks-far`, `collection`, ...).
    fn name(&self) -> &str;
    /// Sizes and bounds of the spaces.
    fn spec(&self) -> EnvSpec;
    /// Starts an episode: draws a start and a goal from `rng`.
    fn reset(&mut self, rng: &mut Rng) -> Obs;
    /// Applies one action.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError>;
    /// The reward for having achieved `achieved` when `desired` was asked for; pure, so that
    /// relabelled transitions can be rewarded without the env's state.
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32;
    /// Whether having achieved `achieved` ends an episode whose goal is `desired` (success);
    /// pure, like [`GoalEnv::compute_reward`], for relabelled transitions (HER).
    fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool;
    /// The distance between two goals that ignores obstacles (the thesis's "true" distance).
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32;
    /// An action of the uniform random policy.
    fn random_action(&self, rng: &mut Rng) -> Vec<f32>;
}
