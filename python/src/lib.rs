//! `hgb._hgb`: the Rust half of the Python package `hgb`. It binds what the package needs
//! and nothing more: the PointEnv (`Env`), a whole run (`train`, the library's
//! `hgb::run::train::train`) and a finished run's agent (`load`, rebuilt on the native backend).
//! The Gymnasium env, the keyword arguments and the result types are Python, in
//! `python/hgb/__init__.py`.
//!
//! Arrays cross as contiguous `float32` numpy arrays, which the Python half makes; a wrong
//! shape or a non-finite value is a `ValueError` naming the argument. Every error of the
//! library reaches Python with its whole chain of causes in the message: refusals of the
//! input (a config, an env name, an action) as `ValueError`, files as `OSError`, the rest as
//! `RuntimeError`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use hgb::run::agent::Weights;
use hgb::run::config::{ConfigArgs, RunConfig, RunFlags};
use hgb::run::train::{Outcome, TrainOptions};
use hgb_core::agent::AgentKind;
use hgb_core::distance::Distance;
use hgb_core::env::GoalEnv;
use hgb_core::graph::Graph;
use hgb_core::graph_file::GraphFile;
use hgb_core::memory::Memory;
use hgb_core::native::NativeBackend;
use hgb_core::sgm::Sgm;
use hgb_core::{Rng, rng_for};
use hgb_envs::PointEnv;
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

mod gym_env;
mod memory;

use gym_env::GymEnv;

/// The Python exception of a library error, its causes in the message.
fn py_err(e: hgb::Error) -> PyErr {
    use hgb::Error as E;
    let refused = matches!(
        e,
        E::Config(_)
            | E::ConfigToml { .. }
            | E::Env(_)
            | E::UnknownBackend { .. }
            | E::BackendNotCompiled { .. }
            | E::Edit(_)
            | E::OutputExists(_)
            | E::Core(hgb_core::Error::Config { .. })
            | E::Core(hgb_core::Error::Env(_))
    );
    let io = matches!(e, E::Io { .. });
    let message = format!("{:#}", anyhow::Error::new(e));
    if refused {
        PyValueError::new_err(message)
    } else if io {
        PyOSError::new_err(message)
    } else {
        PyRuntimeError::new_err(message)
    }
}

fn core_err(e: hgb_core::Error) -> PyErr {
    py_err(e.into())
}

/// The rows of a `[n, dim]` array as one slice, refusing another width or a non-finite value.
fn rows<'a>(what: &str, a: &'a PyReadonlyArray2<'_, f32>, dim: usize) -> PyResult<&'a [f32]> {
    let [n, d] = a.shape() else {
        unreachable!("a 2-d array")
    };
    if *d != dim {
        return Err(PyValueError::new_err(format!(
            "{what}: rows of {dim} numbers expected, got shape ({n}, {d})"
        )));
    }
    let values = a
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: {bad} is not finite"
        )));
    }
    Ok(values)
}

/// The pairs of row `i` of `a` and row `i` of `b`, which must have as many rows.
fn pairs<'a>(a: &'a [f32], b: &'a [f32], dim: usize) -> PyResult<Vec<(&'a [f32], &'a [f32])>> {
    if a.len() != b.len() {
        return Err(PyValueError::new_err(format!(
            "{} rows and {} rows: both arguments need as many",
            a.len() / dim,
            b.len() / dim
        )));
    }
    Ok(a.chunks(dim).zip(b.chunks(dim)).collect())
}

fn matrix<'py>(
    py: Python<'py>,
    values: Vec<f32>,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let rows = values.len() / cols.max(1);
    PyArray1::from_vec(py, values).reshape([rows, cols])
}

/// A PointEnv variant or map, stepped one episode at a time; the Gymnasium env
/// `hgb.PointEnv` wraps it.
#[pyclass(module = "hgb._hgb")]
struct Env {
    env: PointEnv,
    rng: Rng,
}

/// An observation as `(observation, achieved_goal, desired_goal)`.
type ObsArrays<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<f32>>,
);

