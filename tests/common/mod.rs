//! Running the `hgb` binary from the CLI tests, and reading what its runs write. Each test
//! file uses some of these, so the rest is dead code there.
#![allow(dead_code)]

pub mod browser;
pub mod http;

use std::path::Path;
use std::process::{Command, Output};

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
