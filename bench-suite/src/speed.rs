//! The `speed` suite: per compiled backend, in one process, the same seeds, a warm-up, then
//! the median and spread over repeats of: DDPG updates per second at batch 64, 256 and 1024
//! (the full update: critic step, actor step, both soft updates, with the batch sampled, as
//! `benches/ddpg_update.rs`); the actor's latency at batch 1; the wall time of one
//! full-protocol run (SPEC §5). Backend-independent, measured once: SGM insertion time per
//! candidate and Dijkstra time per plan at 100, 1,000 and 10,000 nodes (true distances);
//! env steps per second. PyTorch: `python/ddpg_update.py`, the identical update on the CPU
//! with one thread, when its virtualenv exists.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use hgb::backends::{BackendJob, run_on};
use hgb_conformance::synthetic_replay;
use hgb_core::ddpg::{Ddpg, DdpgConfig};
use hgb_core::distance::Distance;
use hgb_core::env::GoalEnv;
use hgb_core::sgm::{Sgm, SgmConfig};
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;
use rand::RngExt;
use serde::Serialize;

use crate::stats::Spread;

/// The batch sizes of the update measurements.
pub const BATCHES: [usize; 3] = [64, 256, 1024];
/// The graph sizes of the SGM and Dijkstra measurements.
pub const GRAPH_SIZES: [usize; 3] = [100, 1_000, 10_000];

/// How much to measure.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Plan {
    pub quick: bool,
    pub repeats: usize,
    /// Updates before timing, at each batch size.
    pub warmup_updates: usize,
    /// Updates per repeat at batch 64 (scaled by 64 / batch for larger batches, at least 5).
    pub updates_at_64: usize,
    pub actor_calls: usize,
    pub env_steps: usize,
    /// Work per repeat of the graph measurements: candidates (or plans) x nodes.
    pub graph_work: usize,
}

impl Plan {
    pub fn new(quick: bool) -> Plan {
        if quick {
            Plan {
                quick,
                repeats: 3,
                warmup_updates: 20,
                updates_at_64: 40,
                actor_calls: 300,
                env_steps: 20_000,
                graph_work: 200_000,
            }
        } else {
            Plan {
                quick,
                repeats: 7,
                warmup_updates: 200,
                updates_at_64: 400,
                actor_calls: 5_000,
                env_steps: 200_000,
                graph_work: 2_000_000,
            }
        }
    }

    fn updates(&self, batch: usize) -> usize {
        (self.updates_at_64 * 64 / batch).max(5)
    }

    /// The protocol run's overrides: SPEC §5's defaults, or a reduced one with `--quick`.
    pub fn protocol_overrides(&self) -> Vec<String> {
        let mut o = vec![
            "agent=hgb".into(),
            "run.env=oneline-far".into(),
            "experiment.seed=0".into(),
            "run.snapshot_every=0".into(),
        ];
        if self.quick {
            o.extend([
                "experiment.collect_episodes=200".into(),
                "experiment.episodes=5".into(),
                "experiment.iterations=50".into(),
            ]);
        }
        o
    }
}

/// One measurement at one size.
#[derive(Debug, Clone, Serialize)]
pub struct AtSize {
    pub size: usize,
    #[serde(flatten)]
    pub spread: Spread,
}

/// What one backend measured.
#[derive(Debug, Clone, Serialize)]
pub struct BackendSpeed {
    pub backend: String,
    /// Updates per second, by batch size.
    pub updates_per_second: Vec<AtSize>,
    /// Microseconds per actor call at batch 1.
    pub actor_latency_us: Spread,
    /// Seconds of one run of the protocol in `protocol_overrides`.
    pub protocol_run_seconds: f64,
    pub protocol_success_rate: f64,
}

