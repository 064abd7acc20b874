//! The `hgb` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use hgb::config::RunConfig;
use hgb::train::{TrainOptions, default_out, train};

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

#[derive(Subcommand)]
enum Command {
    /// Collect with the random policy, then train; writes a run directory.
    Train {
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
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// List the env variants.
    Envs,
    /// List the compiled backends with their versions and thread settings.
    Backends,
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
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Envs => {
            for name in hgb_envs::variant_names() {
                println!("{name}");
            }
            Ok(())
        }
        Command::Backends => {
            for line in hgb::backends::describe() {
                println!("{line}");
            }
            Ok(())
        }
        Command::Train {
            agent,
            env,
            backend,
            episodes,
            collect_episodes,
            iterations,
            seed,
            config,
            set,
            out,
            force,
            quiet,
        } => {
            let text = match &config {
                Some(path) => std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?,
                None => String::new(),
            };
            let mut overrides = set;
            let mut flag = |key: &str, value: Option<String>| {
                if let Some(v) = value {
                    overrides.push(format!("{key}={v}"));
                }
            };
            flag(
                "agent",
                agent.map(|a| match a {
                    Agent::Hgb => "\"hgb\"".to_string(),
                    Agent::Hddpg => "\"hddpg\"".to_string(),
                }),
            );
            flag("run.backend", backend.map(|b| format!("{b:?}")));
            flag("experiment.episodes", episodes.map(|v| v.to_string()));
            flag(
                "experiment.collect_episodes",
                collect_episodes.map(|v| v.to_string()),
            );
            flag("experiment.iterations", iterations.map(|v| v.to_string()));
            flag("experiment.seed", seed.map(|v| v.to_string()));
            let mut run_config = RunConfig::from_toml(&text, &overrides)?;
            if let Some(env) = env {
                if env.ends_with(".toml") {
                    let map =
                        std::fs::read_to_string(&env).with_context(|| format!("reading {env}"))?;
                    run_config.run.map = Some(hgb_envs::PointEnvConfig::from_toml_str(&map)?);
                } else {
                    run_config.run.env = env;
                    run_config.run.map = None;
                }
            }
            run_config.validate()?;
            let out = out.unwrap_or_else(|| default_out(&run_config));
            let opts = TrainOptions {
                out: out.clone(),
                force,
                progress: !quiet,
            };
            let s = train(&run_config, &opts)?;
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
            Ok(())
        }
    }
}
