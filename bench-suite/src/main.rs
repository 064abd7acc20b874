//! hgb-bench: the bench suite of hgb.
//!
//! - `hgb-bench speed [--quick] [--backends LIST] --out DIR`: speed per compiled backend and
//!   PyTorch's (see [`speed`]);
//! - `hgb-bench results [--quick] [--seeds N] [--shard i/n] [--backends LIST] [--config FILE]
//!   [--set K=V] --out DIR`: the SPEC §5 protocols as independent, resumable jobs (see [`jobs`]);
//! - `hgb-bench merge DIR... [--out OUT]`: one report over every run found under the DIRs
//!   (shards, earlier sweeps, runs made with `hgb train`; see [`merge`]);
//! - `hgb-bench compare LABEL=DIR... [--protocol P] [--backend B]`: sweeps of different
//!   configs side by side, a column each, printed as markdown (see [`compare`]).
//!
//! The first three write `report.md`, `report.json` and SVG plots ([`report`], [`plots`]);
//! `compare` writes nothing. The thesis's numbers are in [`thesis`].

mod compare;
mod floor;
mod jobs;
mod merge;
mod plots;
mod report;
mod speed;
mod stats;
mod thesis;
mod torch;
mod updates;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "hgb-bench",
    version,
    about = "The bench suite of hgb: speed and results reports"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Speed per compiled backend (DDPG updates, actor latency, a protocol run), the core's
    /// SGM, Dijkstra and env, and PyTorch's update when its virtualenv exists.
    Speed {
        /// A reduced configuration (a minute or two).
        #[arg(long)]
        quick: bool,
        /// Comma-separated backends (default: every compiled one).
        #[arg(long, value_delimiter = ',')]
        backends: Option<Vec<String>>,
        #[arg(long)]
        out: PathBuf,
    },
    /// The in-distribution and out-of-distribution protocols (SPEC §5), one job per run.
    Results {
        /// A reduced budget and 2 seeds by default (a few minutes).
        #[arg(long)]
        quick: bool,
        /// Seeds per variant and agent (default 10; 2 with --quick).
        #[arg(long)]
        seeds: Option<u64>,
        /// Run only shard i of n (0-based, as SLURM_ARRAY_TASK_ID); no report is written,
        /// `hgb-bench merge DIR` makes it once every shard is done.
        #[arg(long)]
        shard: Option<String>,
        /// Comma-separated backends (default: every compiled one).
        #[arg(long, value_delimiter = ',')]
        backends: Option<Vec<String>>,
        /// Comma-separated protocols: indist, ood-frozen, ood-finetune (default: all three).
        /// The ood jobs start from the indist H-DDPG empty-close runs of their seeds, which
        /// join the list when it lacks them: on a cluster, run the indist jobs first.
        #[arg(long, value_delimiter = ',')]
        protocols: Option<Vec<String>>,
        /// Comma-separated variants (default: all nine). An ood job's pretraining run (the
        /// indist H-DDPG empty-close run of its seed) joins the list when it lacks it.
        #[arg(long, value_delimiter = ',')]
        variants: Option<Vec<String>>,
        /// Comma-separated agents: hddpg, hgb (default: both).
        #[arg(long, value_delimiter = ',')]
        agents: Option<Vec<String>>,
        /// A TOML config, as `hgb train --config` (e.g. `presets/hgb-plus.toml`), applied to
        /// every run of the sweep after the budget and before `--set`, and recorded in
        /// suite.json as the overrides it amounts to. Its `agent`, if any, is the sweep's
        /// default `--agents`; the fields each job sets (env, map, backend, seed) are refused.
        #[arg(long)]
        config: Option<PathBuf>,
        /// KEY=VALUE, as `hgb train --set`, applied to every run of the sweep after the
        /// budget's (e.g. `experiment.collection=reference`); repeatable. Part of the budget
        /// that suite.json records.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Jobs run at once (default: one per core).
        #[arg(long)]
        jobs: Option<usize>,
        /// Print the shard's jobs (and whether each is done) and exit.
        #[arg(long)]
        list: bool,
        /// Keep every file of each finished job (checkpoint, weights, graph, snapshots), to
        /// look at its networks and graph afterwards; by default a job keeps only its config,
        /// summary and episodes (a sweep's files stay small).
        #[arg(long)]
        keep: bool,
        #[arg(long)]
        out: PathBuf,
    },
    /// One report over every run (a directory with a summary.json) found under the DIRs.
    Merge {
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the report goes (default: the first DIR).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Sweeps of different configs side by side: a markdown table on stdout, a column per
    /// LABEL=DIR (the runs found under DIR, as merge finds them), each column after the first
    /// with Welch's t against the first. Columns whose suite.json records another budget
    /// (episodes, collection, updates, OOD length) are refused.
    Compare {
        /// LABEL=DIR, two or more (e.g. `true=bench-suite/results`).
        #[arg(required = true, num_args = 2..)]
        columns: Vec<String>,
        /// The protocol compared: indist, ood-frozen or ood-finetune.
        #[arg(long, default_value = "indist")]
        protocol: String,
        #[arg(long, default_value = "native")]
        backend: String,
    },
}