/// What the core measured (the same on every backend).
#[derive(Debug, Clone, Serialize)]
pub struct CoreSpeed {
    /// Microseconds per candidate offered to an SGM of `size` nodes.
    pub sgm_insert_us: Vec<AtSize>,
    /// The same with the `critic` distance (native backend, SPEC §2's networks): one batch
    /// of `2 size + 1` distances per candidate.
    pub sgm_insert_critic_us: Vec<AtSize>,
    /// Microseconds per Dijkstra plan on a graph of `size` nodes.
    pub dijkstra_us: Vec<AtSize>,
    /// Env steps per second (hooks-far, random actions).
    pub env_steps_per_second: Spread,
}

/// The protocol run on native with the `critic` distance, beside native's with `true`.
#[derive(Debug, Clone, Serialize)]
pub struct LearnedProtocol {
    /// What the learned run sets beside the protocol (`distance.kind=critic`, ...).
    pub overrides: Vec<String>,
    pub learned_seconds: f64,
    pub learned_success_rate: f64,
    /// The `true`-distance run that ran at the same time, on the other core.
    pub true_seconds: f64,
    /// `learned_seconds / true_seconds` (issue 15's bound: at most 2).
    pub ratio: f64,
}

/// PyTorch's update, by batch size.
#[derive(Debug, Clone, Serialize)]
pub struct TorchSpeed {
    pub python: PathBuf,
    pub torch_version: String,
    pub updates_per_second: Vec<AtSize>,
}

struct UpdateJob {
    plan: Plan,
}

impl BackendJob for UpdateJob {
    type Output = Result<(Vec<AtSize>, Spread)>;

    fn run<B: Backend>(self, backend: B) -> Self::Output {
        let plan = self.plan;
        let spec = PointEnv::variant("hooks-far")?.spec();
        let replay = synthetic_replay(10_000, 0);
        let mut updates = Vec::new();
        let mut last = None;
        for batch in BATCHES {
            // the same seeds on every backend: the same initial weights and batches
            let mut rng = hgb_core::rng_for(0, 4);
            let mut ddpg = Ddpg::new(
                backend.clone(),
                DdpgConfig {
                    batch_size: batch,
                    ..DdpgConfig::default()
                },
                spec,
                hgb_core::distance::Critics::Scalar { count: 1 },
                &mut hgb_core::rng_for(0, 0),
            )?;
            let mut step = |ddpg: &mut Ddpg<B>| -> Result<()> {
                let b = replay.sample(batch, &mut rng, None).context("batch")?;
                ddpg.update(&b)?;
                Ok(())
            };
            // past the first steps, where Adam's moments are still all zero
            for _ in 0..plan.warmup_updates {
                step(&mut ddpg)?;
            }
            let n = plan.updates(batch);
            let mut rates = Vec::new();
            for _ in 0..plan.repeats {
                let start = Instant::now();
                for _ in 0..n {
                    step(&mut ddpg)?;
                }
                rates.push(n as f64 / start.elapsed().as_secs_f64());
            }
            updates.push(AtSize {
                size: batch,
                spread: Spread::of(&rates),
            });
            last = Some(ddpg);
        }
        let ddpg = last.context("no batch size")?;
        for _ in 0..plan.actor_calls / 10 {
            ddpg.act(&[1.0, 2.0], &[8.0, 9.0])?;
        }
        let mut latencies = Vec::new();
        for _ in 0..plan.repeats {
            let start = Instant::now();
            for i in 0..plan.actor_calls {
                let x = (i % 10) as f32;
                std::hint::black_box(ddpg.act(&[x, 2.0], &[8.0, 9.0 - x])?);
            }
            latencies.push(start.elapsed().as_secs_f64() * 1e6 / plan.actor_calls as f64);
        }
        Ok((updates, Spread::of(&latencies)))
    }
}