fn obs_arrays<'py>(py: Python<'py>, obs: &hgb_core::env::Obs) -> ObsArrays<'py> {
    (
        PyArray1::from_slice(py, &obs.observation),
        PyArray1::from_slice(py, &obs.achieved_goal),
        PyArray1::from_slice(py, &obs.desired_goal),
    )
}

#[pymethods]
impl Env {
    /// The variant `name` (`hgb envs` lists them) or the map file `name` (`.toml`); its
    /// starts and goals are drawn from a generator seeded with `seed`.
    #[new]
    fn new(name: &str, seed: u64) -> PyResult<Self> {
        let config = hgb::run::config::env_config(name).map_err(py_err)?;
        let env = PointEnv::new(config).map_err(|e| py_err(e.into()))?;
        Ok(Env {
            env,
            rng: rng_for(seed, 0),
        })
    }

    /// Starts the draws of starts and goals again from `seed`.
    fn seed(&mut self, seed: u64) {
        self.rng = rng_for(seed, 0);
    }

    #[getter]
    fn name(&self) -> String {
        self.env.name().to_owned()
    }

    /// `(obs_dim, goal_dim, action_dim, action_bound, max_episode_steps)`.
    #[getter]
    fn spec(&self) -> (usize, usize, usize, f32, usize) {
        let s = self.env.spec();
        (
            s.obs_dim,
            s.goal_dim,
            s.action_dim,
            s.action_bound,
            s.max_episode_steps,
        )
    }

    /// The arena's `(width, height)`: every position lies in `[0, width] x [0, height]`.
    #[getter]
    fn arena(&self) -> (f64, f64) {
        let a = self.env.arena();
        (a.width, a.height)
    }

    /// The distance within which a goal counts as reached.
    #[getter]
    fn success_radius(&self) -> f64 {
        self.env.config().success_radius
    }

    /// Starts an episode with the next start and goal of the generator.
    fn reset<'py>(&mut self, py: Python<'py>) -> PyResult<ObsArrays<'py>> {
        let obs = self
            .env
            .reset(&mut self.rng)
            .map_err(|e| core_err(hgb_core::Error::Env(e)))?;
        Ok(obs_arrays(py, &obs))
    }

    /// One step: `(observation, achieved_goal, desired_goal, reward, terminated, truncated)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'_, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<f32>>,
        f32,
        bool,
        bool,
    )> {
        let action = action
            .as_slice()
            .map_err(|e| PyValueError::new_err(format!("action: {e}")))?;
        let step = self
            .env
            .step(action)
            .map_err(|e| core_err(hgb_core::Error::Env(e)))?;
        let (o, a, d) = obs_arrays(py, &step.obs);
        Ok((o, a, d, step.reward, step.terminated, step.truncated))
    }

    /// The reward of each row pair (`[n, goal_dim]` each).
    fn compute_reward<'py>(
        &self,
        py: Python<'py>,
        achieved: PyReadonlyArray2<'_, f32>,
        desired: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let rewards = self.each_pair(&achieved, &desired, |e, a, d| e.compute_reward(a, d))?;
        Ok(PyArray1::from_vec(py, rewards))
    }

    /// Whether each row pair ends an episode in success.
    fn compute_terminated<'py>(
        &self,
        py: Python<'py>,
        achieved: PyReadonlyArray2<'_, f32>,
        desired: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let done = self.each_pair(&achieved, &desired, |e, a, d| e.compute_terminated(a, d))?;
        Ok(PyArray1::from_vec(py, done))
    }
}

impl Env {
    /// `f` of the env and each row pair of `achieved` and `desired` (`[n, goal_dim]` each).
    fn each_pair<T>(
        &self,
        achieved: &PyReadonlyArray2<'_, f32>,
        desired: &PyReadonlyArray2<'_, f32>,
        f: impl Fn(&PointEnv, &[f32], &[f32]) -> T,
    ) -> PyResult<Vec<T>> {
        let dim = self.env.spec().goal_dim;
        let (a, d) = (
            rows("achieved_goal", achieved, dim)?,
            rows("desired_goal", desired, dim)?,
        );
        Ok(pairs(a, d, dim)?
            .into_iter()
            .map(|(a, d)| f(&self.env, a, d))
            .collect())
    }
}

