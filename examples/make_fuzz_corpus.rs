//! Writes the fuzzers' seed corpus into fuzz/corpus: `cargo run --example make_fuzz_corpus`.

use std::path::Path;

use hgb::run::config::RunConfig;
use hgb_core::distance::DistanceKind;
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{Phase, Runner};
use hgb_core::graph_file::GraphFile;
use hgb_core::native::NativeBackend;
use hgb_envs::PointEnv;

#[path = "../fuzz/fuzz_targets/checkpoint_config.rs"]
mod checkpoint_config;

fn write(dir: &str, name: &str, bytes: &[u8]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(dir);
    std::fs::create_dir_all(&dir).expect("corpus dir");
    std::fs::write(dir.join(name), bytes).expect("corpus file");
}

fn main() {
    let defaults = RunConfig::default().to_toml().expect("toml");
    write("config", "defaults.toml", defaults.as_bytes());
    // the guide's config and custom map (the files keep the names of when the README had them)
    let guide = include_str!("../docs/guide/configuration.md");
    for (i, block) in guide.split("```toml\n").skip(1).enumerate() {
        let text = block.split("```").next().unwrap_or("");
        write("config", &format!("readme-{i}.toml"), text.as_bytes());
    }

    let mut env = PointEnv::variant("hooks-mid").expect("variant");
    let config = checkpoint_config::config();
    let mut runner = Runner::new(NativeBackend, config, env.spec()).expect("runner");
    runner
        .collect(&mut PointEnv::collection())
        .expect("collect");
    let first = runner.checkpoint().expect("checkpoint");
    write("checkpoint", "after-collection.safetensors", &first);
    runner.episode(&mut env, Phase::Train).expect("episode");
    let second = runner.checkpoint().expect("checkpoint");
    write("checkpoint", "after-one-episode.safetensors", &second);

    let memory = runner.agent().memory().expect("an HGB agent");
    let graph = GraphFile::from_graph(memory.graph(), "hooks-mid", DistanceKind::True);
    write("graph_json", "hooks-mid.json", graph.to_json().as_bytes());
    let tiny = r#"{"env":"e","distance":"true","nodes":[{"id":0,"state":[0.0,0.0]},{"id":3,"state":[1.0,0.0]}],"edges":[{"from":0,"to":3,"weight":1.0}]}"#;
    write("graph_json", "tiny.json", tiny.as_bytes());

    // edit requests as the live page sends them, for picture 1 of the fuzz target's grid
    for (name, edit) in [
        ("remove-edge", r#"{"op":"remove_edge","from":0,"to":1}"#),
        (
            "remove-edge-both",
            r#"{"op":"remove_edge","from":1,"to":2,"both":true}"#,
        ),
        (
            "add-edge",
            r#"{"op":"add_edge","from":0,"to":7,"weight":2.5}"#,
        ),
        ("remove-node", r#"{"op":"remove_node","node":5}"#),
    ] {
        let body = format!(r#"{{"frame":1,"edit":{edit}}}"#);
        write("edit_request", &format!("{name}.json"), body.as_bytes());
    }
}