/// An SGM over the points of a square grid of spacing 0.5 (> tau = 0.4, so every point is
/// a node), offered through `consider` with the true distance; `n` nodes.
fn grid_sgm(n: usize, env: &PointEnv) -> Result<Sgm> {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut sgm = Sgm::new(SgmConfig::default());
    let d = |a: &[f32], b: &[f32]| env.true_distance(a, b);
    for k in 0..n {
        let (i, j) = (k % side, k / side);
        sgm.consider(&[i as f32 * 0.5, j as f32 * 0.5], &d)?;
    }
    assert_eq!(sgm.graph().node_count(), n, "every grid point is a node");
    Ok(sgm)
}

/// The `critic` distance of SPEC §2's untrained networks on the native backend.
struct CriticDistance(Ddpg<hgb_core::native::NativeBackend>);

impl Distance for CriticDistance {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> hgb_core::Result<Vec<f32>> {
        self.0.distances(pairs)
    }
}

/// Microseconds per candidate, `plan.repeats` times: `candidates` points uniform over
/// `[0, width] x [0, height]`, drawn from `rng`, each offered to `sgm` under `d`.
fn time_candidates(
    sgm: &mut Sgm,
    d: &dyn Distance,
    candidates: usize,
    (width, height): (f32, f32),
    plan: &Plan,
    rng: &mut hgb_core::Rng,
) -> Result<Spread> {
    let mut times = Vec::new();
    for _ in 0..plan.repeats {
        let points: Vec<[f32; 2]> = (0..candidates)
            .map(|_| [rng.random::<f32>() * width, rng.random::<f32>() * height])
            .collect();
        let start = Instant::now();
        for p in &points {
            std::hint::black_box(sgm.consider(p, d)?);
        }
        times.push(start.elapsed().as_secs_f64() * 1e6 / candidates as f64);
    }
    Ok(Spread::of(&times))
}

fn core_speed(plan: &Plan) -> Result<CoreSpeed> {
    let env = PointEnv::variant("hooks-far")?;
    let d = |a: &[f32], b: &[f32]| env.true_distance(a, b);
    let mut rng = hgb_core::rng_for(0, 5);
    let mut sgm_insert_us = Vec::new();
    let mut dijkstra_us = Vec::new();
    let critic = CriticDistance(Ddpg::new(
        hgb_core::native::NativeBackend,
        DdpgConfig::default(),
        env.spec(),
        hgb_core::distance::Critics::Scalar { count: 1 },
        &mut hgb_core::rng_for(0, 0),
    )?);
    let mut sgm_insert_critic_us = Vec::new();
    for n in GRAPH_SIZES {
        let mut sgm = grid_sgm(n, &env)?;
        let side = (n as f64).sqrt().ceil() as usize;
        let (width, height) = ((side - 1) as f32 * 0.5, (n / side - 1) as f32 * 0.5);
        // Candidates uniform over the grid's full rows: each is within 0.36 < tau of a node,
        // so it is redundant (as most visited states are) and the graph keeps its size.
        let candidates = (plan.graph_work / n).max(20);
        let spread = time_candidates(&mut sgm, &d, candidates, (width, height), plan, &mut rng)?;
        assert_eq!(sgm.graph().node_count(), n);
        sgm_insert_us.push(AtSize { size: n, spread });
        // The critic's candidates go to a copy, whose node-to-node table holds the true
        // distances: filling it with the critic's would take n^2 forwards (10^8 at 10,000
        // nodes), and what a candidate costs is its own batch of 2 n + 1 distances and the
        // TWC scan, which the table's values do not change. The copy may grow a node per
        // candidate; that is the work an added candidate costs.
        let mut learned = sgm.clone();
        let candidates = (plan.graph_work / 50 / n).max(3);
        let spread = time_candidates(
            &mut learned,
            &critic,
            candidates,
            (width, height),
            plan,
            &mut rng,
        )?;
        sgm_insert_critic_us.push(AtSize { size: n, spread });
        let graph = sgm.graph();
        let ids: Vec<_> = graph.nodes().map(|(id, _)| id).collect();
        let plans = (plan.graph_work / n / 4).max(10);
        let mut times = Vec::new();
        for _ in 0..plan.repeats {
            let pairs: Vec<_> = (0..plans)
                .map(|_| {
                    (
                        ids[rng.random_range(0..ids.len())],
                        ids[rng.random_range(0..ids.len())],
                    )
                })
                .collect();
            let start = Instant::now();
            for &(a, b) in &pairs {
                std::hint::black_box(graph.shortest_path(a, b));
            }
            times.push(start.elapsed().as_secs_f64() * 1e6 / plans as f64);
        }
        dijkstra_us.push(AtSize {
            size: n,
            spread: Spread::of(&times),
        });
    }
    let mut env = PointEnv::variant("hooks-far")?;
    let mut rng = hgb_core::rng_for(0, 1);
    let mut policy = hgb_core::rng_for(0, 3);
    let mut rates = Vec::new();
    for _ in 0..plan.repeats {
        env.reset(&mut rng);
        let start = Instant::now();
        for _ in 0..plan.env_steps {
            let a = env.random_action(&mut policy);
            let s = env.step(&a)?;
            if s.terminated || s.truncated {
                env.reset(&mut rng);
            }
        }
        rates.push(plan.env_steps as f64 / start.elapsed().as_secs_f64());
    }
    Ok(CoreSpeed {
        sgm_insert_us,
        sgm_insert_critic_us,
        dijkstra_us,
        env_steps_per_second: Spread::of(&rates),
    })
}

