//! The env bridge: [`GymEnv`], hgb's [`GoalEnv`] over a Python env of the goal-env convention
//! (Gymnasium-Robotics', the one Stable-Baselines3's `HerReplayBuffer` relies on). Rust stays
//! the trainer: it steps the Python env with the GIL held, and the bridge only resets, steps,
//! rewards and samples.
//!
//! What an env must have, refused at construction with the missing part named:
//! - a `Dict` observation space with `observation`, `achieved_goal` and `desired_goal`, each
//!   a one-dimensional `Box`;
//! - a one-dimensional `Box` action space with finite bounds;
//! - `compute_reward(achieved_goal, desired_goal, info)` on the unwrapped env, vectorised over
//!   a leading batch axis, whose reward at the goal differs from its reward far from it;
//! - a step limit (`env.spec.max_episode_steps`, or `max_episode_steps=`).
//!
//! How its reward and success become hgb's (the learner counts steps: -1 per step, 0 at
//! success, so that the learned distance is in steps):
//! - success of a goal pair is `compute_reward(achieved, desired) == compute_reward(g, g)`,
//!   the env's own reward at its goal (PointMaze: 1; Fetch: 0). A reward that is neither
//!   that nor the reward far from the goal (a dense reward) is refused when it is seen:
//!   success cannot be read from it;
//! - a step succeeds when its `info["is_success"]` (or `info["success"]`) says so, and by the
//!   rule above when the info has neither;
//! - hgb's reward is 0 on success, else -1; its `terminated` is success, and an episode ends
//!   at its first success even where the env goes on (PointMaze's `continuing_task=True`);
//!   the env's own termination without success ends the episode as a truncation (the
//!   learner keeps bootstrapping), as does its truncation or the step limit;
//! - HER relabels a batch with one call of `compute_reward`, mapped the same way.
//!
//! Actions: the actor's `[-1, 1]^n` maps affinely onto the env's `[low, high]` (a symmetric
//! `[-b, b]` is a scaling by `b`); the collection phase's random actions are uniform there,
//! drawn from the run's generator. Each `reset` passes `seed=` drawn from the run's
//! generator, so a run's seed fixes the env's whole sequence of episodes.
//!
//! A Python exception raised by the env (or a refusal of what it returned) is kept, and the
//! caller raises it when the run stops ([`GymEnv::failure`]); the run sees an
//! [`EnvError::Failed`] naming it. Ctrl-C during a step sets the run's stop flag: the run
//! ends after the episode, with a checkpoint.

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use hgb_core::Rng;
use hgb_core::env::{EnvError, EnvSpec, GoalEnv, Obs, Step};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rand::RngExt;

/// The three parts of a goal-env observation, in the order hgb stores them.
const KEYS: [&str; 3] = ["observation", "achieved_goal", "desired_goal"];

/// How far from a goal the "far" probe of `compute_reward` is, in each coordinate.
const FAR: f32 = 1.0e4;

/// Where a bridge keeps the first Python exception of its run, shared with the caller that
/// raises it when the run has stopped.
#[derive(Clone, Default)]
pub struct Failure(Rc<RefCell<Option<PyErr>>>);

impl Failure {
    /// The exception kept, if any, taken out.
    pub fn take(&self) -> Option<PyErr> {
        self.0.borrow_mut().take()
    }
}

/// A Python goal env, stepped from Rust on the thread that holds the GIL.
pub struct GymEnv<'py> {
    env: Bound<'py, PyAny>,
    /// `env.unwrapped`, whose `compute_reward` relabels.
    unwrapped: Bound<'py, PyAny>,
    np: Bound<'py, PyModule>,
    name: String,
    spec: EnvSpec,
    low: Vec<f32>,
    high: Vec<f32>,
    /// The env's reward at its goal: the mark of success.
    success_reward: f64,
    /// Its reward far from the goal.
    failure_reward: f64,
    steps: usize,
    running: bool,
    /// The first Python exception of the run, raised again when it stops.
    failure: Failure,
    /// The run's stop flag, set by Ctrl-C.
    stop: Arc<AtomicUsize>,
}

/// A uniform action of the actor's `[-1, 1]^dim` (the env's `[low, high]` once mapped).
fn uniform_action(dim: usize, rng: &mut Rng) -> Vec<f32> {
    (0..dim).map(|_| rng.random_range(-1.0..=1.0)).collect()
}

/// A `ValueError` about the env.
fn refuse(what: impl Into<String>) -> PyErr {
    PyValueError::new_err(what.into())
}

/// Whether `space` is a `gymnasium.spaces.{kind}`.
fn is_space(space: &Bound<'_, PyAny>, kind: &str) -> PyResult<bool> {
    let class = space.py().import("gymnasium.spaces")?.getattr(kind)?;
    space.is_instance(&class)
}

