//! The agent: H-DDPG, and HGB-DDPG as the same agent with a graph memory and a planner on
//! top. One episode flows env -> plan (graph, Dijkstra) -> actor + noise -> env.step ->
//! replay (relabelled to the waypoint) -> graph -> waypoint bookkeeping and cleanup.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::ddpg::{Ddpg, DdpgConfig, Losses, OptimiserSteps};
use crate::distance::{Distance, DistanceConfig, DistanceKind, KnownPairs};
use crate::edits::{GraphEdit, Vetoes};
use crate::env::{EnvSpec, GoalEnv};
use crate::error::{Error, Result};
use crate::graph::{Graph, NodeIndex};
use crate::graph_file::GraphFile;
use crate::memory::{Memory, Route, RouteLog};
use crate::noise::{NoiseConfig, OuNoise};
use crate::normalizer::Normalizer;
use crate::planner::{Ends, PlannerConfig, Reached};
use crate::replay::{Relabel, ReplayBuffer, Transition};
use crate::reservoir::Reservoir;
use crate::sgm::{DistanceTable, RebuildFrom, Sgm, SgmConfig, Unseen};
use crate::tensor::Backend;
use crate::tensor_file::TensorFile;

/// Which agent to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum AgentKind {
    /// Goal-conditioned DDPG alone.
    Hddpg,
    /// H-DDPG with Sparse Graphical Memory and a planner.
    Hgb,
}

impl AgentKind {
    /// Both agents.
    pub const ALL: [AgentKind; 2] = [AgentKind::Hddpg, AgentKind::Hgb];

    /// The agent called `name` (`hddpg` or `hgb`).
    pub fn from_name(name: &str) -> Option<AgentKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The name used on the command line and in files.
    pub const fn name(self) -> &'static str {
        match self {
            AgentKind::Hddpg => "hddpg",
            AgentKind::Hgb => "hgb",
        }
    }

    /// The name as the thesis writes it, for reports.
    pub const fn title(self) -> &'static str {
        match self {
            AgentKind::Hddpg => "H-DDPG",
            AgentKind::Hgb => "HGB-DDPG",
        }
    }
}

/// How actions are chosen in an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// The env's uniform random policy.
    Random,
    /// The actor, with or without exploration noise.
    Actor {
        /// Add the Ornstein-Uhlenbeck noise to the actor's action (training), or act
        /// deterministically (evaluation).
        noise: bool,
    },
}

/// What an episode does besides acting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeOptions {
    /// How actions are chosen.
    pub policy: Policy,
    /// Store transitions in the replay buffer.
    pub store: bool,
    /// Plan on the graph and head for waypoints (ignored without a memory).
    pub plan: bool,
    /// Offer every visited state to the graph (ignored without a memory).
    pub grow_graph: bool,
    /// Remove the edge to a waypoint not reached within `max_tries` steps, and replan.
    pub cleanup: bool,
}

impl EpisodeOptions {
    /// A training episode: noisy actor, everything stored, graph used, grown and cleaned.
    pub const TRAIN: EpisodeOptions = EpisodeOptions {
        policy: Policy::Actor { noise: true },
        store: true,
        plan: true,
        grow_graph: true,
        cleanup: true,
    };

    /// An evaluation episode: the actor without noise, planning with cleanup, nothing stored
    /// and the graph not grown.
    pub const EVALUATE: EpisodeOptions = EpisodeOptions {
        policy: Policy::Actor { noise: false },
        store: false,
        plan: true,
        grow_graph: false,
        cleanup: true,
    };
}

/// The random generators an episode draws from.
#[derive(Debug)]
pub struct EpisodeRngs<'a> {
    /// Starts and goals.
    pub env: &'a mut Rng,
    /// Exploration noise.
    pub noise: &'a mut Rng,
    /// Random actions.
    pub policy: &'a mut Rng,
}

