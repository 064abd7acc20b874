//! Finding run results under directories, and aggregating them into the thesis's tables.
//!
//! Any directory tree works: every directory with a `summary.json` is a run (a job of this
//! suite, or a run made with `hgb train`). Its protocol comes from its `ood.json` (written
//! by out-of-distribution runs), else from a path component named `indist`, `ood-frozen` or
//! `ood-finetune`, else it is in-distribution.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use crate::jobs::Protocol;
use crate::stats::{Sample, mean_sem, pooled_t, z_difference};

/// The part of `summary.json` the report uses.
#[derive(Debug, Clone, Deserialize)]
struct SummaryFile {
    agent: String,
    env: String,
    backend: String,
    seed: u64,
    episodes: usize,
    success_rate: f64,
    success_rate_last_50: f64,
    wall_seconds: f64,
}

#[derive(Debug, Clone, Deserialize)]
struct OodFile {
    mode: String,
    /// Missing in runs made before hgb recorded it: those continued a run of their own agent.
    #[serde(default)]
    pretrained_agent: Option<String>,
}

/// One finished run.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub backend: String,
    pub protocol: String,
    pub env: String,
    pub agent: String,
    pub seed: u64,
    pub episodes: usize,
    pub success_rate: f64,
    pub success_rate_last_50: f64,
    pub wall_seconds: f64,
    /// Out-of-distribution runs: the agent of the run they continued.
    pub pretrained_agent: Option<String>,
    pub dir: PathBuf,
    /// The `success` column of `episodes.csv` (0 or 1 per episode).
    #[serde(skip)]
    pub successes: Vec<f64>,
}

/// What [`collect`] found.
pub struct Collected {
    /// Every readable run, one per (backend, protocol, env, agent, seed).
    pub runs: Vec<RunResult>,
    /// The run directories whose result files could not be read, or disagree with each
    /// other (a truncated `episodes.csv`, a corrupted `summary.json`), with the reason; not
    /// merged.
    pub unreadable: Vec<(PathBuf, String)>,
}

/// Every run found under `roots`, one per (backend, protocol, env, agent, seed): the first
/// found wins, and duplicates are reported on stderr.
pub fn collect(roots: &[PathBuf]) -> Result<Collected> {
    let mut dirs = Vec::new();
    for root in roots {
        walk(root, &mut dirs).with_context(|| format!("reading {}", root.display()))?;
    }
    let mut runs: BTreeMap<(String, String, String, String, u64), RunResult> = BTreeMap::new();
    let mut unreadable = Vec::new();
    for dir in dirs {
        let run = match read_run(&dir) {
            Ok(run) => run,
            Err(e) => {
                unreadable.push((dir, format!("{e:#}")));
                continue;
            }
        };
        let key = (
            run.backend.clone(),
            run.protocol.clone(),
            run.env.clone(),
            run.agent.clone(),
            run.seed,
        );
        if let Some(first) = runs.get(&key) {
            eprintln!(
                "duplicate run {key:?}: {} ignored, {} kept",
                dir.display(),
                first.dir.display()
            );
            continue;
        }
        runs.insert(key, run);
    }
    Ok(Collected {
        runs: runs.into_values().collect(),
        unreadable,
    })
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    // an out-of-distribution job's private pretraining copy, left by a killed job
    if dir.extension().is_some_and(|e| e == "pretrain") {
        return Ok(());
    }
    if dir.join("summary.json").is_file() {
        out.push(dir.to_path_buf());
    }
    let mut children: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .map(|e| e.path())
        .collect();
    children.sort();
    for child in children {
        walk(&child, out)?;
    }
    Ok(())
}

