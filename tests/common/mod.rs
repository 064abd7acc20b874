//! Running the `hgb` binary from the CLI tests.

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
