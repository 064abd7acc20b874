//! The graph memory's options beyond the thesis: cleanup's removals kept through rebuilds
//! (`planner.keep_removed_after`, counting every removal or only removals in a row), rebuilds from a reservoir of every visited state instead
//! of the replay buffer (`sgm.rebuild_from = "reservoir"`), a plan towards the goal when
//! no path reaches it (`planner.fallback = "nearest"`), and waypoints reached only when the
//! env's success test says so (`planner.reached = "success"`).

use crate::common::{Scripted, agent_with, episode_on_the_graph};
use hgb_core::agent::EpisodeOutcome;
use hgb_core::graph::euclidean;
use hgb_core::planner::{Fallback, PlannerConfig, Reached};
use hgb_core::sgm::{RebuildFrom, SgmConfig};

/// The edges `(from x, to x)` after each of `episodes` episodes of an agent that cannot move
/// and fails the edge A -> B of the plan A (0) -> B (0.8) -> C (1.6), each episode followed by
/// a rebuild from the same three states (the last episode's B at `b_last`, 0.8 before), with
/// the edges cleanup removed in the episode.
fn edges_after_cleanups_and_rebuilds(
    keep_removed_after: usize,
    episodes: usize,
    b_last: f32,
) -> Vec<(usize, Vec<(f32, f32)>)> {
    let mut env = Scripted::new(0.0, 1.7, 10);
    let planner = PlannerConfig {
        keep_removed_after,
        ..PlannerConfig::default()
    };
    let mut agent = agent_with(&env, Some((SgmConfig::default(), planner)), 1000);
    let mut after = Vec::new();
    for e in 0..episodes {
        let b = if e + 1 == episodes { b_last } else { 0.8 };
        let states: Vec<Vec<f32>> = [0.0, b, 1.6].iter().map(|&x| vec![x, 0.0]).collect();
        let sgm = &mut agent.memory_mut().unwrap().sgm_mut();
        sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
            .unwrap();
        if e == 0 {
            // 0.8 apart: A <-> B and B <-> C; A and C are 1.6 apart, past max_distance
            assert_eq!(sgm.graph().edge_count(), 4);
        }
        let out = episode_on_the_graph(&mut agent, &mut env);
        let sgm = &mut agent.memory_mut().unwrap().sgm_mut();
        sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
            .unwrap();
        let x = |n| sgm.graph().state(n).unwrap()[0];
        let mut edges: Vec<(f32, f32)> =
            sgm.graph().edges().map(|(a, b, _)| (x(a), x(b))).collect();
        edges.sort_by(|a, b| a.partial_cmp(b).unwrap());
        after.push((out.removed_edges, edges));
    }
    after
}

#[test]
fn removals_are_kept_through_rebuilds_once_counted_often_enough() {
    let all = vec![(0.0, 0.8), (0.8, 0.0), (0.8, 1.6), (1.6, 0.8)];
    let bc = vec![(0.8, 1.6), (1.6, 0.8)];
    // the SPEC's cleanup: every rebuild makes A <-> B again, and every episode removes it
    assert_eq!(
        edges_after_cleanups_and_rebuilds(0, 3, 0.8),
        vec![(2, all.clone()); 3]
    );
    // kept at the first removal: only B <-> C from then on; with no path left, the second
    // episode removes nothing
    assert_eq!(
        edges_after_cleanups_and_rebuilds(1, 2, 0.8),
        vec![(2, bc.clone()), (0, bc.clone())]
    );
    // kept at the second: the first rebuild restores A <-> B, the second does not
    assert_eq!(
        edges_after_cleanups_and_rebuilds(2, 2, 0.8),
        vec![(2, all.clone()), (2, bc)]
    );
    // B 0.1 from where it was (within tau both ways) is the same place: the second removal
    // counts, and the veto holds against the moved B too
    let moved = vec![(0.9, 1.6), (1.6, 0.9)];
    assert_eq!(
        edges_after_cleanups_and_rebuilds(2, 2, 0.9),
        vec![(2, all), (2, moved)]
    );
}