/// The PointEnv variants, in the order `hgb envs` lists them.
#[pyfunction]
fn variants() -> Vec<&'static str> {
    hgb_envs::variant_names().to_vec()
}

/// The map hgb draws a saved memory's Gymnasium-Robotics maze `id` with, as
/// `(rows, cell size, x centre, y centre)` (rows of `#` and `.`); `None` for another id.
#[pyfunction]
fn known_maze(id: &str) -> Option<(Vec<String>, f64, f64, f64)> {
    hgb::picture::mazes::known(id).map(|m| (m.rows, m.scale, m.x_center, m.y_center))
}

/// The steps to go of critic values `q` of a -1-per-step reward, each clipped to
/// `[0, max]`: hgb's own conversion ([`hgb_core::distance::steps_from_q`]).
#[pyfunction]
fn steps_from_q<'py>(
    py: Python<'py>,
    q: PyReadonlyArray1<'py, f32>,
    gamma: f32,
    max: f32,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let q = q.as_slice()?;
    let d = q
        .iter()
        .map(|&q| hgb_core::distance::steps_from_q(q, gamma, max));
    Ok(PyArray1::from_vec(py, d.collect()))
}

/// The backends compiled into this build of the package.
#[pyfunction]
fn backends() -> Vec<&'static str> {
    hgb::backends::compiled()
}

/// How often the waiting Python thread looks for a signal (Ctrl-C) during a run.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// `hgb train`'s flags as the Python half passes them: one dict, for either env.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
struct Flags {
    agent: String,
    backend: String,
    out: Option<PathBuf>,
    episodes: Option<usize>,
    collect_episodes: Option<usize>,
    iterations: Option<usize>,
    seed: Option<u64>,
    config: Option<PathBuf>,
    set: Vec<String>,
    progress: bool,
    force: bool,
    /// Where the live view listens (`host:port`, a loopback address), if at all.
    serve: Option<String>,
    /// Called with the live view's URL (its token in it) once it listens.
    on_serve: Option<Py<PyAny>>,
}

impl Flags {
    /// The run's resolved config (`env`: the PointEnv variant or map; `None` leaves it to
    /// the caller) and its options, with `stop` as the flag that stops it.
    fn resolve(
        self,
        env: Option<String>,
        stop: &Arc<AtomicUsize>,
    ) -> PyResult<(RunConfig, TrainOptions, Serve)> {
        let agent = AgentKind::from_name(&self.agent).ok_or_else(|| {
            PyValueError::new_err(format!(
                "unknown agent `{}`; known agents: hddpg, hgb",
                self.agent
            ))
        })?;
        let args = ConfigArgs {
            config: self.config,
            set: self.set,
            flags: RunFlags {
                agent: Some(agent),
                env,
                backend: Some(self.backend),
                episodes: self.episodes,
                collect_episodes: self.collect_episodes,
                iterations: self.iterations,
                seed: self.seed,
                snapshot_every: None,
            },
        };
        let config = args.resolve().map_err(py_err)?;
        let opts = TrainOptions {
            out: self
                .out
                .unwrap_or_else(|| hgb::run::train::default_out(&config)),
            force: self.force,
            progress: self.progress,
            stop: Some(stop.clone()),
            ..TrainOptions::default()
        };
        let serve = Serve {
            addr: self.serve,
            on_serve: self.on_serve,
        };
        Ok((config, opts, serve))
    }
}

/// What `serve=` asks for: a live view on `addr`, its URL given to `on_serve`.
struct Serve {
    addr: Option<String>,
    on_serve: Option<Py<PyAny>>,
}

impl Serve {
    /// Starts the live view of a run of `config` (its env final) when asked, and has `opts`
    /// publish to it.
    fn start(self, config: &RunConfig, opts: &mut TrainOptions) -> PyResult<Option<Served>> {
        let Some(addr) = self.addr else {
            return Ok(None);
        };
        let served = Served::start(&addr, self.on_serve, config, &opts.out)?;
        opts.live = Some(served.live.clone());
        Ok(Some(served))
    }
}