/// What happened in an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeOutcome {
    /// The env reported success.
    pub success: bool,
    /// The sum of the env's rewards.
    pub ret: f32,
    /// Steps taken (at most the env's `max_episode_steps`).
    pub steps: usize,
    /// Plans made (at the start, after cleanups, and at each step while there was none).
    pub plans: usize,
    /// Edges removed by cleanup (counting each direction).
    pub removed_edges: usize,
    /// The states the agent was in: the start, then one per step (`steps + 1` entries).
    pub trajectory: Vec<Vec<f32>>,
    /// The episode's goal.
    pub goal: Vec<f32>,
    /// The first plan's waypoints as node ids, start node first (`None`: no plan was made).
    pub first_plan: Option<Vec<usize>>,
    /// The start and goal nodes the first planning attempt localised, at the episode's start
    /// (`None`: the episode did not plan).
    pub first_ends: Option<Ends>,
    /// Waypoints reached, over all the episode's plans.
    pub waypoints_reached: usize,
    /// The edges cleanup removed, as `(from, to)` node ids, in the order it removed them
    /// (`removed_edges` of them).
    pub removed: Vec<(usize, usize)>,
}

impl EpisodeOutcome {
    /// Records what the episode's route did: its plans, waypoints and cleanups.
    fn follow(&mut self, log: &RouteLog) {
        let ids = |(a, b): &(NodeIndex, NodeIndex)| (a.index(), b.index());
        self.plans = log.plans;
        self.first_plan = (log.first_plan.as_ref()).map(|p| p.iter().map(|n| n.index()).collect());
        self.first_ends = log.first_ends;
        self.waypoints_reached = log.waypoints_reached;
        self.removed = log.removed.iter().map(ids).collect();
        self.removed_edges = self.removed.len();
    }
}

/// The agent's state besides its tensors: everything a checkpoint needs to continue exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentState {
    /// The exploration noise, its current value included.
    pub noise: OuNoise,
    /// The replay buffer, every stored transition included.
    pub replay: ReplayBuffer,
    /// The graph, removed edges gone (HGB-DDPG only).
    pub graph: Option<GraphFile>,
    /// The node ids of the graph's node-to-node distances, whose values are the tensor
    /// [`GRAPH_DISTANCES`] (a learned distance's, which the critic has moved on from since).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub graph_table: Option<Vec<usize>>,
    /// The optimisers' step counts (they set AdamW's bias corrections); the moments are in
    /// the tensor file.
    pub optimiser_steps: OptimiserSteps,
    /// The SGM's vetoes: the hand edits' and the cleanups kept for good (absent when there
    /// are none, and in checkpoints older than the field, whose vetoes come from the edits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vetoes: Option<Vetoes>,
    /// The reservoir of visited states (with `sgm.rebuild_from = "reservoir"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub visited: Option<Reservoir>,
    /// The nodes rebuilds kept without offering their states, with how many rebuilds in a
    /// row did (with `sgm.kept_node_rebuilds`; absent when there are none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unseen: Option<Unseen>,
    /// The inputs' normaliser (with `ddpg.normalize`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normalizer: Option<Normalizer>,
}

/// The checkpoint tensor of the graph's node-to-node distances, `[N, N]`.
pub const GRAPH_DISTANCES: &str = "graph.distances";

/// What [`Agent::train`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainStats {
    /// Updates that ran.
    pub updates: usize,
    /// Their mean losses (`None` when none ran).
    pub mean: Option<Losses>,
}

/// An H-DDPG or HGB-DDPG agent.
#[derive(Debug, Clone)]
pub struct Agent<B: Backend> {
    ddpg: Ddpg<B>,
    noise: OuNoise,
    replay: ReplayBuffer,
    memory: Option<Memory>,
    /// Every state stored, sampled, for rebuilds (`sgm.rebuild_from = "reservoir"`).
    visited: Option<Reservoir>,
    spec: EnvSpec,
    distance: DistanceKind,
}

/// The node ([`EnvSpec::node`]) of every state a stored transition starts or ends in,
/// oldest first (what a rebuild from the buffer offers).
fn buffer_states<'a>(
    replay: &'a ReplayBuffer,
    spec: &EnvSpec,
) -> impl Iterator<Item = Cow<'a, [f32]>> {
    replay.iter().flat_map(|t| {
        [
            spec.node(t.achieved_goal, t.obs),
            spec.node(t.next_achieved_goal, t.next_obs),
        ]
    })
}

