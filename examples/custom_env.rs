//! Bringing your own env: a continuous four-rooms maze, described by a string grid, trained
//! with HGB-DDPG through the library API (no PointEnv, no CLI).
//!
//! ```sh
//! cargo run --release --example custom_env [EPISODES]
//! ```
//!
//! The env implements the core's [`GoalEnv`]; [`Runner`] does the rest (collection, graph,
//! planner, DDPG). Each `#` of the grid is a wall cell of side 1; the agent moves at most 1 a
//! step and stops at the last free point of its move, and it succeeds within 0.5 of its goal.

use hgb_core::agent::AgentKind;
use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
use hgb_core::experiment::{Config, Phase, Runner};
use hgb_core::native::NativeBackend;
use rand::RngExt;

/// Four rooms joined by four doors; `S` marks where starts are drawn, `G` where goals are.
const FOUR_ROOMS: &str = "\
###########
#SSSS#....#
#SSSS#....#
#SSSS.....#
#SSSS#....#
##.####.###
#....#GGGG#
#....#GGGG#
#.....GGGG#
#....#GGGG#
###########";

/// A maze of unit cells; positions are `(x, y)`, the top-left corner of the grid at (0, 0).
struct Maze {
    grid: Vec<Vec<char>>,
    starts: Vec<[f32; 2]>,
    goals: Vec<[f32; 2]>,
    position: [f32; 2],
    goal: [f32; 2],
    steps: usize,
}

/// The corners of the cells of `grid` whose mark passes `pick`.
fn cells(grid: &[Vec<char>], pick: impl Fn(char) -> bool) -> Vec<[f32; 2]> {
    let mut found = Vec::new();
    for (y, row) in grid.iter().enumerate() {
        for (x, &mark) in row.iter().enumerate() {
            if pick(mark) {
                found.push([x as f32, y as f32]);
            }
        }
    }
    found
}

impl Maze {
    fn parse(text: &str) -> Maze {
        let grid: Vec<Vec<char>> = text.lines().map(|l| l.chars().collect()).collect();
        Maze {
            starts: cells(&grid, |c| c == 'S'),
            goals: cells(&grid, |c| c == 'G'),
            grid,
            position: [0.0; 2],
            goal: [0.0; 2],
            steps: 0,
        }
    }

    /// The collection variant: starts and goals anywhere off the walls.
    fn anywhere(mut self) -> Maze {
        self.starts = cells(&self.grid, |c| c != '#');
        self.goals = self.starts.clone();
        self
    }

    fn free(&self, [x, y]: [f32; 2]) -> bool {
        let cell = |v: f32| (v >= 0.0).then_some(v as usize);
        let mark = cell(y)
            .zip(cell(x))
            .and_then(|(y, x)| self.grid.get(y)?.get(x));
        mark.is_some_and(|&c| c != '#')
    }

    fn obs(&self) -> Obs {
        Obs {
            observation: self.position.to_vec(),
            achieved_goal: self.position.to_vec(),
            desired_goal: self.goal.to_vec(),
        }
    }

    /// A uniform point in a uniformly drawn cell of `cells`.
    fn draw(cells: &[[f32; 2]], rng: &mut hgb_core::Rng) -> [f32; 2] {
        let [x, y] = cells[rng.random_range(0..cells.len())];
        [x + rng.random::<f32>(), y + rng.random::<f32>()]
    }
}

impl GoalEnv for Maze {
    fn name(&self) -> &str {
        "four-rooms"
    }

    fn spec(&self) -> EnvSpec {
        EnvSpec {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
            action_bound: 1.0,
            max_episode_steps: 50,
        }
    }

    fn reset(&mut self, rng: &mut hgb_core::Rng) -> Result<Obs, EnvError> {
        (self.position, self.goal, self.steps) = (
            Self::draw(&self.starts, rng),
            Self::draw(&self.goals, rng),
            0,
        );
        Ok(self.obs())
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        let &[dx, dy] = action else {
            return Err(EnvError::InvalidAction {
                action: action.to_vec(),
                reason: "expected 2 numbers".into(),
            });
        };
        let scale = 1.0f32.min(1.0 / dx.hypot(dy).max(f32::MIN_POSITIVE));
        // Walk the move in tenths and stop before the first one that enters a wall.
        let [x, y] = self.position;
        let path = (1..=10).map(|i| {
            [
                x + dx * scale * i as f32 / 10.0,
                y + dy * scale * i as f32 / 10.0,
            ]
        });
        if let Some(last) = path.take_while(|&p| self.free(p)).last() {
            self.position = last;
        }
        self.steps += 1;
        let reward = self.compute_reward(&self.position, &self.goal);
        Ok(Step {
            obs: self.obs(),
            reward,
            terminated: self.compute_terminated(&self.position, &self.goal),
            truncated: self.steps >= 50,
        })
    }

    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        if self.true_distance(achieved, desired) <= 0.5 {
            0.0
        } else {
            -1.0
        }
    }

    fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool {
        self.compute_reward(achieved, desired) == 0.0
    }

    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        hgb_core::graph::euclidean(a, b)
    }

    fn random_action(&self, rng: &mut hgb_core::Rng) -> Vec<f32> {
        vec![
            rng.random::<f32>() * 2.0 - 1.0,
            rng.random::<f32>() * 2.0 - 1.0,
        ]
    }
}

fn main() -> anyhow::Result<()> {
    let mut env = Maze::parse(FOUR_ROOMS);
    let mut anywhere = Maze::parse(FOUR_ROOMS).anywhere();
    // SPEC defaults, with a budget that runs in seconds.
    let mut config = Config::new(AgentKind::Hgb);
    config.experiment.collect_episodes = 300;
    config.experiment.iterations = 50;
    config.ddpg.hidden = vec![64, 64];
    let episodes = match std::env::args().nth(1) {
        Some(n) => n.parse()?,
        None => 200,
    };
    let mut runner = Runner::new(NativeBackend, config, env.spec())?;
    let collected = runner.collect(&mut anywhere)?;
    println!(
        "collection: {} steps, {} successes",
        collected.steps, collected.successes
    );
    let mut successes = Vec::new();
    for _ in 0..episodes {
        let (record, _) = runner.episode(&mut env, Phase::Train)?;
        successes.push(usize::from(record.success));
    }
    let last_50 = &successes[successes.len().saturating_sub(50)..];
    let graph = runner.agent().memory().map(|m| m.graph());
    println!(
        "HGB-DDPG on four-rooms: {} of {episodes} episodes reached their goal ({} of the last {}); graph of {} nodes, {} edges",
        successes.iter().sum::<usize>(),
        last_50.iter().sum::<usize>(),
        last_50.len(),
        graph.map_or(0, |g| g.node_count()),
        graph.map_or(0, |g| g.edge_count()),
    );
    Ok(())
}
