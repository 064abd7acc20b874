//! A saved memory (`hgb.Memory.save`: a `graph.json` and no run) opened by `hgb view`,
//! `hgb serve` and `hgb render --graph`, drawn over the walls of the env its file names: a
//! PointEnv variant, or a Gymnasium-Robotics maze by its registered map; and `hgb graph show
//! --env` counting the edges across the same walls.

use std::path::Path;
use std::process::{Command, Output};

use crate::common::http::{Served, page_data};
use serde_json::Value;

fn hgb(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args(args)
        .output()
        .expect("run hgb")
}

fn ok(args: &[&str]) {
    let o = hgb(args);
    assert!(
        o.status.success(),
        "hgb {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A graph of two nodes and the edges between them, both ways, on `env`.
fn write_graph(dir: &Path, env: &str, a: [f32; 2], b: [f32; 2]) -> String {
    let path = dir.join(format!("{env}.json"));
    let text = serde_json::json!({
        "env": env, "distance": "critic",
        "nodes": [{"id": 0, "state": a}, {"id": 1, "state": b}],
        "edges": [{"from": 0, "to": 1, "weight": 3.0}, {"from": 1, "to": 0, "weight": 3.0}],
    });
    std::fs::write(&path, text.to_string()).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn a_saved_memory_is_viewed_served_and_rendered_over_its_envs_walls() {
    let tmp = tempfile::tempdir().unwrap();
    // oneline-mid's wall runs along y = 5 from x = 0 to 8 (PointEnv, 10 x 10); PointMaze's
    // UMaze has the wall cells of its middle row between y = -0.5 and 0.5 from x = -2.5 to 0.5
    let cases = [
        ("oneline-mid", [2.0, 4.0], [2.0, 6.0], 10.0),
        ("PointMaze_UMaze-v3", [-1.0, 1.0], [-1.0, -1.0], 5.0),
    ];
    for (env, a, b, width) in cases {
        let graph = write_graph(tmp.path(), env, a, b);
        let page = tmp.path().join(format!("{env}.html"));
        ok(&["view", "--graph", &graph, "--out", page.to_str().unwrap()]);
        let data = page_data(&std::fs::read_to_string(&page).unwrap());
        assert_eq!(data["env"]["name"], env);
        assert_eq!(data["env"]["width"].as_f64(), Some(width), "{env}");
        assert!(
            !data["env"]["walls"].as_array().unwrap().is_empty(),
            "{env}"
        );
        let frames = data["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 1);
        // both edges cross the wall between the two nodes
        assert_eq!(frames[0]["crossing"], serde_json::json!([0, 1]), "{env}");

        let svg = tmp.path().join(format!("{env}.svg"));
        ok(&["render", "--graph", &graph, "--out", svg.to_str().unwrap()]);
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("2 nodes, 2 edges, 2 cross a wall"), "{env}");
        assert!(text.contains("a saved memory"), "{env}");

        // hgb graph show --env counts them by the same walls
        let o = hgb(&["graph", "show", &graph, "--env", env, "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stats: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(
            stats["crossing_walls"].as_array().unwrap().len(),
            2,
            "{env}"
        );

        let served = Served::start(&["serve", "--graph", &graph]);
        let (code, headers, html) = served.get_with_headers(&served.with_token("/"));
        assert_eq!(code, 200);
        assert!(headers["content-security-policy"].contains("script-src 'nonce-"));
        // a refusal carries the headers too, and a policy that lets nothing run
        let (code, headers, _) = served.get_with_headers("/");
        assert_eq!(code, 403);
        assert_eq!(
            headers["content-security-policy"],
            "default-src 'none'; frame-ancestors 'none'"
        );
        assert_eq!(headers["referrer-policy"], "no-referrer");
        assert_eq!(
            page_data(&html)["frames"][0]["crossing"],
            frames[0]["crossing"]
        );
        served.kill();
    }
    // the default picture is beside the file
    let graph = write_graph(tmp.path(), "hooks-mid", [1.0, 1.0], [2.0, 2.0]);
    ok(&["render", "--graph", &graph]);
    assert!(tmp.path().join("hooks-mid.png").exists());
    // neither a run directory nor --graph: refused, naming what is missing
    let o = hgb(&["render"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("<RUN_DIR>"));
}
