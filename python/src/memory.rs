//! `hgb._hgb.Memory` and `hgb._hgb.Route`: hgb's map and planner ([`hgb_core::memory`]) over a
//! distance written in Python. The Python half (`hgb.Memory`, `hgb.Planner`) shapes the
//! arrays and documents the methods.
//!
//! The distance is any callable taking two `[n, d]` float32 arrays (from, to) and returning
//! `n` distances; the memory calls it once per batch (a candidate's distances to and from
//! every node are one call). An answer of another shape, NaN or a negative number, or an
//! exception, is a `ValueError` naming what was wrong (the exception as its cause), and the
//! memory is left as it was.

use std::cell::RefCell;

use hgb_core::distance::{Distance, DistanceKind, KnownPairs};
use hgb_core::env::GoalEnv;
use hgb_core::graph::NodeIndex;
use hgb_core::graph_file::GraphFile;
use hgb_core::memory::{Memory as Core, Route as CoreRoute};
use hgb_core::planner::PlannerConfig;
use hgb_core::sgm::{Considered, SgmConfig};
use hgb_envs::PointEnv;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

use crate::{core_err, matrix};

/// `numpy.ascontiguousarray`, looked up once.
static CONTIGUOUS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// A Python callable as a [`Distance`]; the exception it raised, if any, is kept for the
/// error Python sees.
struct PyDistance<'a, 'py> {
    f: &'a Bound<'py, PyAny>,
    raised: RefCell<Option<PyErr>>,
}

impl<'a, 'py> PyDistance<'a, 'py> {
    fn new(f: &'a Bound<'py, PyAny>) -> Self {
        PyDistance {
            f,
            raised: RefCell::new(None),
        }
    }

    /// The Python exception of `e`, an error met with this distance: a `ValueError` whose
    /// cause is the distance's own exception when it raised one.
    fn error(&self, e: hgb_core::Error) -> PyErr {
        match (&e, self.raised.take()) {
            (hgb_core::Error::Distance(_), cause) => {
                let err = PyValueError::new_err(e.to_string());
                err.set_cause(self.f.py(), cause);
                err
            }
            _ => core_err(e),
        }
    }

    fn call(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>, String> {
        let py = self.f.py();
        let dim = pairs[0].0.len();
        if let Some((i, _)) =
            (pairs.iter().enumerate()).find(|(_, (a, b))| a.len() != dim || b.len() != dim)
        {
            let (a, b) = pairs[i];
            return Err(format!(
                "pair {i} has states of {} and {} numbers, the first pair's {dim}: every state \
                 (and goal) the memory is given must have as many",
                a.len(),
                b.len()
            ));
        }
        let n = pairs.len();
        let (mut a, mut b) = (Vec::with_capacity(n * dim), Vec::with_capacity(n * dim));
        for (from, to) in pairs {
            a.extend_from_slice(from);
            b.extend_from_slice(to);
        }
        let (a, b) = (matrix(py, a, dim), matrix(py, b, dim));
        let (a, b) = (a.map_err(|e| e.to_string())?, b.map_err(|e| e.to_string())?);
        let out = self.f.call1((a, b)).map_err(|e| {
            let message = format!("the distance raised {e}");
            *self.raised.borrow_mut() = Some(e);
            message
        })?;
        // a contiguous float32 array (what a numpy or torch distance returns) is read as it is
        let out = match out.cast_into::<numpy::PyArrayDyn<f32>>() {
            Ok(array) if array.is_contiguous() => array,
            other => {
                let out = other.map_or_else(|e| e.into_inner(), Bound::into_any);
                let contiguous = CONTIGUOUS
                    .import(py, "numpy", "ascontiguousarray")
                    .map_err(|e| e.to_string())?;
                contiguous
                    .call1((out, "float32"))
                    .map_err(|e| {
                        format!("the distance returned something that is not numbers ({e})")
                    })?
                    .cast_into::<numpy::PyArrayDyn<f32>>()
                    .map_err(|e| e.to_string())?
            }
        };
        let shape = out.shape().to_vec();
        if shape != [n] {
            return Err(format!(
                "the distance returned shape {shape:?} for {n} pairs; one distance per pair, \
                 shape [{n}], expected"
            ));
        }
        out.to_vec().map_err(|e| e.to_string())
    }
}

impl Distance for PyDistance<'_, '_> {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> hgb_core::Result<Vec<f32>> {
        if pairs.is_empty() {
            return Ok(Vec::new());
        }
        self.call(pairs).map_err(hgb_core::Error::Distance)
    }
}

/// The config of a memory: the defaults of `kind`'s thresholds, then `options`, each a field
/// of `[sgm]` or `[planner]` by its name (`tau`, `max_tries`, `fallback`, ...).
fn configs(
    py: Python<'_>,
    kind: DistanceKind,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<(SgmConfig, PlannerConfig)> {
    let t = kind.default_thresholds();
    let sgm = SgmConfig {
        tau: t.tau,
        max_distance: t.max_distance,
        clip_twc: t.clip_twc,
        ..SgmConfig::default()
    };
    let planner = PlannerConfig {
        close_enough: t.close_enough,
        ..PlannerConfig::default()
    };
    let as_map = |v: serde_json::Value| match v {
        serde_json::Value::Object(m) => m,
        _ => unreachable!("a config section is a table"),
    };
    let (mut sgm, mut planner) = (
        as_map(serde_json::to_value(sgm).expect("a config is plain data")),
        as_map(serde_json::to_value(planner).expect("a config is plain data")),
    );
    if let Some(options) = options {
        let dumps = py.import("json")?.getattr("dumps")?;
        for (key, value) in options.iter() {
            let key: String = key.extract()?;
            let text: String = dumps.call1((value,))?.extract()?;
            let value: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| PyValueError::new_err(format!("option {key}: {e}")))?;
            let section = if sgm.contains_key(&key) {
                &mut sgm
            } else if planner.contains_key(&key) {
                &mut planner
            } else {
                let names: Vec<&String> = sgm.keys().chain(planner.keys()).collect();
                return Err(PyValueError::new_err(format!(
                    "unknown option `{key}`; the memory's options are the fields of [sgm] \
                     and [planner]: {names:?}"
                )));
            };
            section.insert(key, value);
        }
    }
    let refused = |what: &str, e: serde_json::Error| {
        PyValueError::new_err(format!("the memory's {what} options: {e}"))
    };
    Ok((
        serde_json::from_value(sgm.into()).map_err(|e| refused("[sgm]", e))?,
        serde_json::from_value(planner.into()).map_err(|e| refused("[planner]", e))?,
    ))
}

fn kind_of(name: &str) -> PyResult<DistanceKind> {
    DistanceKind::ALL
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = DistanceKind::ALL.iter().map(|k| k.name()).collect();
            PyValueError::new_err(format!("kind {name:?}: one of {names:?} expected"))
        })
}