/// The fields each job of a sweep sets for itself (`jobs::indist_overrides`).
const JOB_FIELDS: &[&str] = &[
    "agent",
    "run.env",
    "run.map",
    "run.backend",
    "experiment.seed",
];

/// Refuses an override of a field each job sets for itself, naming it and `what` gave it.
fn refuse_job_fields(overrides: &[String], what: &str) -> Result<()> {
    for o in overrides {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        if let Some(field) = JOB_FIELDS
            .iter()
            .find(|f| key == **f || key.starts_with(&format!("{f}.")))
        {
            bail!(
                "{what} `{o}`: each job of a sweep sets `{field}` itself \
                 (choose with --agents, --variants, --backends, --seeds)"
            );
        }
    }
    Ok(())
}

/// A `--config` file as the overrides it amounts to, with its `agent` (if any) apart.
fn config_overrides(path: &std::path::Path) -> Result<(Option<String>, Vec<String>)> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("--config {}: {e}", path.display()))?;
    let all = hgb::run::config::toml_overrides(&text)
        .map_err(|e| anyhow::anyhow!("--config {}: {e}", path.display()))?;
    let (agent, rest): (Vec<String>, Vec<String>) =
        all.into_iter().partition(|o| o.starts_with("agent="));
    let what = format!("--config {}:", path.display());
    refuse_job_fields(&rest, &what)?;
    let agent = agent.first().map(|o| {
        let value = o.trim_start_matches("agent=");
        value.trim_matches('"').to_string()
    });
    Ok((agent, rest))
}

fn backends(list: Option<Vec<String>>) -> Result<Vec<String>> {
    let names = list.unwrap_or_else(|| {
        hgb::backends::compiled()
            .into_iter()
            .map(String::from)
            .collect()
    });
    for n in &names {
        hgb::backends::check(n)?;
    }
    if names.is_empty() {
        bail!("--backends: no backend named");
    }
    Ok(names)
}

