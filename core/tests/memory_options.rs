//! The graph memory's options beyond the thesis: cleanup's removals kept through rebuilds
//! (`planner.keep_removed`), and rebuilds from a reservoir of every visited state instead of
//! the replay buffer (`sgm.rebuild_from = "reservoir"`).

mod common;

use common::{Scripted, agent_with};
use hgb_core::agent::EpisodeOptions;
use hgb_core::experiment::Rngs;
use hgb_core::graph::euclidean;
use hgb_core::planner::PlannerConfig;
use hgb_core::sgm::{RebuildFrom, SgmConfig};

/// The edges `(from x, to x)` left after an agent that cannot move fails the edge A -> B of
/// the plan A (0) -> B (0.8) -> C (1.6), then the graph is rebuilt from the same three states.
fn edges_after_cleanup_and_rebuild(keep_removed: bool) -> Vec<(f32, f32)> {
    let mut env = Scripted {
        speed: 0.0,
        goal_x: 1.7,
        limit: 10,
        nan_at: None,
        steps: 0,
    };
    let planner = PlannerConfig {
        keep_removed,
        ..PlannerConfig::default()
    };
    let mut agent = agent_with(&env, Some((SgmConfig::default(), planner)), 1000);
    let states: Vec<Vec<f32>> = [0.0, 0.8, 1.6].iter().map(|&x| vec![x, 0.0]).collect();
    let sgm = &mut agent.memory_mut().unwrap().sgm;
    sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
        .unwrap();
    // 0.8 apart: A <-> B and B <-> C; A and C are 1.6 apart, past max_distance
    assert_eq!(sgm.graph().edge_count(), 4);
    let opts = EpisodeOptions {
        grow_graph: false,
        ..EpisodeOptions::TRAIN
    };
    let out = agent
        .run_episode(&mut env, opts, &mut Rngs::new(1).episode())
        .unwrap();
    assert_eq!(out.removed_edges, 2);
    let sgm = &mut agent.memory_mut().unwrap().sgm;
    assert_eq!(sgm.vetoes().edges.len(), if keep_removed { 2 } else { 0 });
    sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
        .unwrap();
    let x = |n| sgm.graph().state(n).unwrap()[0];
    let mut e: Vec<(f32, f32)> = sgm.graph().edges().map(|(a, b, _)| (x(a), x(b))).collect();
    e.sort_by(|a, b| a.partial_cmp(b).unwrap());
    e
}

#[test]
fn kept_removals_stay_removed_through_a_rebuild() {
    let all = vec![(0.0, 0.8), (0.8, 0.0), (0.8, 1.6), (1.6, 0.8)];
    // the SPEC's cleanup: the rebuild makes A <-> B again
    assert_eq!(edges_after_cleanup_and_rebuild(false), all);
    // kept for good: only B <-> C
    assert_eq!(
        edges_after_cleanup_and_rebuild(true),
        vec![(0.8, 1.6), (1.6, 0.8)]
    );
}

/// The least x among the graph's nodes after one 10-step episode along x (0, 0.6, ..., 6.0)
/// with a replay buffer of 5 transitions, then a rebuild.
fn leftmost_node_after_rebuild(rebuild_from: RebuildFrom) -> f32 {
    let mut env = Scripted {
        speed: 0.6,
        goal_x: 20.0,
        limit: 10,
        nan_at: None,
        steps: 0,
    };
    let sgm = SgmConfig {
        rebuild_from,
        reservoir_capacity: 100,
        ..SgmConfig::default()
    };
    let mut agent = agent_with(&env, Some((sgm, PlannerConfig::default())), 5);
    let opts = EpisodeOptions {
        grow_graph: false,
        ..EpisodeOptions::TRAIN
    };
    agent
        .run_episode(&mut env, opts, &mut Rngs::new(1).episode())
        .unwrap();
    assert_eq!(agent.replay().len(), 5);
    if let Some(r) = agent.visited() {
        // the start and the ten states after it, in the order visited
        let xs: Vec<f32> = r.states().iter().map(|s| s[0]).collect();
        let want: Vec<f32> = (0..=10).map(|i| 0.6 * i as f32).collect();
        assert_eq!(xs, want);
    }
    agent.rebuild_graph(&env).unwrap();
    let graph = &agent.memory().unwrap().sgm.graph();
    graph
        .nodes()
        .map(|(_, s)| s[0])
        .fold(f32::INFINITY, f32::min)
}

#[test]
fn a_reservoir_remembers_what_the_buffer_forgot() {
    // the buffer keeps transitions 6 to 10: states from 3.0 on
    assert_eq!(leftmost_node_after_rebuild(RebuildFrom::Buffer), 0.6 * 5.0);
    assert_eq!(leftmost_node_after_rebuild(RebuildFrom::Reservoir), 0.0);
}
