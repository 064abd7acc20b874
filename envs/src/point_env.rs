//! PointEnv (SPEC section 1): a point agent in a walled 10 x 10 arena that must reach a goal
//! position.
//!
//! State = observation = achieved goal = the agent's position `(x, y)`. The env computes in
//! `f64` and hands out `f32`. One step moves the agent by the action (scaled onto the
//! `step_radius` circle when longer); a move that would meet a wall (interior or border)
//! stops `bounce` short of the first contact, back along the way it came.

use std::sync::OnceLock;

use hgb_core::Rng;
use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
use rand::RngExt;

use crate::config::{ConfigError, PointEnvConfig, Sampling};
use crate::geodesic::Geodesic;
use crate::geometry::{Arena, Point, Segment};
use crate::sampling::{self, is_free};

/// The reward of a step that reaches the goal (thesis eq. 8).
pub const SUCCESS_REWARD: f32 = 0.0;
/// The reward of every other step.
pub const STEP_REWARD: f32 = -1.0;

/// A start or goal given to [`PointEnv::reset_to`] that is not a free point.
#[derive(Debug, thiserror::Error)]
#[error(
    "{what} ({}, {}) must lie inside the arena [0, {}] x [0, {}] and off every wall",
    point.x, point.y, arena.width, arena.height
)]
pub struct PlacementError {
    /// `"start"` or `"goal"`.
    pub what: &'static str,
    /// The refused point.
    pub point: Point,
    /// The env's arena.
    pub arena: Arena,
}

/// The point-mass environment; see the [module docs](self).
#[derive(Debug, Clone)]
pub struct PointEnv {
    config: PointEnvConfig,
    arena: Arena,
    /// The interior walls.
    walls: Vec<Segment>,
    /// The interior walls, then the four borders.
    obstacles: Vec<Segment>,
    /// The visibility graph of the obstacles, built on the first geodesic query.
    geodesic: OnceLock<Geodesic>,
    position: Point,
    goal: Point,
    steps: usize,
    running: bool,
}

