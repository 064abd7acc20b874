//! `hgb view` in a real headless Chromium, driven over the DevTools protocol: the page shows
//! the node and edge counts of the files, the slider moves between snapshots, a mouse click
//! selects an edge and the Delete button deletes it, and the Download button saves a graph
//! file with exactly that edge less, which `hgb eval --graph` accepts. The page makes no
//! network request. Chromium is required (see `common/browser.rs`).

use crate::common;
use std::path::Path;

use crate::common::browser::{Browser, injected_script_runs, wait_for};
use crate::common::ok;
use hgb_core::graph_file::GraphFile;
use serde_json::{Value, json};

fn graph_file(path: &Path) -> GraphFile {
    GraphFile::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_viewer_deletes_a_clicked_edge_and_downloads_the_graph_without_it() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let run_s = run.to_str().unwrap();
    let mut a = common::hgb_run(run_s, "150", "5", "5", "2");
    a.extend(["--snapshot-every", "2"]);
    ok(&a);
    let page = tmp.path().join("view.html");
    ok(&["view", run_s, "--out", page.to_str().unwrap()]);
    let final_graph = graph_file(&run.join("graph.json"));
    let last_snapshot: Value = serde_json::from_str(
        &std::fs::read_to_string(run.join("snapshots/episode-0004.json")).unwrap(),
    )
    .unwrap();
    assert!(final_graph.edges.len() > 10, "too small a graph to test on");

    let downloads = tmp.path().join("downloads");
    std::fs::create_dir_all(&downloads).unwrap();
    let (_browser, mut cdp) = Browser::launch(&tmp.path().join("profile"));
    cdp.call(
        None,
        "Browser.setDownloadBehavior",
        json!({ "behavior": "allow", "downloadPath": downloads.to_str().unwrap() }),
    );
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let s = cdp.open(&url);
    let s = s.as_str();

    // The counts shown are the files' counts: the final graph, then the last snapshot.
    assert_eq!(
        cdp.text(s, "node-count"),
        final_graph.nodes.len().to_string()
    );
    assert_eq!(
        cdp.text(s, "edge-count"),
        final_graph.edges.len().to_string()
    );
    assert!(cdp.text(s, "frame-label").contains("graph.json"));
    // its own script ran (it wrote the counts); one injected without its nonce does not
    assert!(!injected_script_runs(&mut cdp, s));
    cdp.eval(s, "document.getElementById('frame').focus()");
    cdp.key(s, "ArrowLeft", 37);
    assert!(
        cdp.text(s, "frame-label").contains("episode 4"),
        "{}",
        cdp.text(s, "frame-label")
    );
    let snap_graph = &last_snapshot["graph"];
    assert_eq!(
        cdp.text(s, "node-count"),
        snap_graph["nodes"].as_array().unwrap().len().to_string()
    );
    assert_eq!(
        cdp.text(s, "edge-count"),
        snap_graph["edges"].as_array().unwrap().len().to_string()
    );
    cdp.key(s, "ArrowRight", 39);
    assert!(cdp.text(s, "frame-label").contains("graph.json"));

    // A click on an edge selects it.
    let edge = cdp.click_an_edge(s);
    let (from, to) = (edge["from"].as_u64().unwrap(), edge["to"].as_u64().unwrap());
    cdp.click_id(s, "delete");
    assert_eq!(
        cdp.text(s, "edge-count"),
        (final_graph.edges.len() - 1).to_string()
    );
    assert_eq!(cdp.text(s, "deleted-count"), "1");
    assert_eq!(cdp.text(s, "selected"), "none");
    let still_there = cdp.eval(
        s,
        &format!("document.getElementById('hit-{}') !== null", edge["i"]),
    );
    assert_eq!(still_there, json!(false));

    // Download: the file is the final graph with exactly that edge less.
    cdp.click_id(s, "download");
    let saved = downloads.join("graph-edited.json");
    wait_for("the download", || {
        std::fs::read_to_string(&saved).is_ok_and(|t| t.trim_end().ends_with('}'))
    });
    let edited = graph_file(&saved);
    let mut want = final_graph.clone();
    let at = want
        .edges
        .iter()
        .position(|e| (e.from as u64, e.to as u64) == (from, to))
        .unwrap();
    want.edges.remove(at);
    assert_eq!(edited, want);
    assert_eq!(edited.edges.len() + 1, final_graph.edges.len());
    GraphFile::read(&std::fs::read_to_string(&saved).unwrap()).unwrap();

    // The page asked the network for nothing.
    let requests: Vec<String> = cdp
        .events
        .iter()
        .filter(|e| e["method"] == "Network.requestWillBeSent")
        .filter_map(|e| e["params"]["request"]["url"].as_str().map(str::to_owned))
        .collect();
    assert!(
        !requests.is_empty(),
        "no request seen at all: is the Network domain on?"
    );
    for url in &requests {
        assert!(
            ["file:", "data:", "blob:", "about:"]
                .iter()
                .any(|p| url.starts_with(p)),
            "the page requested {url}"
        );
    }
    let _ = cdp.call(None, "Browser.close", json!({}));

    // hgb eval accepts the downloaded graph and plans on it.
    let o = ok(&[
        "eval",
        run_s,
        "--graph",
        saved.to_str().unwrap(),
        "--episodes",
        "2",
        "--no-cleanup",
        "--json",
    ]);
    let report: Value = serde_json::from_str(&o).unwrap();
    assert_eq!(
        report["graph_edges_before"],
        json!(final_graph.edges.len() - 1)
    );
    assert_eq!(report["graph_edges_after"], report["graph_edges_before"]);
    assert_eq!(report["episodes"], json!(2));
}