/// The python of the PyTorch virtualenv: `$HGB_TORCH_PYTHON`, else
/// `${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}/bin/python`, if it exists.
pub fn torch_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HGB_TORCH_PYTHON") {
        return Some(PathBuf::from(p)).filter(|p| p.is_file());
    }
    let venv = std::env::var_os("HGB_TORCH_VENV")
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/hgb/torch-venv"))
        })?;
    Some(venv.join("bin/python")).filter(|p| p.is_file())
}

/// The PyTorch script, embedded so that the binary runs it from anywhere.
const TORCH_SCRIPT: &str = include_str!("../python/ddpg_update.py");

fn torch_speed(plan: &Plan, python: &Path, out: &Path) -> Result<TorchSpeed> {
    let script = out.join("ddpg_update.py");
    std::fs::write(&script, TORCH_SCRIPT)?;
    let mut updates = Vec::new();
    let mut version = String::new();
    for batch in BATCHES {
        let output = std::process::Command::new(python)
            .arg(&script)
            .args(["--batch", &batch.to_string()])
            .args(["--updates", &plan.updates(batch).to_string()])
            .args(["--repeats", &plan.repeats.to_string()])
            .args(["--warmup", &plan.warmup_updates.to_string()])
            .env("OMP_NUM_THREADS", "1")
            .env("MKL_NUM_THREADS", "1")
            .output()
            .with_context(|| format!("running {}", python.display()))?;
        if !output.status.success() {
            anyhow::bail!(
                "{} {}: {}\n{}",
                python.display(),
                script.display(),
                output.status,
                String::from_utf8_lossy(&output.stderr)
            );
        }
        let stdout = String::from_utf8_lossy(&output.stdout);
        let line = stdout
            .lines()
            .last()
            .context("no output from the PyTorch script")?;
        let v: serde_json::Value = serde_json::from_str(line)
            .with_context(|| format!("the PyTorch script printed {line:?}"))?;
        let rates: Vec<f64> = v["updates_per_second"]
            .as_array()
            .context("no updates_per_second")?
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        version = v["torch"].as_str().unwrap_or("").to_string();
        updates.push(AtSize {
            size: batch,
            spread: Spread::of(&rates),
        });
    }
    std::fs::remove_file(&script).ok();
    Ok(TorchSpeed {
        python: python.to_path_buf(),
        torch_version: version,
        updates_per_second: updates,
    })
}