impl PointEnv {
    /// The env of a config, after [`PointEnvConfig::validate`].
    pub fn new(config: PointEnvConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self::from_valid(config))
    }

    /// The env of one of the nine thesis variants (see [`PointEnvConfig::variant`]).
    pub fn variant(name: &str) -> Result<Self, ConfigError> {
        Self::new(PointEnvConfig::variant(name)?)
    }

    /// The collection variant (see [`PointEnvConfig::collection`]).
    pub fn collection() -> Self {
        Self::from_valid(PointEnvConfig::collection())
    }

    fn from_valid(config: PointEnvConfig) -> Self {
        let arena = config.arena();
        let walls = config.wall_segments();
        let obstacles = config.obstacles();
        Self {
            config,
            arena,
            walls,
            obstacles,
            geodesic: OnceLock::new(),
            position: Point::default(),
            goal: Point::default(),
            steps: 0,
            running: false,
        }
    }

    /// The config the env was built from.
    pub fn config(&self) -> &PointEnvConfig {
        &self.config
    }

    /// The arena `[0, width] x [0, height]`.
    pub fn arena(&self) -> Arena {
        self.arena
    }

    /// The interior walls (without the borders).
    pub fn walls(&self) -> &[Segment] {
        &self.walls
    }

    /// Every wall the agent can hit: the interior walls, then the four borders.
    pub fn obstacles(&self) -> &[Segment] {
        &self.obstacles
    }

    /// Whether the segment from `a` to `b` meets an interior wall (touching counts).
    pub fn crosses_wall(&self, a: Point, b: Point) -> bool {
        let path = Segment::new(a, b);
        self.walls.iter().any(|wall| path.intersects(wall))
    }

    /// The geodesic of the arena: its interior walls and its borders (see
    /// [`Geodesic`]), built on first use and kept.
    pub fn geodesic(&self) -> &Geodesic {
        self.geodesic.get_or_init(|| Geodesic::new(&self.obstacles))
    }

    /// The length of the shortest path from `a` to `b` inside the arena that crosses no
    /// interior wall; it may touch and turn round a wall's free end and run along a wall.
    /// `f64::INFINITY` when no such path exists (the walls separate the points, or one lies
    /// outside the arena); NaN when a point is not finite. A point on a wall counts as on
    /// both of its sides. The euclidean distance when the segment from `a` to `b` meets no
    /// wall (see [`PointEnv::crosses_wall`]).
    ///
    /// Exact: the shortest path in the visibility graph over `a`, `b` and the wall endpoints
    /// (see [`Geodesic`]); the graph among the wall endpoints is built once per env.
    pub fn geodesic_length(&self, a: Point, b: Point) -> f64 {
        if !(a.is_finite() && b.is_finite()) {
            return f64::NAN;
        }
        if !(self.arena.contains(a) && self.arena.contains(b)) {
            return f64::INFINITY;
        }
        self.geodesic().length(a, b)
    }

    /// `ceil(geodesic_length(a, b) / step_radius)`: no episode gets the agent from `a` to
    /// exactly `b` in fewer steps, since a step moves at most `step_radius` and never through
    /// a wall (reaching within `success_radius` of `b` can take fewer). A whole number;
    /// `f64::INFINITY` when `b` cannot be reached, NaN when a point is not finite. A length
    /// within 1e-9 steps above a whole number counts as that number, so that rounding in the
    /// sum of a path's pieces cannot add a step.
    pub fn geodesic_steps(&self, a: Point, b: Point) -> f64 {
        let steps = self.geodesic_length(a, b) / self.config.step_radius;
        if steps.is_finite() {
            (steps - 1e-9).ceil().max(0.0)
        } else {
            steps
        }
    }

    /// The agent's position, in full precision.
    pub fn position(&self) -> Point {
        self.position
    }

    /// The current goal, in full precision.
    pub fn goal(&self) -> Point {
        self.goal
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether an episode is running (reset was called and it has not ended).
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// Starts an episode at a chosen start and goal instead of drawing them; both must be free
    /// points (inside the arena and off every wall).
    pub fn reset_to(&mut self, start: Point, goal: Point) -> Result<Obs, PlacementError> {
        for (what, point) in [("start", start), ("goal", goal)] {
            if !is_free(point, &self.arena, &self.obstacles) {
                return Err(PlacementError {
                    what,
                    point,
                    arena: self.arena,
                });
            }
        }
        Ok(self.begin(start, goal))
    }

    /// Where one step with `action` takes the agent from `from` (the SPEC's dynamics, without
    /// touching the env's state).
    ///
    /// The action is scaled onto the `step_radius` circle when longer. If the segment from
    /// `from` to the target meets a wall (interior or border), let C be the contact nearest
    /// to `from`: the agent lands at `C + bounce * (from - C) / |from - C|`, or stays at
    /// `from` when `|from - C| <= bounce`. The result is clamped to the arena.
    pub fn transition(&self, from: Point, action: Point) -> Point {
        let step_radius = self.config.step_radius;
        let norm = action.norm();
        let delta = if norm > step_radius {
            action * (step_radius / norm)
        } else {
            action
        };
        let path = Segment::new(from, from + delta);
        let contact = self
            .obstacles
            .iter()
            .filter_map(|wall| path.intersection(wall))
            .min_by(|a, b| a.distance(from).total_cmp(&b.distance(from)));
        let to = match contact {
            None => path.to,
            Some(c) => {
                let back = from - c;
                let gap = back.norm();
                if gap <= self.config.bounce {
                    from
                } else {
                    c + back * (self.config.bounce / gap)
                }
            }
        };
        self.arena.clamp(to)
    }

    /// Whether `achieved` reaches `desired`: within `success_radius` and no interior wall on
    /// the segment between them (thesis eq. 8).
    pub fn reaches(&self, achieved: Point, desired: Point) -> bool {
        achieved.is_finite()
            && desired.is_finite()
            && achieved.distance(desired) <= self.config.success_radius
            && !self.crosses_wall(achieved, desired)
    }

    fn begin(&mut self, start: Point, goal: Point) -> Obs {
        self.position = start;
        self.goal = goal;
        self.steps = 0;
        self.running = true;
        self.obs()
    }

    fn obs(&self) -> Obs {
        let position = self.position.to_f32_array().to_vec();
        Obs {
            observation: position.clone(),
            achieved_goal: position,
            desired_goal: self.goal.to_f32_array().to_vec(),
        }
    }
}

