//! The edit -> eval loop from the command line, on a real (small) trained run: `hgb graph`
//! shows, prunes and edits graph files into new valid files; `hgb eval` measures the trained
//! agent on the run's graph and on edited ones, and refuses bad graph files naming the
//! problem; snapshots are written and `hgb render` draws them.

use crate::common;
use std::path::Path;
use std::sync::OnceLock;

use hgb_core::graph::NodeIndex;
use hgb_core::graph_file::{EdgeRecord, GraphFile};
use hgb_envs::{Point, PointEnv};
use serde_json::Value;

use crate::common::ok;

/// `hgb ARGS` must fail with an error that mentions each of `want`.
fn refused(args: &[&str], want: &[&str]) {
    let err = common::refused(args);
    for w in want {
        assert!(
            err.contains(w),
            "hgb {args:?}: {err:?} does not mention {w:?}"
        );
    }
}

/// One small HGB-DDPG run on oneline-mid, shared by the tests of this file.
fn run() -> &'static Path {
    static RUN: OnceLock<tempfile::TempDir> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let mut a = common::hgb_run(out.to_str().unwrap(), "300", "12", "30", "4");
        a.extend(["--snapshot-every", "5"]);
        let line = ok(&a);
        // fewer than 50 episodes: the summary says over how many its last-50 rate is
        assert!(line.contains("over 12 episodes (") && line.contains("over the last 12)"));
        dir
    })
    .path()
}

fn run_dir() -> String {
    run().join("run").to_str().unwrap().to_string()
}