/// A state given as one row of numbers.
fn state<'a>(what: &str, a: &'a PyReadonlyArray1<'_, f32>) -> PyResult<&'a [f32]> {
    let v = a
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: {bad} is not finite"
        )));
    }
    Ok(v)
}

/// `[n, d]` states as rows, refusing non-finite values and another width than the graph's.
fn states<'a>(memory: &Core, a: &'a PyReadonlyArray2<'_, f32>) -> PyResult<Vec<&'a [f32]>> {
    let [_, d] = a.shape() else {
        unreachable!("a 2-d array")
    };
    let graph = memory.graph();
    if graph.node_count() > 0 && *d != graph.state_dim() {
        return Err(PyValueError::new_err(format!(
            "states of {d} numbers, but the memory's have {}",
            graph.state_dim()
        )));
    }
    let v = crate::rows("states", a, *d)?;
    Ok(v.chunks(*d).collect())
}

fn node(id: usize) -> NodeIndex {
    NodeIndex::new(id)
}

/// Edges as `(from id, to id)`.
type Edges = Vec<(usize, usize)>;

fn ids(edges: &[(NodeIndex, NodeIndex)]) -> Edges {
    edges.iter().map(|(a, b)| (a.index(), b.index())).collect()
}

/// What a memory measures with.
enum Source {
    /// A Python callable.
    Python(Py<PyAny>),
    /// The string `"true"`: the PointEnv variant's own true distance, hgb's `true` kind.
    True(Box<PointEnv>),
}

impl Source {
    fn of(distance: Py<PyAny>, py: Python<'_>, env: &str) -> PyResult<Self> {
        match distance.extract::<String>(py) {
            Ok(name) if name == "true" => {
                let config = hgb::run::config::env_config(env).map_err(crate::py_err)?;
                let env = PointEnv::new(config).map_err(|e| crate::py_err(e.into()))?;
                Ok(Source::True(Box::new(env)))
            }
            Ok(name) => Err(PyValueError::new_err(format!(
                "distance {name:?}: a callable d(a, b), or \"true\" for a PointEnv variant's \
                 own distance"
            ))),
            Err(_) if distance.bind(py).is_callable() => Ok(Source::Python(distance)),
            Err(_) => Err(PyValueError::new_err(
                "distance: a callable d(a, b) on two [n, d] arrays expected",
            )),
        }
    }
}

/// hgb's map over a Python distance: the SGM, Dijkstra, cleanup and rebuilds.
#[pyclass(module = "hgb._hgb", unsendable)]
pub struct Memory {
    memory: Core,
    distance: Source,
    env: String,
    kind: DistanceKind,
}