/// The reservoir an agent with `sgm` keeps: `None` unless it rebuilds from one.
fn reservoir_for(sgm: &SgmConfig) -> Option<Reservoir> {
    (sgm.rebuild_from == RebuildFrom::Reservoir).then(|| Reservoir::new(sgm.reservoir_capacity))
}

/// The distance the graph and the planner measure with, between graph nodes
/// ([`EnvSpec::node`]): the env's true distance between their goals, or the learner's.
#[derive(Debug)]
pub enum GraphDistance<'a, B: Backend, E: ?Sized> {
    /// The env's [`GoalEnv::true_distance`] between the nodes' goals.
    True {
        /// The env that measures.
        env: &'a E,
        /// Its spaces, to find the goal part of a node ([`EnvSpec::node_goal`]).
        spec: EnvSpec,
    },
    /// The learner's estimate of the steps between them ([`Ddpg::distances`]).
    Learned(&'a Ddpg<B>),
}

impl<'a, B: Backend, E: GoalEnv + ?Sized> GraphDistance<'a, B, E> {
    /// The distance of `kind` for `env` and the learner `ddpg`.
    pub fn new(kind: DistanceKind, ddpg: &'a Ddpg<B>, env: &'a E) -> Self {
        if kind.is_learned() {
            GraphDistance::Learned(ddpg)
        } else {
            GraphDistance::True {
                env,
                spec: ddpg.spec(),
            }
        }
    }
}

impl<B: Backend, E: GoalEnv + ?Sized> Distance for GraphDistance<'_, B, E> {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        match self {
            GraphDistance::True { env, spec } => Ok(pairs
                .iter()
                .map(|(a, b)| env.true_distance(spec.node_goal(a), spec.node_goal(b)))
                .collect()),
            GraphDistance::Learned(ddpg) => ddpg.distances(pairs),
        }
    }
}

/// The distance a waypoint is reached by (`planner.reached`): the planner's own, or with
/// `"success"` the same but infinite wherever the env's success test fails (a node behind a
/// wall), so that "within `close_enough`" also means "a goal there would be achieved".
struct ReachDistance<'a, D: ?Sized, E: ?Sized> {
    d: &'a D,
    env: &'a E,
    spec: EnvSpec,
    rule: Reached,
}

impl<D: Distance + ?Sized, E: GoalEnv + ?Sized> Distance for ReachDistance<'_, D, E> {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        let mut ds = self.d.batch(pairs)?;
        if self.rule == Reached::Success {
            for (d, (state, w)) in ds.iter_mut().zip(pairs) {
                if !self
                    .env
                    .compute_terminated(self.spec.node_goal(state), self.spec.node_goal(w))
                {
                    *d = f32::INFINITY;
                }
            }
        }
        Ok(ds)
    }
}

impl<B: Backend> Agent<B> {
    /// A fresh agent; networks are initialised from `init`, with the critics `distance`
    /// needs. `memory` is `Some` for HGB-DDPG.
    pub fn new(
        backend: B,
        spec: EnvSpec,
        ddpg: DdpgConfig,
        noise: NoiseConfig,
        memory: Option<(SgmConfig, PlannerConfig)>,
        distance: DistanceConfig,
        init: &mut Rng,
    ) -> Result<Self> {
        let replay = ReplayBuffer::new(ddpg.buffer_capacity);
        Ok(Agent {
            visited: memory.and_then(|(sgm, _)| reservoir_for(&sgm)),
            ddpg: Ddpg::new(backend, ddpg, spec, distance.critics(), init)?,
            noise: OuNoise::new(noise, spec.action_dim),
            distance: distance.kind,
            replay,
            memory: memory.map(|(sgm, planner)| Memory::from_parts(Sgm::new(sgm), planner)),
            spec,
        })
    }

