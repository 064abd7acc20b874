//! The goal-conditioned environment interface the core drives (gymnasium-robotics `GoalEnv`
//! style).

use std::borrow::Cow;

use crate::Rng;

/// What the agent sees: its observation, the goal it has achieved (its state in goal space)
/// and the goal it should reach.
#[derive(Debug, Clone, PartialEq)]
pub struct Obs {
    /// The observation, `obs_dim` numbers (PointEnv: the position `(x, y)`).
    pub observation: Vec<f32>,
    /// The goal the current state achieves, `goal_dim` numbers.
    pub achieved_goal: Vec<f32>,
    /// The episode's goal, `goal_dim` numbers.
    pub desired_goal: Vec<f32>,
}

/// The outcome of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// What the agent sees after the step.
    pub obs: Obs,
    /// The step's reward (PointEnv: 0 when the goal is reached, else -1).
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
    InvalidAction {
        /// The action refused.
        action: Vec<f32>,
        /// Why (its length, a NaN).
        reason: String,
    },
    /// `step` before `reset`, or after the episode ended.
    #[error("step called on an episode that is not running (call reset first)")]
    NotRunning,
    /// The env itself failed (an env in another runtime raised, or answered out of shape).
    #[error("the env failed: {0}")]
    Failed(String),
}

/// Sizes and bounds of an environment's spaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvSpec {
    /// Numbers in an observation.
    pub obs_dim: usize,
    /// Numbers in a goal (achieved or desired).
    pub goal_dim: usize,
    /// Numbers in an action.
    pub action_dim: usize,
    /// Actions live in `[-action_bound, action_bound]^action_dim`.
    pub action_bound: f32,
    /// Steps after which an episode is truncated: the horizon of a learned distance.
    pub max_episode_steps: usize,
}

/// What a graph node stores, decided once here for every env.
///
/// A node always begins with its goal: the `achieved_goal` of the state it was taken from,
/// `goal_dim` numbers. That part is what the planner hands the actor as a waypoint, what the
/// true distance, the reached test and the pictures read, and what a hand edit names.
///
/// Where observations are goals (`obs_dim == goal_dim`, PointEnv's `(x, y)`), that is all a
/// node holds. Where they are not (PointMaze: position and velocity against a position;
/// AntMaze: 27 numbers or more against 2), the node also keeps the observation it was seen
/// in, after its goal: `goal_dim + obs_dim` numbers. A learned distance `d(a, b)` is the
/// critic's estimate of the steps from the *observation* of `a` to the *goal* of `b`, and the
/// critic takes a whole observation: a goal alone would leave it to guess the velocity or
/// the joint angles. Keeping the observation the state was really in gives it the input it
/// was trained on; the goal of `b` is all the critic needs of the end, as in training. `b`
/// may be a bare goal (`goal_dim` numbers: the episode's desired goal) wherever only its goal
/// is read.
impl EnvSpec {
    /// Whether a node keeps its observation besides its goal (`obs_dim != goal_dim`).
    pub fn nodes_keep_observations(&self) -> bool {
        self.obs_dim != self.goal_dim
    }

    /// The numbers in a graph node: `goal_dim`, plus `obs_dim` where nodes keep observations.
    pub fn node_dim(&self) -> usize {
        if self.nodes_keep_observations() {
            self.goal_dim + self.obs_dim
        } else {
            self.goal_dim
        }
    }

    /// The node of a state that achieved `achieved_goal` in `observation`; borrowed where a
    /// node is its goal alone.
    pub fn node<'a>(&self, achieved_goal: &'a [f32], observation: &[f32]) -> Cow<'a, [f32]> {
        if self.nodes_keep_observations() {
            Cow::Owned([achieved_goal, observation].concat())
        } else {
            Cow::Borrowed(achieved_goal)
        }
    }

    /// The goal part of a node (or of a bare goal, which is returned whole).
    pub fn node_goal<'a>(&self, node: &'a [f32]) -> &'a [f32] {
        &node[..self.goal_dim.min(node.len())]
    }

    /// The observation part of a node: the node itself where observations are goals.
    pub fn node_observation<'a>(&self, node: &'a [f32]) -> &'a [f32] {
        if self.nodes_keep_observations() {
            &node[self.goal_dim.min(node.len())..]
        } else {
            node
        }
    }
}

