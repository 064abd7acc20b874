//! The `hgb` command: the files a run writes, and the inputs it refuses without writing.

use std::path::Path;
use std::process::{Command, Output};

fn hgb(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args(args)
        .output()
        .expect("run hgb")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn envs_lists_the_nine_variants() {
    let o = hgb(&["envs"]);
    assert!(o.status.success());
    let names: Vec<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(str::to_owned)
        .collect();
    assert_eq!(names.len(), 9, "{names:?}");
    for w in ["empty", "oneline", "hooks"] {
        for d in ["close", "mid", "far"] {
            assert!(names.contains(&format!("{w}-{d}")), "{names:?}");
        }
    }
}

#[test]
fn train_writes_every_file_of_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let out_s = out.to_str().unwrap();
    let o = hgb(&[
        "train",
        "--agent",
        "hgb",
        "--env",
        "oneline-mid",
        "--episodes",
        "4",
        "--collect-episodes",
        "100",
        "--iterations",
        "5",
        "--seed",
        "3",
        "--out",
        out_s,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    let parsed = hgb::run::config::RunConfig::from_toml(&config, &[]).unwrap();
    assert_eq!(parsed.run.env, "oneline-mid");
    assert_eq!(parsed.algorithm.experiment.episodes, 4);
    assert_eq!(parsed.algorithm.experiment.seed, 3);

    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "episode,success,return,steps,graph_nodes,graph_edges,wall_seconds,critic_loss,actor_loss"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 4);
    for (i, row) in rows.iter().enumerate() {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols.len(), 9);
        assert_eq!(cols[0], i.to_string());
        assert!(cols[1] == "0" || cols[1] == "1");
        assert!(
            cols[4].parse::<usize>().unwrap() > 0,
            "HGB run with an empty graph: {row}"
        );
    }

    let graph: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("graph.json")).unwrap()).unwrap();
    assert_eq!(graph["env"], "oneline-mid");
    assert_eq!(graph["distance"], "true");
    let nodes = graph["nodes"].as_array().unwrap();
    assert!(!nodes.is_empty());
    assert_eq!(nodes[0]["state"].as_array().unwrap().len(), 2);
    let edge = &graph["edges"].as_array().unwrap()[0];
    assert!(edge["from"].is_u64() && edge["to"].is_u64() && edge["weight"].is_f64());

    for (file, prefix, layers) in [
        (
            "actor.safetensors",
            "actor",
            [(256, 4), (256, 256), (2, 256)],
        ),
        (
            "critic.safetensors",
            "critic",
            [(256, 6), (256, 256), (1, 256)],
        ),
    ] {
        let bytes = std::fs::read(out.join(file)).unwrap();
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        for (i, (rows, cols)) in layers.iter().enumerate() {
            assert_eq!(
                st.tensor(&format!("{prefix}.fc{i}.weight"))
                    .unwrap()
                    .shape(),
                &[*rows, *cols]
            );
            assert_eq!(
                st.tensor(&format!("{prefix}.fc{i}.bias")).unwrap().shape(),
                &[*rows]
            );
        }
    }

    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["episodes"], 4);
    assert_eq!(summary["collect_episodes"], 100);
    for key in ["success_rate", "success_rate_last_50", "wall_seconds"] {
        let v = summary[key].as_f64().unwrap();
        assert!(v >= 0.0, "{key} = {v}");
    }
    assert_eq!(summary["updates"], 20);
}

fn refused(args: &[&str], want: &[&str], out: &Path) {
    let o = hgb(args);
    assert!(!o.status.success(), "{args:?} was accepted");
    let err = stderr(&o);
    for w in want {
        assert!(
            err.contains(w),
            "{args:?}: stderr {err:?} does not mention {w:?}"
        );
    }
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn bad_input_is_refused_by_name_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("never");
    let o = out.to_str().unwrap();
    refused(
        &["train", "--env", "hooks-near", "--out", o],
        &["hooks-near", "hooks-mid"],
        &out,
    );
    refused(
        &["train", "--backend", "jax", "--out", o],
        &["jax", "native"],
        &out,
    );
    // A known backend left out of this build names its feature (every one is compiled in
    // with `--features all-backends`; the default build leaves out burn and tch).
    if let Some(hgb::backends::Known {
        name,
        feature: Some(feature),
        ..
    }) = hgb::backends::KNOWN.iter().find(|k| !k.compiled)
    {
        refused(
            &["train", "--backend", name, "--out", o],
            &[name, &format!("--features {feature}")],
            &out,
        );
    }
    refused(
        &["train", "--set", "ddpg.gamma=1.5", "--out", o],
        &["ddpg.gamma", "1.5", "[0, 1]"],
        &out,
    );
    refused(
        &["train", "--episodes", "0", "--out", o],
        &["experiment.episodes"],
        &out,
    );
    refused(
        &["train", "--set", "sgm.tau=-1", "--out", o],
        &["sgm.tau"],
        &out,
    );
    refused(
        &["train", "--set", "planner.max_tries=0", "--out", o],
        &["planner.max_tries"],
        &out,
    );
    let config = tmp.path().join("bad.toml");
    std::fs::write(&config, "[ddpg]\nlearning_rate = 0.1\n").unwrap();
    refused(
        &["train", "--config", config.to_str().unwrap(), "--out", o],
        &["learning_rate"],
        &out,
    );
    let map = tmp.path().join("map.toml");
    std::fs::write(&map, "name = \"box\"\nbounce = 5.0\n").unwrap();
    refused(
        &["train", "--env", map.to_str().unwrap(), "--out", o],
        &["bounce"],
        &out,
    );
}

#[test]
fn an_existing_run_directory_is_not_overwritten() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("episodes.csv"), "precious").unwrap();
    let o = hgb(&[
        "train",
        "--episodes",
        "1",
        "--collect-episodes",
        "1",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("episodes.csv")).unwrap(),
        "precious"
    );
}