impl Memory {
    /// Runs `f` on the memory with the distance; on an error the memory is as it was.
    fn with<T>(
        &mut self,
        py: Python<'_>,
        f: impl FnOnce(&mut Core, &dyn Distance) -> hgb_core::Result<T>,
    ) -> PyResult<T> {
        match &self.distance {
            Source::Python(d) => {
                let d = d.bind(py).clone();
                let d = PyDistance::new(&d);
                f(&mut self.memory, &d).map_err(|e| d.error(e))
            }
            Source::True(env) => {
                let d = |a: &[f32], b: &[f32]| env.true_distance(a, b);
                f(&mut self.memory, &d).map_err(core_err)
            }
        }
    }
}

#[pymethods]
impl Memory {
    #[new]
    #[pyo3(signature = (distance, env, kind, options=None))]
    fn new(
        py: Python<'_>,
        distance: Py<PyAny>,
        env: String,
        kind: &str,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let kind = kind_of(kind)?;
        let (sgm, planner) = configs(py, kind, options)?;
        Ok(Memory {
            memory: Core::new(sgm, planner).map_err(core_err)?,
            distance: Source::of(distance, py, &env)?,
            env,
            kind,
        })
    }

    /// A memory holding the graph of `text` (graph.json), its env and kind from the file.
    #[staticmethod]
    #[pyo3(signature = (distance, text, options=None))]
    fn from_json(
        py: Python<'_>,
        distance: Py<PyAny>,
        text: &str,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let file = GraphFile::from_json(text).map_err(core_err)?;
        let (sgm, planner) = configs(py, file.distance, options)?;
        Ok(Memory {
            memory: Core::from_json(text, sgm, planner).map_err(core_err)?,
            distance: Source::of(distance, py, &file.env)?,
            env: file.env,
            kind: file.distance,
        })
    }

    /// Offers each state in turn; returns, per state, the node now standing for it (new or
    /// the one it was redundant with), or -1 where a veto kept it out. On an error the memory
    /// is as it was before the call.
    fn add(&mut self, py: Python<'_>, states: PyReadonlyArray2<'_, f32>) -> PyResult<Vec<i64>> {
        let rows = self::states(&self.memory, &states)?;
        let before = (rows.len() > 1).then(|| self.memory.clone());
        let out = self.with(py, |m, d| {
            rows.iter()
                .map(|s| {
                    Ok(match m.add(s, d)? {
                        Considered::Added(n) | Considered::Redundant(n) => n.index() as i64,
                        Considered::Vetoed => -1,
                    })
                })
                .collect()
        });
        if let (Err(_), Some(before)) = (&out, before) {
            self.memory = before;
        }
        out
    }

    /// Rebuilds the graph from `states`; the vetoes hold.
    fn rebuild(&mut self, py: Python<'_>, states: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        let [_, d] = states.shape() else {
            unreachable!("a 2-d array")
        };
        let rows: Vec<&[f32]> = crate::rows("states", &states, *d)?.chunks(*d).collect();
        self.with(py, |m, dist| m.rebuild(rows.iter().copied(), dist))
    }

    /// The waypoints from `start` to `goal` as node ids, start node first; `None` when there
    /// is no plan (head for the goal).
    fn plan(
        &mut self,
        py: Python<'_>,
        start: PyReadonlyArray1<'_, f32>,
        goal: PyReadonlyArray1<'_, f32>,
    ) -> PyResult<Option<Vec<usize>>> {
        let (start, goal) = (state("start", &start)?, state("goal", &goal)?);
        let plan = self.with(py, |m, d| m.plan(start, goal, d))?;
        Ok(plan.map(|p| p.waypoints().iter().map(|n| n.index()).collect()))
    }

    /// Reports that the edge `from -> to` could not be travelled: removed both ways;
    /// returns the edges removed.
    fn failed(&mut self, py: Python<'_>, from: usize, to: usize) -> PyResult<Vec<(usize, usize)>> {
        for id in [from, to] {
            if self.memory.graph().state(node(id)).is_none() {
                return Err(PyValueError::new_err(format!("no node {id} in the memory")));
            }
        }
        let removed = self.with(py, |m, d| m.failed(node(from), node(to), d))?;
        Ok(ids(&removed))
    }

    /// The number of nodes.
    fn __len__(&self) -> usize {
        self.memory.graph().node_count()
    }

    /// The state of node `id`.
    fn state<'py>(&self, py: Python<'py>, id: usize) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let s = self
            .memory
            .graph()
            .state(node(id))
            .ok_or_else(|| PyValueError::new_err(format!("no node {id} in the memory")))?;
        Ok(PyArray1::from_slice(py, s))
    }

    /// `(ids [n], states [n, d], edges [e, 2] as ids, weights [e])`.
    #[allow(clippy::type_complexity)]
    fn arrays<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<i64>>,
        Bound<'py, numpy::PyArray2<f32>>,
        Bound<'py, numpy::PyArray2<i64>>,
        Bound<'py, PyArray1<f32>>,
    )> {
        let graph = self.memory.graph();
        let dim = graph.state_dim();
        let (mut ids, mut states) = (Vec::new(), Vec::new());
        for (n, s) in graph.nodes() {
            ids.push(n.index() as i64);
            states.extend_from_slice(s);
        }
        let (mut edges, mut weights) = (Vec::new(), Vec::new());
        for (a, b, w) in graph.edges() {
            edges.extend([a.index() as i64, b.index() as i64]);
            weights.push(w);
        }
        let edges = PyArray1::from_vec(py, edges).reshape([weights.len(), 2])?;
        let states = PyArray1::from_vec(py, states).reshape([ids.len(), dim])?;
        Ok((
            PyArray1::from_vec(py, ids),
            states,
            edges,
            PyArray1::from_vec(py, weights),
        ))
    }

    /// The graph as graph.json text.
    fn to_json(&self) -> String {
        self.memory.to_file(&self.env, self.kind).to_json()
    }

    #[getter]
    fn env(&self) -> String {
        self.env.clone()
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.kind.name()
    }

    /// The options in force: `{name: value}` over `[sgm]` and `[planner]`.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let mut all = serde_json::Map::new();
        for section in [
            serde_json::to_value(self.memory.sgm().config()),
            serde_json::to_value(self.memory.planner()),
        ] {
            if let Ok(serde_json::Value::Object(m)) = section {
                all.extend(m);
            }
        }
        let text = serde_json::Value::Object(all).to_string();
        py.import("json")?.getattr("loads")?.call1((text,))
    }
}

