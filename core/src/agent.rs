//! The agent: H-DDPG, and HGB-DDPG as the same agent with a graph memory and a planner on
//! top. One episode flows env -> plan (graph, Dijkstra) -> actor + noise -> env.step ->
//! replay (relabelled to the waypoint) -> graph -> waypoint bookkeeping and cleanup.

use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::ddpg::{Ddpg, DdpgConfig, Losses, OptimiserSteps};
use crate::env::{EnvSpec, GoalEnv};
use crate::error::{Error, Result};
use crate::graph::{Distance, Graph};
use crate::graph_file::{GraphFile, TRUE_DISTANCE};
use crate::noise::{NoiseConfig, OuNoise};
use crate::planner::{Plan, PlannerConfig};
use crate::replay::{ReplayBuffer, Transition};
use crate::sgm::{Sgm, SgmConfig};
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

/// The graph memory of HGB-DDPG: the SGM and the planner's parameters.
#[derive(Debug, Clone)]
pub struct Memory {
    pub sgm: Sgm,
    pub planner: PlannerConfig,
}

/// How actions are chosen in an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// The env's uniform random policy.
    Random,
    /// The actor, with or without exploration noise.
    Actor { noise: bool },
}

/// What an episode does besides acting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeOptions {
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
    /// The edges cleanup removed, as `(from, to)` node ids, in the order it removed them
    /// (`removed_edges` of them).
    pub removed: Vec<(usize, usize)>,
}

/// The agent's state besides its tensors: everything a checkpoint needs to continue exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentState {
    pub noise: OuNoise,
    pub replay: ReplayBuffer,
    /// The graph, removed edges gone (HGB-DDPG only).
    pub graph: Option<GraphFile>,
    pub optimiser_steps: OptimiserSteps,
}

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
    spec: EnvSpec,
}

/// The distance the graph uses: the env's true distance.
fn true_distance<E: GoalEnv>(env: &E) -> impl Fn(&[f32], &[f32]) -> f32 + '_ {
    move |a, b| env.true_distance(a, b)
}

impl<B: Backend> Agent<B> {
    /// A fresh agent; networks are initialised from `init`. `memory` is `Some` for HGB-DDPG.
    pub fn new(
        backend: B,
        spec: EnvSpec,
        ddpg: DdpgConfig,
        noise: NoiseConfig,
        memory: Option<(SgmConfig, PlannerConfig)>,
        init: &mut Rng,
    ) -> Result<Self> {
        let replay = ReplayBuffer::new(ddpg.buffer_capacity);
        Ok(Agent {
            ddpg: Ddpg::new(backend, ddpg, spec, init)?,
            noise: OuNoise::new(noise, spec.action_dim),
            replay,
            memory: memory.map(|(sgm, planner)| Memory {
                sgm: Sgm::new(sgm),
                planner,
            }),
            spec,
        })
    }