/// The run in `dir`, from its `summary.json`, `episodes.csv` and (out-of-distribution)
/// `ood.json`, which must agree: one row per episode of the summary, and the summary's
/// success rate the rows' mean. A file cut short or damaged on disk fails here.
pub fn read_run(dir: &Path) -> Result<RunResult> {
    let s: SummaryFile = serde_json::from_str(
        &std::fs::read_to_string(dir.join("summary.json")).context("summary.json")?,
    )
    .context("summary.json")?;
    let mut pretrained_agent = None;
    let protocol = if let Ok(text) = std::fs::read_to_string(dir.join("ood.json")) {
        let ood: OodFile = serde_json::from_str(&text)?;
        pretrained_agent = Some(ood.pretrained_agent.unwrap_or_else(|| s.agent.clone()));
        format!("ood-{}", ood.mode)
    } else {
        dir.components()
            .filter_map(|c| c.as_os_str().to_str())
            .filter_map(Protocol::from_name)
            .next_back()
            .unwrap_or(Protocol::Indist)
            .name()
            .to_string()
    };
    let mut successes = Vec::new();
    let mut reader = csv::Reader::from_path(dir.join("episodes.csv")).context("episodes.csv")?;
    let column = reader
        .headers()?
        .iter()
        .position(|h| h == "success")
        .context("episodes.csv has no `success` column")?;
    for row in reader.records() {
        let row = row.context("episodes.csv")?;
        successes.push(
            row.get(column)
                .unwrap_or("")
                .parse::<f64>()
                .context("episodes.csv: a `success` that is not a number")?,
        );
    }
    if successes.len() != s.episodes {
        bail!(
            "episodes.csv has {} episodes, summary.json says {}",
            successes.len(),
            s.episodes
        );
    }
    let mean = successes.iter().sum::<f64>() / successes.len().max(1) as f64;
    if (mean - s.success_rate).abs() > 1e-6 {
        bail!(
            "episodes.csv's success rate is {mean}, summary.json says {}",
            s.success_rate
        );
    }
    Ok(RunResult {
        backend: s.backend,
        protocol,
        env: s.env,
        agent: s.agent,
        seed: s.seed,
        episodes: s.episodes,
        success_rate: s.success_rate,
        success_rate_last_50: s.success_rate_last_50,
        wall_seconds: s.wall_seconds,
        pretrained_agent,
        dir: dir.to_path_buf(),
        successes,
    })
}

/// The episodes of the trailing window a learning curve averages over.
pub const CURVE_WINDOW: usize = 10;

/// The runs of one (backend, protocol, env, agent), aggregated.
#[derive(Debug, Clone, Serialize)]
pub struct Group {
    pub backend: String,
    pub protocol: String,
    pub env: String,
    pub agent: String,
    /// Runs (seeds).
    pub n: usize,
    pub seeds: Vec<u64>,
    /// The episode counts of the runs (one value unless runs of different budgets mixed).
    pub episodes: Vec<usize>,
    /// Success rate over each run's episodes: mean and standard error over runs.
    pub mean: f64,
    pub sem: Option<f64>,
    pub last_50_mean: f64,
    pub wall_seconds_mean: f64,
    /// The thesis's mean and standard error (Table 6 or 7), when it has the variant.
    pub thesis_mean: Option<f64>,
    pub thesis_sem: Option<f64>,
    /// (mean - thesis mean) / sqrt(sem^2 + thesis sem^2).
    pub z: Option<f64>,
    /// Per episode: the success rate over the trailing [`CURVE_WINDOW`] episodes, mean and
    /// standard error over runs, over the episodes every run has.
    pub curve_mean: Vec<f64>,
    pub curve_sem: Vec<Option<f64>>,
}

/// Groups `runs` by (backend, protocol, env, agent).
pub fn aggregate(runs: &[RunResult]) -> Vec<Group> {
    let mut by: BTreeMap<(String, String, String, String), Vec<&RunResult>> = BTreeMap::new();
    for r in runs {
        by.entry((
            r.backend.clone(),
            r.protocol.clone(),
            r.env.clone(),
            r.agent.clone(),
        ))
        .or_default()
        .push(r);
    }
    by.into_iter()
        .map(|((backend, protocol, env, agent), rs)| {
            let rates: Vec<f64> = rs.iter().map(|r| r.success_rate).collect();
            let (mean, sem) = mean_sem(&rates);
            let last: Vec<f64> = rs.iter().map(|r| r.success_rate_last_50).collect();
            let wall: Vec<f64> = rs.iter().map(|r| r.wall_seconds).collect();
            let thesis = crate::thesis::lookup(&protocol, &env).map(|row| row.of(&agent));
            let mut episodes: Vec<usize> = rs.iter().map(|r| r.episodes).collect();
            episodes.sort();
            episodes.dedup();
            let smoothed: Vec<Vec<f64>> = rs.iter().map(|r| trailing(&r.successes)).collect();
            let len = smoothed.iter().map(Vec::len).min().unwrap_or(0);
            let (curve_mean, curve_sem) = (0..len)
                .map(|t| mean_sem(&smoothed.iter().map(|c| c[t]).collect::<Vec<_>>()))
                .unzip();
            Group {
                n: rs.len(),
                seeds: rs.iter().map(|r| r.seed).collect(),
                episodes,
                mean,
                sem,
                last_50_mean: mean_sem(&last).0,
                wall_seconds_mean: mean_sem(&wall).0,
                thesis_mean: thesis.map(|t| t.0),
                thesis_sem: thesis.map(|t| t.1),
                z: thesis.and_then(|t| z_difference(mean, sem, t.0, t.1)),
                curve_mean,
                curve_sem,
                backend,
                protocol,
                env,
                agent,
            }
        })
        .collect()
}