/// The one dimension of a `Box` space, refusing any other space.
fn box_dim(space: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    let shape: Option<Vec<usize>> = space.getattr("shape").ok().and_then(|s| s.extract().ok());
    match (is_space(space, "Box")?, shape.as_deref()) {
        (true, Some(&[n])) => Ok(n),
        _ => Err(refuse(format!(
            "{what} must be a one-dimensional Box; got {}",
            space.repr()?
        ))),
    }
}

impl<'py> GymEnv<'py> {
    /// The bridge over `env`, refusing an env outside the goal-env convention.
    pub fn new(
        env: Bound<'py, PyAny>,
        name: String,
        max_episode_steps: Option<usize>,
        stop: Arc<AtomicUsize>,
    ) -> PyResult<Self> {
        let py = env.py();
        let np = py.import("numpy")?;
        let space = env.getattr("observation_space")?;
        let keys: Option<Vec<String>> = space
            .getattr("spaces")
            .ok()
            .and_then(|s| s.call_method0("keys").ok())
            .and_then(|k| k.try_iter().ok())
            .map(|it| it.filter_map(|k| k.ok()?.extract().ok()).collect());
        let keys = keys.filter(|k| KEYS.iter().all(|want| k.iter().any(|k| k == want)));
        if !is_space(&space, "Dict")? || keys.is_none() {
            return Err(refuse(format!(
                "the env's observation space must be a Dict with `observation`, \
                 `achieved_goal` and `desired_goal` (the goal-env convention); got {}",
                space.repr()?
            )));
        }
        let part = |key: &str| -> PyResult<usize> {
            box_dim(
                &space.get_item(key)?,
                &format!("the observation space's `{key}`"),
            )
        };
        let (obs_dim, goal_dim) = (part("observation")?, part("achieved_goal")?);
        if part("desired_goal")? != goal_dim {
            return Err(refuse(
                "the observation space's `achieved_goal` and `desired_goal` differ in size",
            ));
        }
        let action = env.getattr("action_space")?;
        let action_dim = box_dim(&action, "the action space")?;
        let bound = |which: &str| -> PyResult<Vec<f32>> {
            let b = np.call_method1("asarray", (action.getattr(which)?, "float32"))?;
            let b = b.call_method0("ravel")?;
            let b = b.cast::<PyArray1<f32>>()?;
            Ok(b.readonly().as_slice()?.to_vec())
        };
        let (low, high) = (bound("low")?, bound("high")?);
        if low
            .iter()
            .zip(&high)
            .any(|(l, h)| !l.is_finite() || !h.is_finite() || l >= h)
        {
            return Err(refuse(format!(
                "the action space's bounds must be finite, low below high; got {}",
                action.repr()?
            )));
        }
        let from_spec: Option<usize> = env
            .getattr("spec")
            .ok()
            .filter(|s| !s.is_none())
            .and_then(|s| s.getattr("max_episode_steps").ok()?.extract().ok());
        let max_episode_steps = max_episode_steps.or(from_spec).ok_or_else(|| {
            refuse(
                "the env has no step limit (env.spec.max_episode_steps): pass \
                 max_episode_steps=",
            )
        })?;
        if max_episode_steps == 0 {
            return Err(refuse("max_episode_steps must be >= 1"));
        }
        let unwrapped = env.getattr("unwrapped")?;
        if !unwrapped.hasattr("compute_reward")? {
            return Err(refuse(
                "the env has no compute_reward(achieved_goal, desired_goal, info): HER and \
                 hgb's success test need it",
            ));
        }
        let mut bridge = GymEnv {
            env,
            unwrapped,
            np,
            name,
            spec: EnvSpec {
                obs_dim,
                goal_dim,
                action_dim,
                action_bound: 1.0,
                max_episode_steps,
            },
            low,
            high,
            success_reward: 0.0,
            failure_reward: 0.0,
            steps: 0,
            running: false,
            failure: Failure::default(),
            stop,
        };
        // the env's reward at a goal, and far from it, in one vectorised call
        let goal = vec![0.0f32; goal_dim];
        let far = vec![FAR; goal_dim];
        let r = bridge.rewards(&[(&goal, &goal), (&far, &goal)])?;
        if r[0] == r[1] {
            return Err(refuse(format!(
                "compute_reward gives {} at the goal and {FAR} away from it alike: hgb reads \
                 success from the env's reward, and cannot here",
                r[0]
            )));
        }
        (bridge.success_reward, bridge.failure_reward) = (r[0], r[1]);
        Ok(bridge)
    }

    /// Where the first Python exception the env raises in the run (or a refusal of what it
    /// returned) is kept, to raise when the run has stopped.
    pub fn failure(&self) -> Failure {
        self.failure.clone()
    }

