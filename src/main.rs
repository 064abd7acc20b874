//! The `hgb` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use hgb::run::config::ConfigArgs;
use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use hgb::run::train::{Outcome, TrainOptions, default_out, train};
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
        "config", "set", "out", "snapshot_every", "edits",
    ])]
    resume: Option<PathBuf>,
    /// Apply the hand edits of this file (another run's edits.jsonl), each before the
    /// episode it names: the same seed and edits give the same run (HGB-DDPG only).
    #[arg(long, value_name = "FILE")]
    edits: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    #[command(flatten)]
    serve: ServeFlags,
}

/// `--serve`: the live view of the run in a browser.
#[derive(Args)]
struct ServeFlags {
    /// Serve a live view of the run at this address (a loopback one, a free port, by
    /// default) and print its URL: the env, the episode, the plan, the graph and the learning
    /// curves, pushed as the run trains; edits of the graph and pause from the page.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = hgb::live::server::DEFAULT_ADDR)]
    serve: Option<std::net::SocketAddr>,
    /// Allow --serve on an address that is not a loopback one (the page is then reachable
    /// from other machines, guarded by the URL's token alone).
    #[arg(long)]
    serve_allow_remote: bool,
}

/// `hgb serve`'s flags.
#[derive(Args)]
struct ServeArgs {
    /// The run directory; without one, `--graph` alone serves a saved memory.
    #[arg(required_unless_present = "graph")]
    run_dir: Option<std::path::PathBuf>,
    /// Show and edit this graph file as the last frame instead of the run's graph.json; with
    /// no run directory, a saved memory (`hgb.Memory.save`) alone, over its env's walls.
    #[arg(long, value_name = "GRAPH.json")]
    graph: Option<std::path::PathBuf>,
    /// Offer the page's edits (delete edges, download the edited graph); read-only without.
    #[arg(long)]
    edit: bool,
    /// The address to listen on.
    #[arg(long, value_name = "ADDR", default_value = hgb::live::server::DEFAULT_ADDR)]
    addr: std::net::SocketAddr,
    /// Allow an address that is not a loopback one.
    #[arg(long)]
    serve_allow_remote: bool,
}

