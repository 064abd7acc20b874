//! The results suite's jobs: one run each, in its own directory, skipped when finished.
//!
//! A job is one `hgb::run::train::train` run (in-distribution) or one `hgb::run::ood::continue_on`
//! run from the in-distribution `empty-close` run of the same backend, agent and seed
//! (out-of-distribution), written to `DIR/jobs/{backend}/{protocol}/{env}/{agent}/seed{s}/`.
//! Its `summary.json` is its result file: a job whose `summary.json` exists is done.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use hgb::run::config::RunConfig;
use hgb::run::ood::{OodMode, OodOptions};
use hgb::run::train::{Outcome, Summary, TrainOptions};
use hgb_core::agent::AgentKind;

/// The three protocols of SPEC §5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Protocol {
    /// Train on the variant (Table 6).
    Indist,
    /// Pretrained on empty-close, frozen on the variant (Table 7, the thesis text).
    OodFrozen,
    /// Pretrained on empty-close, training on the variant (Table 7, the reference scripts).
    OodFinetune,
}

impl Protocol {
    pub const ALL: [Protocol; 3] = [Protocol::Indist, Protocol::OodFrozen, Protocol::OodFinetune];

    pub fn name(self) -> &'static str {
        match self {
            Protocol::Indist => "indist",
            Protocol::OodFrozen => "ood-frozen",
            Protocol::OodFinetune => "ood-finetune",
        }
    }

    pub fn from_name(name: &str) -> Option<Protocol> {
        Protocol::ALL.into_iter().find(|p| p.name() == name)
    }

    pub fn title(self) -> &'static str {
        match self {
            Protocol::Indist => "In-distribution (thesis Table 6)",
            Protocol::OodFrozen => {
                "Out-of-distribution, frozen: pretrained on empty-close, no training, no noise (thesis Table 7)"
            }
            Protocol::OodFinetune => {
                "Out-of-distribution, finetune: pretrained on empty-close, trained as in a training run (thesis Table 7)"
            }
        }
    }
}

/// The two agents' names, in the order of the thesis's tables.
pub const AGENTS: [&str; 2] = [AgentKind::ALL[0].name(), AgentKind::ALL[1].name()];

/// The thesis's name for the agent called `agent` in result files (the name itself when it
/// is unknown).
pub fn agent_title(agent: &str) -> &str {
    AgentKind::from_name(agent).map_or(agent, |k| k.title())
}

/// The env the out-of-distribution runs are pretrained on.
pub const PRETRAIN_ENV: &str = "empty-close";

/// The agent the out-of-distribution runs are pretrained as (see [`Job::pretrain`]).
pub const PRETRAIN_AGENT: &str = AgentKind::Hddpg.name();

/// The budget of every run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Budget {
    /// `--set`-style overrides applied to every run (`experiment.episodes=...`).
    pub overrides: Vec<String>,
    /// Episodes of an out-of-distribution run.
    pub ood_episodes: usize,
}

impl Budget {
    /// SPEC §5: the defaults (3000 collection episodes, 300 episodes of 200 updates).
    pub fn full() -> Budget {
        Budget {
            overrides: Vec::new(),
            ood_episodes: 300,
        }
    }

    /// `--quick`: 100 collection episodes, 12 episodes of 10 updates, 12 OOD episodes.
    pub fn quick() -> Budget {
        Budget {
            overrides: vec![
                "experiment.collect_episodes=100".into(),
                "experiment.episodes=12".into(),
                "experiment.iterations=10".into(),
                "experiment.graph_reconstruct_freq=6".into(),
            ],
            ood_episodes: 12,
        }
    }
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Job {
    pub backend: String,
    pub protocol: Protocol,
    pub env: String,
    pub agent: String,
    pub seed: u64,
}

impl Job {
    /// `DIR/jobs/{backend}/{protocol}/{env}/{agent}/seed{s}`.
    pub fn dir(&self, root: &Path) -> PathBuf {
        root.join("jobs")
            .join(&self.backend)
            .join(self.protocol.name())
            .join(&self.env)
            .join(&self.agent)
            .join(format!("seed{}", self.seed))
    }

    /// Done: its result files are there and agree ([`crate::merge::read_run`]); a job whose
    /// files were cut short or damaged is not, and runs again.
    pub fn is_done(&self, root: &Path) -> bool {
        crate::merge::read_run(&self.dir(root)).is_ok()
    }

    /// The in-distribution run an out-of-distribution job starts from: the H-DDPG run on
    /// [`PRETRAIN_ENV`] with the job's seed, for both agents. The thesis pretrains the
    /// low-level controller and deploys it as H-DDPG and as HGB-DDPG (its reference code
    /// loads one saved DDPG model for both); an HGB-DDPG job adds the graph to it.
    pub fn pretrain(&self) -> Job {
        Job {
            protocol: Protocol::Indist,
            env: PRETRAIN_ENV.into(),
            agent: PRETRAIN_AGENT.into(),
            ..self.clone()
        }
    }

