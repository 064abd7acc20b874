//! A command whose output goes into a pipe that is already closed (`hgb ... | head`, once
//! `head` has had its lines) ends quietly: no panic, no "Broken pipe" message.

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

use hgb_core::graph::Graph;
use hgb_core::graph_file::GraphFile;

/// Runs `hgb args` with its stdout a pipe whose reading end is closed; returns its stderr.
fn into_closed_pipe(args: &[&str]) -> String {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args(args)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    // killed by SIGPIPE at its first print, or done before it printed anything
    assert!(
        out.status.signal() == Some(libc::SIGPIPE) || out.status.success(),
        "hgb {args:?}: {:?}, {stderr}",
        out.status
    );
    stderr
}

#[test]
fn every_printing_command_ends_quietly_into_a_closed_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let mut g = Graph::new();
    let (a, b) = (g.add_node(vec![1.0, 1.0]), g.add_node(vec![1.5, 1.0]));
    g.set_edge(a, b, 0.5).unwrap();
    let file = dir.path().join("graph.json");
    let json = serde_json::to_string(&GraphFile::from_graph(
        &g,
        "oneline-far",
        hgb_core::distance::DistanceKind::True,
    ))
    .unwrap();
    std::fs::write(&file, json).unwrap();
    let file = file.to_str().unwrap();
    for args in [
        &["envs"][..],
        &["backends"],
        &["--help"],
        &["graph", "show", file],
        &["graph", "show", file, "--env", "oneline-far"],
    ] {
        let stderr = into_closed_pipe(args);
        assert!(
            !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
            "hgb {args:?}: {stderr}"
        );
    }
}
