//! Running the `hgb` binary from the CLI tests, and reading what its runs write.

pub mod browser;
pub mod http;

use std::path::Path;
use std::process::{Command, Output};

/// The flags of a small HGB-DDPG run on oneline-mid into `out`, quiet: `collect` collection
/// and `episodes` training episodes of `iterations` updates each, seed `seed`. Add more after.
pub fn hgb_run<'a>(
    out: &'a str,
    collect: &'a str,
    episodes: &'a str,
    iterations: &'a str,
    seed: &'a str,
) -> Vec<&'a str> {
    vec![
        "train",
        "--agent",
        "hgb",
        "--env",
        "oneline-mid",
        "--collect-episodes",
        collect,
        "--episodes",
        episodes,
        "--iterations",
        iterations,
        "--seed",
        seed,
        "--quiet",
        "--out",
        out,
    ]
}

/// `hgb ARGS`, run to the end.
pub fn hgb(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args(args)
        .output()
        .expect("run hgb")
}

/// The standard output of `hgb ARGS`, which must succeed.
pub fn ok(args: &[&str]) -> String {
    let o = hgb(args);
    assert!(
        o.status.success(),
        "hgb {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The standard error of `hgb ARGS`, which must fail.
pub fn refused(args: &[&str]) -> String {
    let o = hgb(args);
    assert!(!o.status.success(), "hgb {args:?} was accepted");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `episodes.csv` of the run in `dir` without its wall-time column.
pub fn episodes(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("episodes.csv"))
        .unwrap()
        .lines()
        .map(|line| {
            let mut cols: Vec<&str> = line.split(',').collect();
            cols.remove(6);
            cols.join(",")
        })
        .collect()
}

/// The episode rows the run in `dir` has written so far.
pub fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("episodes.csv"))
        .map_or(0, |t| t.lines().count().saturating_sub(1))
}
