//! The `speed` suite: in one process, the same seeds on every backend, a warm-up, then the
//! median and spread over repeats of: DDPG updates per second at batch 64, 256 and 1024
//! (the full update: critic step, actor step, both soft updates, with the batch sampled, as
//! `benches/ddpg_update.rs`) for every backend, PyTorch in each setting of
//! [`crate::torch::MODES`] (`python/ddpg_update.py`, one thread, when its virtualenv exists)
//! and the update's arithmetic floor ([`crate::floor`]), their repeats interleaved
//! ([`crate::updates`]); the actor's latency at batch 1; the wall time of one full-protocol
//! run (SPEC §5). Backend-independent, measured once: SGM insertion time per candidate and
//! Dijkstra time per plan at 100, 1,000 and 10,000 nodes (true distances); env steps per
//! second.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use hgb_core::ddpg::{Ddpg, DdpgConfig};
use hgb_core::distance::Distance;
use hgb_core::env::GoalEnv;
use hgb_core::sgm::{Sgm, SgmConfig};
use hgb_envs::PointEnv;
use rand::RngExt;
use serde::Serialize;

use crate::stats::Spread;
use crate::updates::{FloorUpdates, Measured, Timed};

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

    pub fn updates(&self, batch: usize) -> usize {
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
    /// DDPG updates the protocol run made.
    pub protocol_updates: usize,
    /// The protocol run's wall time over the time its updates alone take at this backend's
    /// batch-64 rate (`protocol_updates / updates_per_second[0]`): 1 where the updates are
    /// all a run does, 1.1 where everything else (env, actor, graph, files) adds 10%.
    pub protocol_over_updates: f64,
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

/// PyTorch's update in each setting it was measured in.
#[derive(Debug, Clone, Serialize)]
pub struct TorchSpeed {
    pub python: PathBuf,
    pub torch_version: String,
    pub settings: Vec<TorchSetting>,
}

/// PyTorch's update in one setting (`--mode` of `python/ddpg_update.py`), by batch size.
#[derive(Debug, Clone, Serialize)]
pub struct TorchSetting {
    pub mode: String,
    pub updates_per_second: Vec<AtSize>,
    /// Seconds of the warm-up at each batch size, untimed in the rates (with `torch.compile`,
    /// its compilation).
    pub warmup_seconds: Vec<(usize, f64)>,
}

impl TorchSpeed {
    /// The fastest setting's median at batch index `k`.
    fn best(&self, k: usize) -> f64 {
        self.settings
            .iter()
            .map(|s| s.updates_per_second[k].spread.median)
            .fold(0.0, f64::max)
    }
}

fn at_sizes(spreads: Vec<Spread>) -> Vec<AtSize> {
    BATCHES
        .iter()
        .zip(spreads)
        .map(|(&size, spread)| AtSize { size, spread })
        .collect()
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
        env.reset(&mut rng)?;
        let start = Instant::now();
        for _ in 0..plan.env_steps {
            let a = env.random_action(&mut policy);
            let s = env.step(&a)?;
            if s.terminated || s.truncated {
                env.reset(&mut rng)?;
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
    /// The arithmetic floor ([`crate::floor`]): one update's matrix products per second, by
    /// batch size, measured interleaved with the updates.
    pub floor_updates_per_second: Vec<AtSize>,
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
    /// This implementation's speed / PyTorch's in its fastest setting, where PyTorch
    /// measured it.
    pub vs_torch_best: Option<f64>,
    /// This implementation's speed / the fastest implementation's (<= 1).
    pub vs_fastest: f64,
    /// This implementation's update time / the floor's (>= 1 but for noise), for updates.
    pub time_over_floor: Option<f64>,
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
        let summary = crate::jobs::train_run(&dir, overrides, crate::jobs::Keep::Results)?;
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
    let (python, mut torch, torch_missing) = match crate::torch::python() {
        Some(python) => match crate::torch::start(&python, out, plan.warmup_updates) {
            Ok(t) => (Some(python), t, None),
            Err(e) => (None, Vec::new(), Some(format!("{e:#}"))),
        },
        None => (
            None,
            Vec::new(),
            Some(
                "no PyTorch virtualenv (HGB_TORCH_PYTHON, HGB_TORCH_VENV, ~/.cache/hgb/torch-venv)"
                    .into(),
            ),
        ),
    };
    eprintln!(
        "DDPG updates and actor latency, interleaved: {}{}, the floor",
        backends.join(", "),
        torch
            .iter()
            .map(|t| format!(", pytorch-{}", t.mode))
            .collect::<String>()
    );
    let mut floor = FloorUpdates::default();
    let mut others: Vec<&mut dyn Timed> = torch.iter_mut().map(|t| t as &mut dyn Timed).collect();
    others.push(&mut floor);
    let mut results = crate::updates::measure(plan, backends, others)?.into_iter();
    let torch_results: Vec<Measured> = results.by_ref().take(torch.len()).collect();
    let floor_updates_per_second = at_sizes(
        results
            .next()
            .context("no floor measured")?
            .updates_per_second,
    );
    let torch = python.map(|python| TorchSpeed {
        python,
        torch_version: torch.first().map_or(String::new(), |t| t.version.clone()),
        settings: torch
            .iter()
            .zip(torch_results)
            .map(|(t, m)| TorchSetting {
                mode: t.mode.to_string(),
                updates_per_second: at_sizes(m.updates_per_second),
                warmup_seconds: t.warmup_seconds.clone(),
            })
            .collect(),
    });
    let mut measured = Vec::new();
    for (name, m) in backends.iter().zip(results) {
        eprintln!("{name}: one protocol run");
        let mut o = plan.protocol_overrides();
        o.push(format!("run.backend={name}"));
        let dir = out.join("protocol-run").join(name);
        let start = Instant::now();
        let summary = crate::jobs::train_run(&dir, &o, crate::jobs::Keep::Results)?;
        let seconds = start.elapsed().as_secs_f64();
        let rate_64 = m.updates_per_second[0].median;
        measured.push(BackendSpeed {
            backend: name.clone(),
            updates_per_second: at_sizes(m.updates_per_second),
            actor_latency_us: m.actor_latency_us.context("a backend without an actor")?,
            protocol_run_seconds: seconds,
            protocol_success_rate: summary.success_rate,
            protocol_updates: summary.updates,
            protocol_over_updates: seconds * rate_64 / summary.updates.max(1) as f64,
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
    let ratios = ratios(&measured, torch.as_ref(), &floor_updates_per_second);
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
        floor_updates_per_second,
        ratios,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    crate::report::write_speed(&report, out)?;
    Ok(report)
}

/// Speed ratios of every measure every backend made, and of PyTorch's updates in each
/// setting (as `pytorch-MODE`).
fn ratios(backends: &[BackendSpeed], torch: Option<&TorchSpeed>, floor: &[AtSize]) -> Vec<Ratio> {
    let mut out = Vec::new();
    // (measure, [(implementation, speed)], PyTorch's best speed, the floor's speed), with
    // speed = a rate, or 1 / a time
    type Measure = (String, Vec<(String, f64)>, Option<f64>, Option<f64>);
    let mut measures: Vec<Measure> = Vec::new();
    for (k, batch) in BATCHES.iter().enumerate() {
        let mut impls: Vec<(String, f64)> = backends
            .iter()
            .map(|b| (b.backend.clone(), b.updates_per_second[k].spread.median))
            .collect();
        for s in torch.iter().flat_map(|t| &t.settings) {
            impls.push((
                format!("pytorch-{}", s.mode),
                s.updates_per_second[k].spread.median,
            ));
        }
        measures.push((
            format!("updates/s, batch {batch}"),
            impls,
            torch.map(|t| t.best(k)),
            floor.get(k).map(|f| f.spread.median),
        ));
    }
    measures.push((
        "actor latency, batch 1".into(),
        backends
            .iter()
            .map(|b| (b.backend.clone(), 1.0 / b.actor_latency_us.median))
            .collect(),
        None,
        None,
    ));
    measures.push((
        "protocol run wall time".into(),
        backends
            .iter()
            .map(|b| (b.backend.clone(), 1.0 / b.protocol_run_seconds))
            .collect(),
        None,
        None,
    ));
    for (measure, impls, torch, floor) in measures {
        let fastest = impls.iter().map(|i| i.1).fold(0.0f64, f64::max);
        for (name, speed) in impls {
            out.push(Ratio {
                measure: measure.clone(),
                vs_torch_best: torch.map(|t| speed / t),
                vs_fastest: speed / fastest,
                time_over_floor: floor.map(|f| f / speed),
                implementation: name,
            });
        }
    }
    out
}