/// The backend every other backend is compared with: the reference implementation.
pub const REFERENCE_BACKEND: &str = "native";

/// A backend's success rate against the reference backend's, for one protocol, variant and
/// agent: the "backends side by side" table. Same protocol and seeds 0..n, but not the same
/// numbers: floating-point differences between frameworks grow over a run, so only the
/// distributions can agree.
#[derive(Debug, Clone, Serialize)]
pub struct VsReference {
    pub protocol: String,
    pub env: String,
    pub agent: String,
    pub backend: String,
    /// Student's t of the difference from the reference, with the two groups' variances
    /// pooled ([`pooled_t`]).
    pub t: Option<f64>,
}

/// Every non-reference group that has a reference group to compare with.
pub fn versus_reference(groups: &[Group]) -> Vec<VsReference> {
    let sample = |g: &Group| {
        Some(Sample {
            mean: g.mean,
            sem: g.sem?,
            n: g.n,
        })
    };
    groups
        .iter()
        .filter(|g| g.backend != REFERENCE_BACKEND)
        .filter_map(|g| {
            let r = groups.iter().find(|r| {
                r.backend == REFERENCE_BACKEND
                    && r.protocol == g.protocol
                    && r.env == g.env
                    && r.agent == g.agent
            })?;
            Some(VsReference {
                protocol: g.protocol.clone(),
                env: g.env.clone(),
                agent: g.agent.clone(),
                backend: g.backend.clone(),
                t: sample(g).zip(sample(r)).and_then(|(g, r)| pooled_t(g, r)),
            })
        })
        .collect()
}

/// The success rate over the trailing window ending at each episode.
fn trailing(successes: &[f64]) -> Vec<f64> {
    (0..successes.len())
        .map(|t| {
            let w = &successes[(t + 1).saturating_sub(CURVE_WINDOW)..=t];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trailing_window_and_grouping() {
        assert_eq!(trailing(&[1.0, 0.0, 1.0]), vec![1.0, 0.5, 2.0 / 3.0]);
        let run = |seed, rate: f64| RunResult {
            backend: "native".into(),
            protocol: "indist".into(),
            env: "oneline-far".into(),
            agent: "hgb".into(),
            seed,
            episodes: 2,
            success_rate: rate,
            success_rate_last_50: rate,
            wall_seconds: 1.0,
            pretrained_agent: None,
            dir: PathBuf::new(),
            successes: vec![rate, rate],
        };
        let groups = aggregate(&[run(0, 0.0), run(1, 1.0)]);
        assert_eq!(groups.len(), 1);
        let g = &groups[0];
        assert_eq!((g.n, g.mean, g.sem), (2, 0.5, Some(0.5)));
        assert_eq!(g.thesis_mean, Some(0.46));
        assert_eq!(g.curve_mean, vec![0.5, 0.5]);

        // candle 0.8 ± 0.2 (2 runs) against native 0.5 ± 0.1 (10 runs): t = 1.2372 (the
        // hand-worked example of stats::pooled_t)
        let mut candle = groups[0].clone();
        (candle.backend, candle.mean, candle.sem) = ("candle".into(), 0.8, Some(0.2));
        let mut native = groups[0].clone();
        (native.mean, native.sem, native.n) = (0.5, Some(0.1), 10);
        // a backend's group without a native one has nothing to be compared with
        let mut other = candle.clone();
        other.env = "hooks-far".into();
        let vs = versus_reference(&[native, candle, other]);
        assert_eq!(vs.len(), 1);
        assert_eq!(
            (vs[0].backend.as_str(), vs[0].env.as_str()),
            ("candle", "oneline-far")
        );
        assert!((vs[0].t.unwrap() - 1.2372).abs() < 1e-4);
    }
}
