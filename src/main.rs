//! The `hgb` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};
use hgb::config::RunConfig;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use hgb::train::{Outcome, TrainOptions, default_out, train};
use signal_hook::consts::{SIGINT, SIGTERM};

#[derive(Parser)]
#[command(
    name = "hgb",
    version,
    about = "Graph-based planning over goal-conditioned DDPG (H-DDPG, HGB-DDPG)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Agent {
    /// HGB-DDPG: H-DDPG with Sparse Graphical Memory and a Dijkstra planner.
    Hgb,
    /// H-DDPG: goal-conditioned DDPG alone.
    Hddpg,
}

/// `hgb train`'s flags.
#[derive(Args)]
struct TrainArgs {
    /// The agent.
    #[arg(long, value_enum)]
    agent: Option<Agent>,
    /// The env variant (see `hgb envs`), or a custom map file (`.toml`).
    #[arg(long)]
    env: Option<String>,
    /// The backend (see `hgb backends`); native by default.
    #[arg(long)]
    backend: Option<String>,
    /// Training episodes (300).
    #[arg(long)]
    episodes: Option<usize>,
    /// Collection-phase episodes (3000).
    #[arg(long)]
    collect_episodes: Option<usize>,
    /// DDPG updates after each episode (200).
    #[arg(long)]
    iterations: Option<usize>,
    /// Seed of every random generator (0).
    #[arg(long)]
    seed: Option<u64>,
    /// A TOML config; flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Any config field, as `dotted.key=value` (e.g. `ddpg.gamma=0.98`); repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// The run directory (runs/{agent}-{env}-seed{seed}).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite a run directory that is not empty.
    #[arg(long, conflicts_with = "resume")]
    force: bool,
    /// Continue the run in this directory from its last checkpoint, with its own
    /// config.toml (other run flags are refused).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = [
        "agent", "env", "backend", "episodes", "collect_episodes", "iterations", "seed",
        "config", "set", "out",
    ])]
    resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Collect with the random policy, then train; writes a run directory.
    Train(Box<TrainArgs>),
    /// List the env variants.
    Envs,
    /// List the compiled backends with their versions and thread settings.
    Backends,
}

// mimalloc: glibc's malloc maps and unmaps the large temporaries of each update (candle's
// autodiff allocates ~256 KB buffers per parameter), which costs more than the arithmetic.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Exit statuses of a run stopped by a signal: 128 + the signal number, as shells report.
fn signal_status(signal: usize) -> u8 {
    (128 + signal).min(255) as u8
}

fn main() -> ExitCode {
    // Before anything starts a thread: the fast single-threaded setting for candle's pools
    // unless the user chose otherwise, and flush-to-zero, which new threads inherit.
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if std::env::var_os(var).is_none() {
            // SAFETY: no other thread exists yet.
            unsafe { std::env::set_var(var, "1") };
        }
    }
    hgb_core::fpu::set_flush_denormals(true);
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// A flag that SIGINT and SIGTERM set to their signal number; the run checks it between
/// episodes.
fn stop_flag() -> anyhow::Result<Arc<AtomicUsize>> {
    let flag = Arc::new(AtomicUsize::new(0));
    for signal in [SIGINT, SIGTERM] {
        signal_hook::flag::register_usize(signal, flag.clone(), signal as usize)
            .context("installing the signal handler")?;
    }
    Ok(flag)
}

fn report(outcome: Outcome, out: &std::path::Path) -> ExitCode {
    match outcome {
        Outcome::Finished(s) => {
            println!(
                "{} on {} ({} backend, seed {}): success rate {:.3} over {} episodes ({:.3} over the last 50); {:.1} s; files in {}",
                s.agent,
                s.env,
                s.backend,
                s.seed,
                s.success_rate,
                s.episodes,
                s.success_rate_last_50,
                s.wall_seconds,
                out.display()
            );
            ExitCode::SUCCESS
        }
        Outcome::Interrupted { signal, episodes } => {
            eprintln!(
                "stopped by signal {signal} after {episodes} episodes; checkpoint and files written to {}; continue with: hgb train --resume {}",
                out.display(),
                out.display()
            );
            ExitCode::from(signal_status(signal))
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Envs => {
            for name in hgb_envs::variant_names() {
                println!("{name}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Backends => {
            for line in hgb::backends::describe() {
                println!("{line}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Train(args) => train_command(*args),
    }
}

/// The resolved config of `hgb train`: defaults, `--config`, `--set`, then the named flags.
fn run_config(args: &TrainArgs) -> anyhow::Result<RunConfig> {
    let text = match &args.config {
        Some(path) => {
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?
        }
        None => String::new(),
    };
    let mut overrides = args.set.clone();
    let agent = args.agent.map(|a| match a {
        Agent::Hgb => "\"hgb\"",
        Agent::Hddpg => "\"hddpg\"",
    });
    let flags = [
        ("agent", agent.map(str::to_string)),
        (
            "run.backend",
            args.backend.as_ref().map(|b| format!("{b:?}")),
        ),
        ("experiment.episodes", args.episodes.map(|v| v.to_string())),
        (
            "experiment.collect_episodes",
            args.collect_episodes.map(|v| v.to_string()),
        ),
        (
            "experiment.iterations",
            args.iterations.map(|v| v.to_string()),
        ),
        ("experiment.seed", args.seed.map(|v| v.to_string())),
    ];
    for (key, value) in flags {
        if let Some(v) = value {
            overrides.push(format!("{key}={v}"));
        }
    }
    let mut config = RunConfig::from_toml(&text, &overrides)?;
    match &args.env {
        Some(map) if map.ends_with(".toml") => {
            let text = std::fs::read_to_string(map).with_context(|| format!("reading {map}"))?;
            config.run.map = Some(hgb_envs::PointEnvConfig::from_toml_str(&text)?);
        }
        Some(name) => {
            config.run.env = name.clone();
            config.run.map = None;
        }
        None => {}
    }
    config.validate()?;
    Ok(config)
}

fn train_command(args: TrainArgs) -> anyhow::Result<ExitCode> {
    let mut opts = TrainOptions {
        out: PathBuf::new(),
        force: args.force,
        progress: !args.quiet,
        stop: Some(stop_flag()?),
    };
    if let Some(dir) = &args.resume {
        let outcome = hgb::train::resume(dir, &opts)?;
        return Ok(report(outcome, dir));
    }
    let config = run_config(&args)?;
    opts.out = args.out.clone().unwrap_or_else(|| default_out(&config));
    let outcome = train(&config, &opts)?;
    Ok(report(outcome, &opts.out))
}