    /// Adds the networks, the optimiser moments and a learned distance's node-to-node
    /// distances to `file` and returns the rest of the state.
    pub fn save(&self, file: &mut TensorFile) -> Result<AgentState> {
        let table = self
            .memory
            .as_ref()
            .filter(|_| self.distance.is_learned())
            .and_then(|m| m.sgm().table());
        if let Some(t) = table.filter(|t| !t.ids().is_empty()) {
            let n = t.ids().len();
            file.insert(GRAPH_DISTANCES, vec![n, n], t.rows().concat());
        }
        Ok(AgentState {
            optimiser_steps: self.ddpg.save_into(file)?,
            noise: self.noise.clone(),
            replay: self.replay.clone(),
            graph: self
                .memory
                .as_ref()
                .map(|m| m.to_file("checkpoint", self.distance)),
            graph_table: table.map(|t| t.ids().to_vec()),
            vetoes: self
                .memory
                .as_ref()
                .map(|m| m.sgm().vetoes().clone())
                .filter(|v| !v.is_empty()),
            visited: self.visited.clone(),
            unseen: self
                .memory
                .as_ref()
                .map(|m| m.sgm().unseen().clone())
                .filter(|u| !u.is_empty()),
            normalizer: self.ddpg.normalizer().cloned(),
        })
    }

    /// Restores what [`Agent::save`] saved; nothing changes unless all of it loads.
    pub fn restore(&mut self, state: AgentState, file: &TensorFile) -> Result<()> {
        let graph = match (&self.memory, &state.graph) {
            (Some(_), Some(g)) => Some(g.to_graph()?),
            (None, None) => None,
            _ => {
                return Err(Error::Graph(
                    "the checkpoint's agent kind (graph or none) differs from the config's".into(),
                ));
            }
        };
        state
            .replay
            .validate(self.ddpg.config().buffer_capacity, &self.spec)?;
        state
            .noise
            .validate(&self.noise.config(), self.spec.action_dim)?;
        match (&self.visited, &state.visited) {
            (Some(mine), Some(theirs)) => theirs.validate(mine.capacity(), self.spec.node_dim())?,
            (None, None) => {}
            _ => {
                return Err(Error::Checkpoint(
                    "the checkpoint's reservoir of visited states (kept or not) differs from \
                     the config's sgm.rebuild_from"
                        .into(),
                ));
            }
        }
        let mut sgm = self.memory.as_ref().map(|m| m.sgm().clone());
        if let (Some(sgm), Some(graph)) = (&mut sgm, graph) {
            *sgm.graph_mut() = graph;
            if let Some(vetoes) = state.vetoes {
                sgm.set_vetoes(vetoes);
            }
            if let Some(unseen) = state.unseen {
                let dim = self.spec.node_dim();
                let limit = sgm.config().kept_node_rebuilds.unwrap_or(0);
                if let Some((s, n)) = unseen
                    .iter()
                    .find(|(s, n)| s.len() != dim || *n == 0 || *n > limit)
                {
                    return Err(Error::Checkpoint(format!(
                        "a kept node's count of rebuilds without its state is {n} for a state of                          {} numbers; this config keeps nodes of {dim} numbers through at most                          {limit} (sgm.kept_node_rebuilds)",
                        s.len()
                    )));
                }
                sgm.set_unseen(unseen);
            }
            if let Some(ids) = state.graph_table {
                let n = ids.len();
                let d = if n == 0 {
                    Vec::new()
                } else {
                    file.get(GRAPH_DISTANCES, &[n, n])?
                        .chunks(n)
                        .map(<[f32]>::to_vec)
                        .collect()
                };
                sgm.set_table(DistanceTable::new(ids, d))?;
            }
        }
        let mut ddpg = self.ddpg.clone();
        ddpg.load_from(file, state.optimiser_steps)?;
        match (state.normalizer, ddpg.normalizer().is_some()) {
            (Some(n), _) => ddpg.set_normalizer(n)?,
            (None, false) => {}
            (None, true) => {
                return Err(Error::Checkpoint(
                    "the config normalises inputs (ddpg.normalize), but the checkpoint holds \
                     no normaliser"
                        .into(),
                ));
            }
        }
        self.ddpg = ddpg;
        self.noise = state.noise;
        self.replay = state.replay;
        self.visited = state.visited;
        if let (Some(memory), Some(sgm)) = (&mut self.memory, sgm) {
            *memory.sgm_mut() = sgm;
        }
        Ok(())
    }