    /// Keeps `e` (the first one) and gives the run its message.
    fn fail(&self, e: PyErr) -> EnvError {
        let message = e.to_string();
        self.failure.0.borrow_mut().get_or_insert(e);
        EnvError::Failed(message)
    }

    /// `compute_reward` of each pair, in one call: `[n, goal_dim]` arrays in, `[n]` out.
    fn rewards(&self, pairs: &[(&[f32], &[f32])]) -> PyResult<Vec<f64>> {
        let py = self.env.py();
        let n = pairs.len();
        let dim = self.spec.goal_dim;
        let stack = |side: usize| -> PyResult<Bound<'py, PyArray2<f32>>> {
            let flat: Vec<f32> = pairs
                .iter()
                .flat_map(|p| if side == 0 { p.0 } else { p.1 })
                .copied()
                .collect();
            PyArray1::from_vec(py, flat).reshape([n, dim])
        };
        let info = PyList::new(py, (0..n).map(|_| PyDict::new(py)))?;
        let r = self
            .unwrapped
            .call_method1("compute_reward", (stack(0)?, stack(1)?, info))?;
        let r = self.np.call_method1("asarray", (r, "float64"))?;
        let shape: Vec<usize> = r.getattr("shape")?.extract()?;
        if shape != [n] {
            return Err(refuse(format!(
                "compute_reward of [{n}, {dim}] goals returned shape {shape:?}, not [{n}]: \
                 it must be vectorised over the leading axis, as SB3's HerReplayBuffer calls \
                 it"
            )));
        }
        let r = r.cast::<PyArray1<f64>>()?.readonly();
        let r = r.as_slice()?.to_vec();
        if let Some(bad) = r.iter().find(|r| !r.is_finite()) {
            return Err(refuse(format!("compute_reward returned {bad}")));
        }
        Ok(r)
    }

    /// Whether the env's reward `r` marks success, refusing a reward that is neither its
    /// reward at the goal nor far from it.
    fn succeeded(&self, r: f64) -> PyResult<bool> {
        if r == self.success_reward {
            Ok(true)
        } else if r == self.failure_reward {
            Ok(false)
        } else {
            Err(refuse(format!(
                "compute_reward returned {r}, which is neither its reward at the goal ({}) \
                 nor far from it ({}): hgb reads success from a sparse reward; use the \
                 env's sparse version",
                self.success_reward, self.failure_reward
            )))
        }
    }

    /// One of the observation dict's parts as `f32`, refusing another size or a
    /// non-finite value.
    fn part(&self, obs: &Bound<'py, PyAny>, key: &str, dim: usize) -> PyResult<Vec<f32>> {
        let a = self
            .np
            .call_method1("asarray", (obs.get_item(key)?, "float32"))?;
        let a = a.call_method0("ravel")?;
        let a = a.cast::<PyArray1<f32>>()?.readonly();
        let v = a.as_slice()?.to_vec();
        if v.len() != dim {
            return Err(refuse(format!(
                "the observation's `{key}` has {} numbers, not the {dim} of its space",
                v.len()
            )));
        }
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(refuse(format!("the observation's `{key}` holds {bad}")));
        }
        Ok(v)
    }

    fn obs(&self, obs: &Bound<'py, PyAny>) -> PyResult<Obs> {
        let s = self.spec;
        Ok(Obs {
            observation: self.part(obs, "observation", s.obs_dim)?,
            achieved_goal: self.part(obs, "achieved_goal", s.goal_dim)?,
            desired_goal: self.part(obs, "desired_goal", s.goal_dim)?,
        })
    }

    fn try_reset(&mut self, seed: u32) -> PyResult<Obs> {
        let py = self.env.py();
        let kwargs = PyDict::new(py);
        kwargs.set_item("seed", seed)?;
        let out = self.env.call_method("reset", (), Some(&kwargs))?;
        let obs = self.obs(&out.get_item(0)?)?;
        self.steps = 0;
        self.running = true;
        Ok(obs)
    }

    fn try_step(&mut self, action: &[f32]) -> PyResult<Step> {
        let py = self.env.py();
        if let Err(e) = py.check_signals() {
            // Ctrl-C: the run stops after this episode, with a checkpoint
            if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                self.stop.store(libc::SIGINT as usize, Ordering::SeqCst);
            } else {
                return Err(e);
            }
        }
        let scaled: Vec<f32> = action
            .iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(a, (l, h))| l + (a.clamp(-1.0, 1.0) + 1.0) * 0.5 * (h - l))
            .collect();
        let out = self
            .env
            .call_method1("step", (PyArray1::from_vec(py, scaled),))?;
        let (obs, reward, env_terminated, env_truncated, info): (
            Bound<'py, PyAny>,
            f64,
            bool,
            bool,
            Bound<'py, PyAny>,
        ) = out.extract().map_err(|e| {
            refuse(format!(
                "the env's step must return (observation, reward, terminated, truncated, \
                 info): {e}"
            ))
        })?;
        let obs = self.obs(&obs)?;
        if !reward.is_finite() {
            return Err(refuse(format!(
                "the env's step returned the reward {reward}"
            )));
        }
        let reported = ["is_success", "success"]
            .iter()
            .find_map(|k| info.get_item(k).ok())
            .map(|v| v.is_truthy())
            .transpose()?;
        let success = match reported {
            Some(s) => s,
            None => {
                let r = self.rewards(&[(&obs.achieved_goal, &obs.desired_goal)])?;
                self.succeeded(r[0])?
            }
        };
        self.steps += 1;
        let truncated = !success
            && (env_terminated || env_truncated || self.steps >= self.spec.max_episode_steps);
        self.running = !(success || truncated);
        Ok(Step {
            obs,
            reward: if success { 0.0 } else { -1.0 },
            terminated: success,
            truncated,
        })
    }

    /// Success of each pair by `compute_reward`, in one call.
    fn successes(&self, pairs: &[(&[f32], &[f32])]) -> PyResult<Vec<bool>> {
        self.rewards(pairs)?
            .into_iter()
            .map(|r| self.succeeded(r))
            .collect()
    }
}