    pub fn label(&self) -> String {
        format!(
            "{}/{}/{}/{}/seed{}",
            self.backend,
            self.protocol.name(),
            self.env,
            self.agent,
            self.seed
        )
    }
}

/// Every job of a sweep, in a fixed order: backend, protocol (in-distribution first, so the
/// pretraining runs come before the runs that need them), variant, agent, seed.
pub fn all_jobs(backends: &[String], seeds: u64) -> Vec<Job> {
    let mut jobs = Vec::new();
    for protocol in Protocol::ALL {
        for backend in backends {
            for env in crate::thesis::variants() {
                for agent in AGENTS {
                    for seed in 0..seeds {
                        jobs.push(Job {
                            backend: backend.clone(),
                            protocol,
                            env: env.into(),
                            agent: agent.into(),
                            seed,
                        });
                    }
                }
            }
        }
    }
    jobs
}

/// `jobs` with the pretraining run of each out-of-distribution job in it ([`Job::pretrain`]):
/// those missing are put first, by backend name and seed, so that a part of the table
/// (`--protocols ood-frozen`, `--variants`, `--agents hgb`) runs each of them once instead of
/// every job training a private copy.
pub fn with_pretraining(jobs: Vec<Job>) -> Vec<Job> {
    let mut missing: Vec<Job> = jobs
        .iter()
        .filter(|j| j.protocol != Protocol::Indist)
        .map(Job::pretrain)
        .filter(|p| !jobs.contains(p))
        .collect();
    missing.sort();
    missing.dedup();
    missing.extend(jobs);
    missing
}

/// Shard `i` of `n` (0-based): the jobs whose index in [`all_jobs`] is `i` modulo `n`.
pub fn shard(jobs: Vec<Job>, i: usize, n: usize) -> Vec<Job> {
    jobs.into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i)
        .map(|(_, j)| j)
        .collect()
}

/// Parses `i/n` with `0 <= i < n`.
pub fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let (i, n) = text
        .split_once('/')
        .context("--shard must be i/n, e.g. 0/8 (0-based)")?;
    let (i, n): (usize, usize) = (i.trim().parse()?, n.trim().parse()?);
    if n == 0 || i >= n {
        bail!("--shard {text}: need 0 <= i < n (shards are 0-based, as SLURM_ARRAY_TASK_ID)");
    }
    Ok((i, n))
}

/// The files a finished job keeps; the rest (checkpoint, weights, graph, snapshots) is
/// deleted to keep sweeps small (unless the sweep keeps everything: `--keep`). The
/// pretraining runs keep their checkpoint and config.
pub const KEPT: &[&str] = &["config.toml", "summary.json", "episodes.csv", "ood.json"];

fn prune(dir: &Path, keep_checkpoint: bool) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| dir.display().to_string())? {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if KEPT.contains(&name.as_str()) || (keep_checkpoint && name == hgb::run::train::CHECKPOINT)
        {
            continue;
        }
        let path = entry.path();
        if entry.file_type()?.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        }
        .with_context(|| path.display().to_string())?;
    }
    Ok(())
}

/// What a finished job's directory keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Keep {
    /// [`KEPT`] only.
    Results,
    /// [`KEPT`] and the checkpoint (a pretraining run, which the ood jobs start from).
    Checkpoint,
    /// Every file.
    All,
}

/// One `hgb::run::train::train` run with `overrides` into `dir` (resumed from its checkpoint
/// when an earlier attempt was interrupted), then pruned to what `keep` says.
pub fn train_run(dir: &Path, overrides: &[String], keep: Keep) -> Result<Summary> {
    let opts = TrainOptions {
        out: dir.to_path_buf(),
        force: true,
        ..TrainOptions::default()
    };
    let resumable =
        dir.join(hgb::run::train::CHECKPOINT).is_file() && dir.join("config.toml").is_file();
    let outcome = match resumable.then(|| hgb::run::train::resume(dir, &opts)) {
        Some(Ok(outcome)) => outcome,
        _ => {
            let config = RunConfig::from_toml("", overrides)?;
            hgb::run::train::train(&config, &opts)?
        }
    };
    let summary = match outcome {
        Outcome::Finished(summary) => summary,
        Outcome::Interrupted { signal, .. } => bail!("interrupted by signal {signal}"),
    };
    match keep {
        Keep::All => {}
        Keep::Checkpoint => prune(dir, true)?,
        Keep::Results => prune(dir, false)?,
    }
    Ok(summary)
}

