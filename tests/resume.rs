//! Runs that survive: a run killed with SIGKILL mid-episode, or stopped by SIGINT or SIGTERM,
//! and then resumed, ends bit for bit where an uninterrupted run with the same seed ends
//! (`episodes.csv` and TensorBoard's event file but wall time, and the final weights), on
//! every compiled backend.

use crate::common;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::{episodes, rows};

fn hgb() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hgb"))
}

fn run_args<'a>(backend: &'a str, out: &'a str, episodes: &'a str) -> Vec<&'a str> {
    let mut a = common::hgb_run(out, "200", episodes, "60", "11");
    a.extend([
        "--backend",
        backend,
        "--set",
        "run.checkpoint_every=3",
        "--set",
        "experiment.graph_reconstruct_freq=5",
    ]);
    a
}

fn finish(o: Output) {
    assert!(
        o.status.success(),
        "hgb failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Trains a run of `episodes` episodes to its end.
fn train(backend: &str, out: &Path, episodes: &str) {
    finish(
        hgb()
            .args(run_args(backend, out.to_str().unwrap(), episodes))
            .output()
            .unwrap(),
    );
}

/// Starts a 16-episode run in the background.
fn spawn(backend: &str, out: &Path, stderr: Stdio) -> Child {
    hgb()
        .args(run_args(backend, out.to_str().unwrap(), "16"))
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap()
}

/// Resumes a stopped run to its end.
fn resume(out: &Path) {
    finish(
        hgb()
            .args(["train", "--quiet", "--resume", out.to_str().unwrap()])
            .output()
            .unwrap(),
    );
}

/// Waits until the run has written `n` episode rows; panics if it ends first.
fn wait_for_rows(child: &mut Child, dir: &Path, n: usize) {
    let start = Instant::now();
    while rows(dir) < n {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before it wrote {n} episodes");
        }
        assert!(start.elapsed() < Duration::from_secs(300), "no progress");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn assert_same_run(reference: &Path, resumed: &Path, what: &str) {
    assert_eq!(
        episodes(reference),
        episodes(resumed),
        "{what}: episodes.csv differs"
    );
    assert_eq!(
        scalars(reference),
        scalars(resumed),
        "{what}: the TensorBoard scalars differ"
    );
    for file in ["actor.safetensors", "critic.safetensors", "graph.json"] {
        let a = std::fs::read(reference.join(file)).unwrap();
        let b = std::fs::read(resumed.join(file)).unwrap();
        assert!(a == b, "{what}: {file} differs");
    }
}

/// The (step, tag, value) of every scalar in the run's one event file.
fn scalars(dir: &Path) -> Vec<(i64, String, f32)> {
    let files = hgb::run::tensorboard::find(dir).unwrap();
    assert_eq!(files.len(), 1, "{}: {files:?}", dir.display());
    let scalars = hgb::run::tensorboard::read(&files[0]).unwrap();
    scalars
        .into_iter()
        .map(|s| (s.step, s.tag, s.value))
        .collect()
}

#[test]
fn sigkill_then_resume_equals_an_uninterrupted_run() {
    for backend in hgb::backends::compiled() {
        let tmp = tempfile::tempdir().unwrap();
        let reference = tmp.path().join("reference");
        let killed = tmp.path().join("killed");
        train(backend, &reference, "16");

        let mut child = spawn(backend, &killed, Stdio::null());
        wait_for_rows(&mut child, &killed, 7);
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let written = rows(&killed);
        assert!(
            written < 16,
            "{backend}: the run finished before it was killed"
        );

        resume(&killed);
        assert_same_run(
            &reference,
            &killed,
            &format!("{backend}, killed after {written} episodes"),
        );
    }
}

#[test]
fn sigint_and_sigterm_checkpoint_and_exit_with_their_status() {
    for (signal, status) in [("INT", 130), ("TERM", 143)] {
        let backend = "native";
        let tmp = tempfile::tempdir().unwrap();
        let reference = tmp.path().join("reference");
        let stopped = tmp.path().join("stopped");
        train(backend, &reference, "16");

        let mut child = spawn(backend, &stopped, Stdio::piped());
        wait_for_rows(&mut child, &stopped, 4);
        let pid = child.id().to_string();
        assert!(
            Command::new("kill")
                .args([&format!("-{signal}"), &pid])
                .status()
                .unwrap()
                .success()
        );
        let o = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(status), "SIG{signal}: {stderr}");
        assert!(
            stderr.contains("--resume"),
            "SIG{signal}: no resume hint in {stderr:?}"
        );
        let done = rows(&stopped);
        for file in [
            "checkpoint.safetensors",
            "actor.safetensors",
            "critic.safetensors",
            "graph.json",
            "summary.json",
        ] {
            assert!(stopped.join(file).exists(), "SIG{signal}: {file} missing");
        }
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(stopped.join("summary.json")).unwrap()).unwrap();
        assert_eq!(
            summary["episodes"], done,
            "SIG{signal}: the summary is not of the episodes run"
        );

        resume(&stopped);
        assert_same_run(
            &reference,
            &stopped,
            &format!("SIG{signal} after {done} episodes"),
        );
    }
}

#[test]
fn resume_refuses_a_damaged_checkpoint_and_keeps_it() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    train("native", &dir, "2");
    let path = dir.join("checkpoint.safetensors");
    let good = std::fs::read(&path).unwrap();
    let flip = |at: usize| {
        let mut flipped = good.clone();
        flipped[at] ^= 0x10;
        flipped
    };
    let damaged_files = [
        good[..good.len() / 2].to_vec(),
        b"not a checkpoint".to_vec(),
        flip(20),                // in the header
        flip(good.len() - 1000), // in the tensor data
    ];
    for damaged in damaged_files {
        std::fs::write(&path, &damaged).unwrap();
        let o = hgb()
            .args(["train", "--quiet", "--resume", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(stderr.contains("checkpoint"), "{stderr}");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            damaged,
            "the refused checkpoint was changed"
        );
    }
}