#[derive(Subcommand)]
enum GraphCommand {
    /// Node and edge counts, degrees, components; with --env, the edges that cross its walls.
    Show {
        graph: PathBuf,
        /// An env to check the edges against: a PointEnv variant or map file (.toml), or a
        /// Gymnasium-Robotics maze id (PointMaze_Medium-v3, ...).
        #[arg(long, value_name = "VARIANT")]
        env: Option<String>,
        /// Print the statistics as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Remove the edge A -> B (ids as in the file's `edges`).
    RemoveEdge {
        #[command(flatten)]
        files: EditFiles,
        a: usize,
        b: usize,
        /// Remove B -> A too, when it exists.
        #[arg(long)]
        both: bool,
    },
    /// Add the edge A -> B.
    AddEdge {
        #[command(flatten)]
        files: EditFiles,
        a: usize,
        b: usize,
        /// The weight; by default the graph's distance between the two states (the
        /// euclidean one for `"distance": "true"`; a learned one needs --run).
        #[arg(long, value_name = "W")]
        weight: Option<f32>,
        /// The run whose networks measure a learned distance's default weight.
        #[arg(long, value_name = "RUN_DIR")]
        run: Option<PathBuf>,
    },
    /// Remove node N and its edges (the other ids stay).
    RemoveNode {
        #[command(flatten)]
        files: EditFiles,
        n: usize,
    },
    /// Remove every edge that crosses a wall of the env (the oracle cleanup).
    PruneWalls {
        #[command(flatten)]
        files: EditFiles,
        /// A PointEnv variant or map file (.toml), or a Gymnasium-Robotics maze id.
        #[arg(long, value_name = "VARIANT")]
        env: String,
    },
}

/// The files of a graph edit: the graph it reads and the new file it writes.
#[derive(Args)]
struct EditFiles {
    graph: PathBuf,
    #[arg(long, value_name = "NEW.json")]
    out: PathBuf,
}

/// `hgb eval`'s flags.
#[derive(Args)]
struct EvalArgs {
    #[command(flatten)]
    options: hgb::commands::eval::EvalOptions,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// `hgb distance`'s flags.
#[derive(Args)]
struct DistanceArgs {
    #[command(flatten)]
    options: hgb::commands::distance::DistanceOptions,
    /// Print the result as JSON.
    #[arg(long)]
    json: bool,
}

/// `hgb diagnose`'s flags.
#[derive(Args)]
struct DiagnoseArgs {
    #[command(flatten)]
    options: hgb::commands::diagnose::DiagnoseOptions,
    /// Print the windows as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Collect with the random policy, then train; writes a run directory.
    Train(Box<TrainArgs>),
    /// Draw a snapshot of a run: env and trajectory, plan, replay buffer, graph (SVG or PNG).
    Render(hgb::picture::render::RenderOptions),
    /// Inspect and edit graph files; every edit writes a new file.
    #[command(subcommand)]
    Graph(GraphCommand),
    /// Evaluate a run's trained agent (networks frozen, no noise) on its graph or another.
    Eval(Box<EvalArgs>),
    /// How good a run's learned distance is: rank correlation with the exact geodesic, and a
    /// heat map of d(s, goal).
    Distance(DistanceArgs),
    /// Where a run's episodes fail, from its snapshots (train with --snapshot-every 1):
    /// graph and buffer coverage, plans found, wall edges, waypoints reached, per episode.
    Diagnose(DiagnoseArgs),
    /// Write one self-contained HTML page to browse the snapshots and edit the graph.
    View(hgb::live::view::ViewOptions),
    /// Serve the page of `hgb view` over a run's snapshots, until stopped (Ctrl-C).
    Serve(ServeArgs),
    /// List the env variants.
    Envs,
    /// List the compiled backends with their versions and thread settings.
    Backends,
}

// mimalloc: glibc's malloc maps and unmaps the large temporaries of each update (candle's
// autodiff allocates ~256 KB buffers per parameter), which costs more than the arithmetic.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Prints a command's report as pretty JSON or as its text (which ends in a newline).
fn print_report(
    report: &(impl serde::Serialize + std::fmt::Display),
    json: bool,
) -> anyhow::Result<ExitCode> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print!("{report}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Exit statuses of a run stopped by a signal: 128 + the signal number, as shells report.
fn signal_status(signal: usize) -> u8 {
    (128 + signal).min(255) as u8
}

fn main() -> ExitCode {
    // A closed pipe (`hgb graph show FILE | head`) ends the process quietly, as it ends any
    // Unix tool, instead of a panic at the next print (Rust ignores SIGPIPE by default).
    // SAFETY: no other thread exists yet, and SIG_DFL is a valid disposition.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    // SAFETY: no other thread exists yet.
    if let Err(e) = unsafe { hgb::backends::init_process(true) } {
        eprintln!("warning: {:#}; burn will run slower", anyhow::Error::new(e));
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
                "{} on {} ({} backend, seed {}): success rate {:.3} over {} episodes ({:.3} over the last {}); {:.1} s; files in {}",
                s.agent,
                s.env,
                s.backend,
                s.seed,
                s.success_rate,
                s.episodes,
                s.success_rate_last_50,
                s.episodes.min(50),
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
        Command::Render(options) => {
            let out = hgb::picture::render::render(&options)?;
            println!("wrote {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Graph(command) => graph_command(command),
        Command::Distance(args) => print_report(
            &hgb::commands::distance::distance(&args.options)?,
            args.json,
        ),
        Command::Diagnose(args) => print_report(
            &hgb::commands::diagnose::diagnose(&args.options)?,
            args.json,
        ),
        Command::Eval(args) => {
            let report = hgb::commands::eval::eval(&args.options)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!("{report}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::View(options) => {
            let frames = hgb::live::view::view(&options)?;
            println!("wrote {} ({frames} frames)", options.out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Serve(args) => serve_command(args),
    }
}

/// Prints a server's URL on its own line of stdout, at once (scripts read it).
fn announce(what: &str, server: &hgb::live::server::Server) {
    use std::io::Write;
    println!("{what}: {}", server.url());
    let _ = std::io::stdout().flush();
}

fn serve_command(args: ServeArgs) -> anyhow::Result<ExitCode> {
    let options = hgb::live::view::ViewOptions {
        run_dir: args.run_dir,
        out: PathBuf::new(),
        graph: args.graph,
    };
    let listen = hgb::live::server::Listen {
        addr: args.addr,
        allow_remote: args.serve_allow_remote,
    };
    let server = hgb::live::server::page(&listen, hgb::live::view::html(&options, args.edit)?)?;
    announce("serving", &server);
    let stop = stop_flag()?;
    while stop.load(std::sync::atomic::Ordering::SeqCst) == 0 {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    Ok(ExitCode::SUCCESS)
}

/// Starts the live view of a run of `config` into `out` when `--serve` asks for it.
fn live_view(
    flags: &ServeFlags,
    config: &hgb::run::config::RunConfig,
    out: &std::path::Path,
) -> anyhow::Result<Option<(hgb::live::server::Server, Arc<hgb::live::state::Live>)>> {
    let Some(addr) = flags.serve else {
        return Ok(None);
    };
    let listen = hgb::live::server::Listen {
        addr,
        allow_remote: flags.serve_allow_remote,
    };
    let (server, live) = hgb::live::start(&listen, config, out)?;
    announce("live view", &server);
    Ok(Some((server, live)))
}

fn env(name: &str) -> anyhow::Result<hgb::picture::env::EnvPicture> {
    Ok(hgb::picture::env::EnvPicture::walled(name)?)
}

fn edges(list: &[hgb::commands::graph::EdgeInfo]) -> String {
    list.iter()
        .map(|e| format!("{} -> {} (weight {})", e.from, e.to, e.weight))
        .collect::<Vec<_>>()
        .join(", ")
}

fn graph_command(command: GraphCommand) -> anyhow::Result<ExitCode> {
    use hgb::commands::graph as g;
    match command {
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
            Ok(ExitCode::SUCCESS)
        }
        GraphCommand::RemoveEdge { files, a, b, both } => edit(&files, |graph, _| {
            Ok(format!(
                "removed {}",
                edges(&g::remove_edge(graph, a, b, both)?)
            ))
        }),
        GraphCommand::AddEdge {
            files,
            a,
            b,
            weight,
            run,
        } => edit(&files, |graph, kind| {
            let added = match (kind.is_learned() && weight.is_none(), &run) {
                (false, _) => g::add_edge(graph, a, b, weight, &hgb_core::graph::euclidean)?,
                (true, Some(run)) => hgb::run::agent::with_run_distance(run, None, |d, _| {
                    g::add_edge(graph, a, b, None, d)
                })?,
                (true, None) => {
                    return Err(hgb::error::Error::Edit(format!(
                        "the graph's weights are the {kind} distance (learned, in steps): give \
                         --weight W, or --run RUN_DIR to measure it with that run's networks"
                    )));
                }
            };
            Ok(format!("added {}", edges(&[added])))
        }),
        GraphCommand::RemoveNode { files, n } => edit(&files, |graph, _| {
            let gone = g::remove_node(graph, n)?;
            Ok(format!("removed node {n} and its edges ({gone})"))
        }),
        GraphCommand::PruneWalls { files, env: name } => {
            let env = env(&name)?;
            edit(&files, |graph, _| {
                let removed = g::prune_walls(graph, &env)?;
                Ok(format!(
                    "removed the {} edges that cross a wall of {name}",
                    removed.len()
                ))
            })
        }
    }
}

/// Reads `files.graph`, makes `change` (given the graph and its distance; it says what it
/// did), and writes the new graph to `files.out`.
fn edit(
    files: &EditFiles,
    change: impl FnOnce(
        &mut hgb_core::graph::Graph,
        hgb_core::distance::DistanceKind,
    ) -> hgb::error::Result<String>,
) -> anyhow::Result<ExitCode> {
    use hgb::commands::graph as g;
    let loaded = g::read(&files.graph)?;
    let mut graph = loaded.graph.clone();
    let what = change(&mut graph, loaded.distance)?;
    g::write(&files.out, &files.graph, &loaded, &graph)?;
    println!(
        "{what}; wrote {}: {} nodes, {} edges",
        files.out.display(),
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
        ..TrainOptions::default()
    };
    let (config, out) = match &args.resume {
        Some(dir) => (hgb::run::dir::read_config(dir)?, dir.clone()),
        None => {
            let config = args.config.resolve()?;
            let out = args.out.clone().unwrap_or_else(|| default_out(&config));
            (config, out)
        }
    };
    if let Some(file) = &args.edits {
        opts.edits = hgb::run::dir::read_edits(file)?;
    }
    let served = live_view(&args.serve, &config, &out)?;
    opts.live = served.as_ref().map(|(_, live)| live.clone());
    let outcome = match &args.resume {
        Some(dir) => hgb::run::train::resume(dir, &opts),
        None => {
            opts.out = out.clone();
            train(&config, &opts)
        }
    };
    if let Some((_, live)) = &served {
        live.end();
    }
    Ok(report(outcome?, &out))
}
