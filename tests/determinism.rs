//! The same seed gives the same run: `episodes.csv` twice, all columns but wall time.

use hgb::run::config::RunConfig;
use hgb::run::train::{TrainOptions, train};

fn episodes_without_wall_time(config: &RunConfig, dir: &std::path::Path) -> Vec<String> {
    let opts = TrainOptions {
        out: dir.to_path_buf(),
        ..Default::default()
    };
    train(config, &opts).unwrap();
    let csv = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    csv.lines()
        .map(|line| {
            let mut cols: Vec<&str> = line.split(',').collect();
            cols.remove(6); // wall_seconds
            cols.join(",")
        })
        .collect()
}

#[test]
fn same_seed_same_episodes_csv() {
    let overrides: Vec<String> = [
        "run.env=\"hooks-mid\"",
        "experiment.collect_episodes=300",
        "experiment.episodes=8",
        "experiment.iterations=20",
        "experiment.graph_reconstruct_freq=4",
        "experiment.seed=7",
    ]
    .map(String::from)
    .to_vec();
    let config = RunConfig::from_toml("", &overrides).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let first = episodes_without_wall_time(&config, &tmp.path().join("a"));
    let second = episodes_without_wall_time(&config, &tmp.path().join("b"));
    assert_eq!(first.len(), 9);
    assert_eq!(first, second);

    let mut other = config.clone();
    other.algorithm.experiment.seed = 8;
    let third = episodes_without_wall_time(&other, &tmp.path().join("c"));
    assert_ne!(first[1..], third[1..], "a different seed gave the same run");
}