impl GoalEnv for GymEnv<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn spec(&self) -> EnvSpec {
        self.spec
    }

    fn reset(&mut self, rng: &mut Rng) -> Result<Obs, EnvError> {
        let seed = rng.random::<u32>();
        self.try_reset(seed).map_err(|e| self.fail(e))
    }

    fn step(&mut self, action: &[f32]) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        if let Some(e) = self.failure.0.borrow().as_ref() {
            return Err(EnvError::Failed(e.to_string()));
        }
        if action.len() != self.spec.action_dim || action.iter().any(|a| !a.is_finite()) {
            return Err(EnvError::InvalidAction {
                action: action.to_vec(),
                reason: format!("{} finite numbers expected", self.spec.action_dim),
            });
        }
        self.try_step(action).map_err(|e| self.fail(e))
    }

    fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
        if self.compute_terminated(achieved, desired) {
            0.0
        } else {
            -1.0
        }
    }

    /// A failure here is kept and raised when the run stops, and the pair counts as no
    /// success (the trait's answer cannot fail; the next step reports it).
    fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool {
        match self.successes(&[(achieved, desired)]) {
            Ok(s) => s[0],
            Err(e) => {
                self.fail(e);
                false
            }
        }
    }

    fn compute_outcomes(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<(f32, bool)>, EnvError> {
        let s = self.successes(pairs).map_err(|e| self.fail(e))?;
        Ok(s.into_iter()
            .map(|s| (if s { 0.0 } else { -1.0 }, s))
            .collect())
    }

    /// The euclidean distance between goals, walls and joints ignored (as PointEnv's).
    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        hgb_core::graph::euclidean(a, b)
    }

    fn random_action(&self, rng: &mut Rng) -> Vec<f32> {
        uniform_action(self.spec.action_dim, rng)
    }
}

/// What a finished run on a Gymnasium env keeps of it (`config.toml`'s `[run.gym]`): its
/// spaces, and the euclidean distance between goals as its true distance. `hgb.load`'s agent
/// acts, plans and measures with it; it cannot be stepped (the simulator is Python's).
pub struct GoalSpace {
    id: String,
    spec: EnvSpec,
}

impl GoalSpace {
    pub fn of(recorded: &hgb::run::config::GymEnv) -> Self {
        GoalSpace {
            id: recorded.id.clone(),
            spec: recorded.spec(),
        }
    }

    fn not_here(&self) -> EnvError {
        EnvError::Failed(format!(
            "`{}` is recorded here, not loaded: step it from Python (hgb.train, hgb.resume)",
            self.id
        ))
    }
}

impl GoalEnv for GoalSpace {
    fn name(&self) -> &str {
        &self.id
    }

    fn spec(&self) -> EnvSpec {
        self.spec
    }

    fn reset(&mut self, _rng: &mut Rng) -> Result<Obs, EnvError> {
        Err(self.not_here())
    }

    fn step(&mut self, _action: &[f32]) -> Result<Step, EnvError> {
        Err(self.not_here())
    }

    /// Unknown without the env: never asked by a loaded agent, which does not step.
    fn compute_reward(&self, _achieved: &[f32], _desired: &[f32]) -> f32 {
        -1.0
    }

    /// Unknown without the env: never asked by a loaded agent, which does not step.
    fn compute_terminated(&self, _achieved: &[f32], _desired: &[f32]) -> bool {
        false
    }

    fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        hgb_core::graph::euclidean(a, b)
    }

    fn random_action(&self, rng: &mut Rng) -> Vec<f32> {
        uniform_action(self.spec.action_dim, rng)
    }
}
