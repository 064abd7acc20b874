//! Graph nodes of an env whose observations are not goals (PointMaze's position and velocity
//! against a position): a node is its goal, then the observation it was seen in
//! (`EnvSpec::node`), the actor is handed the goal part of a waypoint, and a learned distance
//! plans there too.

use crate::common::Sled;
use hgb_core::agent::AgentKind;
use hgb_core::distance::DistanceKind;
use hgb_core::env::{EnvSpec, GoalEnv};
use hgb_core::experiment::{Config, Phase, Runner};
use hgb_core::graph::euclidean;
use hgb_core::native::NativeBackend;

fn config(kind: DistanceKind) -> Config {
    let mut c = Config::with_distance(AgentKind::Hgb, kind);
    c.ddpg.hidden = vec![16];
    c.experiment.collect_episodes = 20;
    c.experiment.episodes = 4;
    c.experiment.iterations = 10;
    c.experiment.graph_reconstruct_freq = 2;
    c
}

#[test]
fn a_node_is_its_goal_then_its_observation() {
    let spec = Sled::new().spec();
    assert!(spec.nodes_keep_observations());
    assert_eq!(spec.node_dim(), 6);
    let node = spec.node(&[1.0, 2.0], &[1.0, 2.0, 0.5, -0.5]);
    assert_eq!(&*node, &[1.0, 2.0, 1.0, 2.0, 0.5, -0.5]);
    assert_eq!(spec.node_goal(&node), &[1.0, 2.0]);
    assert_eq!(spec.node_observation(&node), &[1.0, 2.0, 0.5, -0.5]);
    // where observations are goals, a node is the goal itself, borrowed
    let point = EnvSpec { obs_dim: 2, ..spec };
    assert!(!point.nodes_keep_observations());
    assert!(matches!(
        point.node(&[1.0, 2.0], &[1.0, 2.0]),
        std::borrow::Cow::Borrowed(_)
    ));
    assert_eq!(point.node_observation(&[1.0, 2.0]), &[1.0, 2.0]);
}

/// Every node of `runner`'s graph, at least `at_least` of them: six numbers, a goal and the
/// observation of the same state (the sled's position is both), and a state the run stored.
fn assert_nodes_are_visited_states(runner: &Runner<NativeBackend>, at_least: usize) {
    let graph = runner.agent().memory().unwrap().graph();
    assert!(
        graph.node_count() >= at_least,
        "{} nodes",
        graph.node_count()
    );
    let stored: Vec<Vec<f32>> = runner
        .agent()
        .replay()
        .iter()
        .flat_map(|t| [t.obs.to_vec(), t.next_obs.to_vec()])
        .collect();
    for (_, s) in graph.nodes() {
        assert_eq!(s.len(), 6);
        assert_eq!(
            s[..2],
            s[2..4],
            "the goal is the observation's position: {s:?}"
        );
        assert!(
            stored.iter().any(|o| o[..] == s[2..]),
            "{s:?} was not stored"
        );
    }
}

#[test]
fn the_true_distance_weighs_edges_by_the_goals() {
    let mut env = Sled::new();
    let mut runner = Runner::new(NativeBackend, config(DistanceKind::True), env.spec()).unwrap();
    runner.collect(&mut env).unwrap();
    for _ in 0..4 {
        runner.episode(&mut env, Phase::Train).unwrap();
    }
    assert_nodes_are_visited_states(&runner, 10);
    let graph = runner.agent().memory().unwrap().graph();
    assert!(graph.edge_count() > 0);
    for (a, b, w) in graph.edges() {
        let (a, b) = (graph.state(a).unwrap(), graph.state(b).unwrap());
        assert_eq!(w, euclidean(&a[..2], &b[..2]));
        assert!(w < 1.0, "max_distance");
    }
}

#[test]
fn a_learned_distance_plans_where_observations_are_not_goals() {
    let mut env = Sled::new();
    let mut runner = Runner::new(NativeBackend, config(DistanceKind::Critic), env.spec()).unwrap();
    runner.collect(&mut env).unwrap();
    for _ in 0..4 {
        runner.episode(&mut env, Phase::Train).unwrap();
    }
    // an untrained critic's distances are all near 0, so its graph may be a single node
    assert_nodes_are_visited_states(&runner, 1);
    // the critic measures from one node's observation to the other's goal
    let agent = runner.agent();
    let graph = agent.memory().unwrap().graph();
    let d = agent.distance(&env);
    let nodes: Vec<&[f32]> = graph.nodes().map(|(_, s)| s).collect();
    for (a, b) in nodes.iter().zip(nodes.iter().rev()).take(20) {
        let fresh = hgb_core::distance::Distance::batch(&d, &[(a, b)]).unwrap()[0];
        let goal_only = hgb_core::distance::Distance::batch(&d, &[(a, &b[..2])]).unwrap()[0];
        assert_eq!(fresh, goal_only, "only the goal of `to` is read");
        assert!(fresh.is_finite() && fresh >= 0.0);
    }
    // and a checkpoint of it resumes
    let bytes = runner.checkpoint().unwrap();
    let mut again =
        Runner::resume(NativeBackend, runner.config().clone(), env.spec(), &bytes).unwrap();
    let (a, _) = runner.episode(&mut env, Phase::Train).unwrap();
    let mut env2 = Sled::new();
    let (b, _) = again.episode(&mut env2, Phase::Train).unwrap();
    assert_eq!(
        (a.success, a.steps, a.graph_nodes),
        (b.success, b.steps, b.graph_nodes)
    );
}
