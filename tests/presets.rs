//! The presets in `presets/` hold exactly the changes their comments name, and run.

use crate::common::ok;
use hgb::run::config::RunConfig;
use hgb_core::planner::{Fallback, Reached};
use hgb_core::replay::HerConfig;

#[test]
fn hgb_plus_is_the_spec_defaults_with_the_hooks_far_options() {
    let text = include_str!("../presets/hgb-plus.toml");
    let preset = RunConfig::from_toml(text, &[]).unwrap();
    preset.validate().unwrap();
    let mut want = RunConfig::default();
    let a = &mut want.algorithm;
    a.ddpg.her = Some(HerConfig::future(4));
    a.sgm.rebuild_keeps_nodes = true;
    a.planner.waypoint_terminal = true;
    a.planner.keep_removed_after = 2;
    a.planner.removals_in_a_row = true;
    a.planner.fallback = Fallback::Nearest;
    a.planner.reached = Reached::Success;
    assert_eq!(preset.to_toml().unwrap(), want.to_toml().unwrap());
}

#[test]
fn hgb_plus_trains_and_its_run_keeps_the_options() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/hgb-plus.toml");
    ok(&[
        "train",
        "--config",
        preset,
        "--env",
        "hooks-far",
        "--collect-episodes",
        "40",
        "--episodes",
        "3",
        "--iterations",
        "4",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    let written = std::fs::read_to_string(out.join("config.toml")).unwrap();
    let run = RunConfig::from_toml(&written, &[]).unwrap();
    assert_eq!(run.run.env, "hooks-far");
    assert_eq!(run.algorithm.planner.reached, Reached::Success);
    assert!(run.algorithm.planner.removals_in_a_row);
    assert!(run.algorithm.sgm.rebuild_keeps_nodes);
    assert!(run.algorithm.ddpg.her.is_some());
    assert!(out.join("graph.json").is_file());
}