/// One episode's way through a memory ([`hgb_core::memory::Route`]).
///
/// The distance is taken as fixed over the route (an episode, with the agent not training
/// within it, as hgb's runner takes it): the nodes' distances to the goal are computed once
/// and read again at every step that localises (every step without a plan), where they were
/// half the pairs.
#[pyclass(module = "hgb._hgb", unsendable)]
pub struct Route {
    route: CoreRoute,
    /// The pairs to the goal computed so far.
    to_goal: KnownPairs,
}

impl Default for Route {
    fn default() -> Self {
        Route {
            route: CoreRoute::default(),
            to_goal: KnownPairs::new(true),
        }
    }
}

#[pymethods]
impl Route {
    #[new]
    fn new() -> Self {
        Route::default()
    }

    /// The waypoint to head for from `here` towards `goal` (a node id), planning when there
    /// is no plan; `None`: head for the goal.
    #[pyo3(signature = (memory, here, goal, cleanup=true))]
    fn waypoint(
        &mut self,
        py: Python<'_>,
        memory: &mut Memory,
        here: PyReadonlyArray1<'_, f32>,
        goal: PyReadonlyArray1<'_, f32>,
        cleanup: bool,
    ) -> PyResult<Option<usize>> {
        let (here, goal) = (state("state", &here)?, state("goal", &goal)?);
        let (route, to_goal) = (&mut self.route, &self.to_goal);
        let w = memory.with(py, |m, d| {
            let read = to_goal.reading_to(d, goal);
            route.waypoint(m, here, goal, &read, d, cleanup)
        })?;
        Ok(w.map(|n| n.index()))
    }

    /// After a step that ended in `here`: whether it reached the waypoint, and past
    /// `max_tries` misses the failed edge reported (with `cleanup`; without it the route
    /// gives up for the episode); returns the edges removed.
    #[pyo3(signature = (memory, here, cleanup=true))]
    fn stepped(
        &mut self,
        py: Python<'_>,
        memory: &mut Memory,
        here: PyReadonlyArray1<'_, f32>,
        cleanup: bool,
    ) -> PyResult<(Option<bool>, Edges)> {
        let here = state("state", &here)?;
        let route = &mut self.route;
        let (reached, removed) = memory.with(py, |m, d| {
            let reached = m.reached(route, here, d)?;
            Ok((reached, route.stepped(m, reached, cleanup, d)?))
        })?;
        Ok((reached, ids(&removed)))
    }

    /// `{plans, waypoints_reached, removed, first_plan, first_ends}` so far.
    fn log<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let log = self.route.log();
        let out = PyDict::new(py);
        out.set_item("plans", log.plans)?;
        out.set_item("waypoints_reached", log.waypoints_reached)?;
        out.set_item("removed", ids(&log.removed))?;
        let first: Option<Vec<usize>> =
            (log.first_plan.as_ref()).map(|p| p.iter().map(|n| n.index()).collect());
        out.set_item("first_plan", first)?;
        let ends =
            (log.first_ends).map(|e| (e.start.map(|n| n.index()), e.goal.map(|n| n.index())));
        out.set_item("first_ends", ends)?;
        Ok(out)
    }
}