/// The overrides of an in-distribution run.
fn indist_overrides(job: &Job, budget: &Budget) -> Vec<String> {
    let mut o = vec![
        format!("agent={}", job.agent),
        format!("run.env={}", job.env),
        format!("run.backend={}", job.backend),
        format!("experiment.seed={}", job.seed),
        "run.snapshot_every=0".into(),
    ];
    o.extend(budget.overrides.iter().cloned());
    o
}

/// Runs `job` into its directory under `root`; `keep_all`: keep every file it writes.
pub fn run_job(job: &Job, root: &Path, budget: &Budget, keep_all: bool) -> Result<Summary> {
    let dir = job.dir(root);
    let keep = if keep_all {
        Keep::All
    } else if *job == job.pretrain() {
        Keep::Checkpoint
    } else {
        Keep::Results
    };
    match job.protocol {
        Protocol::Indist => train_run(&dir, &indist_overrides(job, budget), keep),
        Protocol::OodFrozen | Protocol::OodFinetune => {
            let pre = job.pretrain();
            let mut pre_dir = pre.dir(root);
            let mut private = None;
            if !hgb::run::ood::is_pretrained(&pre_dir) {
                // Another shard may own the pretraining run: train a private copy (the same
                // seed gives the same run) next to this job, and remove it afterwards.
                let own = dir.with_file_name(format!("seed{}.pretrain", job.seed));
                eprintln!(
                    "  {}: pretraining run {} not finished; training a private copy (run the indist jobs first to avoid this)",
                    job.label(),
                    pre.label()
                );
                train_run(&own, &indist_overrides(&pre, budget), Keep::Checkpoint)?;
                pre_dir = own.clone();
                private = Some(own);
            }
            let summary = hgb::run::ood::continue_on(&OodOptions {
                pretrained: pre_dir,
                env: job.env.clone(),
                agent: Some(
                    AgentKind::from_name(&job.agent)
                        .with_context(|| format!("unknown agent `{}`", job.agent))?,
                ),
                mode: if job.protocol == Protocol::OodFrozen {
                    OodMode::Frozen
                } else {
                    OodMode::Finetune
                },
                episodes: budget.ood_episodes,
                out: dir.clone(),
                force: true,
            })?;
            if let Some(own) = private {
                std::fs::remove_dir_all(&own).ok();
            }
            if !keep_all {
                prune(&dir, false)?;
            }
            Ok(summary)
        }
    }
}

/// What running a list of jobs gave.
#[derive(Debug, Default)]
pub struct SweepOutcome {
    pub ran: usize,
    pub skipped: usize,
    /// Jobs another process was running (their lock was held), left to it.
    pub held_elsewhere: usize,
    pub failed: Vec<(Job, String)>,
}

/// How far a sweep is, shared by its job runners.
#[derive(Default)]
struct Progress {
    /// Jobs run, failed ones included.
    ran: usize,
    failed: Vec<(Job, String)>,
    /// Jobs another process on the same directory finished while this one ran.
    finished_elsewhere: usize,
    /// Jobs another process was running when this one came to them.
    held_elsewhere: usize,
}

/// A job's lock: the file `seedN.lock` beside its directory, held with an advisory lock
/// ([`File::try_lock`](std::fs::File::try_lock): `flock(2)` on Linux, which Linux's NFS client maps to a lock the
/// server holds) while the job runs, so that two shards on one output directory never run
/// one job at the same time. The kernel releases such a lock when the process holding it
/// exits, however it exits (SIGKILL, a cancelled Slurm task, a crash): a dead holder cannot
/// keep a job locked, so there is no pid or age to judge staleness by. The file stays (an
/// empty file, git-ignored): removing it could let two processes lock two different files
/// of the same name.
struct JobLock {
    _file: std::fs::File,
}

impl JobLock {
    /// The lock of the job in `dir`, or `None` while another process holds it.
    fn try_acquire(dir: &Path) -> Result<Option<JobLock>> {
        let path = dir.with_extension("lock");
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).with_context(|| parent.display().to_string())?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| path.display().to_string())?;
        match file.try_lock() {
            Ok(()) => Ok(Some(JobLock { _file: file })),
            Err(std::fs::TryLockError::WouldBlock) => Ok(None),
            Err(std::fs::TryLockError::Error(e)) => {
                Err(e).with_context(|| format!("locking {}", path.display()))
            }
        }
    }
}

