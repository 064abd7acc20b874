//! The map and the planner as one component any agent can drive: a Sparse Graphical Memory
//! ([`crate::sgm`]) grown from the states it is offered, Dijkstra over it ([`crate::planner`]),
//! cleanup of the edges an agent fails to travel, and rebuilds, all measured with a
//! [`Distance`] the caller gives (the true distance, hgb's critic, another library's, a
//! user's own).
//!
//! [`Memory`] is the map; [`Route`] is one episode's way through it: it plans at the start,
//! moves on when a waypoint is reached, heads for the goal when there is no plan, and reports
//! an edge it failed to travel to the memory. hgb's own agent ([`crate::agent`]) runs its
//! episodes on these two; the Python package's `hgb.Memory` and `hgb.Planner` are the same.
//!
//! Every distance the memory asks for is checked: one number per pair, none NaN or negative
//! ([`Error::Distance`]). A refused or failed distance leaves the memory as it was.
//!
//! # Example
//!
//! Points on a line, one unit apart, and an agent that moves one unit a step towards the
//! waypoint it is given:
//!
//! ```
//! use hgb_core::graph::euclidean;
//! use hgb_core::memory::{Memory, Route};
//! use hgb_core::planner::PlannerConfig;
//! use hgb_core::sgm::SgmConfig;
//!
//! let sgm = SgmConfig { tau: 0.4, max_distance: 1.5, ..SgmConfig::default() };
//! let mut memory = Memory::new(sgm, PlannerConfig::default())?;
//! let line: Vec<Vec<f32>> = (0..6).map(|x| vec![x as f32, 0.0]).collect();
//! memory.rebuild(line.iter().map(|s| &s[..]), &euclidean)?;
//! assert_eq!(memory.graph().node_count(), 6);
//!
//! // a plan from near 0 to near 5: every node on the way
//! let plan = memory.plan(&[0.1, 0.0], &[4.9, 0.0], &euclidean)?.expect("a path");
//! assert_eq!(plan.waypoints().len(), 6);
//!
//! // an episode: head for each waypoint in turn, then for the goal
//! let (mut here, goal) = (vec![0.1f32, 0.0], [4.9f32, 0.0]);
//! let mut route = Route::new();
//! for _ in 0..10 {
//!     let target = match route.waypoint(&mut memory, &here, &goal, &euclidean, &euclidean, true)? {
//!         Some(w) => memory.graph().state(w).unwrap().to_vec(),
//!         None => goal.to_vec(),
//!     };
//!     here[0] += (target[0] - here[0]).clamp(-1.0, 1.0);
//!     let reached = memory.reached(&route, &here, &euclidean)?;
//!     route.stepped(&mut memory, reached, true, &euclidean)?;
//! }
//! assert!((here[0] - 4.9).abs() < 1e-6);
//! assert_eq!(route.log().waypoints_reached, 6);
//! # Ok::<(), hgb_core::Error>(())
//! ```

use petgraph::stable_graph::NodeIndex;

use crate::distance::{Distance, DistanceKind};
use crate::error::{Error, Result};
use crate::graph::Graph;
use crate::graph_file::GraphFile;
use crate::planner::{Ends, Fallback, Plan, PlannerConfig};
use crate::sgm::{Considered, Sgm, SgmConfig};

/// The map: the Sparse Graphical Memory and how plans are made and followed on it.
#[derive(Debug, Clone)]
pub struct Memory {
    sgm: Sgm,
    planner: PlannerConfig,
}

impl Memory {
    /// An empty memory; refuses parameters out of range.
    pub fn new(sgm: SgmConfig, planner: PlannerConfig) -> Result<Self> {
        sgm.validate()?;
        planner.validate()?;
        Ok(Memory::from_parts(Sgm::new(sgm), planner))
    }

    /// A memory of an existing SGM (a restored or hand-edited one).
    pub fn from_parts(sgm: Sgm, planner: PlannerConfig) -> Self {
        Memory { sgm, planner }
    }