/// A run's live view (`serve=`): the page is served while this lives, and told the run
/// ended when it is dropped.
struct Served {
    _server: hgb::live::server::Server,
    live: Arc<hgb::live::state::Live>,
}

impl Served {
    /// Serves the live view of a run of `config` into `out` on the loopback address `addr`,
    /// then calls `on_serve` with its URL.
    fn start(
        addr: &str,
        on_serve: Option<Py<PyAny>>,
        config: &RunConfig,
        out: &Path,
    ) -> PyResult<Self> {
        let addr: std::net::SocketAddr = addr.parse().map_err(|e| {
            PyValueError::new_err(format!("serve={addr:?}: not an address host:port ({e})"))
        })?;
        if !addr.ip().is_loopback() {
            return Err(PyValueError::new_err(format!(
                "serve={addr}: not a loopback address; from Python the live view listens on \
                 this machine only (127.0.0.1 or [::1])"
            )));
        }
        let listen = hgb::live::server::Listen {
            addr,
            allow_remote: false,
        };
        let (server, live) = hgb::live::start(&listen, config, out).map_err(py_err)?;
        if let Some(f) = on_serve {
            Python::attach(|py| f.call1(py, (server.url(),)))?;
        }
        Ok(Served {
            _server: server,
            live,
        })
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.live.end();
    }
}

/// Trains a run, as `hgb train` does with `flags`, on the PointEnv variant or map `env` into
/// `flags["out"]` (`runs/AGENT-ENV-seedN` when `None`); returns the run directory and its
/// `summary.json` as text. The run goes on in a thread of its own while this one waits for
/// it, so that Ctrl-C stops it as SIGINT stops `hgb train`: after the current episode, with
/// a checkpoint (`hgb train --resume` continues it), then `KeyboardInterrupt`.
#[pyfunction]
fn train(py: Python<'_>, env: String, flags: Flags) -> PyResult<(String, String)> {
    let stop = Arc::new(AtomicUsize::new(0));
    let (config, mut opts, serve) = flags.resolve(Some(env), &stop)?;
    let _served = serve.start(&config, &mut opts)?;
    let out = opts.out.clone();
    let run = std::thread::spawn(move || {
        let _thread = hgb::backends::init_training_thread()?;
        hgb::run::train::train(&config, &opts)
    });
    let mut interrupted = None;
    while !run.is_finished() {
        py.detach(|| std::thread::sleep(SIGNAL_POLL));
        if interrupted.is_none()
            && let Err(e) = py.check_signals()
        {
            stop.store(libc::SIGINT as usize, Ordering::SeqCst);
            interrupted = Some(e);
        }
    }
    let outcome = run
        .join()
        .map_err(|_| PyRuntimeError::new_err("the training thread panicked"))?
        .map_err(py_err)?;
    match (outcome, interrupted) {
        (Outcome::Interrupted { episodes, .. }, e) => Err(e.unwrap_or_else(|| {
            PyKeyboardInterrupt::new_err(format!(
                "stopped after {episodes} episodes; continue with `hgb train --resume {}`",
                out.display()
            ))
        })),
        (Outcome::Finished(_), Some(e)) => Err(e),
        (outcome, None) => finished(&out, outcome),
    }
}

/// The Python result of a finished or interrupted run in `out`.
fn finished(out: &Path, outcome: Outcome) -> PyResult<(String, String)> {
    match outcome {
        Outcome::Finished(summary) => {
            let summary = serde_json::to_string(&summary)
                .map_err(|e| PyRuntimeError::new_err(format!("summary: {e}")))?;
            Ok((out.display().to_string(), summary))
        }
        Outcome::Interrupted { episodes, .. } => Err(PyKeyboardInterrupt::new_err(format!(
            "stopped after {episodes} episodes; continue with hgb.resume({:?})",
            out.display().to_string()
        ))),
    }
}

