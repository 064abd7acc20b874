//! The learned distance from the command line, on a small trained run with
//! `distance.kind = critic`: `hgb distance` measures it against the geodesic and draws its
//! heat map; `graph.json` records the kind; `hgb eval` plans with it and refuses a graph of
//! another kind; `hgb graph add-edge` takes its default weight from the run's critic.

use std::path::Path;

use hgb_core::distance::DistanceKind;
use hgb_core::graph_file::GraphFile;
use serde_json::Value;

use crate::common::{ok, refused};

#[test]
fn a_critic_run_is_measured_planned_on_and_edited_with_its_distance() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let r = run.to_str().unwrap();
    ok(&[
        "train",
        "--agent",
        "hgb",
        "--env",
        "oneline-far",
        "--collect-episodes",
        "60",
        "--episodes",
        "3",
        "--iterations",
        "20",
        "--seed",
        "2",
        "--set",
        "ddpg.hidden=[16, 16]",
        "--set",
        "distance.kind=critic",
        "--set",
        "sgm.tau=0.01",
        "--set",
        "sgm.clip_twc=false",
        "--set",
        "ddpg.her={strategy=\"future\",k=4}",
        "--quiet",
        "--out",
        r,
    ]);
    let graph =
        GraphFile::from_json(&std::fs::read_to_string(run.join("graph.json")).unwrap()).unwrap();
    assert_eq!(graph.distance, DistanceKind::Critic);
    assert!(graph.nodes.len() >= 2, "a graph to edit");

    // hgb distance: the report, its file, and the heat map
    let out = tmp.path().join("d");
    let text = ok(&[
        "distance",
        r,
        "--pairs",
        "300",
        "--goal",
        "9.5,9.5",
        "--cells",
        "12",
        "--bound-states",
        "60",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let report: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(report["distance"], "critic");
    assert_eq!(report["pairs_drawn"], 300);
    let rho = report["spearman_euclidean_geodesic"].as_f64().unwrap();
    assert!(rho > 0.5 && rho <= 1.0, "euclidean vs geodesic {rho}");
    assert!(report["spearman_learned_geodesic"].is_number());
    // the path bound, measured with the run's thresholds over 60 states
    let bound = &report["path_bound"];
    assert_eq!(bound["states"], 60);
    assert!(
        (bound["tau"].as_f64().unwrap() - 0.01).abs() < 1e-6,
        "{bound}"
    );
    let nodes = bound["nodes"].as_u64().unwrap();
    assert!((1..=60).contains(&nodes), "{bound}");
    let pairs = bound["pairs"].as_u64().unwrap();
    assert!(pairs <= 60 * 59);
    assert!(bound["missing"].as_u64().unwrap() + bound["exceeded"].as_u64().unwrap() <= pairs);
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("distance.json")).unwrap()).unwrap();
    assert_eq!(file, report);
    for name in ["distance-map.png", "distance-map.svg"] {
        assert!(out.join(name).metadata().unwrap().len() > 1000, "{name}");
    }
    let e = refused(&["distance", r, "--goal", "9.5"]);
    assert!(e.contains("not a point X,Y"), "{e}");

    // --env: the same weights measured among another env's walls (the pairs are that env's:
    // hooks-far's walls lengthen more of them than oneline-far's one wall does)
    let ood_out = tmp.path().join("d-ood");
    let ood = |env: &str| {
        let text = ok(&[
            "distance",
            r,
            "--pairs",
            "300",
            "--bound-states",
            "0",
            "--env",
            env,
            "--json",
            "--out",
            ood_out.to_str().unwrap(),
        ]);
        serde_json::from_str::<Value>(&text).unwrap()
    };
    let (own, hooks) = (ood("oneline-far"), ood("hooks-far"));
    assert_eq!(own["env"], "oneline-far");
    assert_eq!(
        own["spearman_learned_geodesic"],
        report["spearman_learned_geodesic"]
    );
    assert_eq!(hooks["env"], "hooks-far");
    assert!(
        hooks["detour_pairs"].as_u64().unwrap() > own["detour_pairs"].as_u64().unwrap(),
        "{hooks} against {own}"
    );
    let e = refused(&["distance", r, "--env", "nowhere"]);
    assert!(e.contains("nowhere"), "{e}");

    // hgb eval plans on the critic's graph, and refuses a graph of the true distance
    let eval: Value = serde_json::from_str(&ok(&["eval", r, "--episodes", "2", "--json"])).unwrap();
    assert_eq!(eval["episodes"], 2);
    let mut other = graph.clone();
    other.distance = DistanceKind::True;
    let other_path = tmp.path().join("true.json");
    std::fs::write(&other_path, other.to_json()).unwrap();
    let e = refused(&["eval", r, "--graph", other_path.to_str().unwrap()]);
    assert!(
        e.contains("true distance") && e.contains("critic distance"),
        "{e}"
    );

    // add-edge: a learned graph's default weight is the run's critic's distance
    let (a, b) = (graph.edges[0].from, graph.edges[0].to);
    let state = |id: usize| {
        graph
            .nodes
            .iter()
            .find(|n| n.id == id)
            .unwrap()
            .state
            .clone()
    };
    let want =
        hgb::run::agent::with_run_distance(&run, None, |d, _| Ok(d.one(&state(a), &state(b))?))
            .unwrap();
    let (g, cut, added) = (
        run.join("graph.json"),
        tmp.path().join("cut.json"),
        tmp.path().join("added.json"),
    );
    let (a, b) = (a.to_string(), b.to_string());
    let (g, cut_s, added_s) = (
        g.to_str().unwrap(),
        cut.to_str().unwrap(),
        added.to_str().unwrap(),
    );
    ok(&["graph", "remove-edge", g, &a, &b, "--out", cut_s]);
    let e = refused(&["graph", "add-edge", cut_s, &a, &b, "--out", added_s]);
    assert!(e.contains("--run RUN_DIR"), "{e}");
    ok(&[
        "graph", "add-edge", cut_s, &a, &b, "--out", added_s, "--run", r,
    ]);
    let back = GraphFile::from_json(&std::fs::read_to_string(&added).unwrap()).unwrap();
    let got = back
        .edges
        .iter()
        .find(|e| (e.from.to_string(), e.to.to_string()) == (a.clone(), b.clone()));
    assert_eq!(got.map(|e| e.weight), Some(want));
    assert!(Path::new(&added).exists());
}
