//! Faults during a sweep (issue 18): a sweep killed mid-job and started again ends with the
//! result files of an uninterrupted one; result files damaged on disk are named by `merge`,
//! not merged, and run again by `results`; two processes on one output directory never run a
//! job at the same time; a job whose lock holder died is run, one whose holder lives is left
//! to it. Each sweep here is two quick H-DDPG jobs (seconds).

use std::path::Path;
use std::process::{Command, Output, Stdio};

const SWEEP: &[&str] = &[
    "results",
    "--quick",
    "--backends",
    "native",
    "--protocols",
    "indist",
    "--agents",
    "hddpg",
    "--variants",
    "empty-close",
    "--seeds",
    "2",
    "--jobs",
    "1",
    "--out",
];

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args(args)
        .output()
        .expect("hgb-bench runs")
}

fn sweep(out: &Path) -> Output {
    sweep_with(out, &[])
}

/// The sweep with more `results` options after its own.
fn sweep_with(out: &Path, more: &[&str]) -> Output {
    let mut args = SWEEP.to_vec();
    args.push(out.to_str().unwrap());
    args.extend(more);
    bench(&args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn job(out: &Path, seed: u64) -> std::path::PathBuf {
    out.join(format!("jobs/native/indist/empty-close/hddpg/seed{seed}"))
}

/// `episodes.csv` without its wall-time column, and `summary.json` without its wall time.
fn results_of(dir: &Path) -> (String, serde_json::Value) {
    let csv = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|h| *h == "wall_seconds").unwrap();
    let rows: Vec<String> = csv
        .lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect();
    let mut summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    summary.as_object_mut().unwrap().remove("wall_seconds");
    (rows.join("\n"), summary)
}

/// Jobs long enough to be killed in the middle (30 episodes of 200 updates, a checkpoint
/// every 5), as a Slurm task is by `scancel` or a node's failure.
const LONGER: &[&str] = &[
    "--set",
    "experiment.episodes=30",
    "--set",
    "experiment.iterations=200",
    "--set",
    "run.checkpoint_every=5",
];

#[test]
fn a_sweep_killed_mid_job_and_started_again_ends_as_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let reference = tmp.path().join("reference");
    let whole = sweep_with(&reference, LONGER);
    assert!(whole.status.success(), "{}", stderr(&whole));

    let out = tmp.path().join("killed");
    let mut args = SWEEP.to_vec();
    args.push(out.to_str().unwrap());
    args.extend(LONGER);
    let mut task = Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
        .args(&args)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // SIGKILL once seed 0 is past its first training checkpoint and not finished
    let csv = job(&out, 0).join("episodes.csv");
    let past_a_checkpoint = || std::fs::read_to_string(&csv).is_ok_and(|t| t.lines().count() > 8);
    let started = std::time::Instant::now();
    while !past_a_checkpoint() {
        assert!(
            started.elapsed().as_secs() < 300,
            "seed 0 never got past a checkpoint"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    task.kill().unwrap();
    task.wait().unwrap();
    assert!(
        !job(&out, 0).join("summary.json").exists(),
        "seed 0 finished before the kill: the jobs are too short for this machine"
    );
    assert!(job(&out, 0).join("checkpoint.safetensors").exists());

    let again = sweep_with(&out, LONGER);
    assert!(again.status.success(), "{}", stderr(&again));
    for seed in [0, 1] {
        assert_eq!(
            results_of(&job(&out, seed)),
            results_of(&job(&reference, seed)),
            "seed {seed} differs from the uninterrupted sweep's"
        );
    }
}

#[test]
fn damaged_result_files_are_named_by_merge_and_run_again() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let first = sweep(&out);
    assert!(first.status.success(), "{}", stderr(&first));
    let before = [results_of(&job(&out, 0)), results_of(&job(&out, 1))];

    // seed 0: episodes.csv cut short; seed 1: summary.json overwritten by garbage
    let csv = job(&out, 0).join("episodes.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let cut: Vec<&str> = text.lines().collect();
    std::fs::write(&csv, cut[..cut.len() - 2].join("\n") + "\n").unwrap();
    std::fs::write(job(&out, 1).join("summary.json"), "{\"agent\": \"hdd").unwrap();

    let merged = bench(&["merge", out.to_str().unwrap()]);
    assert!(!merged.status.success(), "merge accepted damaged runs");
    let err = stderr(&merged);
    for seed in [0, 1] {
        assert!(
            err.contains(&format!("not merged: {}", job(&out, seed).display())),
            "merge does not name seed {seed}: {err}"
        );
    }
    assert!(err.contains("episodes.csv has"), "{err}");
    assert!(err.contains("summary.json"), "{err}");

    let again = sweep(&out);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("2 ran, 0 skipped"),
        "{}",
        stderr(&again)
    );
    let after = [results_of(&job(&out, 0)), results_of(&job(&out, 1))];
    assert_eq!(after, before, "the re-run jobs differ from the first ones");
    let merged = bench(&["merge", out.to_str().unwrap()]);
    assert!(merged.status.success(), "{}", stderr(&merged));
}

#[test]
fn two_processes_on_one_directory_never_run_a_job_twice() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let mut args = SWEEP.to_vec();
    args.push(out.to_str().unwrap());
    let spawn = || {
        Command::new(env!("CARGO_BIN_EXE_hgb-bench"))
            .args(&args)
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(a.status.success() && b.status.success());
    // every job ran in exactly one of the two ("[k/n] LABEL: success rate ...")
    for seed in [0, 1] {
        let label = format!("native/indist/empty-close/hddpg/seed{seed}: success rate");
        let runs = [&a, &b]
            .iter()
            .filter(|o| stderr(o).contains(&label))
            .count();
        assert_eq!(
            runs,
            1,
            "seed {seed} ran {runs} times:\n{}\n---\n{}",
            stderr(&a),
            stderr(&b)
        );
    }
    let merged = bench(&["merge", out.to_str().unwrap()]);
    assert!(merged.status.success(), "{}", stderr(&merged));
    assert!(stderr(&merged).contains("2 runs"), "{}", stderr(&merged));
}

/// `flock(1)` (util-linux) holds the lock of seed 0's job: while it lives the sweep leaves
/// that job to it; once it is killed with SIGKILL, the kernel has released the lock and the
/// next sweep runs the job.
#[test]
fn a_live_holder_keeps_its_job_and_a_killed_one_does_not() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let lock = job(&out, 0).with_extension("lock");
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    // --no-fork: flock becomes `sleep`, so the holder is the process that gets killed
    let mut holder = Command::new("flock")
        .arg("--no-fork")
        .arg(&lock)
        .args(["sleep", "600"])
        .spawn()
        .expect("flock (util-linux) runs");
    // wait until flock holds it: a non-blocking flock of our own fails
    let held = (0..100).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(50));
        !Command::new("flock")
            .args(["--nonblock", lock.to_str().unwrap(), "true"])
            .status()
            .unwrap()
            .success()
    });
    assert!(held, "flock never took the lock");

    let first = sweep(&out);
    let err = stderr(&first);
    assert!(first.status.success(), "{err}");
    assert!(
        err.contains("native/indist/empty-close/hddpg/seed0: running in another process"),
        "{err}"
    );
    assert!(
        err.contains("1 ran, 0 skipped, 1 left to another process"),
        "{err}"
    );
    assert!(!job(&out, 0).join("summary.json").exists());

    holder.kill().unwrap(); // SIGKILL
    holder.wait().unwrap();
    let second = sweep(&out);
    let err = stderr(&second);
    assert!(second.status.success(), "{err}");
    assert!(
        err.contains("1 ran, 1 skipped, 0 left to another process"),
        "{err}"
    );
    assert!(job(&out, 0).join("summary.json").exists());
}
