//! `hgb train --serve` in a real headless Chromium (see `common/browser.rs`), against a real
//! run: the page shows a run paused from its API before it trains; Resume starts it and the
//! page's episode counter advances while it trains; Pause holds it and Resume starts it again; an edge deleted by clicking it is gone from the next pushed graph, from
//! the final `graph.json`, and is in `edits.jsonl` with its episode; and a SIGKILL after the
//! edit, then `--resume`, gives the same `episodes.csv` (all columns but wall time) as an
//! uninterrupted run given that `edits.jsonl`. The screenshot in docs/guide/live-view.md is
//! this test's (`HGB_SCREENSHOT=docs/live-view.png` writes it there).

use crate::common;
use std::path::Path;
use std::time::Duration;

use crate::common::browser::{Browser, Cdp, injected_script_runs, wait_for};
use crate::common::http::Served;
use crate::common::{episodes, ok, rows};
use base64::Engine;
use hgb_core::edits::{Edit, GraphEdit};
use hgb_core::graph_file::GraphFile;
use serde_json::{Value, json};

const EPISODES: usize = 150;

fn args<'a>(out: &'a str, episodes: &'a str) -> Vec<&'a str> {
    let mut a = common::hgb_run(out, "100", episodes, "30", "4");
    // no rebuild: the clicked edge's nodes stay in the graph to the end
    a.extend([
        "--set",
        "run.checkpoint_every=3",
        "--set",
        "experiment.graph_reconstruct_freq=1000",
    ]);
    a
}

fn counter(cdp: &mut Cdp, s: &str) -> usize {
    cdp.text(s, "live-episode").parse().unwrap()
}