/// The outcome of a run on `env`: the env's own exception first, when it raised one (the
/// run's error, which names the checkpoint to resume from, as its cause).
fn on_env(failure: &gym_env::Failure, result: hgb::Result<Outcome>) -> PyResult<Outcome> {
    result.map_err(|e| {
        let err = py_err(e);
        match failure.take() {
            Some(raised) => {
                Python::attach(|py| raised.set_cause(py, Some(err)));
                raised
            }
            None => err,
        }
    })
}

/// A Gymnasium-Robotics maze as the Python half reads it: rows of `#` and `.`, the cell
/// size, and the map's centre.
type Maze = (Vec<String>, f64, f64, f64);

/// Trains a run, as [`train`] does, on the Python goal env `env` (see [`gym_env`]), on this
/// thread with the GIL held. `id`, `kwargs` (JSON) and `maze` record what the env is in the
/// run's `config.toml`. Ctrl-C stops it after the current episode, with a checkpoint.
#[pyfunction]
fn train_env(
    env: Bound<'_, PyAny>,
    id: String,
    kwargs: String,
    maze: Option<Maze>,
    max_episode_steps: Option<usize>,
    flags: Flags,
) -> PyResult<(String, String)> {
    let stop = Arc::new(AtomicUsize::new(0));
    let bridge = GymEnv::new(env, id.clone(), max_episode_steps, stop.clone())?;
    let (mut config, mut opts, serve) = flags.resolve(None, &stop)?;
    let s = bridge.spec();
    config.run.gym = Some(hgb::run::config::GymEnv {
        id,
        kwargs,
        obs_dim: s.obs_dim,
        goal_dim: s.goal_dim,
        action_dim: s.action_dim,
        action_bound: s.action_bound,
        max_episode_steps: s.max_episode_steps,
        maze: maze.map(
            |(rows, scale, x_center, y_center)| hgb::run::config::MazeMap {
                rows,
                scale,
                x_center,
                y_center,
            },
        ),
    });
    let _served = serve.start(&config, &mut opts)?;
    let failure = bridge.failure();
    let _thread = hgb::backends::init_training_thread().map_err(py_err)?;
    let result = hgb::run::train::train_on(&config, &opts, bridge);
    finished(&opts.out, on_env(&failure, result)?)
}

/// The Gymnasium env the run in `run_dir` trained on, as `(id, kwargs JSON)`; `None` for a
/// PointEnv run.
#[pyfunction]
fn run_gym_env(run_dir: PathBuf) -> PyResult<Option<(String, String)>> {
    let config = hgb::run::dir::read_config(&run_dir).map_err(py_err)?;
    Ok(config.run.gym.map(|g| (g.id, g.kwargs)))
}

/// Continues the checkpointed run in `run_dir` (made by [`train_env`]) on `env`.
#[pyfunction]
#[pyo3(signature = (run_dir, env, *, max_episode_steps=None, progress=false))]
fn resume_env(
    run_dir: PathBuf,
    env: Bound<'_, PyAny>,
    max_episode_steps: Option<usize>,
    progress: bool,
) -> PyResult<(String, String)> {
    let config = hgb::run::dir::read_config(&run_dir).map_err(py_err)?;
    let id = config
        .run
        .gym
        .as_ref()
        .map(|g| g.id.clone())
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "{} is a run on PointEnv: continue it with `hgb train --resume`",
                run_dir.display()
            ))
        })?;
    let stop = Arc::new(AtomicUsize::new(0));
    let bridge = GymEnv::new(env, id, max_episode_steps, stop.clone())?;
    let opts = TrainOptions {
        progress,
        stop: Some(stop),
        ..TrainOptions::default()
    };
    let failure = bridge.failure();
    let _thread = hgb::backends::init_training_thread().map_err(py_err)?;
    let result = hgb::run::train::resume_on(&run_dir, &opts, bridge);
    finished(&run_dir, on_env(&failure, result)?)
}

/// A finished run's agent, its networks on the native backend, and its graph. Native's
/// tensors are not `Send`: the object stays on the Python thread that loaded it.
#[pyclass(module = "hgb._hgb", unsendable)]
struct Agent {
    run_dir: PathBuf,
    config: RunConfig,
    /// The PointEnv it trained on, or what its config records of a Gymnasium env.
    env: Box<dyn GoalEnv>,
    agent: hgb_core::agent::Agent<NativeBackend>,
    graph: Option<Graph>,
}

