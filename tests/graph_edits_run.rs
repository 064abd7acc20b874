//! Hand edits of a training run's graph: applied at an episode boundary, kept through the
//! rebuilds that follow, and part of what a checkpoint resumes bit for bit, whether they were
//! scheduled (`hgb train --edits`) or made live and then recovered from the edits file after
//! a crash. With the true distance and with the critic's (HER on).

use hgb_core::agent::AgentKind;
use hgb_core::distance::{Distance, DistanceKind};
use hgb_core::edits::{Edit, GraphEdit};
use hgb_core::experiment::{Config, Phase, Runner};
use hgb_core::graph_file::GraphFile;
use hgb_core::native::NativeBackend;
use hgb_core::replay::HerConfig;
use hgb_envs::PointEnv;

const ENV: &str = "oneline-mid";

fn config(kind: DistanceKind) -> Config {
    let mut c = Config::with_distance(AgentKind::Hgb, kind);
    c.experiment.seed = 3;
    c.experiment.collect_episodes = 40;
    c.experiment.iterations = 15;
    c.experiment.graph_reconstruct_freq = 3;
    c.ddpg.hidden = vec![16, 16];
    c.ddpg.her = Some(HerConfig::future(4));
    if kind.is_learned() {
        // as in tests/resume_learned.rs: a barely trained critic needs a fine threshold for
        // a graph of many nodes
        c.sgm.tau = 0.002;
        c.sgm.clip_twc = false;
    }
    c
}

fn env() -> PointEnv {
    PointEnv::variant(ENV).unwrap()
}

fn spec() -> hgb_core::env::EnvSpec {
    hgb_core::env::GoalEnv::spec(&env())
}

fn start(config: &Config) -> Runner<NativeBackend> {
    let mut r = Runner::new(NativeBackend, config.clone(), spec()).unwrap();
    r.collect(&mut PointEnv::collection()).unwrap();
    r
}

/// Everything a run leaves: the episode records (wall time aside), the weights, the graph
/// and the edits it applied.
fn outcome(r: &Runner<NativeBackend>) -> (Vec<String>, Vec<u8>, String, Vec<Edit>) {
    let records = r
        .records()
        .iter()
        .map(|e| {
            format!(
                "{} {} {} {} {} {:?}",
                e.success, e.ret, e.steps, e.graph_nodes, e.graph_edges, e.critic_loss
            )
        })
        .collect();
    let ddpg = r.agent().ddpg();
    let graph = r.agent().memory().unwrap().graph();
    (
        records,
        ddpg.critics_to_safetensors().unwrap(),
        GraphFile::from_graph(graph, ENV, r.agent().distance_kind()).to_json(),
        r.edits().to_vec(),
    )
}

/// Three edits of the graph the run has after `episodes` episodes: remove both ways an edge
/// that exists both ways, remove a node apart from it, add (or reweigh) an edge between two
/// other nodes.
fn edits_after(config: &Config, episodes: usize) -> Vec<GraphEdit> {
    let mut r = start(config);
    let mut e = env();
    for _ in 0..episodes {
        r.episode(&mut e, Phase::Train).unwrap();
    }
    let g = r.agent().memory().unwrap().graph();
    let state = |n| g.state(n).unwrap().to_vec();
    let (a, b, _) = g
        .edges()
        .find(|&(a, b, _)| g.edge_weight(b, a).is_some())
        .expect("an edge both ways");
    let nodes: Vec<_> = g.nodes().map(|(n, _)| n).collect();
    let c = *nodes.iter().rev().find(|&&n| n != a && n != b).unwrap();
    let mut others = nodes.iter().filter(|n| ![a, b, c].contains(n));
    let (from, to) = (*others.next().unwrap(), *others.next().unwrap());
    vec![
        GraphEdit::RemoveEdge {
            from: state(a),
            to: state(b),
            both: true,
        },
        GraphEdit::RemoveNode { state: state(c) },
        GraphEdit::AddEdge {
            from: state(from),
            to: state(to),
            weight: Some(50.0),
        },
    ]
}

fn at(episode: usize, edits: &[GraphEdit]) -> Vec<Edit> {
    edits
        .iter()
        .map(|e| Edit {
            episode,
            edit: e.clone(),
        })
        .collect()
}

const KINDS: [DistanceKind; 2] = [DistanceKind::True, DistanceKind::Critic];