impl GoalEnv for PointEnv {
    fn name(&self) -> &str {
        &self.config.name
    }

    fn spec(&self) -> EnvSpec {
        EnvSpec {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
            action_bound: self.config.step_radius as f32,
            max_episode_steps: self.config.max_episode_steps,
        }
    }

    /// Draws a start and a goal as the config's [`Sampling`] says, each redrawn until free.
    fn reset(&mut self, rng: &mut Rng) -> Result<Obs, EnvError> {
        let arena = self.arena;
        let obstacles = &self.obstacles;
        let (start, goal) = match self.config.sampling {
            Sampling::Disks {
                start_center,
                goal_center,
                radius,
            } => {
                let sc = Point::new(start_center[0], start_center[1]);
                let gc = Point::new(goal_center[0], goal_center[1]);
                let start = sampling::free_point(rng, &arena, obstacles, |r| {
                    sampling::in_disk(r, sc, radius)
                });
                let goal = sampling::free_point(rng, &arena, obstacles, |r| {
                    sampling::in_disk(r, gc, radius)
                });
                (start, goal)
            }
            Sampling::Collection {
                min_goal_distance,
                max_goal_distance,
            } => {
                let start =
                    sampling::free_point(rng, &arena, obstacles, |r| sampling::in_arena(r, &arena));
                let goal = sampling::free_point(rng, &arena, obstacles, |r| {
                    sampling::in_annulus(r, start, min_goal_distance, max_goal_distance)
                });
                (start, goal)
            }
        };
        Ok(self.begin(start, goal))
    }

    /// Moves the agent (see [`PointEnv::transition`]) and rewards the new position with
    /// [`GoalEnv::compute_reward`] on the `f32` observation it returns, so that relabelling
    /// that observation gives the same reward. `terminated` on success; `truncated` once
    /// `max_episode_steps` steps were taken (also when that last step succeeds, as in
    /// gymnasium's `TimeLimit`).
    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        let invalid = |reason: String| EnvError::InvalidAction {
            action: action.to_vec(),
            reason,
        };
        let action_point = Point::from_f32_slice(action)
            .ok_or_else(|| invalid(format!("expected 2 numbers, got {}", action.len())))?;
        if !action_point.is_finite() {
            return Err(invalid("not finite".to_owned()));
        }
        self.position = self.transition(self.position, action_point);
        self.steps += 1;
        let obs = self.obs();
        let reward = self.compute_reward(&obs.achieved_goal, &obs.desired_goal);
        let terminated = self.compute_terminated(&obs.achieved_goal, &obs.desired_goal);
        let truncated = self.steps >= self.config.max_episode_steps;
        if terminated || truncated {
            self.running = false;
        }
        Ok(Step {
            obs,
            reward,
            terminated,
            truncated,
        })
    }

    /// [`SUCCESS_REWARD`] when [`PointEnv::reaches`], else [`STEP_REWARD`] (also for goals
    /// that are not two finite numbers).
    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        match (
            Point::from_f32_slice(achieved),
            Point::from_f32_slice(desired),
        ) {
            (Some(a), Some(d)) if self.reaches(a, d) => SUCCESS_REWARD,
            _ => STEP_REWARD,
        }
    }

    /// Success: [`GoalEnv::compute_reward`] is [`SUCCESS_REWARD`].
    fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool {
        self.compute_reward(achieved, desired) == SUCCESS_REWARD
    }

    /// The euclidean distance, ignoring walls; NaN when the lengths differ.
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        if a.len() != b.len() {
            return f32::NAN;
        }
        let squared: f64 = a
            .iter()
            .zip(b)
            .map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2))
            .sum();
        squared.sqrt() as f32
    }

    /// Uniform in the disk of radius `step_radius`: `r = step_radius * sqrt(U)`, then
    /// `angle = 2 pi U`.
    fn random_action(&self, rng: &mut Rng) -> Vec<f32> {
        let r = self.config.step_radius * rng.random::<f64>().sqrt();
        let angle = std::f64::consts::TAU * rng.random::<f64>();
        vec![(r * angle.cos()) as f32, (r * angle.sin()) as f32]
    }
}
