//! Out-of-distribution runs (`hgb::run::ood`): a finished H-DDPG run continued as HGB-DDPG on a
//! harder env (the thesis's protocol) plans on a graph rebuilt from the pretrained run's
//! replay buffer, says where its weights came from, and is the same run when repeated.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use hgb::run::config::RunConfig;
use hgb::run::ood::{OodMode, OodOptions, continue_on, is_pretrained};
use hgb::run::train::{Outcome, Summary, TrainOptions, resume, train};
use hgb_core::agent::AgentKind;
use serde_json::Value;

fn pretrain_config() -> RunConfig {
    let overrides: Vec<String> = [
        "agent=hddpg",
        "run.env=empty-close",
        "experiment.collect_episodes=60",
        "experiment.episodes=5",
        "experiment.iterations=20",
        // 5 % 4 != 0: only the rebuild at the start of an ood run fills the new graph
        "experiment.graph_reconstruct_freq=4",
        "experiment.seed=3",
        "run.snapshot_every=0",
    ]
    .map(String::from)
    .to_vec();
    RunConfig::from_toml("", &overrides).unwrap()
}

fn pretrain(dir: &Path) {
    let opts = TrainOptions {
        out: dir.to_path_buf(),
        ..TrainOptions::default()
    };
    assert!(matches!(
        train(&pretrain_config(), &opts).unwrap(),
        Outcome::Finished(_)
    ));
}

fn ood(pretrained: &Path, agent: Option<AgentKind>, mode: OodMode, out: &Path) {
    try_ood(pretrained, agent, mode, out).unwrap();
}

fn try_ood(
    pretrained: &Path,
    agent: Option<AgentKind>,
    mode: OodMode,
    out: &Path,
) -> hgb::error::Result<Summary> {
    continue_on(&OodOptions {
        pretrained: pretrained.to_path_buf(),
        env: "oneline-far".into(),
        agent,
        mode,
        episodes: 3,
        out: out.to_path_buf(),
        force: false,
    })
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `episodes.csv` without its wall-time column.
fn episodes(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_seconds").unwrap();
    text.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect()
}

fn column(rows: &[String], name: &str) -> Vec<f64> {
    let at = rows[0].split(',').position(|h| h == name).unwrap();
    rows[1..]
        .iter()
        .map(|r| r.split(',').nth(at).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn an_hddpg_run_continues_as_hgb_on_a_graph_of_its_buffer() {
    let tmp = tempfile::tempdir().unwrap();
    let pre = tmp.path().join("pre");
    pretrain(&pre);

    for mode in [OodMode::Frozen, OodMode::Finetune] {
        let out = tmp.path().join(format!("hgb-{}", mode.name()));
        ood(&pre, Some(AgentKind::Hgb), mode, &out);
        let record = json(&out.join("ood.json"));
        assert_eq!(record["pretrained_agent"], "hddpg");
        assert_eq!(record["agent"], "hgb");
        assert_eq!(json(&out.join("summary.json"))["agent"], "hgb");
        let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
        assert!(config.contains("agent = \"hgb\""), "{config}");
        // the graph is built from the pretrained run's buffer before the first episode
        let rows = episodes(&out);
        let nodes = column(&rows, "graph_nodes");
        assert_eq!(nodes.len(), 3);
        assert!(nodes.iter().all(|&n| n > 10.0), "{nodes:?}");
        // frozen: no updates; finetune: the run's 20 after each episode
        let updates = json(&out.join("summary.json"))["updates"].as_u64().unwrap();
        assert_eq!(updates, if mode == OodMode::Frozen { 0 } else { 60 });

        // the same pretrained run and options give the same episodes
        let again = tmp.path().join(format!("hgb-{}-again", mode.name()));
        ood(&pre, Some(AgentKind::Hgb), mode, &again);
        assert_eq!(episodes(&again), rows);
    }

    // without `agent`, the pretrained run's agent, without a graph
    let same = tmp.path().join("hddpg");
    ood(&pre, None, OodMode::Frozen, &same);
    assert_eq!(json(&same.join("ood.json"))["agent"], "hddpg");
    let nodes = column(&episodes(&same), "graph_nodes");
    assert!(nodes.iter().all(|&n| n == 0.0), "{nodes:?}");
}

#[test]
fn a_pretraining_run_stopped_by_a_signal_is_refused_until_it_is_resumed_to_its_end() {
    let tmp = tempfile::tempdir().unwrap();
    let pre = tmp.path().join("pre");
    let out = tmp.path().join("ood");
    let opts = TrainOptions {
        out: pre.clone(),
        // SIGINT's number, set before the first episode: the run stops at its first check
        stop: Some(Arc::new(AtomicUsize::new(2))),
        ..TrainOptions::default()
    };
    let Outcome::Interrupted { episodes: done, .. } = train(&pretrain_config(), &opts).unwrap()
    else {
        panic!("a run with its stop flag set finished");
    };
    assert!(done < 5, "stopped after {done} of 5 episodes");
    assert!(
        pre.join("summary.json").is_file(),
        "a stopped run writes its summary so far"
    );
    assert!(!is_pretrained(&pre));
    let refused = try_ood(&pre, Some(AgentKind::Hgb), OodMode::Frozen, &out).unwrap_err();
    assert!(
        refused
            .to_string()
            .contains(&format!("stopped after {done} of its 5 episodes")),
        "{refused}"
    );
    assert!(!out.exists(), "a refused ood run wrote its directory");

    // killed before any summary: refused, naming the missing file
    let summary = std::fs::read(pre.join("summary.json")).unwrap();
    std::fs::remove_file(pre.join("summary.json")).unwrap();
    let refused = try_ood(&pre, None, OodMode::Frozen, &out).unwrap_err();
    assert!(refused.to_string().contains("no summary.json"), "{refused}");
    std::fs::write(pre.join("summary.json"), summary).unwrap();

    let opts = TrainOptions {
        out: pre.clone(),
        ..TrainOptions::default()
    };
    assert!(matches!(resume(&pre, &opts).unwrap(), Outcome::Finished(_)));
    assert!(is_pretrained(&pre));
    ood(&pre, Some(AgentKind::Hgb), OodMode::Frozen, &out);
    assert_eq!(column(&episodes(&out), "graph_nodes").len(), 3);
}