    /// Gives the agent a graph memory (`Some`: HGB-DDPG) or takes it away (`None`: H-DDPG),
    /// keeping the networks, noise and replay buffer. A new memory starts with an empty graph:
    /// [`Agent::rebuild_graph`] fills it from the replay buffer. An agent that already has a
    /// memory keeps it, graph included.
    pub fn set_memory(&mut self, memory: Option<(SgmConfig, PlannerConfig)>) {
        match (memory, self.memory.is_some()) {
            (Some((sgm, planner)), false) => {
                // a transition's end is the next one's start: each state once
                self.visited = reservoir_for(&sgm).map(|mut r| {
                    let mut last: Option<Cow<[f32]>> = None;
                    for s in buffer_states(&self.replay, &self.spec) {
                        if last.as_deref() != Some(&*s) {
                            r.push(&s);
                        }
                        last = Some(s);
                    }
                    r
                });
                self.memory = Some(Memory::from_parts(Sgm::new(sgm), planner))
            }
            (None, true) => {
                self.memory = None;
                self.visited = None;
            }
            _ => {}
        }
    }

    /// The env's dimensions the agent was made for.
    pub fn spec(&self) -> EnvSpec {
        self.spec
    }

    /// Which agent this is.
    pub fn kind(&self) -> AgentKind {
        if self.memory.is_some() {
            AgentKind::Hgb
        } else {
            AgentKind::Hddpg
        }
    }

    /// The distance the graph uses.
    pub fn distance_kind(&self) -> DistanceKind {
        self.distance
    }

    /// The distance the graph uses, for `env`.
    pub fn distance<'a, E: GoalEnv + ?Sized>(&'a self, env: &'a E) -> GraphDistance<'a, B, E> {
        GraphDistance::new(self.distance, &self.ddpg, env)
    }

    /// The learner.
    pub fn ddpg(&self) -> &Ddpg<B> {
        &self.ddpg
    }

    /// The learner, for loading weights.
    pub fn ddpg_mut(&mut self) -> &mut Ddpg<B> {
        &mut self.ddpg
    }

    /// The replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// The graph memory (HGB-DDPG only).
    pub fn memory(&self) -> Option<&Memory> {
        self.memory.as_ref()
    }

    /// The graph memory, for edits (HGB-DDPG only).
    pub fn memory_mut(&mut self) -> Option<&mut Memory> {
        self.memory.as_mut()
    }

    /// Replaces the graph of the memory with `graph` (an exported, perhaps hand-edited one).
    /// Refuses an agent without a graph memory (H-DDPG) and a graph whose states are not
    /// nodes of this agent's env (another dimension, [`EnvSpec::node_dim`]); nothing changes
    /// then.
    pub fn set_graph(&mut self, graph: Graph) -> Result<()> {
        let want = self.spec.node_dim();
        let dim = graph.state_dim();
        if graph.node_count() > 0 && dim != want {
            return Err(Error::Graph(format!(
                "the graph's states have dimension {dim}, but this env's states have {want}"
            )));
        }
        let memory = self.memory.as_mut().ok_or_else(|| {
            Error::Graph("this agent has no graph memory (H-DDPG); it cannot use a graph".into())
        })?;
        *memory.sgm_mut().graph_mut() = graph;
        Ok(())
    }

    /// Applies a hand edit to the graph now, with the agent's distance for `env`, and keeps
    /// its veto through later growth and rebuilds ([`crate::edits`]). Refuses H-DDPG (no
    /// graph) and an edit whose states are not this env's nodes; nothing changes then.
    pub fn edit_graph<E: GoalEnv + ?Sized>(&mut self, edit: &GraphEdit, env: &E) -> Result<()> {
        edit.validate(self.spec.node_dim())?;
        let memory = self.memory.as_mut().ok_or_else(|| {
            Error::Graph("this agent has no graph memory (H-DDPG); it cannot be edited".into())
        })?;
        let d = GraphDistance::new(self.distance, &self.ddpg, env);
        memory.sgm_mut().edit(edit, &d)
    }

    /// Rebuilds the graph, with the agent's distance for `env`, from every state a stored
    /// transition starts or ends in, oldest first, or from the reservoir's states in the
    /// order they were visited (`sgm.rebuild_from`). Does nothing for H-DDPG.
    pub fn rebuild_graph<E: GoalEnv + ?Sized>(&mut self, env: &E) -> Result<()> {
        if let Some(memory) = &mut self.memory {
            let d = GraphDistance::new(self.distance, &self.ddpg, env);
            match &self.visited {
                Some(r) => memory.rebuild(r.states(), &d)?,
                None => {
                    let states: Vec<Cow<[f32]>> = buffer_states(&self.replay, &self.spec).collect();
                    memory.rebuild(states.iter().map(|s| &**s), &d)?
                }
            }
        }
        Ok(())
    }