fn state_of(graph: &Value, id: u64) -> Option<Vec<f32>> {
    graph["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["id"] == json!(id))
        .map(|n| serde_json::from_value(n["state"].clone()).unwrap())
}

fn has_edge(g: &GraphFile, from: &[f32], to: &[f32]) -> bool {
    let id = |s: &[f32]| g.nodes.iter().find(|n| n.state == s).map(|n| n.id);
    match (id(from), id(to)) {
        (Some(a), Some(b)) => g.edges.iter().any(|e| e.from == a && e.to == b),
        _ => panic!("a node of the deleted edge is gone from the graph"),
    }
}

#[test]
fn the_live_page_follows_the_run_pauses_it_and_its_edits_survive_a_kill() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let total = EPISODES.to_string();
    let mut a = args(dir.to_str().unwrap(), &total);
    a.push("--serve");
    let run = Served::start(&a);
    // Held before its first training episode until the page resumes it: the run must not
    // end before the test is done with it, however long the browser takes to start (it
    // trains 150 episodes in seconds, and the test once lost that race).
    assert_eq!(run.post(&run.with_token("/pause"), b"").0, 200);
    let (_browser, mut cdp) = Browser::launch(&tmp.path().join("profile"));
    let s = cdp.open(&run.url);
    let s = s.as_str();
    wait_for("the page to show the run paused", || {
        cdp.text(s, "live-state") == "paused"
    });
    assert_eq!(counter(&mut cdp, s), 0);
    // under the served page's policy its own script runs (it shows the state), nothing else
    assert!(!injected_script_runs(&mut cdp, s));
    let (_, headers, html) = run.get_with_headers(&run.with_token("/"));
    let policy = &headers["content-security-policy"];
    let nonce = html
        .split("nonce=\"")
        .nth(1)
        .and_then(|t| t.split('"').next())
        .unwrap();
    assert!(
        policy.contains(&format!("script-src 'nonce-{nonce}'")),
        "{policy}"
    );
    assert!(policy.starts_with("default-src 'none'") && policy.contains("frame-ancestors 'none'"));
    assert_eq!(headers["referrer-policy"], "no-referrer");
    assert_eq!(headers["cache-control"], "no-store");
    assert_eq!(headers["x-content-type-options"], "nosniff");

    // Resume: the counter advances as the run trains.
    cdp.click_id(s, "resume");
    wait_for("the counter to reach 3", || counter(&mut cdp, s) >= 3);
    assert_eq!(cdp.text(s, "live-state"), "training");

    // Pause holds it at an episode boundary: the counter and the run's rows stop there.
    cdp.click_id(s, "pause");
    wait_for("the page to show the pause", || {
        cdp.text(s, "live-state") == "paused"
    });
    let mut at = 0;
    wait_for("the run to hold", || {
        at = counter(&mut cdp, s);
        std::thread::sleep(Duration::from_millis(500));
        counter(&mut cdp, s) == at && rows(&dir) == at
    });
    assert!(at < EPISODES, "the run ended before the pause");
    // the page holds each episode's record once (a reconnection does not repeat them)
    assert_eq!(cdp.eval(s, "window.hgbView.records()"), json!(at));

    // Click an edge, press Delete: the next pushed graph lacks it.
    let graph = cdp.eval(s, "window.hgbView.graph()");
    let version = cdp.eval(s, "window.hgbView.version()");
    let edge = cdp.click_an_edge(s);
    let (from, to) = (edge["from"].as_u64().unwrap(), edge["to"].as_u64().unwrap());
    cdp.key(s, "Delete", 46);
    wait_for("a graph without the edge", || {
        cdp.eval(s, "window.hgbView.version()") != version
    });
    let pushed = cdp.eval(s, "window.hgbView.graph()");
    let edges = |g: &Value| -> Vec<(u64, u64)> {
        g["edges"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| (e["from"].as_u64().unwrap(), e["to"].as_u64().unwrap()))
            .collect()
    };
    assert!(edges(&graph).contains(&(from, to)));
    assert!(
        !edges(&pushed).contains(&(from, to)),
        "the pushed graph has it"
    );
    assert!(
        cdp.text(s, "live-message")
            .contains(&format!("queued before episode {at}")),
        "{}",
        cdp.text(s, "live-message")
    );
    let (from_state, to_state) = (
        state_of(&graph, from).unwrap(),
        state_of(&graph, to).unwrap(),
    );
    let logged = std::fs::read_to_string(dir.join("edits.jsonl")).unwrap();
    assert_eq!(
        hgb_core::edits::parse_jsonl(&logged).unwrap(),
        vec![Edit {
            episode: at,
            edit: GraphEdit::RemoveEdge {
                from: from_state.clone(),
                to: to_state.clone(),
                both: false
            }
        }]
    );
    let shot = cdp.call(
        Some(s),
        "Page.captureScreenshot",
        json!({ "format": "png" }),
    );
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot["data"].as_str().unwrap())
        .unwrap();
    std::fs::write(
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("live-view.png"),
        &png,
    )
    .unwrap();
    if let Some(path) = std::env::var_os("HGB_SCREENSHOT") {
        std::fs::write(path, &png).unwrap();
    }

    // Resume starts the counter again; then the run is killed mid-way.
    cdp.click_id(s, "resume");
    wait_for("the counter to move on", || counter(&mut cdp, s) >= at + 4);
    assert_eq!(cdp.text(s, "live-state"), "training");
    // the page's event stream never broke while the run lived
    assert_eq!(cdp.eval(s, "window.hgbView.streamErrors()"), json!(0));
    run.kill();
    let killed_at = rows(&dir);
    assert!(killed_at < EPISODES, "the run ended before the kill");
    let _ = cdp.call(None, "Browser.close", json!({}));

    // Resumed, it ends as a fresh run given its edits file does, and without the edge.
    ok(&["train", "--resume", dir.to_str().unwrap(), "--quiet"]);
    let replay = tmp.path().join("replay");
    let edits = dir.join("edits.jsonl");
    let mut b = args(replay.to_str().unwrap(), &total);
    b.extend(["--edits", edits.to_str().unwrap()]);
    ok(&b);
    assert_eq!(rows(&dir), EPISODES);
    assert_eq!(episodes(&dir), episodes(&replay));
    let read = |d: &Path| {
        GraphFile::from_json(&std::fs::read_to_string(d.join("graph.json")).unwrap()).unwrap()
    };
    let last = read(&dir);
    assert!(!has_edge(&last, &from_state, &to_state));
    // the same graph; its edges' order in the file may differ: a checkpoint keeps the edges,
    // not the free slots of a graph that was never rebuilt (a gap noted on the issue)
    let sorted = |mut g: GraphFile| {
        g.edges.sort_by_key(|e| (e.from, e.to));
        g
    };
    assert_eq!(sorted(last), sorted(read(&replay)));
}