    /// Adds the networks and optimiser moments to `file` and returns the rest of the state.
    pub fn save(&self, file: &mut TensorFile) -> Result<AgentState> {
        Ok(AgentState {
            optimiser_steps: self.ddpg.save_into(file)?,
            noise: self.noise.clone(),
            replay: self.replay.clone(),
            graph: self
                .memory
                .as_ref()
                .map(|m| GraphFile::from_graph(m.sgm.graph(), "checkpoint", TRUE_DISTANCE)),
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
        self.ddpg.load_from(file, state.optimiser_steps)?;
        self.noise = state.noise;
        self.replay = state.replay;
        if let (Some(memory), Some(graph)) = (&mut self.memory, graph) {
            *memory.sgm.graph_mut() = graph;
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
                self.memory = Some(Memory {
                    sgm: Sgm::new(sgm),
                    planner,
                })
            }
            (None, true) => self.memory = None,
            _ => {}
        }
    }

    /// Which agent this is.
    pub fn kind(&self) -> AgentKind {
        if self.memory.is_some() {
            AgentKind::Hgb
        } else {
            AgentKind::Hddpg
        }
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
    /// goals of this agent's env (another dimension); nothing changes then.
    pub fn set_graph(&mut self, graph: Graph) -> Result<()> {
        let want = self.spec.goal_dim;
        let dim = graph.state_dim();
        if graph.node_count() > 0 && dim != want {
            return Err(Error::Graph(format!(
                "the graph's states have dimension {dim}, but this env's states have {want}"
            )));
        }
        let memory = self.memory.as_mut().ok_or_else(|| {
            Error::Graph("this agent has no graph memory (H-DDPG); it cannot use a graph".into())
        })?;
        *memory.sgm.graph_mut() = graph;
        Ok(())
    }

    /// Rebuilds the graph from every state a stored transition starts or ends in, oldest
    /// first. Does nothing for H-DDPG.
    pub fn rebuild_graph(&mut self, d: &Distance) {
        if let Some(memory) = &mut self.memory {
            let states = self
                .replay
                .iter()
                .flat_map(|t| [t.achieved_goal.as_slice(), t.next_achieved_goal.as_slice()]);
            memory.sgm.rebuild(states, d);
        }
    }

    /// Up to `iterations` DDPG updates on batches from the replay buffer (none while it holds
    /// less than a batch); returns how many ran and their mean losses.
    pub fn train(&mut self, iterations: usize, rng: &mut Rng) -> Result<TrainStats> {
        let batch_size = self.ddpg.config().batch_size;
        let mut sum = Losses {
            critic: 0.0,
            actor: 0.0,
        };
        let mut done = 0;
        for _ in 0..iterations {
            let Some(batch) = self.replay.sample(batch_size, rng) else {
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
        let mut obs = env.reset(rngs.env);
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
            removed: Vec::new(),
        };
        let mut plan: Option<Plan> = None;
        loop {
            // Plan at the start, after a cleanup, and whenever there is none. A plan whose
            // waypoints are all reached stays: the episode's goal is then the target.
            if let (true, Some(memory)) = (planning, &self.memory) {
                let d = true_distance(env);
                let ce = memory.planner.close_enough;
                if plan.is_none() {
                    plan = Plan::new(
                        memory.sgm.graph(),
                        &obs.achieved_goal,
                        &obs.desired_goal,
                        &d,
                        ce,
                    );
                    out.plans += plan.is_some() as usize;
                    if let (None, Some(p)) = (&out.first_plan, &plan) {
                        out.first_plan = Some(p.waypoints().iter().map(|n| n.index()).collect());
                    }
                }
                if let Some(p) = &mut plan {
                    p.skip_reached(memory.sgm.graph(), &obs.achieved_goal, &d, ce);
                }
            }
            let waypoint = plan.as_ref().and_then(|p| p.current()).and_then(|w| {
                let memory = self.memory.as_ref()?;
                Some((w, memory.sgm.graph().state(w)?.to_vec()))
            });
            let goal = waypoint
                .as_ref()
                .map_or(obs.desired_goal.clone(), |(_, s)| s.clone());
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

            let reached = match (&waypoint, &self.memory) {
                (Some((_, w)), Some(memory)) => Some(
                    env.true_distance(&step.obs.achieved_goal, w) <= memory.planner.close_enough,
                ),
                _ => None,
            };
            if opts.store {
                let (reward, terminated) = match (reached, &self.memory) {
                    (Some(true), Some(memory)) => (
                        memory.planner.waypoint_reward,
                        step.terminated || memory.planner.waypoint_terminal,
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
                });
            }
            if let (true, Some(memory)) = (opts.grow_graph, &mut self.memory) {
                let d = true_distance(env);
                memory.sgm.consider(&step.obs.achieved_goal, &d);
            }
            if let (Some(false), Some(p), Some(memory)) = (reached, &mut plan, &mut self.memory) {
                if p.count_try() > memory.planner.max_tries && opts.cleanup {
                    if let (Some(from), Some(to)) = (p.previous(), p.current()) {
                        let graph = memory.sgm.graph_mut();
                        for (a, b) in [(from, to), (to, from)] {
                            if graph.remove_edge(a, b) {
                                out.removed_edges += 1;
                                out.removed.push((a.index(), b.index()));
                            }
                        }
                    }
                    plan = None;
                }
            }
            obs = step.obs;
            if step.terminated || step.truncated {
                return Ok(out);
            }
        }
    }
}