/// Runs `jobs` on `workers` threads, in-distribution jobs before the others (so the
/// pretraining runs exist when they are needed); finished jobs are skipped, also those that
/// another process working on the same directory finishes while this one runs. A job that
/// fails is reported in the outcome; a runner thread that cannot be readied for the
/// backends' pools stops the sweep.
pub fn run_all(
    jobs: &[Job],
    root: &Path,
    budget: &Budget,
    workers: usize,
    keep_all: bool,
) -> Result<SweepOutcome> {
    let todo: Vec<&Job> = jobs.iter().filter(|j| !j.is_done(root)).collect();
    let skipped = jobs.len() - todo.len();
    if skipped > 0 {
        eprintln!("{skipped} job(s) already finished, skipped");
    }
    let total = todo.len();
    let progress = Mutex::new(Progress::default());
    for phase in [true, false] {
        let queue: Mutex<VecDeque<&Job>> = Mutex::new(
            todo.iter()
                .copied()
                .filter(|j| (j.protocol == Protocol::Indist) == phase)
                .collect(),
        );
        let run_queue = || -> Result<()> {
            let _thread = hgb::backends::init_worker_thread()?;
            loop {
                let Some(job) = queue.lock().expect("queue").pop_front() else {
                    return Ok(());
                };
                let Some(_lock) = JobLock::try_acquire(&job.dir(root))? else {
                    eprintln!("{}: running in another process, left to it", job.label());
                    progress.lock().expect("progress").held_elsewhere += 1;
                    continue;
                };
                // after the lock: another process may have finished it since the queue was made
                if job.is_done(root) {
                    progress.lock().expect("progress").finished_elsewhere += 1;
                    continue;
                }
                let start = Instant::now();
                let result = run_job(job, root, budget, keep_all);
                let mut p = progress.lock().expect("progress");
                p.ran += 1;
                match result {
                    Ok(s) => eprintln!(
                        "[{}/{total}] {}: success rate {:.3} ({:.1} s)",
                        p.ran,
                        job.label(),
                        s.success_rate,
                        start.elapsed().as_secs_f64()
                    ),
                    Err(e) => {
                        eprintln!("[{}/{total}] {}: FAILED: {e:#}", p.ran, job.label());
                        p.failed.push((job.clone(), format!("{e:#}")));
                    }
                }
            }
        };
        std::thread::scope(|scope| {
            let runners: Vec<_> = (0..workers.max(1))
                .map(|_| scope.spawn(run_queue))
                .collect();
            runners
                .into_iter()
                .try_for_each(|r| r.join().expect("a job runner panicked"))
        })?;
    }
    let p = progress.into_inner().expect("progress");
    Ok(SweepOutcome {
        ran: p.ran - p.failed.len(),
        skipped: skipped + p.finished_elsewhere,
        held_elsewhere: p.held_elsewhere,
        failed: p.failed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_jobs_and_pretraining_comes_first() {
        let jobs = all_jobs(&["native".into(), "candle".into()], 3);
        assert_eq!(jobs.len(), 3 * 2 * 9 * 2 * 3);
        let mut union: Vec<Job> = (0..7).flat_map(|i| shard(jobs.clone(), i, 7)).collect();
        union.sort();
        let mut sorted = jobs.clone();
        sorted.sort();
        assert_eq!(union, sorted);
        let first_ood = jobs
            .iter()
            .position(|j| j.protocol != Protocol::Indist)
            .unwrap();
        assert!(
            jobs[..first_ood]
                .iter()
                .all(|j| j.protocol == Protocol::Indist)
        );
        assert_eq!(parse_shard("2/8").unwrap(), (2, 8));
        assert!(parse_shard("8/8").is_err() && parse_shard("x").is_err());
        let j = &jobs[first_ood];
        assert_eq!(
            j.dir(Path::new("D")),
            Path::new("D/jobs/native/ood-frozen/empty-close/hddpg/seed0")
        );
        assert_eq!(
            j.pretrain().dir(Path::new("D")),
            Path::new("D/jobs/native/indist/empty-close/hddpg/seed0")
        );
    }

    #[test]
    fn a_part_of_the_table_gets_its_pretraining_runs_once_and_first() {
        let all = all_jobs(&["native".into()], 2);
        let part: Vec<Job> = all
            .iter()
            .filter(|j| j.protocol == Protocol::OodFrozen && j.agent == "hgb")
            .cloned()
            .collect();
        let with = with_pretraining(part.clone());
        let pre: Vec<Job> = (0..2)
            .map(|seed| Job {
                backend: "native".into(),
                protocol: Protocol::Indist,
                env: PRETRAIN_ENV.into(),
                agent: PRETRAIN_AGENT.into(),
                seed,
            })
            .collect();
        assert_eq!(with[..2], pre[..]);
        assert_eq!(with[2..], part[..]);
        // a list that has them already, the whole table, is left as it is
        assert_eq!(with_pretraining(all.clone()), all);
        assert_eq!(with_pretraining(with.clone()), with);
    }
}