/// The budget a results directory was started with, from its `suite.json`; `None` when it
/// has none (a directory of runs made otherwise).
fn read_suite(dir: &std::path::Path) -> Result<Option<serde_json::Value>> {
    let path = dir.join("suite.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let suite =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(Some(suite))
}

/// `suite.json`: the budget a results directory was started with; a later run into the same
/// directory must use the same one, so that skipped jobs match the rest.
fn check_budget(out: &std::path::Path, budget: &jobs::Budget) -> Result<()> {
    let want =
        serde_json::json!({ "overrides": budget.overrides, "ood_episodes": budget.ood_episodes });
    match read_suite(out)? {
        Some(have) if have != want => bail!(
            "{} was started with the budget {have}, not {want} (--quick differs?); use another --out",
            out.display()
        ),
        Some(_) => {}
        None => {
            std::fs::create_dir_all(out)?;
            let path = out.join("suite.json");
            hgb::run::dir::write_atomic(&path, serde_json::to_string_pretty(&want)?.as_bytes())?;
        }
    }
    Ok(())
}

/// The overrides the sweeps among `dirs` were started with (their `suite.json`), when any
/// is; sweeps of different budgets are not merged into one table.
fn sweep_budget(dirs: &[PathBuf]) -> Result<Option<Vec<String>>> {
    let mut found: Option<(serde_json::Value, &PathBuf)> = None;
    for dir in dirs {
        let Some(suite) = read_suite(dir)? else {
            continue;
        };
        match &found {
            Some((first, from)) if *first != suite => bail!(
                "{} and {} were run with different budgets ({first} vs {suite}); merge them separately",
                from.display(),
                dir.display()
            ),
            Some(_) => {}
            None => found = Some((suite, dir)),
        }
    }
    found
        .map(|(suite, dir)| {
            serde_json::from_value(suite["overrides"].clone()).map_err(|e| {
                anyhow::anyhow!("{}: overrides: {e}", dir.join("suite.json").display())
            })
        })
        .transpose()
}

fn main() -> Result<()> {
    // SAFETY: no other thread exists yet. The same process settings as `hgb train` (one
    // thread per framework pool, flush-to-zero), so that a job's numbers are a `hgb train`
    // run's and the speeds are the ones users get.
    unsafe { hgb::backends::init_process(true) }?;
    let cli = Cli::parse();
    let started = Instant::now();
    match cli.command {
        Command::Speed {
            quick,
            backends: list,
            out,
        } => {
            let names = backends(list)?;
            speed::run(quick, &names, &out)?;
            eprintln!(
                "speed report in {} ({:.0} s)",
                out.join("report.md").display(),
                started.elapsed().as_secs_f64()
            );
        }
        Command::Results {
            quick,
            seeds,
            shard,
            backends: list,
            protocols,
            variants,
            agents,
            config,
            set,
            jobs: workers,
            list: print,
            keep,
            out,
        } => {
            let names = backends(list)?;
            let seeds = seeds.unwrap_or(if quick { 2 } else { 10 });
            let mut budget = if quick {
                jobs::Budget::quick()
            } else {
                jobs::Budget::full()
            };
            let (file_agent, file_overrides) = match &config {
                Some(path) => config_overrides(path)?,
                None => (None, Vec::new()),
            };
            refuse_job_fields(&set, "--set")?;
            budget.overrides.extend(file_overrides);
            budget.overrides.extend(set);
            let agents = match (agents, file_agent) {
                (Some(list), Some(a)) if list.iter().any(|l| *l != a) => {
                    bail!(
                        "--agents {}: the --config file's agent is `{a}`",
                        list.join(",")
                    )
                }
                (Some(list), _) => Some(list),
                (None, file) => file.map(|a| vec![a]),
            };
            // a bad key or value is refused here, naming it, before any job starts
            hgb::run::config::RunConfig::from_toml("", &budget.overrides)?.validate()?;
            let mut todo = jobs::all_jobs(&names, seeds);
            if let Some(list) = &variants {
                let known: Vec<&str> = thesis::variants().collect();
                if let Some(v) = list.iter().find(|v| !known.contains(&v.as_str())) {
                    bail!("--variants: unknown `{v}`; known: {}", known.join(", "));
                }
                todo.retain(|j| list.contains(&j.env));
            }
            if let Some(list) = &agents {
                if let Some(a) = list.iter().find(|a| !jobs::AGENTS.contains(&a.as_str())) {
                    bail!(
                        "--agents: unknown `{a}`; known: {}",
                        jobs::AGENTS.join(", ")
                    );
                }
                todo.retain(|j| list.contains(&j.agent));
            }
            if let Some(list) = &protocols {
                let mut wanted = Vec::new();
                for p in list {
                    wanted.push(jobs::Protocol::from_name(p).ok_or_else(|| {
                        anyhow::anyhow!(
                            "--protocols: unknown `{p}`; known: indist, ood-frozen, ood-finetune"
                        )
                    })?);
                }
                todo.retain(|j| wanted.contains(&j.protocol));
            }
            let selected = todo.len();
            todo = jobs::with_pretraining(todo);
            if todo.len() > selected {
                eprintln!(
                    "{} pretraining job(s) (indist {} {}) added: the ood jobs start from them",
                    todo.len() - selected,
                    jobs::PRETRAIN_ENV,
                    jobs::PRETRAIN_AGENT
                );
            }
            if let Some(s) = &shard {
                let (i, n) = jobs::parse_shard(s)?;
                todo = jobs::shard(todo, i, n);
            }
            if print {
                for j in &todo {
                    let done = if j.is_done(&out) { "done" } else { "todo" };
                    println!("{done} {}", j.label());
                }
                return Ok(());
            }
            check_budget(&out, &budget)?;
            let workers = workers
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            eprintln!(
                "{} job(s) on {workers} worker(s) into {}",
                todo.len(),
                out.display()
            );
            let outcome = jobs::run_all(&todo, &out, &budget, workers, keep)?;
            let failed: Vec<String> = outcome
                .failed
                .iter()
                .map(|(j, e)| format!("{}: {e}", j.label()))
                .collect();
            eprintln!(
                "{} ran, {} skipped, {} left to another process, {} failed ({:.0} s)",
                outcome.ran,
                outcome.skipped,
                outcome.held_elsewhere,
                failed.len(),
                started.elapsed().as_secs_f64()
            );
            if shard.is_some() {
                eprintln!(
                    "shard done; when every shard is: hgb-bench merge {}",
                    out.display()
                );
            } else {
                let found = merge::collect(&[out.join("jobs")])?;
                report_unreadable(&found.unreadable);
                report::write_results(
                    &out,
                    &[out.join("jobs")],
                    Some(budget.overrides.clone()),
                    &found.runs,
                    failed.clone(),
                )?;
                eprintln!("results report in {}", out.join("report.md").display());
            }
            if !failed.is_empty() {
                bail!("{} job(s) failed", failed.len());
            }
        }
        Command::Merge { dirs, out } => {
            let out = out.unwrap_or_else(|| dirs[0].clone());
            let budget = sweep_budget(&dirs)?;
            let found = merge::collect(&dirs)?;
            report_unreadable(&found.unreadable);
            if found.runs.is_empty() {
                bail!(
                    "no readable run (a directory with a summary.json) under the given directories"
                );
            }
            report::write_results(&out, &dirs, budget, &found.runs, Vec::new())?;
            eprintln!(
                "{} runs; report in {}",
                found.runs.len(),
                out.join("report.md").display()
            );
            if !found.unreadable.is_empty() {
                bail!(
                    "{} run(s) not merged: their result files are damaged (`hgb-bench results` \
                     runs their jobs again)",
                    found.unreadable.len()
                );
            }
        }
        Command::Compare {
            columns,
            protocol,
            backend,
        } => {
            if jobs::Protocol::from_name(&protocol).is_none() {
                bail!("--protocol {protocol}: not one of indist, ood-frozen, ood-finetune");
            }
            let parsed: Vec<(String, PathBuf)> = (columns.iter())
                .map(|spec| compare::parse_column(spec))
                .collect::<Result<_>>()?;
            let suites = (parsed.iter())
                .map(|(label, dir)| Ok((label.clone(), read_suite(dir)?)))
                .collect::<Result<Vec<_>>>()?;
            compare::check_budgets(&suites)?;
            let mut read = Vec::new();
            for (label, dir) in parsed {
                let found = merge::collect(std::slice::from_ref(&dir))?;
                report_unreadable(&found.unreadable);
                if !found.unreadable.is_empty() {
                    bail!(
                        "{label}: {} run(s) under {} have damaged result files",
                        found.unreadable.len(),
                        dir.display()
                    );
                }
                let groups = merge::aggregate(&found.runs);
                if !groups
                    .iter()
                    .any(|g| g.protocol == protocol && g.backend == backend)
                {
                    bail!(
                        "{label}: no {protocol} run on {backend} under {}",
                        dir.display()
                    );
                }
                read.push(compare::Column { label, dir, groups });
            }
            print!("{}", compare::table(&protocol, &backend, &read));
        }
    }
    Ok(())
}

/// Names on stderr each run whose result files could not be read; they are left out.
fn report_unreadable(unreadable: &[(PathBuf, String)]) {
    for (dir, why) in unreadable {
        eprintln!("not merged: {}: {why}", dir.display());
    }
}
