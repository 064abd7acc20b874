//! The `hgb` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use hgb::config::ConfigArgs;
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

/// `hgb train`'s flags.
#[derive(Args)]
struct TrainArgs {
    #[command(flatten)]
    config: ConfigArgs,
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
        "config", "set", "out", "snapshot_every",
    ])]
    resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `hgb render`'s flags.
#[derive(Args)]
struct RenderArgs {
    /// The run directory.
    run_dir: PathBuf,
    /// The snapshot's training episode (the last snapshot by default).
    #[arg(long, value_name = "N")]
    episode: Option<usize>,
    /// The picture, FILE.svg or FILE.png (RUN_DIR/render-episode-NNNN.png).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Width in pixels.
    #[arg(long, default_value_t = 1200)]
    size: u32,
    /// Draw this graph file instead of the snapshot's, with the plan made on it from the
    /// episode's start to its goal.
    #[arg(long, value_name = "GRAPH.json")]
    graph: Option<PathBuf>,
}

#[derive(Subcommand)]
enum GraphCommand {
    /// Node and edge counts, degrees, components; with --env, the edges that cross its walls.
    Show {
        graph: PathBuf,
        /// An env variant or map file (.toml) to check the edges against.
        #[arg(long, value_name = "VARIANT")]
        env: Option<String>,
        /// Print the statistics as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Remove the edge A -> B (ids as in the file's `edges`).
    RemoveEdge {
        graph: PathBuf,
        a: usize,
        b: usize,
        /// Remove B -> A too, when it exists.
        #[arg(long)]
        both: bool,
        #[arg(long, value_name = "NEW.json")]
        out: PathBuf,
    },
    /// Add the edge A -> B.
    AddEdge {
        graph: PathBuf,
        a: usize,
        b: usize,
        /// The weight (the euclidean distance between the two states by default).
        #[arg(long, value_name = "W")]
        weight: Option<f32>,
        #[arg(long, value_name = "NEW.json")]
        out: PathBuf,
    },
    /// Remove node N and its edges (the other ids stay).
    RemoveNode {
        graph: PathBuf,
        n: usize,
        #[arg(long, value_name = "NEW.json")]
        out: PathBuf,
    },
    /// Remove every edge that crosses a wall of the env (the oracle cleanup).
    PruneWalls {
        graph: PathBuf,
        #[arg(long, value_name = "VARIANT")]
        env: String,
        #[arg(long, value_name = "NEW.json")]
        out: PathBuf,
    },
}

/// `hgb eval`'s flags.
#[derive(Args)]
struct EvalArgs {
    /// The run directory.
    run_dir: PathBuf,
    /// The env variant or map file (.toml); the run's env by default.
    #[arg(long, value_name = "VARIANT")]
    env: Option<String>,
    /// A graph file to plan on (the run's graph.json by default).
    #[arg(long, value_name = "FILE")]
    graph: Option<PathBuf>,
    /// Evaluation episodes.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// Seed of the starts and goals (the run's seed by default): the same seed gives the
    /// same episodes for every graph.
    #[arg(long)]
    seed: Option<u64>,
    /// Keep the graph fixed: no cleanup of edges the agent fails to travel.
    #[arg(long)]
    no_cleanup: bool,
    /// The backend (the run's by default).
    #[arg(long)]
    backend: Option<String>,
    /// Write the graph as it is after the episodes (cleanup's removals gone) to this file.
    #[arg(long, value_name = "FILE")]
    graph_out: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// `hgb view`'s flags.
#[derive(Args)]
struct ViewArgs {
    /// The run directory.
    run_dir: PathBuf,
    /// The page to write.
    #[arg(long, value_name = "FILE.html")]
    out: PathBuf,
    /// Show and edit this graph file as the last frame instead of the run's graph.json.
    #[arg(long, value_name = "GRAPH.json")]
    graph: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Command {
    /// Collect with the random policy, then train; writes a run directory.
    Train(Box<TrainArgs>),
    /// Draw a snapshot of a run: env and trajectory, plan, replay buffer, graph (SVG or PNG).
    Render(RenderArgs),
    /// Inspect and edit graph files; every edit writes a new file.
    #[command(subcommand)]
    Graph(GraphCommand),
    /// Evaluate a run's trained agent (networks frozen, no noise) on its graph or another.
    Eval(Box<EvalArgs>),
    /// Write one self-contained HTML page to browse the snapshots and edit the graph.
    View(ViewArgs),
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
    // SAFETY: no other thread exists yet.
    if let Err(e) = unsafe { hgb::backends::init_process(true) } {
        eprintln!("warning: {e}; burn will run slower");
    }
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
        Command::Render(args) => {
            let out = hgb::render::render(&hgb::render::RenderOptions {
                run_dir: args.run_dir,
                episode: args.episode,
                out: args.out,
                size: args.size,
                graph: args.graph,
            })?;
            println!("wrote {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Graph(command) => graph_command(command),
        Command::Eval(args) => {
            let report = hgb::eval::eval(&hgb::eval::EvalOptions {
                run_dir: args.run_dir,
                env: args.env,
                graph: args.graph,
                episodes: args.episodes,
                seed: args.seed,
                cleanup: !args.no_cleanup,
                backend: args.backend,
                graph_out: args.graph_out,
            })?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!("{report}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::View(args) => {
            let frames = hgb::view::view(&hgb::view::ViewOptions {
                run_dir: args.run_dir,
                out: args.out.clone(),
                graph: args.graph,
            })?;
            println!("wrote {} ({frames} frames)", args.out.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn env(name: &str) -> anyhow::Result<hgb_envs::PointEnv> {
    Ok(hgb_envs::PointEnv::new(hgb::config::env_config(name)?)?)
}

fn edges(list: &[hgb::graph_cmd::EdgeInfo]) -> String {
    list.iter()
        .map(|e| format!("{} -> {} (weight {})", e.from, e.to, e.weight))
        .collect::<Vec<_>>()
        .join(", ")
}

fn graph_command(command: GraphCommand) -> anyhow::Result<ExitCode> {
    use hgb::graph_cmd as g;
    let (input, out, loaded, graph, what) = match command {
        GraphCommand::Show {
            graph,
            env: name,
            json,
        } => {
            let loaded = g::read(&graph)?;
            let env = name.as_deref().map(env).transpose()?;
            let stats = g::stats(&loaded, env.as_ref())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&stats)?);
            } else {
                print!("{stats}");
            }
            return Ok(ExitCode::SUCCESS);
        }
        GraphCommand::RemoveEdge {
            graph,
            a,
            b,
            both,
            out,
        } => {
            let loaded = g::read(&graph)?;
            let mut edited = loaded.graph.clone();
            let removed = g::remove_edge(&mut edited, a, b, both)?;
            let what = format!("removed {}", edges(&removed));
            (graph, out, loaded, edited, what)
        }
        GraphCommand::AddEdge {
            graph,
            a,
            b,
            weight,
            out,
        } => {
            let loaded = g::read(&graph)?;
            let mut edited = loaded.graph.clone();
            let added = g::add_edge(&mut edited, a, b, weight)?;
            let what = format!("added {}", edges(&[added]));
            (graph, out, loaded, edited, what)
        }
        GraphCommand::RemoveNode { graph, n, out } => {
            let loaded = g::read(&graph)?;
            let mut edited = loaded.graph.clone();
            let gone = g::remove_node(&mut edited, n)?;
            let what = format!("removed node {n} and its edges ({gone})");
            (graph, out, loaded, edited, what)
        }
        GraphCommand::PruneWalls {
            graph,
            env: name,
            out,
        } => {
            let loaded = g::read(&graph)?;
            let env = env(&name)?;
            let mut edited = loaded.graph.clone();
            let removed = g::prune_walls(&mut edited, &env)?;
            let what = format!(
                "removed the {} edges that cross a wall of {name}",
                removed.len()
            );
            (graph, out, loaded, edited, what)
        }
    };
    g::write(&out, &input, &loaded, &graph)?;
    println!(
        "{what}; wrote {}: {} nodes, {} edges",
        out.display(),
        graph.node_count(),
        graph.edge_count()
    );
    Ok(ExitCode::SUCCESS)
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
    let config = args.config.resolve()?;
    opts.out = args.out.clone().unwrap_or_else(|| default_out(&config));
    let outcome = train(&config, &opts)?;
    Ok(report(outcome, &opts.out))
}