#[test]
fn scheduled_edits_hold_through_rebuilds_and_resume_bit_identical() {
    for kind in KINDS {
        let c = config(kind);
        let edits = edits_after(&c, 2);
        let run = |stop_at: Option<usize>| {
            let mut r = start(&c);
            r.schedule(at(2, &edits)).unwrap();
            let mut e = env();
            for i in 0..8 {
                if stop_at == Some(i) {
                    let bytes = r.checkpoint().unwrap();
                    r = Runner::resume(NativeBackend, c.clone(), spec(), &bytes).unwrap();
                }
                r.episode(&mut e, Phase::Train).unwrap();
            }
            r
        };
        let reference = run(None);
        assert_eq!(reference.edits(), at(2, &edits), "{kind}");
        // 1: the edits still pending in the checkpoint; 4: applied, between two rebuilds
        for stop in [1, 4] {
            assert!(
                outcome(&reference) == outcome(&run(Some(stop))),
                "{kind}: resumed at {stop}, the run differs"
            );
        }

        // the edits changed the run, and the rebuilds at 3 and 6 kept them
        let mut plain = start(&c);
        let mut e = env();
        for _ in 0..8 {
            plain.episode(&mut e, Phase::Train).unwrap();
        }
        assert_ne!(
            outcome(&plain).0,
            outcome(&reference).0,
            "{kind}: edits changed nothing"
        );
        let agent = reference.agent();
        let env = env();
        let d = agent.distance(&env);
        let sgm = agent.memory().unwrap().sgm();
        let tau = sgm.config().tau;
        // the critic that grew the graph has trained since: only the true distance can be
        // asked again; with the critic's, the states themselves must stay out
        let same = |x: &[f32], y: &[f32]| {
            x == y
                || (kind == DistanceKind::True
                    && d.one(x, y).unwrap() <= tau
                    && d.one(y, x).unwrap() <= tau)
        };
        let g = sgm.graph();
        let GraphEdit::RemoveNode { state: removed } = &edits[1] else {
            unreachable!()
        };
        assert!(
            g.nodes().all(|(_, s)| !same(s, removed)),
            "{kind}: a node the same as the removed one came back"
        );
        let GraphEdit::RemoveEdge { from: a, to: b, .. } = &edits[0] else {
            unreachable!()
        };
        for (u, v, _) in g.edges() {
            let (su, sv) = (g.state(u).unwrap(), g.state(v).unwrap());
            assert!(
                !((same(su, a) && same(sv, b)) || (same(su, b) && same(sv, a))),
                "{kind}: a removed edge came back as {} -> {}",
                u.index(),
                v.index()
            );
        }
    }
}

#[test]
fn live_edits_recovered_from_the_edits_file_resume_bit_identical() {
    for kind in KINDS {
        let c = config(kind);
        let edits = edits_after(&c, 5);
        let live = |r: &mut Runner<NativeBackend>| {
            for e in &edits {
                r.edit(e.clone(), &env()).unwrap();
            }
        };
        let mut e = env();
        let mut reference = start(&c);
        for i in 0..8 {
            if i == 5 {
                live(&mut reference);
            }
            reference.episode(&mut e, Phase::Train).unwrap();
        }

        // the killed process: a checkpoint before episode 4, the live edits before 5 in its
        // edits file, killed during episode 6
        let mut killed = start(&c);
        let mut bytes = Vec::new();
        for i in 0..6 {
            if i == 4 {
                bytes = killed.checkpoint().unwrap();
            }
            if i == 5 {
                live(&mut killed);
            }
            killed.episode(&mut e, Phase::Train).unwrap();
        }
        let written = killed.edits().to_vec();
        assert_eq!(written, at(5, &edits));
        let mut resumed = Runner::resume(NativeBackend, c.clone(), spec(), &bytes).unwrap();
        resumed.recover_edits(written.clone()).unwrap();
        for _ in 4..8 {
            resumed.episode(&mut e, Phase::Train).unwrap();
        }
        assert!(
            outcome(&reference) == outcome(&resumed),
            "{kind}: recovered from the edits file, the run differs"
        );

        // an edits file that lacks the checkpoint's own edits is refused
        let bytes = killed.checkpoint().unwrap();
        let mut r = Runner::resume(NativeBackend, c.clone(), spec(), &bytes).unwrap();
        let err = r
            .recover_edits(written[1..].to_vec())
            .unwrap_err()
            .to_string();
        assert!(err.contains("does not begin with"), "{err}");
    }
}