/// A goal-conditioned environment.
///
/// # Example
///
/// A point on the line `[0, 10]` that moves at most 1 a step, from 0 towards a goal drawn
/// in `[5, 9)`; success within 0.5 of the goal:
///
/// ```
/// use hgb_core::Rng;
/// use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
/// use rand::RngExt;
///
/// #[derive(Default)]
/// struct Line { x: f32, goal: f32, steps: usize }
///
/// impl GoalEnv for Line {
///     fn name(&self) -> &str { "line" }
///     fn spec(&self) -> EnvSpec {
///         EnvSpec {
///             obs_dim: 1, goal_dim: 1, action_dim: 1,
///             action_bound: 1.0, max_episode_steps: 20,
///         }
///     }
///     fn reset(&mut self, rng: &mut Rng) -> Result<Obs, EnvError> {
///         (self.x, self.goal, self.steps) = (0.0, rng.random_range(5.0..9.0), 0);
///         Ok(self.obs())
///     }
///     fn step(&mut self, a: &[f32]) -> Result<Step, EnvError> {
///         if a.len() != 1 || !a[0].is_finite() {
///             let reason = "not one finite number".into();
///             return Err(EnvError::InvalidAction { action: a.to_vec(), reason });
///         }
///         self.x = (self.x + a[0].clamp(-1.0, 1.0)).clamp(0.0, 10.0);
///         self.steps += 1;
///         let obs = self.obs();
///         let reward = self.compute_reward(&obs.achieved_goal, &obs.desired_goal);
///         let terminated = self.compute_terminated(&obs.achieved_goal, &obs.desired_goal);
///         Ok(Step { obs, reward, terminated, truncated: !terminated && self.steps == 20 })
///     }
///     fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
///         if self.compute_terminated(achieved, desired) { 0.0 } else { -1.0 }
///     }
///     fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool {
///         self.true_distance(achieved, desired) <= 0.5
///     }
///     fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 { (a[0] - b[0]).abs() }
///     fn random_action(&self, rng: &mut Rng) -> Vec<f32> { vec![rng.random_range(-1.0..=1.0)] }
/// }
///
/// impl Line {
///     fn obs(&self) -> Obs {
///         let (x, goal) = (vec![self.x], vec![self.goal]);
///         Obs { observation: x.clone(), achieved_goal: x, desired_goal: goal }
///     }
/// }
///
/// let mut env = Line::default();
/// let obs = env.reset(&mut hgb_core::rng_for(0, 0))?;
/// assert!((5.0..9.0).contains(&obs.desired_goal[0]));
/// assert!(env.step(&[f32::NAN]).is_err());
/// let mut step = env.step(&[3.0])?; // clipped to the action bound
/// assert_eq!(step.obs.achieved_goal, [1.0]);
/// while !step.terminated {
///     step = env.step(&[1.0])?;
/// }
/// assert_eq!(step.reward, 0.0);
/// assert!(env.true_distance(&step.obs.achieved_goal, &obs.desired_goal) <= 0.5);
/// # Ok::<(), EnvError>(())
/// ```
pub trait GoalEnv {
    /// The variant's name (`hooks-far`, `collection`, ...).
    fn name(&self) -> &str;
    /// Sizes and bounds of the spaces.
    fn spec(&self) -> EnvSpec;
    /// Starts an episode: draws a start and a goal from `rng`.
    fn reset(&mut self, rng: &mut Rng) -> Result<Obs, EnvError>;
    /// Applies one action.
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError>;
    /// The reward for having achieved `achieved` when `desired` was asked for; pure, so that
    /// relabelled transitions can be rewarded without the env's state.
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32;
    /// Whether having achieved `achieved` ends an episode whose goal is `desired` (success);
    /// pure, like [`GoalEnv::compute_reward`], for relabelled transitions (HER).
    fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool;
    /// [`GoalEnv::compute_reward`] and [`GoalEnv::compute_terminated`] of each
    /// `(achieved, desired)` pair, in one call: HER relabels a batch at a time, and an env
    /// behind a foreign call (a Python env) answers a batch in one crossing.
    fn compute_outcomes(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<(f32, bool)>, EnvError> {
        Ok(pairs
            .iter()
            .map(|(a, d)| (self.compute_reward(a, d), self.compute_terminated(a, d)))
            .collect())
    }
    /// The distance between two goals that ignores obstacles (the thesis's "true" distance).
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32;
    /// An action of the uniform random policy.
    fn random_action(&self, rng: &mut Rng) -> Vec<f32>;
}