    /// A memory holding the graph of a `graph.json` text (its node-to-node distances are
    /// computed when the next state is offered); refuses a file that is not one, and
    /// parameters out of range.
    pub fn from_json(text: &str, sgm: SgmConfig, planner: PlannerConfig) -> Result<Self> {
        let (_, graph) = GraphFile::read(text)?;
        let mut memory = Memory::new(sgm, planner)?;
        *memory.sgm.graph_mut() = graph;
        Ok(memory)
    }

    /// The graph in the `graph.json` form the command line reads: built on `env`, its
    /// weights from a distance of `kind`. The vetoes are not in it (they are in a run's
    /// checkpoint).
    pub fn to_file(&self, env: &str, kind: DistanceKind) -> GraphFile {
        GraphFile::from_graph(self.sgm.graph(), env, kind)
    }

    /// The graph.
    pub fn graph(&self) -> &Graph {
        self.sgm.graph()
    }

    /// The SGM: its parameters, vetoes and node-to-node distances.
    pub fn sgm(&self) -> &Sgm {
        &self.sgm
    }

    /// The SGM, for hand edits and restoring a checkpoint.
    pub fn sgm_mut(&mut self) -> &mut Sgm {
        &mut self.sgm
    }

    /// How plans are made and followed.
    pub fn planner(&self) -> &PlannerConfig {
        &self.planner
    }

    /// Changes how plans are made and followed; refuses parameters out of range.
    pub fn set_planner(&mut self, planner: PlannerConfig) -> Result<()> {
        planner.validate()?;
        self.planner = planner;
        Ok(())
    }

    /// Offers a state: the TWC insertion ([`Sgm::consider`]).
    pub fn add(&mut self, state: &[f32], d: &dyn Distance) -> Result<Considered> {
        self.sgm.consider(state, &Checked(d))
    }

    /// Rebuilds the graph from `states` ([`Sgm::rebuild`]); the vetoes hold. On an error the
    /// memory is as it was.
    pub fn rebuild<'s>(
        &mut self,
        states: impl IntoIterator<Item = &'s [f32]>,
        d: &dyn Distance,
    ) -> Result<()> {
        let mut sgm = self.sgm.clone();
        sgm.rebuild(states, &Checked(d))?;
        self.sgm = sgm;
        Ok(())
    }

    /// The nodes nearest to `start` and to `goal`, each within `planner.close_enough`
    /// ([`Plan::localise`]: one batch of distances).
    pub fn localise(&self, start: &[f32], goal: &[f32], d: &dyn Distance) -> Result<Ends> {
        Plan::localise(
            self.sgm.graph(),
            start,
            goal,
            &Checked(d),
            self.planner.close_enough,
        )
    }

    /// A plan from `start` to `goal`: localise both, then Dijkstra between their nodes, or
    /// with `planner.fallback = "nearest"` towards the node nearest to the goal that the start
    /// can reach. `None`: head for the goal itself.
    pub fn plan(&self, start: &[f32], goal: &[f32], d: &dyn Distance) -> Result<Option<Plan>> {
        let ends = self.localise(start, goal, d)?;
        match Plan::between(self.sgm.graph(), ends) {
            Some(plan) => Ok(Some(plan)),
            None => self.fallback(ends, goal, d),
        }
    }

    /// What to head for without a path between `ends` (`planner.fallback`).
    fn fallback(&self, ends: Ends, goal: &[f32], d: &dyn Distance) -> Result<Option<Plan>> {
        match self.planner.fallback {
            Fallback::Goal => Ok(None),
            Fallback::Nearest => Plan::toward(self.sgm.graph(), ends, goal, &Checked(d)),
        }
    }

    /// Whether `state` has reached `waypoint`: within `planner.close_enough` by `d` (the
    /// distance the memory plans with, or a stricter one, as hgb's `planner.reached =
    /// "success"`). `false` for a node the graph no longer has.
    pub fn at(&self, state: &[f32], waypoint: NodeIndex, d: &dyn Distance) -> Result<bool> {
        match self.sgm.graph().state(waypoint) {
            Some(w) => Ok(Checked(d).one(state, w)? <= self.planner.close_enough),
            None => Ok(false),
        }
    }

    /// Whether the state an agent is in after a step has reached the waypoint `route` heads
    /// for ([`Memory::at`]); `None` when it heads for no waypoint.
    pub fn reached(&self, route: &Route, state: &[f32], d: &dyn Distance) -> Result<Option<bool>> {
        route.target.map(|w| self.at(state, w, d)).transpose()
    }

    /// Reports that an agent failed to travel the edge `from -> to` (cleanup): the edge is
    /// removed both ways and, with `planner.keep_removed_after`, the removal is counted
    /// against the places it joins and kept through growth and rebuilds once counted that
    /// often. Returns the edges removed, in order.
    pub fn failed(
        &mut self,
        from: NodeIndex,
        to: NodeIndex,
        d: &dyn Distance,
    ) -> Result<Vec<(NodeIndex, NodeIndex)>> {
        let keep_after = self.planner.keep_removed_after;
        let both = [(from, to), (to, from)];
        if keep_after > 0 {
            return self.sgm.remove_edges_counted(
                &both,
                keep_after,
                self.planner.caps(),
                &Checked(d),
            );
        }
        Ok(both
            .into_iter()
            .filter(|&(a, b)| self.sgm.remove_edge(a, b))
            .collect())
    }

    /// Reports that an agent travelled the edge `from -> to`: with
    /// `planner.removals_in_a_row`, the count of cleanup's removals between its places is
    /// cleared. Does nothing otherwise.
    pub fn travelled(&mut self, from: NodeIndex, to: NodeIndex, d: &dyn Distance) -> Result<()> {
        if self.planner.removals_in_a_row {
            self.sgm.clear_strikes(from, to, &Checked(d))?;
        }
        Ok(())
    }
}

