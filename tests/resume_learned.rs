//! A run checkpointed and resumed ends bit for bit where the uninterrupted run ends, with HER
//! and with each learned distance (whose graph keeps node-to-node distances the critic has
//! moved on from, so the checkpoint must keep them), and with the graph memory's options
//! (a reservoir of visited states, cleanup's removals kept for good).

use hgb_core::agent::AgentKind;
use hgb_core::distance::DistanceKind;
use hgb_core::experiment::{Config, Phase, Runner};
use hgb_core::graph_file::GraphFile;
use hgb_core::native::NativeBackend;
use hgb_core::replay::HerConfig;
use hgb_core::sgm::RebuildFrom;
use hgb_envs::PointEnv;

fn config(kind: DistanceKind, her: bool) -> Config {
    let mut c = Config::with_distance(AgentKind::Hgb, kind);
    c.experiment.seed = 5;
    c.experiment.collect_episodes = 40;
    c.experiment.iterations = 15;
    c.experiment.graph_reconstruct_freq = 3;
    c.ddpg.hidden = vec![16, 16];
    if kind.is_learned() {
        // a barely trained critic's distances differ little between states: a fine TWC
        // threshold still gives a graph of many nodes, whose distance table must survive
        // (unclipped: a distributional critic's untrained distances are all near 50 bins)
        c.sgm.tau = 0.002;
        c.sgm.clip_twc = false;
    }
    c.ddpg.her = her.then_some(HerConfig::future(4));
    c
}

/// Everything a run leaves: the episode records (wall time aside), the weights, the graph.
fn outcome(r: &Runner<NativeBackend>) -> (Vec<String>, Vec<u8>, Vec<u8>, String) {
    let records = r
        .records()
        .iter()
        .map(|e| {
            format!(
                "{} {} {} {} {} {} {:?} {:?}",
                e.episode,
                e.success,
                e.ret,
                e.steps,
                e.graph_nodes,
                e.graph_edges,
                e.critic_loss,
                e.actor_loss
            )
        })
        .collect();
    let ddpg = r.agent().ddpg();
    let graph = r.agent().memory().unwrap().graph();
    (
        records,
        ddpg.actor()
            .to_safetensors(ddpg.backend(), "actor")
            .unwrap(),
        ddpg.critics_to_safetensors().unwrap(),
        GraphFile::from_graph(graph, "oneline-mid", r.agent().distance_kind()).to_json(),
    )
}

fn run(config: &Config, episodes: usize, stop_at: Option<usize>) -> Runner<NativeBackend> {
    let mut env = PointEnv::variant("oneline-mid").unwrap();
    let spec = hgb_core::env::GoalEnv::spec(&env);
    let mut r = Runner::new(NativeBackend, config.clone(), spec).unwrap();
    r.collect(&mut PointEnv::collection()).unwrap();
    for i in 0..episodes {
        if stop_at == Some(i) {
            let bytes = r.checkpoint().unwrap();
            r = Runner::resume(NativeBackend, config.clone(), spec, &bytes).unwrap();
        }
        r.episode(&mut env, Phase::Train).unwrap();
    }
    r
}

#[test]
fn resume_is_bit_identical_with_her_and_each_learned_distance() {
    for (kind, her) in [
        (DistanceKind::Distributional, true),
        (DistanceKind::True, true),
        (DistanceKind::Critic, false),
        (DistanceKind::Critic, true),
        (DistanceKind::Ensemble, false),
    ] {
        let c = config(kind, her);
        let reference = run(&c, 8, None);
        // 4 is past a rebuild (episode 3) and before the next (episode 6)
        let resumed = run(&c, 8, Some(4));
        let (a, b) = (outcome(&reference), outcome(&resumed));
        let what = format!("{kind}, HER {her}");
        assert_eq!(a.0, b.0, "{what}: episode records differ");
        assert!(a.1 == b.1, "{what}: actor differs");
        assert!(a.2 == b.2, "{what}: critics differ");
        assert_eq!(a.3, b.3, "{what}: graph differs");
        assert!(
            reference.agent().memory().unwrap().graph().node_count() > 10,
            "{what}: the graph is empty, the test shows nothing"
        );
    }
}

#[test]
fn resume_is_bit_identical_with_a_reservoir_and_kept_removals() {
    let mut c = config(DistanceKind::True, false);
    // enough collection for a graph that plans, and so for cleanups
    c.experiment.collect_episodes = 400;
    c.sgm.rebuild_from = RebuildFrom::Reservoir;
    // fewer than the run visits: the reservoir evicts
    c.sgm.reservoir_capacity = 1000;
    c.planner.keep_removed_after = 2;
    let reference = run(&c, 8, None);
    let resumed = run(&c, 8, Some(4));
    let (a, b) = (outcome(&reference), outcome(&resumed));
    assert_eq!(a.0, b.0, "episode records differ");
    assert!(a.1 == b.1 && a.2 == b.2, "networks differ");
    assert_eq!(a.3, b.3, "graph differs");
    let memory = |r: &Runner<NativeBackend>| {
        let agent = r.agent();
        (
            agent.memory().unwrap().sgm().vetoes().clone(),
            agent.visited().unwrap().clone(),
        )
    };
    let (vetoes, visited) = memory(&reference);
    assert_eq!(
        (&vetoes, &visited),
        (&memory(&resumed).0, &memory(&resumed).1)
    );
    assert!(
        !vetoes.strikes.is_empty(),
        "no cleanup happened: the test shows nothing"
    );
    assert!(
        visited.seen() > 1000 && visited.len() == 1000,
        "{}",
        visited.seen()
    );
}