/// The speed report: every number measured.
#[derive(Debug, Clone, Serialize)]
pub struct SpeedReport {
    pub suite: &'static str,
    pub plan: Plan,
    pub protocol: Vec<String>,
    pub machine: Machine,
    pub backend_descriptions: Vec<String>,
    pub backends: Vec<BackendSpeed>,
    pub core: CoreSpeed,
    /// Native's protocol run with the `critic` distance (when native was measured).
    /// The protocol run on native with each of [`LEARNED`], each against a `true` run at
    /// the same time.
    pub learned_protocol: Vec<LearnedProtocol>,
    pub torch: Option<TorchSpeed>,
    /// Why PyTorch was not measured, when it was not.
    pub torch_missing: Option<String>,
    pub ratios: Vec<Ratio>,
    pub wall_seconds: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub cpus: usize,
    pub os: &'static str,
    pub arch: &'static str,
    /// Flush-to-zero and denormals-are-zero were on (`hgb::backends::init_process`).
    pub flush_denormals: bool,
}

/// A speed ratio (> 1: faster) of one implementation's median.
#[derive(Debug, Clone, Serialize)]
pub struct Ratio {
    pub measure: String,
    pub implementation: String,
    /// This implementation's speed / PyTorch's, where PyTorch measured it.
    pub vs_torch: Option<f64>,
    /// This implementation's speed / the fastest implementation's (<= 1).
    pub vs_fastest: f64,
}

/// The learned distances the suite times a protocol run with: the `critic` kind as it
/// comes, and with HER (the setting the results recommend).
/// Each with the name of its runs' directories.
pub const LEARNED: [(&str, &[&str]); 2] = [
    ("critic", &["distance.kind=critic"]),
    (
        "critic-her",
        &["distance.kind=critic", "ddpg.her={strategy=\"future\",k=4}"],
    ),
];

/// One protocol run on native with `sets` and one with the `true` distance, at once (one
/// per core), so that the machine's drift over minutes hits both alike; into
/// `protocol-run/native-NAME` and `protocol-run/native-true-beside-NAME`.
fn learned_protocol(
    plan: &Plan,
    (name, sets): (&str, &[&str]),
    out: &Path,
) -> Result<LearnedProtocol> {
    eprintln!(
        "native: a protocol run with {} beside one with the true distance",
        sets.join(" ")
    );
    let mut base = plan.protocol_overrides();
    base.push("run.backend=native".into());
    let mut learned = base.clone();
    learned.extend(sets.iter().map(|s| s.to_string()));
    let timed = |dir: PathBuf, overrides: &[String]| -> Result<(f64, f64)> {
        let start = Instant::now();
        let summary = crate::jobs::train_run(&dir, overrides, false)?;
        Ok((start.elapsed().as_secs_f64(), summary.success_rate))
    };
    let (learned_run, true_run) = std::thread::scope(|scope| {
        let dir = out.join("protocol-run").join(format!("native-{name}"));
        let learned = scope.spawn(|| timed(dir, &learned));
        let truth = timed(
            out.join("protocol-run")
                .join(format!("native-true-beside-{name}")),
            &base,
        );
        (learned.join(), truth)
    });
    let (learned_seconds, learned_success_rate) =
        learned_run.map_err(|_| anyhow::anyhow!("the learned protocol run panicked"))??;
    let (true_seconds, _) = true_run?;
    Ok(LearnedProtocol {
        overrides: sets.iter().map(|s| s.to_string()).collect(),
        learned_seconds,
        learned_success_rate,
        true_seconds,
        ratio: learned_seconds / true_seconds,
    })
}