/// A distance whose every answer is checked: one per pair, not NaN, not negative.
struct Checked<'a>(&'a dyn Distance);

impl Distance for Checked<'_> {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        let ds = self.0.batch(pairs)?;
        if ds.len() != pairs.len() {
            return Err(Error::Distance(format!(
                "{} distances for {} pairs (one per pair expected)",
                ds.len(),
                pairs.len()
            )));
        }
        if let Some((i, d)) = ds.iter().enumerate().find(|(_, d)| d.is_nan() || **d < 0.0) {
            let (from, to) = pairs[i];
            return Err(Error::Distance(format!(
                "d({from:?}, {to:?}) = {d} (pair {i} of {}): distances must be >= 0 and \
                 not NaN",
                pairs.len()
            )));
        }
        Ok(ds)
    }
}

/// What a [`Route`] did over its episode.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RouteLog {
    /// Plans made (at the start, after cleanups, and at each step while there was none).
    pub plans: usize,
    /// The first plan's waypoints, start node first.
    pub first_plan: Option<Vec<NodeIndex>>,
    /// The nodes the first planning attempt localised.
    pub first_ends: Option<Ends>,
    /// Waypoints reached, over all plans.
    pub waypoints_reached: usize,
    /// The edges cleanup removed, in order.
    pub removed: Vec<(NodeIndex, NodeIndex)>,
}

/// One episode's way through a [`Memory`]: call [`Route::waypoint`] before each step for
/// what to head for, and [`Route::stepped`] after it with whether the waypoint was reached
/// ([`Memory::reached`]).
#[derive(Debug, Clone, Default)]
pub struct Route {
    plan: Option<Plan>,
    /// The waypoint the last [`Route::waypoint`] returned.
    target: Option<NodeIndex>,
    /// The ends Dijkstra last found no path between, and the graph's stamp then: with no
    /// path it searches all that is reachable from the start, and it would do so again at
    /// every step while nothing changes.
    no_path: Option<(Ends, u64)>,
    /// With cleanup off, a waypoint was not reached within `max_tries`: the route plans no
    /// more this episode (the graph is kept as it is, so it would plan the same way again).
    given_up: bool,
    log: RouteLog,
}

