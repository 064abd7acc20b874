//! What HGB-DDPG stores while it follows a plan (SPEC §4): each transition with its waypoint
//! as the goal, rewarded `waypoint_reward` when it reached the waypoint, else the env's
//! reward; `terminated` stays the env's, or, with `planner.waypoint_terminal`, is set where
//! the waypoint was reached.

use crate::common::{Scripted, episode_on_the_graph, small_agent};
use hgb_core::planner::{Ends, PlannerConfig};

/// (goal x, reward, terminated) of every stored transition of one episode along
/// A (0,0) -> B (1,0) -> C (2,0) -> D (3,0), the goal at (3.2, 0), moving 0.6 a step.
fn stored(waypoint_terminal: bool) -> Vec<(f32, f32, bool)> {
    let mut env = Scripted::new(0.6, 3.2, 6);
    let mut agent = small_agent(&env, true);
    let memory = agent.memory_mut().unwrap();
    let planner = PlannerConfig {
        waypoint_terminal,
        ..*memory.planner()
    };
    memory.set_planner(planner).unwrap();
    let graph = memory.sgm_mut().graph_mut();
    let nodes = [0.0, 1.0, 2.0, 3.0].map(|x| graph.add_node(vec![x, 0.0]));
    for w in nodes.windows(2) {
        graph.set_edge(w[0], w[1], 1.0).unwrap();
        graph.set_edge(w[1], w[0], 1.0).unwrap();
    }
    let out = episode_on_the_graph(&mut agent, &mut env);
    assert_eq!((out.steps, out.plans, out.removed_edges), (6, 1, 0));
    // A at the start, then B, C and D
    assert_eq!(out.waypoints_reached, 4);
    let ends = Ends {
        start: Some(nodes[0]),
        goal: Some(nodes[3]),
    };
    assert_eq!(out.first_ends, Some(ends));
    agent
        .replay()
        .iter()
        .map(|t| (t.goal[0], t.reward, t.terminated))
        .collect()
}

#[test]
fn reached_waypoints_are_rewarded_and_optionally_terminal() {
    // positions 0.6, 1.2, 1.8, 2.4, 3.0, 3.6: B is reached at step 1 (0.4 away), C at step 3
    // (0.2), D at step 5 (0.0); then the episode's goal is the target
    let reached = [true, false, true, false, true, false];
    let goals = [1.0, 2.0, 2.0, 3.0, 3.0, 3.2];
    for terminal in [false, true] {
        let want: Vec<(f32, f32, bool)> = (0..6)
            .map(|i| {
                let r = if reached[i] { 0.0 } else { -1.0 };
                (goals[i], r, terminal && reached[i])
            })
            .collect();
        assert_eq!(stored(terminal), want, "waypoint_terminal = {terminal}");
    }
}