/// The agent of the run in `run_dir`: its `config.toml`, weights and, for an HGB-DDPG run,
/// `graph.json` (an H-DDPG run writes an empty one).
#[pyfunction]
fn load(run_dir: PathBuf) -> PyResult<Agent> {
    let config = hgb::run::dir::read_config(&run_dir).map_err(py_err)?;
    let env: Box<dyn GoalEnv> = match &config.run.gym {
        Some(recorded) => Box::new(gym_env::GoalSpace::of(recorded)),
        None => {
            let c = config.run.env_config().map_err(py_err)?;
            Box::new(PointEnv::new(c).map_err(|e| py_err(e.into()))?)
        }
    };
    let weights = Weights::read(&run_dir).map_err(py_err)?;
    let seed = config.algorithm.experiment.seed;
    let agent = weights
        .agent(NativeBackend, &config, env.spec(), None, seed)
        .map_err(py_err)?;
    let graph = match config.algorithm.agent {
        AgentKind::Hgb => Some(read_graph(&run_dir.join("graph.json"))?),
        AgentKind::Hddpg => None,
    };
    Ok(Agent {
        run_dir,
        config,
        env,
        agent,
        graph,
    })
}

fn read_graph(path: &Path) -> PyResult<Graph> {
    let text = std::fs::read_to_string(path).map_err(|e| py_err(hgb::Error::io(path)(e)))?;
    let (_, graph) = GraphFile::read(&text).map_err(|source| {
        py_err(hgb::Error::GraphFile {
            path: path.to_path_buf(),
            source,
        })
    })?;
    Ok(graph)
}

impl Agent {
    fn graph(&self) -> PyResult<&Graph> {
        self.graph.as_ref().ok_or_else(|| {
            PyValueError::new_err(format!(
                "the run {} is an H-DDPG run: it has no graph and plans nothing",
                self.run_dir.display()
            ))
        })
    }
}

#[pymethods]
impl Agent {
    #[getter]
    fn run_dir(&self) -> String {
        self.run_dir.display().to_string()
    }