/// Runs the suite on `backends` and writes `out/report.md`, `out/report.json` and
/// `out/plots/speed.svg`.
pub fn run(quick: bool, backends: &[String], out: &Path) -> Result<SpeedReport> {
    let started = Instant::now();
    let plan = Plan::new(quick);
    std::fs::create_dir_all(out)?;
    let mut measured = Vec::new();
    for name in backends {
        eprintln!("{name}: DDPG updates and actor latency");
        let (updates, actor) = run_on(name, UpdateJob { plan })??;
        eprintln!("{name}: one protocol run");
        let mut o = plan.protocol_overrides();
        o.push(format!("run.backend={name}"));
        let dir = out.join("protocol-run").join(name);
        let start = Instant::now();
        let summary = crate::jobs::train_run(&dir, &o, false)?;
        measured.push(BackendSpeed {
            backend: name.clone(),
            updates_per_second: updates,
            actor_latency_us: actor,
            protocol_run_seconds: start.elapsed().as_secs_f64(),
            protocol_success_rate: summary.success_rate,
        });
    }
    let learned_protocol = if backends.iter().any(|b| b == "native") {
        LEARNED
            .iter()
            .map(|&learned| learned_protocol(&plan, learned, out))
            .collect::<Result<_>>()?
    } else {
        Vec::new()
    };
    eprintln!("core: SGM insertion, Dijkstra, env steps");
    let core = core_speed(&plan)?;
    let (torch, torch_missing) = match torch_python() {
        Some(python) => {
            eprintln!("PyTorch: {}", python.display());
            match torch_speed(&plan, &python, out) {
                Ok(t) => (Some(t), None),
                Err(e) => (None, Some(format!("{e:#}"))),
            }
        }
        None => (
            None,
            Some(
                "no PyTorch virtualenv (HGB_TORCH_PYTHON, HGB_TORCH_VENV, ~/.cache/hgb/torch-venv)"
                    .into(),
            ),
        ),
    };
    let ratios = ratios(&measured, torch.as_ref());
    let report = SpeedReport {
        suite: "speed",
        plan,
        protocol: plan.protocol_overrides(),
        machine: Machine {
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: std::env::consts::OS,
            arch: std::env::consts::ARCH,
            flush_denormals: hgb_core::fpu::flush_denormals(),
        },
        backend_descriptions: hgb::backends::describe(),
        backends: measured,
        core,
        learned_protocol,
        torch,
        torch_missing,
        ratios,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    crate::report::write_speed(&report, out)?;
    Ok(report)
}

/// Speed ratios of every measure every backend made (and PyTorch's updates).
fn ratios(backends: &[BackendSpeed], torch: Option<&TorchSpeed>) -> Vec<Ratio> {
    let mut out = Vec::new();
    // (measure, [(implementation, speed)], PyTorch's speed) with speed = a rate, or 1 / a time
    type Measure = (String, Vec<(String, f64)>, Option<f64>);
    let mut measures: Vec<Measure> = Vec::new();
    for (k, batch) in BATCHES.iter().enumerate() {
        let t = torch.map(|t| t.updates_per_second[k].spread.median);
        let mut impls: Vec<(String, f64)> = backends
            .iter()
            .map(|b| (b.backend.clone(), b.updates_per_second[k].spread.median))
            .collect();
        if let Some(t) = t {
            impls.push(("pytorch".into(), t));
        }
        measures.push((format!("updates/s, batch {batch}"), impls, t));
    }
    measures.push((
        "actor latency, batch 1".into(),
        backends
            .iter()
            .map(|b| (b.backend.clone(), 1.0 / b.actor_latency_us.median))
            .collect(),
        None,
    ));
    measures.push((
        "protocol run wall time".into(),
        backends
            .iter()
            .map(|b| (b.backend.clone(), 1.0 / b.protocol_run_seconds))
            .collect(),
        None,
    ));
    for (measure, impls, torch) in measures {
        let fastest = impls.iter().map(|i| i.1).fold(0.0f64, f64::max);
        for (name, speed) in impls {
            out.push(Ratio {
                measure: measure.clone(),
                vs_torch: torch.map(|t| speed / t),
                vs_fastest: speed / fastest,
                implementation: name,
            });
        }
    }
    out
}