    /// The reservoir of visited states, when the graph is rebuilt from one.
    pub fn visited(&self) -> Option<&Reservoir> {
        self.visited.as_ref()
    }

    /// Up to `iterations` DDPG updates on batches from the replay buffer (none while it holds
    /// less than a batch), relabelled by HER through `env` when `ddpg.her` is on; returns how
    /// many ran and their mean losses.
    pub fn train(
        &mut self,
        iterations: usize,
        rng: &mut Rng,
        env: &dyn Relabel,
    ) -> Result<TrainStats> {
        let batch_size = self.ddpg.config().batch_size;
        let her = self.ddpg.config().her;
        let mut sum = Losses {
            critic: 0.0,
            actor: 0.0,
        };
        let mut done = 0;
        for _ in 0..iterations {
            let relabel = her.as_ref().map(|h| (h, env));
            let Some(batch) = self.replay.sample(batch_size, rng, relabel)? else {
                break;
            };
            let l = self.ddpg.update(&batch)?;
            sum.critic += l.critic;
            sum.actor += l.actor;
            done += 1;
        }
        Ok(TrainStats {
            updates: done,
            mean: (done > 0).then(|| Losses {
                critic: sum.critic / done as f32,
                actor: sum.actor / done as f32,
            }),
        })
    }

    /// `episodes` evaluation episodes ([`EpisodeOptions::EVALUATE`]) on `env`, their starts
    /// and goals drawn from `rng`. The graph is left as it was, the edges its cleanups
    /// removed included, and nothing else of the agent changes, so that evaluating changes
    /// nothing of the run.
    pub fn evaluate<E: GoalEnv>(
        &mut self,
        env: &mut E,
        episodes: usize,
        rng: &mut Rng,
    ) -> Result<Vec<EpisodeOutcome>> {
        let memory = self.memory.clone();
        // an evaluation episode draws neither noise nor random actions
        let (mut noise, mut policy) = (rng.clone(), rng.clone());
        let mut rngs = EpisodeRngs {
            env: rng,
            noise: &mut noise,
            policy: &mut policy,
        };
        let outcomes = (0..episodes)
            .map(|_| self.run_episode(env, EpisodeOptions::EVALUATE, &mut rngs))
            .collect();
        self.memory = memory;
        outcomes
    }

    /// The action for `obs` heading for `goal` under `policy`, clipped to the action space.
    fn action<E: GoalEnv>(
        &mut self,
        env: &E,
        policy: Policy,
        obs: &[f32],
        goal: &[f32],
        rngs: &mut EpisodeRngs,
    ) -> Result<Vec<f32>> {
        let bound = self.spec.action_bound;
        let mut a = match policy {
            Policy::Random => env.random_action(rngs.policy),
            Policy::Actor { noise } => {
                let mut a = self.ddpg.act(obs, goal)?;
                if noise {
                    a.iter_mut()
                        .zip(self.noise.sample(rngs.noise))
                        .for_each(|(a, n)| *a += n);
                }
                a
            }
        };
        a.iter_mut().for_each(|x| *x = x.clamp(-bound, bound));
        Ok(a)
    }

