//! `sgm.kept_node_rebuilds`: a graph whose rebuilds keep its nodes (`sgm.rebuild_keeps_nodes`)
//! lets a node go once that many rebuilds in a row did not offer its state (it left the
//! buffer), so that the graph can shrink again; the count is part of a checkpoint.

use crate::common::{Sled, train_records};
use hgb_core::agent::AgentKind;
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{Config, EpisodeRecord, Runner};
use hgb_core::native::NativeBackend;

/// A small HGB-DDPG whose buffer holds a few episodes and whose graph is rebuilt after each.
fn config(kept_node_rebuilds: Option<usize>) -> Config {
    let mut c = Config::new(AgentKind::Hgb);
    c.ddpg.hidden = vec![16];
    c.ddpg.batch_size = 16;
    c.ddpg.buffer_capacity = 64;
    c.experiment.collect_episodes = 10;
    c.experiment.iterations = 5;
    c.experiment.graph_reconstruct_freq = 1;
    c.sgm.rebuild_keeps_nodes = true;
    c.sgm.kept_node_rebuilds = kept_node_rebuilds;
    c
}

#[test]
fn kept_nodes_go_after_their_rebuilds_without_their_states_and_the_count_resumes_exactly() {
    let (mut a, mut b) = (Sled::new(), Sled::new());
    let mut forever = Runner::new(NativeBackend, config(None), a.spec()).unwrap();
    let mut limited = Runner::new(NativeBackend, config(Some(2)), b.spec()).unwrap();
    forever.collect(&mut a).unwrap();
    limited.collect(&mut b).unwrap();
    let kept_for_good = train_records(&mut forever, &mut a, 30);
    let with_limit = train_records(&mut limited, &mut b, 30);
    let nodes = |r: &[EpisodeRecord]| r.iter().map(|e| e.graph_nodes).collect::<Vec<_>>();
    // kept for good, the graph never shrinks; with the limit it does, and ends smaller
    let grown = nodes(&kept_for_good);
    assert!(grown.windows(2).all(|w| w[1] >= w[0]), "{grown:?}");
    let limited_nodes = nodes(&with_limit);
    assert!(
        limited_nodes.windows(2).any(|w| w[1] < w[0]),
        "{limited_nodes:?}"
    );
    assert!(limited_nodes[29] < grown[29], "{limited_nodes:?} {grown:?}");
    let unseen = limited.agent().memory().unwrap().sgm().unseen().clone();
    assert!(!unseen.is_empty());
    assert!(unseen.iter().all(|(_, n)| (1..=2).contains(n)));
    // resumed from a checkpoint, the counts and the run go on as they would have
    let bytes = limited.checkpoint().unwrap();
    let mut back =
        Runner::resume(NativeBackend, limited.config().clone(), b.spec(), &bytes).unwrap();
    assert_eq!(back.agent().memory().unwrap().sgm().unseen(), &unseen);
    assert_eq!(
        train_records(&mut limited, &mut b, 5),
        train_records(&mut back, &mut Sled::new(), 5)
    );
}
