//! Cleanup (SPEC §3): a waypoint not reached within `max_tries` steps loses the edge from the
//! previous waypoint, in both directions and nothing else, and the agent replans.

use crate::common::{Scripted, episode_on_the_graph, small_agent};
use petgraph::stable_graph::NodeIndex;

#[test]
fn cleanup_removes_exactly_the_failed_edges_and_replans() {
    // The agent cannot move: it stays at the origin, the goal at (2.2, 0).
    let mut env = Scripted::new(0.0, 2.2, 20);
    let mut agent = small_agent(&env, true);
    // A (0,0) -> B (1,0) -> C (2,0), plus a direct A -> C that costs more, and D off the way.
    let graph = agent.memory_mut().unwrap().sgm_mut().graph_mut();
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
    let out = episode_on_the_graph(&mut agent, &mut env);

    // Plan 1: A, B, C. A is reached at once; B fails for 6 steps (> max_tries = 5): A<->B go.
    // Plan 2: A, C (direct). C fails for 6 more steps: A<->C go. Then no path remains, and the
    // remaining 8 steps replan in vain (H-DDPG fallback).
    assert_eq!(out.steps, 20);
    assert_eq!(out.plans, 2);
    assert_eq!(out.removed_edges, 4);
    // what the episode recorded: the first plan, the removed edges in order, every state
    let id = |n: NodeIndex| n.index();
    assert_eq!(out.first_plan, Some(vec![id(a), id(b), id(c)]));
    // the first attempt found A near the start and C near the goal; A was passed at the start
    // of each plan and nothing after it
    let ends = out.first_ends.unwrap();
    assert_eq!((ends.start, ends.goal), (Some(a), Some(c)));
    assert_eq!(out.waypoints_reached, 2);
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
    let graph = agent.memory().unwrap().graph();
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
    let goals: Vec<Vec<f32>> = agent.replay().iter().map(|t| t.goal.to_vec()).collect();
    assert_eq!(goals[..6], vec![vec![1.0, 0.0]; 6][..]);
    assert_eq!(goals[6..12], vec![vec![2.0, 0.0]; 6][..]);
    assert_eq!(goals[12..], vec![vec![2.2, 0.0]; 8][..]);
}