impl Route {
    /// A route with no plan yet (an episode's start).
    pub fn new() -> Self {
        Route::default()
    }

    /// The waypoint to head for from `here`: plans when there is no plan (at the start,
    /// after a cleanup, and while none is found), then moves past every waypoint `here` has
    /// reached by `reach` (within `planner.close_enough`), reporting each edge travelled to
    /// the memory when `cleanup` is on ([`Memory::travelled`]). `None`: head for `goal`
    /// itself (no plan, every waypoint reached, or the route gave up: [`Route::stepped`]).
    /// Localisation and the fallback measure with `d`.
    pub fn waypoint(
        &mut self,
        memory: &mut Memory,
        here: &[f32],
        goal: &[f32],
        d: &dyn Distance,
        reach: &dyn Distance,
        cleanup: bool,
    ) -> Result<Option<NodeIndex>> {
        if self.given_up {
            return Ok(None);
        }
        if self.plan.is_none() {
            let ends = memory.localise(here, goal, d)?;
            self.log.first_ends.get_or_insert(ends);
            let known = (ends, memory.graph().stamp());
            if self.no_path != Some(known) {
                self.plan = Plan::between(memory.graph(), ends);
                self.no_path = self.plan.is_none().then_some(known);
            }
            if self.plan.is_none() {
                self.plan = memory.fallback(ends, goal, d)?;
            }
            self.log.plans += self.plan.is_some() as usize;
            if let (None, Some(p)) = (&self.log.first_plan, &self.plan) {
                self.log.first_plan = Some(p.waypoints().to_vec());
            }
        }
        if let Some(p) = &mut self.plan {
            let close_enough = memory.planner.close_enough;
            let passed = p.skip_reached(memory.graph(), here, &Checked(reach), close_enough)?;
            self.log.waypoints_reached += passed;
            if cleanup {
                for (a, b) in p.passed_edges(passed) {
                    memory.travelled(a, b, d)?;
                }
            }
        }
        self.target = self.plan.as_ref().and_then(Plan::current);
        Ok(self.target)
    }

    /// After a step towards the waypoint: when it was not `reached`, counts a try, and past
    /// `planner.max_tries` drops the plan. With `cleanup` on, it reports the edge to the
    /// waypoint as failed ([`Memory::failed`]) first, so that the next [`Route::waypoint`]
    /// plans again without it; with `cleanup` off the graph is left as it is, and the route
    /// gives up for the episode: it heads for the goal from then on. `reached` is `None`
    /// when the step headed for no waypoint. Returns the edges removed.
    pub fn stepped(
        &mut self,
        memory: &mut Memory,
        reached: Option<bool>,
        cleanup: bool,
        d: &dyn Distance,
    ) -> Result<Vec<(NodeIndex, NodeIndex)>> {
        let Some(p) = &mut self.plan else {
            return Ok(Vec::new());
        };
        if reached != Some(false) || p.count_try() <= memory.planner.max_tries {
            return Ok(Vec::new());
        }
        if !cleanup {
            self.plan = None;
            self.target = None;
            self.given_up = true;
            return Ok(Vec::new());
        }
        let removed = match (p.previous(), p.current()) {
            (Some(from), Some(to)) => memory.failed(from, to, d)?,
            _ => Vec::new(),
        };
        self.log.removed.extend(&removed);
        self.plan = None;
        self.target = None;
        Ok(removed)
    }

    /// The plan being followed.
    pub fn plan(&self) -> Option<&Plan> {
        self.plan.as_ref()
    }

    /// What the route did so far.
    pub fn log(&self) -> &RouteLog {
        &self.log
    }
}
