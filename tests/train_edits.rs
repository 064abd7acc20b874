//! `hgb train --edits FILE`: hand edits replayed into a fresh run, each before its episode,
//! written to the run's `edits.jsonl`; the same seed and edits give the same run, also when it
//! is SIGKILLed after an edit and resumed. Bad edits files are refused before anything is
//! written.

use crate::common;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{episodes, ok, refused, rows};
use hgb_core::graph_file::GraphFile;

fn args<'a>(out: &'a str, episodes: &'a str, edits: &'a str) -> Vec<&'a str> {
    let mut a = common::hgb_run(out, "100", episodes, "30", "4");
    a.extend([
        "--set",
        "run.checkpoint_every=3",
        "--set",
        "experiment.graph_reconstruct_freq=5",
    ]);
    if !edits.is_empty() {
        a.extend(["--edits", edits]);
    }
    a
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

/// An edits file for episode 4 of a run like the one in `probe` (4 episodes, so its final
/// graph is the graph that episode starts from): remove an edge that exists both ways, both
/// ways, and remove a node of neither end.
fn edits_file(probe: &Path, file: &Path) -> String {
    let g = GraphFile::from_json(&read(&probe.join("graph.json"))).unwrap();
    let state = |id: usize| g.nodes.iter().find(|n| n.id == id).unwrap().state.clone();
    let e = g
        .edges
        .iter()
        .find(|e| g.edges.iter().any(|r| r.from == e.to && r.to == e.from))
        .expect("an edge both ways");
    let other = g
        .nodes
        .iter()
        .rev()
        .find(|n| n.id != e.from && n.id != e.to)
        .unwrap();
    let json = |v: &[f32]| serde_json::to_string(v).unwrap();
    let text = format!(
        "{{\"episode\":4,\"op\":\"remove_edge\",\"from\":{},\"to\":{},\"both\":true}}\n\
         {{\"episode\":4,\"op\":\"remove_node\",\"state\":{}}}\n",
        json(&state(e.from)),
        json(&state(e.to)),
        json(&other.state)
    );
    std::fs::write(file, &text).unwrap();
    text
}

#[test]
fn edits_replay_into_the_same_run_and_survive_sigkill() {
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name);
    let s = |name: &str| p(name).to_str().unwrap().to_string();
    ok(&args(&s("probe"), "4", ""));
    let file = p("edits.jsonl");
    let text = edits_file(&p("probe"), &file);
    let f = file.to_str().unwrap();

    ok(&args(&s("a"), "10", ""));
    ok(&args(&s("b"), "10", f));
    ok(&args(&s("c"), "10", f));
    assert_eq!(
        episodes(&p("b")),
        episodes(&p("c")),
        "same seed and edits, another run"
    );
    assert_ne!(
        episodes(&p("a")),
        episodes(&p("b")),
        "the edits changed nothing"
    );
    // every applied edit, with its episode, in the order applied
    assert_eq!(read(&p("b").join("edits.jsonl")), text);
    assert!(!p("a").join("edits.jsonl").exists());
    let (ga, gb) = (
        read(&p("a").join("graph.json")),
        read(&p("b").join("graph.json")),
    );
    assert_ne!(ga, gb);

    // killed after the edits (episode 4) and before the next checkpoint may have written
    let mut child = Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args(args(&s("k"), "10", f))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while rows(&p("k")) < 5 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended too soon"
        );
        assert!(start.elapsed() < Duration::from_secs(300), "no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    ok(&["train", "--quiet", "--resume", &s("k")]);
    assert_eq!(
        episodes(&p("b")),
        episodes(&p("k")),
        "resumed after SIGKILL"
    );
    assert_eq!(read(&p("k").join("edits.jsonl")), text);
    assert_eq!(read(&p("k").join("graph.json")), gb);
}

#[test]
fn bad_edits_files_are_refused_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = out.to_str().unwrap();
    let file = tmp.path().join("edits.jsonl");
    let f = file.to_str().unwrap();
    let node = r#"{"episode":1,"op":"remove_node","state":[1.0,1.0]}"#;
    let cases = [
        (
            format!("{node}\n{{\"episode\":2,\"op\":\"explode\"}}\n"),
            "line 2",
        ),
        (
            r#"{"episode":1,"op":"remove_node","state":[1.0,1.0,1.0]}"#.to_string(),
            "dimension 3",
        ),
        (
            r#"{"episode":1,"op":"add_edge","from":[1.0,1.0],"to":[2.0,2.0],"weight":-1}"#
                .to_string(),
            "weight",
        ),
        (
            r#"{"episode":3,"op":"remove_node","state":[1.0,1.0]}"#.to_string(),
            "episode 3",
        ),
    ];
    for (text, want) in cases {
        std::fs::write(&file, text).unwrap();
        let err = refused(&args(o, "3", f));
        assert!(err.contains(want), "{want}: {err}");
        assert!(!out.exists(), "{want}: a run directory was written");
    }
    std::fs::write(&file, node).unwrap();
    let mut hddpg = args(o, "3", f);
    hddpg[2] = "hddpg";
    let err = refused(&hddpg);
    assert!(err.contains("--agent hgb"), "{err}");
    assert!(!out.exists());
    let err = refused(&["train", "--resume", o, "--edits", f]);
    assert!(err.contains("--edits"), "{err}");
}