fn file(path: &Path) -> GraphFile {
    GraphFile::from_json(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn point(f: &GraphFile, id: usize) -> Point {
    let n = f.nodes.iter().find(|n| n.id == id).unwrap();
    Point::from_f32_slice(&n.state).unwrap()
}

fn eval_json(args: &[&str]) -> Value {
    let mut all = vec!["eval", "--json"];
    all.extend_from_slice(args);
    serde_json::from_str(&ok(&all)).unwrap()
}

#[test]
fn snapshots_are_written_and_rendered() {
    let dir = run().join("run");
    let names: Vec<String> = std::fs::read_dir(dir.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut names = names;
    names.sort();
    // the first episode, every 5th, and the last (11)
    assert_eq!(
        names,
        [
            "episode-0000.json",
            "episode-0005.json",
            "episode-0010.json",
            "episode-0011.json"
        ]
    );
    let last: Value =
        serde_json::from_slice(&std::fs::read(dir.join("snapshots/episode-0011.json")).unwrap())
            .unwrap();
    // the last snapshot's graph is the run's final graph
    let graph: Value =
        serde_json::from_slice(&std::fs::read(dir.join("graph.json")).unwrap()).unwrap();
    assert_eq!(last["graph"], graph);
    let steps = last["steps"].as_u64().unwrap() as usize;
    assert_eq!(last["trajectory"].as_array().unwrap().len(), steps + 1);

    let svg = run().join("render.svg");
    let png = run().join("render.png");
    ok(&[
        "render",
        &run_dir(),
        "--episode",
        "5",
        "--out",
        svg.to_str().unwrap(),
    ]);
    ok(&[
        "render",
        &run_dir(),
        "--out",
        png.to_str().unwrap(),
        "--size",
        "600",
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("training episode 5"));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    refused(
        &["render", &run_dir(), "--episode", "3"],
        &["no snapshot of episode 3", "0, 5, 10, 11"],
    );
    refused(&["render", &run_dir(), "--out", "x.jpg"], &[".svg or .png"]);
}

#[test]
fn a_snapshot_is_read_as_the_graph_it_holds() {
    let dir = run().join("run");
    let rd = run_dir();
    let snap = |n: &str| dir.join(format!("snapshots/episode-{n}.json"));
    let last = snap("0011");
    // the last snapshot holds the final graph: the same evaluation, episode for episode
    let with_file = eval_json(&[&rd, "--episodes", "4", "--no-cleanup"]);
    let with_snap = eval_json(&[
        &rd,
        "--episodes",
        "4",
        "--no-cleanup",
        "--graph",
        last.to_str().unwrap(),
    ]);
    for key in [
        "successes",
        "mean_steps",
        "graph_nodes",
        "graph_edges_before",
    ] {
        assert_eq!(with_snap[key], with_file[key], "{key}");
    }
    // an earlier snapshot: its own graph, not the final one
    let early = snap("0005");
    let held: Value = serde_json::from_slice(&std::fs::read(&early).unwrap()).unwrap();
    let shown: Value =
        serde_json::from_str(&ok(&["graph", "show", early.to_str().unwrap(), "--json"])).unwrap();
    assert_eq!(
        shown["nodes"],
        held["graph"]["nodes"].as_array().unwrap().len()
    );
    assert_eq!(
        shown["edges"],
        held["graph"]["edges"].as_array().unwrap().len()
    );
    let at_five = eval_json(&[&rd, "--episodes", "1", "--graph", early.to_str().unwrap()]);
    assert_eq!(at_five["graph_nodes"], shown["nodes"]);
    assert_eq!(at_five["graph_edges_before"], shown["edges"]);
}

#[test]
fn prune_walls_removes_exactly_the_crossing_edges_and_eval_measures_both_graphs() {
    let dir = run().join("run");
    let graph = dir.join("graph.json");
    let original = file(&graph);
    let env = PointEnv::variant("oneline-mid").unwrap();
    let crossing: Vec<(usize, usize)> = original
        .edges
        .iter()
        .filter(|e| env.crosses_wall(point(&original, e.from), point(&original, e.to)))
        .map(|e| (e.from, e.to))
        .collect();
    assert!(
        !crossing.is_empty(),
        "the run's graph has no edge across the wall to prune"
    );

    let stats: Value = serde_json::from_str(&ok(&[
        "graph",
        "show",
        graph.to_str().unwrap(),
        "--env",
        "oneline-mid",
        "--json",
    ]))
    .unwrap();
    assert_eq!(stats["nodes"], original.nodes.len());
    assert_eq!(stats["edges"], original.edges.len());
    let shown: Vec<(usize, usize)> = stats["crossing_walls"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["from"].as_u64().unwrap() as usize,
                e["to"].as_u64().unwrap() as usize,
            )
        })
        .collect();
    assert_eq!(shown, crossing);
    let text = ok(&[
        "graph",
        "show",
        graph.to_str().unwrap(),
        "--env",
        "oneline-mid",
    ]);
    assert!(
        text.contains(&format!(
            "edges crossing a wall of oneline-mid: {}",
            crossing.len()
        )),
        "{text}"
    );

    let pruned = run().join("pruned.json");
    ok(&[
        "graph",
        "prune-walls",
        graph.to_str().unwrap(),
        "--env",
        "oneline-mid",
        "--out",
        pruned.to_str().unwrap(),
    ]);
    let p = file(&pruned);
    assert_eq!(p.nodes, original.nodes);
    let kept: Vec<_> = original
        .edges
        .iter()
        .filter(|e| !crossing.contains(&(e.from, e.to)))
        .cloned()
        .collect();
    assert_eq!(p.edges, kept);
    assert_eq!((p.env.as_str(), p.distance.name()), ("oneline-mid", "true"));

    // Eval on both, the same episodes (same seed); the graph is kept fixed with --no-cleanup.
    let rd = run_dir();
    let base = eval_json(&[
        &rd,
        "--env",
        "oneline-mid",
        "--episodes",
        "8",
        "--no-cleanup",
    ]);
    let fixed = eval_json(&[
        &rd,
        "--env",
        "oneline-mid",
        "--graph",
        pruned.to_str().unwrap(),
        "--episodes",
        "8",
        "--no-cleanup",
    ]);
    for (report, edges) in [(&base, original.edges.len()), (&fixed, kept.len())] {
        assert_eq!(report["episodes"], 8);
        assert_eq!(report["graph_edges_before"], edges);
        assert_eq!(report["graph_edges_after"], edges);
        assert_eq!(report["removed_edges"], 0);
        let rate = report["success_rate"].as_f64().unwrap();
        let successes = report["successes"].as_f64().unwrap();
        assert!((rate - successes / 8.0).abs() < 1e-12);
    }
    // the same seed gives the same measurement
    let again = eval_json(&[
        &rd,
        "--env",
        "oneline-mid",
        "--episodes",
        "8",
        "--no-cleanup",
    ]);
    assert_eq!(again, base);
    // with cleanup the graph loses exactly what cleanup reports, and --graph-out has it
    let after = run().join("after-cleanup.json");
    let cleaned = eval_json(&[
        &rd,
        "--episodes",
        "8",
        "--graph-out",
        after.to_str().unwrap(),
    ]);
    let removed = cleaned["removed_edges"].as_u64().unwrap() as usize;
    assert_eq!(cleaned["graph_edges_after"], original.edges.len() - removed);
    assert_eq!(file(&after).edges.len(), original.edges.len() - removed);
    // the text report
    let line = ok(&["eval", &rd, "--episodes", "2"]);
    assert!(
        line.contains("success rate") && line.contains("graph.json"),
        "{line}"
    );
}

#[test]
fn each_edit_writes_a_new_valid_file_with_exactly_that_change() {
    let graph = run().join("run/graph.json");
    let g = graph.to_str().unwrap();
    let original = file(&graph);
    let e = original.edges[original.edges.len() / 2].clone();
    let (a, b) = (e.from.to_string(), e.to.to_string());

    let out = run().join("minus-edge.json");
    let o = out.to_str().unwrap();
    ok(&["graph", "remove-edge", g, &a, &b, "--out", o]);
    let edited = file(&out);
    let mut want = original.clone();
    want.edges.retain(|x| (x.from, x.to) != (e.from, e.to));
    assert_eq!(edited.edges.len(), original.edges.len() - 1);
    assert_eq!(edited, want);
    assert_eq!(file(&graph), original, "the input was changed");

    // add it back, with its weight given: the original again
    let back = run().join("back.json");
    ok(&[
        "graph",
        "add-edge",
        o,
        &a,
        &b,
        "--weight",
        &e.weight.to_string(),
        "--out",
        back.to_str().unwrap(),
    ]);
    let back = file(&back);
    assert_eq!(back.edges.len(), original.edges.len());
    let restored = back.to_graph().unwrap();
    assert_eq!(
        restored.edge_weight(NodeIndex::new(e.from), NodeIndex::new(e.to)),
        Some(e.weight)
    );
    refused(
        &[
            "graph",
            "remove-edge",
            o,
            &a,
            &b,
            "--out",
            "/tmp/never.json",
        ],
        &[&format!("no edge {a} -> {b}")],
    );
    refused(
        &["graph", "add-edge", g, &a, &b, "--out", "/tmp/never.json"],
        &["already exists"],
    );

    // remove a node: it and its edges go, every other id stays
    let n = e.from;
    let minus_node = run().join("minus-node.json");
    ok(&[
        "graph",
        "remove-node",
        g,
        &n.to_string(),
        "--out",
        minus_node.to_str().unwrap(),
    ]);
    let m = file(&minus_node);
    assert_eq!(m.nodes.len(), original.nodes.len() - 1);
    assert!(m.nodes.iter().all(|x| x.id != n));
    let mut want_edges = original.edges.clone();
    want_edges.retain(|x| x.from != n && x.to != n);
    assert_eq!(m.edges, want_edges);
    assert_eq!(
        m.nodes.iter().map(|x| x.id).collect::<Vec<_>>(),
        original
            .nodes
            .iter()
            .map(|x| x.id)
            .filter(|&i| i != n)
            .collect::<Vec<_>>()
    );

    // no edit in place, and unknown ids are refused
    refused(
        &["graph", "remove-edge", g, &a, &b, "--out", g],
        &["in place"],
    );
    refused(
        &[
            "graph",
            "remove-node",
            g,
            "999999",
            "--out",
            "/tmp/never.json",
        ],
        &["no node 999999"],
    );
}

#[test]
fn eval_refuses_invalid_graph_files_naming_the_problem() {
    let graph = run().join("run/graph.json");
    let text = std::fs::read_to_string(&graph).unwrap();
    let original = file(&graph);
    let rd = run_dir();
    let write = |name: &str, f: &GraphFile| {
        let path = run().join(name);
        std::fs::write(&path, f.to_json()).unwrap();
        path
    };
    let mut unknown = original.clone();
    unknown.edges[0].to = 987_654;
    let mut negative = original.clone();
    negative.edges[0].weight = -0.5;
    let mut three_d = original.clone();
    for n in &mut three_d.nodes {
        n.state.push(0.0);
    }
    let cases = [
        (write("unknown.json", &unknown), "unknown node 987654"),
        (write("negative.json", &negative), "must be finite and >= 0"),
        (write("three-d.json", &three_d), "dimension 3"),
    ];
    for (path, want) in &cases {
        refused(
            &[
                "eval",
                &rd,
                "--graph",
                path.to_str().unwrap(),
                "--episodes",
                "1",
            ],
            &[want, path.to_str().unwrap()],
        );
    }
    // NaN cannot even be written in JSON
    let nan = run().join("nan.json");
    let w = format!("\"weight\": {}", original.edges[0].weight);
    assert!(text.contains(&w), "{w}");
    std::fs::write(&nan, text.replacen(&w, "\"weight\": NaN", 1)).unwrap();
    refused(
        &[
            "eval",
            &rd,
            "--graph",
            nan.to_str().unwrap(),
            "--episodes",
            "1",
        ],
        &["NaN is not a number in JSON"],
    );
    // an edge listed twice, and a self-loop, named with their entries in `edges`
    let mut twice = original.clone();
    let again = twice.edges[3].clone();
    twice.edges.push(again.clone());
    let last = twice.edges.len() - 1;
    let mut looped = original.clone();
    let n = looped.nodes[1].id;
    looped.edges.insert(
        2,
        EdgeRecord {
            from: n,
            to: n,
            weight: 0.0,
        },
    );
    let cases = [
        (
            write("twice.json", &twice),
            format!(
                "edge {} -> {} appears twice (entries 3 and {last})",
                again.from, again.to
            ),
        ),
        (
            write("self-loop.json", &looped),
            format!("edge {n} -> {n} is a self-loop (entry 2)"),
        ),
    ];
    for (path, want) in &cases {
        let p = path.to_str().unwrap();
        refused(&["eval", &rd, "--graph", p, "--episodes", "1"], &[want, p]);
        // every command that reads a graph file refuses it alike
        refused(&["graph", "show", p], &[want, p]);
        refused(&["render", &rd, "--graph", p], &[want, p]);
        let page = run().join("never.html");
        refused(
            &["view", &rd, "--graph", p, "--out", page.to_str().unwrap()],
            &[want, p],
        );
    }
    refused(
        &["eval", &rd, "--graph", "/nonexistent/g.json"],
        &["/nonexistent/g.json"],
    );
    // the run directory's own files are checked too
    refused(&["eval", "/nonexistent-run"], &["config.toml"]);
}