    /// `hddpg` or `hgb`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.config.algorithm.agent.name()
    }

    /// The env the run trained on (its variant or map name).
    #[getter]
    fn env(&self) -> String {
        self.config.run.env_name().to_owned()
    }

    /// The distance the graph was built and the planner plans with (`true`, `critic`, ...).
    #[getter]
    fn distance_kind(&self) -> String {
        self.agent.distance_kind().to_string()
    }

    /// `(obs_dim, goal_dim, action_dim, node_dim)`: a graph node is its goal, then, where
    /// observations are not goals, its observation (`hgb_core::env::EnvSpec::node`).
    #[getter]
    fn dims(&self) -> (usize, usize, usize, usize) {
        let s = self.env.spec();
        (s.obs_dim, s.goal_dim, s.action_dim, s.node_dim())
    }

    /// The actor's actions (no noise) for `[n, obs_dim]` observations and `[n, goal_dim]`
    /// goals: `[n, action_dim]`.
    fn act<'py>(
        &self,
        py: Python<'py>,
        observations: PyReadonlyArray2<'_, f32>,
        goals: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let s = self.env.spec();
        let obs = rows("observations", &observations, s.obs_dim)?;
        let goals = rows("goals", &goals, s.goal_dim)?;
        if obs.len() / s.obs_dim != goals.len() / s.goal_dim {
            return Err(PyValueError::new_err(format!(
                "{} observations and {} goals: act needs one goal per observation",
                obs.len() / s.obs_dim,
                goals.len() / s.goal_dim
            )));
        }
        let input: Vec<f32> = obs
            .chunks(s.obs_dim)
            .zip(goals.chunks(s.goal_dim))
            .flat_map(|(o, g)| o.iter().chain(g).copied())
            .collect();
        let actions = self.agent.ddpg().act_batch(&input).map_err(core_err)?;
        matrix(py, actions, s.action_dim)
    }

    /// The distance, the graph's kind, from each node (`[n, node_dim]`) to each goal
    /// (`[n, goal_dim]`): `[n]`.
    fn distance<'py>(
        &self,
        py: Python<'py>,
        from: PyReadonlyArray2<'_, f32>,
        to: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let s = self.env.spec();
        let (a, b) = (
            rows("from", &from, s.node_dim())?,
            rows("to", &to, s.goal_dim)?,
        );
        if a.len() / s.node_dim() != b.len() / s.goal_dim {
            return Err(PyValueError::new_err(format!(
                "{} rows and {} rows: both arguments need as many",
                a.len() / s.node_dim(),
                b.len() / s.goal_dim
            )));
        }
        let pairs: Vec<(&[f32], &[f32])> =
            a.chunks(s.node_dim()).zip(b.chunks(s.goal_dim)).collect();
        let d = self
            .agent
            .distance(&*self.env)
            .batch(&pairs)
            .map_err(core_err)?;
        Ok(PyArray1::from_vec(py, d))
    }

    /// The planner's waypoints from the node `start` (`node_dim` numbers) to `goal` on the
    /// run's graph, as their nodes (`[k, node_dim]`, the node nearest the start first);
    /// `None` when no node is within reach of either or no path joins them.
    fn plan<'py>(
        &self,
        py: Python<'py>,
        start: PyReadonlyArray2<'_, f32>,
        goal: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        let graph = self.graph()?;
        let s = self.env.spec();
        let (dim, goal_dim) = (s.node_dim(), s.goal_dim);
        let (start, goal) = (rows("start", &start, dim)?, rows("goal", &goal, goal_dim)?);
        if start.len() != dim || goal.len() != goal_dim {
            return Err(PyValueError::new_err(
                "plan takes one start and one goal".to_string(),
            ));
        }
        // the run's own planner (its fallback included) on the run's graph
        let a = &self.config.algorithm;
        let memory = Memory::from_parts(Sgm::with_graph(a.sgm, graph.clone()), a.planner);
        let distance = self.agent.distance(&*self.env);
        let plan = memory.plan(start, goal, &distance).map_err(core_err)?;
        plan.map(|plan| {
            let states = plan
                .waypoints()
                .iter()
                .flat_map(|&n| graph.state(n).expect("a waypoint is a node").to_vec())
                .collect();
            matrix(py, states, dim)
        })
        .transpose()
    }

    /// The run's graph as `(nodes [n, node_dim], edges [e, 2] (row indices into nodes,
    /// from then to), weights [e])`.
    #[allow(clippy::type_complexity)]
    fn graph_arrays<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray2<i64>>,
        Bound<'py, PyArray1<f32>>,
    )> {
        let graph = self.graph()?;
        let dim = self.env.spec().node_dim();
        let mut row = std::collections::HashMap::new();
        let mut states = Vec::with_capacity(graph.node_count() * dim);
        for (i, (n, s)) in graph.nodes().enumerate() {
            row.insert(n, i as i64);
            states.extend_from_slice(s);
        }
        let mut edges = Vec::with_capacity(2 * graph.edge_count());
        let mut weights = Vec::with_capacity(graph.edge_count());
        for (a, b, w) in graph.edges() {
            edges.extend([row[&a], row[&b]]);
            weights.push(w);
        }
        let edges = PyArray1::from_vec(py, edges).reshape([weights.len(), 2])?;
        Ok((
            matrix(py, states, dim)?,
            edges,
            PyArray1::from_vec(py, weights),
        ))
    }
}

#[pymodule]
fn _hgb(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<Agent>()?;
    m.add_class::<memory::Memory>()?;
    m.add_class::<memory::Route>()?;
    m.add_function(wrap_pyfunction!(variants, m)?)?;
    m.add_function(wrap_pyfunction!(backends, m)?)?;
    m.add_function(wrap_pyfunction!(known_maze, m)?)?;
    m.add_function(wrap_pyfunction!(steps_from_q, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(train_env, m)?)?;
    m.add_function(wrap_pyfunction!(resume_env, m)?)?;
    m.add_function(wrap_pyfunction!(run_gym_env, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    Ok(())
}