    /// Runs one episode on `env`.
    pub fn run_episode<E: GoalEnv>(
        &mut self,
        env: &mut E,
        opts: EpisodeOptions,
        rngs: &mut EpisodeRngs,
    ) -> Result<EpisodeOutcome> {
        let mut obs = env.reset(rngs.env)?;
        self.noise.episode_start();
        let planning = opts.plan && self.memory.is_some();
        let mut out = EpisodeOutcome {
            success: false,
            ret: 0.0,
            steps: 0,
            plans: 0,
            removed_edges: 0,
            trajectory: vec![obs.achieved_goal.clone()],
            goal: obs.desired_goal.clone(),
            first_plan: None,
            first_ends: None,
            waypoints_reached: 0,
            removed: Vec::new(),
        };
        let mut route = Route::new();
        // The networks do not change within an episode, so a learned distance is the same
        // each time a pair is asked: the last candidate's batch (to and from every node) and
        // localisation's own are kept, and localisation, which runs at every step without a
        // plan, reads them (its start is the last candidate, and the nodes' distances to the
        // goal are the episode's) in place of its 2 N pairs.
        let known = KnownPairs::new(self.distance.is_learned());
        let spec = self.spec;
        loop {
            let here = spec.node(&obs.achieved_goal, &obs.observation);
            // Plan at the start, after a cleanup, and whenever there is none. A plan whose
            // waypoints are all reached stays: the episode's goal is then the target.
            let waypoint = match (planning, &mut self.memory) {
                (true, Some(memory)) => {
                    let d = GraphDistance::new(self.distance, &self.ddpg, &*env);
                    let reach = ReachDistance {
                        d: &d,
                        env: &*env,
                        spec,
                        rule: memory.planner().reached,
                    };
                    let read = known.reading(&d);
                    let w = route.waypoint(
                        memory,
                        &here,
                        &obs.desired_goal,
                        &read,
                        &reach,
                        opts.cleanup,
                    )?;
                    w.and_then(|w| memory.graph().state(w)).map(<[f32]>::to_vec)
                }
                _ => None,
            };
            // the actor heads for the waypoint's goal
            let goal = waypoint
                .as_ref()
                .map_or(&obs.desired_goal[..], |s| spec.node_goal(s))
                .to_vec();
            let action = self.action(env, opts.policy, &obs.observation, &goal, rngs)?;
            let step = env.step(&action)?;
            if !step.reward.is_finite() || step.obs.observation.iter().any(|x| !x.is_finite()) {
                return Err(Error::NonFinite {
                    what: format!("the env's step (observation {:?})", step.obs.observation),
                    value: step.reward,
                });
            }
            out.steps += 1;
            out.ret += step.reward;
            out.trajectory.push(step.obs.achieved_goal.clone());
            out.success |= step.terminated;

            let next = spec.node(&step.obs.achieved_goal, &step.obs.observation);
            let reached = match (planning, &self.memory) {
                (true, Some(memory)) => {
                    let d = GraphDistance::new(self.distance, &self.ddpg, &*env);
                    let reach = ReachDistance {
                        d: &d,
                        env: &*env,
                        spec,
                        rule: memory.planner().reached,
                    };
                    memory.reached(&route, &next, &reach)?
                }
                _ => None,
            };
            if let (true, Some(r)) = (opts.store, &mut self.visited) {
                if out.steps == 1 {
                    r.push(&here);
                }
                r.push(&next);
            }
            if opts.store {
                if out.steps == 1 {
                    self.ddpg.observe(&obs.observation, &obs.achieved_goal);
                }
                self.ddpg
                    .observe(&step.obs.observation, &step.obs.achieved_goal);
            }
            if opts.store {
                let (reward, terminated) = match (reached, &self.memory) {
                    (Some(true), Some(memory)) => (
                        memory.planner().waypoint_reward,
                        step.terminated || memory.planner().waypoint_terminal,
                    ),
                    _ => (step.reward, step.terminated),
                };
                self.replay.push(Transition {
                    obs: obs.observation.clone(),
                    achieved_goal: obs.achieved_goal.clone(),
                    goal,
                    action,
                    reward,
                    next_obs: step.obs.observation.clone(),
                    next_achieved_goal: step.obs.achieved_goal.clone(),
                    terminated,
                })?;
            }
            if let (true, Some(memory)) = (opts.grow_graph, &mut self.memory) {
                let d = GraphDistance::new(self.distance, &self.ddpg, &*env);
                memory.add(&next, &known.recording(&d))?;
            }
            if let Some(memory) = &mut self.memory {
                let d = GraphDistance::new(self.distance, &self.ddpg, &*env);
                route.stepped(memory, reached, opts.cleanup, &d)?;
            }
            obs = step.obs;
            if step.terminated || step.truncated {
                if opts.store {
                    self.replay.end_episode();
                }
                out.follow(route.log());
                return Ok(out);
            }
        }
    }
}