/// The least x among the graph's nodes after one 10-step episode along x (0, 0.6, ..., 6.0)
/// with a replay buffer of 5 transitions, then a rebuild.
fn leftmost_node_after_rebuild(rebuild_from: RebuildFrom) -> f32 {
    let mut env = Scripted::new(0.6, 20.0, 10);
    let sgm = SgmConfig {
        rebuild_from,
        reservoir_capacity: 100,
        ..SgmConfig::default()
    };
    let mut agent = agent_with(&env, Some((sgm, PlannerConfig::default())), 5);
    episode_on_the_graph(&mut agent, &mut env);
    assert_eq!(agent.replay().len(), 5);
    if let Some(r) = agent.visited() {
        // the start and the ten states after it, in the order visited
        let xs: Vec<f32> = r.states().iter().map(|s| s[0]).collect();
        let want: Vec<f32> = (0..=10).map(|i| 0.6 * i as f32).collect();
        assert_eq!(xs, want);
    }
    agent.rebuild_graph(&env).unwrap();
    let graph = &agent.memory().unwrap().graph();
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

#[test]
fn a_graph_switched_on_fills_its_reservoir_from_the_buffer_with_each_state_once() {
    let mut env = Scripted::new(0.6, 20.0, 10);
    let mut agent = agent_with(&env, None, 100);
    episode_on_the_graph(&mut agent, &mut env);
    assert_eq!(agent.replay().len(), 10);
    let sgm = SgmConfig {
        rebuild_from: RebuildFrom::Reservoir,
        reservoir_capacity: 100,
        ..SgmConfig::default()
    };
    agent.set_memory(Some((sgm, PlannerConfig::default())));
    // ten transitions, eleven states: a transition's end is the next one's start
    let r = agent.visited().unwrap();
    let xs: Vec<f32> = r.states().iter().map(|s| s[0]).collect();
    let want: Vec<f32> = (0..=10).map(|i| 0.6 * i as f32).collect();
    assert_eq!((xs, r.seen()), (want, 11));
}

/// One episode of `limit` steps of an agent that cannot move, at x = 0, with the goal at
/// `(goal_x, 0)`, on a graph of nodes at `xs` along the x axis, the pairs `joined` joined
/// both ways (weighted by their distance); no growth.
fn still_episode(
    planner: PlannerConfig,
    goal_x: f32,
    limit: usize,
    xs: &[f32],
    joined: &[(usize, usize)],
) -> EpisodeOutcome {
    let mut env = Scripted {
        speed: 0.0,
        goal_x,
        limit,
        nan_at: None,
        steps: 0,
    };
    let mut agent = agent_with(&env, Some((SgmConfig::default(), planner)), 100);
    let graph = agent.memory_mut().unwrap().sgm_mut().graph_mut();
    let nodes: Vec<_> = xs.iter().map(|&x| graph.add_node(vec![x, 0.0])).collect();
    for &(a, b) in joined {
        let w = (xs[a] - xs[b]).abs();
        graph.set_edge(nodes[a], nodes[b], w).unwrap();
        graph.set_edge(nodes[b], nodes[a], w).unwrap();
    }
    episode_on_the_graph(&mut agent, &mut env)
}

/// The first plan of an episode on A (0) <-> B (0.8), C (1.6) apart, the goal at C.
fn first_plan_without_a_path(fallback: Fallback) -> Option<Vec<usize>> {
    let planner = PlannerConfig {
        fallback,
        ..PlannerConfig::default()
    };
    let out = still_episode(planner, 1.6, 3, &[0.0, 0.8, 1.6], &[(0, 1)]);
    let ends = out.first_ends.unwrap();
    assert!(ends.start.is_some() && ends.goal.is_some());
    out.first_plan
}

#[test]
fn the_nearest_fallback_heads_along_the_graph_when_no_path_reaches_the_goal() {
    assert_eq!(first_plan_without_a_path(Fallback::Goal), None);
    assert_eq!(
        first_plan_without_a_path(Fallback::Nearest),
        Some(vec![0, 1])
    );
}

/// (waypoints reached, edges removed) in one 12-step episode of an agent that cannot move,
/// at x = 0, on the plan A (0.3) -> B (1.1): A is within `close_enough` (0.5) of it, but
/// the scripted env's success test never passes (as for a node behind a wall).
fn reached_and_removed(reached: Reached) -> (usize, usize) {
    let planner = PlannerConfig {
        reached,
        ..PlannerConfig::default()
    };
    let out = still_episode(planner, 1.1, 12, &[0.3, 1.1], &[(0, 1)]);
    (out.waypoints_reached, out.removed_edges)
}

#[test]
fn with_the_success_rule_a_node_the_agent_is_not_at_is_not_reached_and_no_edge_is_blamed() {
    // the SPEC's rule: A counts as reached, the agent fails A -> B, cleanup removes it both ways
    assert_eq!(reached_and_removed(Reached::Distance), (1, 2));
    // the success rule: the agent is still heading for A when its tries run out; no edge
    // led to A, so none is removed
    assert_eq!(reached_and_removed(Reached::Success), (0, 0));
}

/// One episode of an agent moving 0.2 a step along x on the plan A (0) -> B (0.8) -> C (1.6),
/// after cleanup has removed A <-> B once (`keep_removed_after = 2`, and a rebuild made the
/// edge again); then cleanup removes A <-> B once more, and the graph is rebuilt. Returns
/// the strikes counted after the episode, and whether A -> B is in the last graph.
fn strikes_and_edge_after_travelling(in_a_row: bool) -> (usize, bool) {
    let mut env = Scripted::new(0.2, 1.6, 12);
    let planner = PlannerConfig {
        keep_removed_after: 2,
        removals_in_a_row: in_a_row,
        ..PlannerConfig::default()
    };
    let mut agent = agent_with(&env, Some((SgmConfig::default(), planner)), 100);
    let states: Vec<Vec<f32>> = [0.0, 0.8, 1.6].iter().map(|&x| vec![x, 0.0]).collect();
    let remove_a_b_and_rebuild = |sgm: &mut hgb_core::sgm::Sgm| {
        let at = |x: f32| sgm.graph().nodes().find(|(_, s)| s[0] == x).unwrap().0;
        let (a, b) = (at(0.0), at(0.8));
        let both = [(a, b), (b, a)];
        assert_eq!(
            sgm.remove_edges_counted(&both, 2, planner.caps(), &euclidean)
                .unwrap(),
            both
        );
        sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
            .unwrap();
    };
    let sgm = &mut agent.memory_mut().unwrap().sgm_mut();
    sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
        .unwrap();
    remove_a_b_and_rebuild(sgm);
    assert_eq!(sgm.graph().edge_count(), 4, "one removal is not kept");
    let out = episode_on_the_graph(&mut agent, &mut env);
    // B at step 2 (x = 0.4), C at step 6 (x = 1.2): both within close_enough, no cleanup
    assert_eq!((out.waypoints_reached, out.removed_edges), (3, 0));
    let sgm = &mut agent.memory_mut().unwrap().sgm_mut();
    let strikes = sgm.vetoes().strikes.len();
    remove_a_b_and_rebuild(sgm);
    let x = |n| sgm.graph().state(n).unwrap()[0];
    let a_b = sgm
        .graph()
        .edges()
        .any(|(f, t, _)| (x(f), x(t)) == (0.0, 0.8));
    (strikes, a_b)
}

#[test]
fn counting_removals_in_a_row_a_travelled_edge_starts_its_count_again() {
    // every removal counts: the one before the episode and the one after make two, a veto
    assert_eq!(strikes_and_edge_after_travelling(false), (2, false));
    // in a row: travelling A -> B cleared both ways' counts, so the removal after the
    // episode is a first one again, and the rebuild makes the edge again
    assert_eq!(strikes_and_edge_after_travelling(true), (0, true));
}
