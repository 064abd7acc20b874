//! Cleanup (SPEC §3): a waypoint not reached within `max_tries` steps loses the edge from the
//! previous waypoint, in both directions and nothing else, and the agent replans.

use hgb_core::agent::{Agent, EpisodeOptions, EpisodeRngs};
use hgb_core::ddpg::DdpgConfig;
use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
use hgb_core::native::NativeBackend;
use hgb_core::noise::NoiseConfig;
use hgb_core::planner::PlannerConfig;
use hgb_core::sgm::SgmConfig;
use hgb_core::{Rng, rng_for};
use petgraph::stable_graph::NodeIndex;

/// An env where the agent cannot move: it stays at the origin, the goal at (2.2, 0).
struct Stuck {
    steps: usize,
}

impl GoalEnv for Stuck {
    fn name(&self) -> &str {
        "stuck"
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
            truncated: self.steps == 20,
        })
    }
    fn compute_reward(&self, _a: &[f32], _d: &[f32]) -> f32 {
        -1.0
    }
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        hgb_core::graph::euclidean(a, b)
    }
    fn random_action(&self, _rng: &mut Rng) -> Vec<f32> {
        vec![0.0, 0.0]
    }
}

impl Stuck {
    fn obs(&self) -> Obs {
        Obs {
            observation: vec![0.0, 0.0],
            achieved_goal: vec![0.0, 0.0],
            desired_goal: vec![2.2, 0.0],
        }
    }
}

#[test]
fn cleanup_removes_exactly_the_failed_edges_and_replans() {
    let config = DdpgConfig {
        hidden: vec![8],
        ..DdpgConfig::default()
    };
    let mut agent = Agent::new(
        NativeBackend,
        Stuck { steps: 0 }.spec(),
        config,
        NoiseConfig::default(),
        Some((SgmConfig::default(), PlannerConfig::default())),
        &mut rng_for(0, 0),
    )
    .unwrap();
    // A (0,0) -> B (1,0) -> C (2,0), plus a direct A -> C that costs more, and D off the way.
    let graph = agent.memory_mut().unwrap().sgm.graph_mut();
    let [a, b, c, d] =
        [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 3.0]].map(|s| graph.add_node(s.to_vec()));
    for (x, y, w) in [
        (a, b, 1.0),
        (b, a, 1.0),
        (b, c, 1.0),
        (c, b, 1.0),
        (a, c, 2.5),
        (c, a, 2.5),
        (a, d, 3.0),
        (d, a, 3.0),
    ] {
        graph.set_edge(x, y, w).unwrap();
    }
    let mut env = Stuck { steps: 0 };
    let (mut r1, mut r2, mut r3) = (rng_for(1, 0), rng_for(1, 1), rng_for(1, 2));
    let opts = EpisodeOptions {
        grow_graph: false,
        ..EpisodeOptions::TRAIN
    };
    let out = agent
        .run_episode(
            &mut env,
            opts,
            &mut EpisodeRngs {
                env: &mut r1,
                noise: &mut r2,
                policy: &mut r3,
            },
        )
        .unwrap();

    // Plan 1: A, B, C. A is reached at once; B fails for 6 steps (> max_tries = 5): A<->B go.
    // Plan 2: A, C (direct). C fails for 6 more steps: A<->C go. Then no path remains, and the
    // remaining 8 steps replan in vain (H-DDPG fallback).
    assert_eq!(out.steps, 20);
    assert_eq!(out.plans, 2);
    assert_eq!(out.removed_edges, 4);
    // what the episode recorded: the first plan, the removed edges in order, every state
    let id = |n: NodeIndex| n.index();
    assert_eq!(out.first_plan, Some(vec![id(a), id(b), id(c)]));
    assert_eq!(
        out.removed,
        vec![
            (id(a), id(b)),
            (id(b), id(a)),
            (id(a), id(c)),
            (id(c), id(a))
        ]
    );
    assert_eq!(out.trajectory, vec![vec![0.0, 0.0]; 21]);
    assert_eq!(out.goal, vec![2.2, 0.0]);
    let graph = agent.memory().unwrap().sgm.graph();
    let mut left: Vec<(usize, usize)> = graph
        .edges()
        .map(|(x, y, _)| (x.index(), y.index()))
        .collect();
    left.sort();
    let mut want = vec![
        (id(b), id(c)),
        (id(c), id(b)),
        (id(a), id(d)),
        (id(d), id(a)),
    ];
    want.sort();
    assert_eq!(left, want);
    // the transitions heading for B and C were stored with those waypoints as goals
    let goals: Vec<Vec<f32>> = agent.replay().iter().map(|t| t.goal.clone()).collect();
    assert_eq!(goals[..6], vec![vec![1.0, 0.0]; 6][..]);
    assert_eq!(goals[6..12], vec![vec![2.0, 0.0]; 6][..]);
    assert_eq!(goals[12..], vec![vec![2.2, 0.0]; 8][..]);
}
