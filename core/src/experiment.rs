//! The experiment protocol (SPEC §5): a collection phase with the random policy, then a
//! training run of episodes, each followed by DDPG updates, with the graph rebuilt from the
//! replay buffer on a schedule.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::agent::{
    Agent, AgentKind, AgentState, EpisodeOptions, EpisodeOutcome, EpisodeRngs, Policy,
};
use crate::ddpg::DdpgConfig;
use crate::distance::{DistanceConfig, DistanceKind};
use crate::edits::{Edit, GraphEdit, Vetoes};
use crate::env::GoalEnv;
use crate::error::{Error, Result, check};
use crate::noise::NoiseConfig;
use crate::planner::PlannerConfig;
use crate::sgm::SgmConfig;
use crate::tensor::Backend;
use crate::tensor_file::TensorFile;
use crate::{Rng, rng_for};

/// How the collection phase acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CollectionProtocol {
    /// The thesis: every collection episode uses the uniform random policy.
    Random,
    /// The reference code: episodes starting within the first `reference_random_steps`
    /// steps are random, later ones use the untrained actor without noise, and HGB-DDPG
    /// grows its graph during those.
    Reference,
}

/// The schedule of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    /// Seed of every random generator of the run.
    pub seed: u64,
    /// Episodes of the collection variant before training.
    pub collect_episodes: usize,
    /// How collection episodes act.
    pub collection: CollectionProtocol,
    /// Random steps of the reference collection protocol.
    pub reference_random_steps: usize,
    /// Training episodes.
    pub episodes: usize,
    /// Stop training after the episode in which the run's env steps (collection included)
    /// reach this many, if that comes before `episodes`; 0: no such limit.
    pub max_env_steps: usize,
    /// DDPG updates after each training episode.
    pub iterations: usize,
    /// When set, the updates after each training episode are this many per step of it
    /// (rounded) in place of `iterations`: SB3's `train_freq = 1, gradient_steps = 1` is 1.
    pub updates_per_step: Option<f32>,
    /// Rebuild the graph from the replay buffer every this many episodes (and at the start).
    pub graph_reconstruct_freq: usize,
    /// Evaluate after the training episode in which the run's env steps (collection
    /// included) pass each multiple of this many; 0: never.
    pub eval_every_steps: usize,
    /// Episodes of each evaluation.
    pub eval_episodes: usize,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            seed: 0,
            collect_episodes: 3000,
            collection: CollectionProtocol::Random,
            reference_random_steps: 10_000,
            episodes: 300,
            max_env_steps: 0,
            iterations: 200,
            updates_per_step: None,
            graph_reconstruct_freq: 50,
            eval_every_steps: 0,
            eval_episodes: 10,
        }
    }
}

/// Everything that decides a run, but the env and the backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `hgb` (HGB-DDPG) or `hddpg` (H-DDPG).
    pub agent: AgentKind,
    /// The schedule (`[experiment]`).
    #[serde(default)]
    pub experiment: ExperimentConfig,
    /// The learner (`[ddpg]`).
    #[serde(default)]
    pub ddpg: DdpgConfig,
    /// The exploration noise (`[noise]`).
    #[serde(default)]
    pub noise: NoiseConfig,
    /// The graph memory (`[sgm]`; HGB-DDPG only).
    #[serde(default)]
    pub sgm: SgmConfig,
    /// The planner (`[planner]`; HGB-DDPG only).
    #[serde(default)]
    pub planner: PlannerConfig,
    /// The distance the graph and the planner use (`[distance] kind = "true"`).
    #[serde(default)]
    pub distance: DistanceConfig,
}

impl Config {
    /// The SPEC's defaults for `agent`.
    pub fn new(agent: AgentKind) -> Self {
        Config {
            agent,
            experiment: ExperimentConfig::default(),
            ddpg: DdpgConfig::default(),
            noise: NoiseConfig::default(),
            sgm: SgmConfig::default(),
            planner: PlannerConfig::default(),
            distance: DistanceConfig::default(),
        }
    }

    /// The SPEC's defaults for `agent` with the distance `kind`, and the thresholds that are
    /// in its unit (`sgm.tau`, `sgm.max_distance`, `planner.close_enough`) at its defaults.
    pub fn with_distance(agent: AgentKind, kind: DistanceKind) -> Self {
        let mut config = Config::new(agent);
        config.distance.kind = kind;
        let t = kind.default_thresholds();
        config.sgm.tau = t.tau;
        config.sgm.max_distance = t.max_distance;
        config.planner.close_enough = t.close_enough;
        config.sgm.clip_twc = t.clip_twc;
        config
    }

    /// Refuses any value out of range, naming the field.
    pub fn validate(&self) -> Result<()> {
        let e = &self.experiment;
        check(
            e.episodes >= 1,
            "experiment.episodes",
            e.episodes,
            "must be >= 1",
        )?;
        check(
            e.graph_reconstruct_freq >= 1,
            "experiment.graph_reconstruct_freq",
            e.graph_reconstruct_freq,
            "must be >= 1",
        )?;
        if let Some(r) = e.updates_per_step {
            check(
                r.is_finite() && r > 0.0,
                "experiment.updates_per_step",
                r,
                "must be > 0",
            )?;
        }
        check(
            e.eval_every_steps == 0 || e.eval_episodes >= 1,
            "experiment.eval_episodes",
            e.eval_episodes,
            "must be >= 1 when experiment.eval_every_steps is set",
        )?;
        self.ddpg.validate()?;
        self.noise.validate()?;
        self.sgm.validate()?;
        self.planner.validate()?;
        self.distance.validate()
    }
}

/// The independent random generators of a run, one per purpose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rngs {
    /// Network initialisation.
    pub init: Rng,
    /// Starts and goals.
    pub env: Rng,
    /// Exploration noise.
    pub noise: Rng,
    /// Random actions.
    pub policy: Rng,
    /// Replay sampling.
    pub replay: Rng,
}

impl Rngs {
    /// The generators of a run seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Rngs {
            init: rng_for(seed, 0),
            env: rng_for(seed, 1),
            noise: rng_for(seed, 2),
            policy: rng_for(seed, 3),
            replay: rng_for(seed, 4),
        }
    }

    /// The generators an episode draws from.
    pub fn episode(&mut self) -> EpisodeRngs<'_> {
        EpisodeRngs {
            env: &mut self.env,
            noise: &mut self.noise,
            policy: &mut self.policy,
        }
    }
}

/// What the collection phase gathered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CollectStats {
    /// Episodes run.
    pub episodes: usize,
    /// Env steps over all of them (each a transition stored).
    pub steps: usize,
    /// Episodes that ended in success.
    pub successes: usize,
}

/// How a training-phase episode runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Noisy actor, transitions stored, DDPG updates after the episode.
    Train,
    /// Networks frozen and acting without noise; the graph is still rebuilt, grown and
    /// cleaned up (the thesis's zero-shot evaluation).
    Frozen,
}

/// One row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The training episode's index, from 0.
    pub episode: usize,
    /// 1 on success, else 0.
    pub success: u8,
    /// The sum of the env's rewards (`return` in the files).
    #[serde(rename = "return")]
    pub ret: f32,
    /// Env steps taken.
    pub steps: usize,
    /// Nodes of the graph after the episode (0 for H-DDPG).
    pub graph_nodes: usize,
    /// Edges of the graph after the episode (0 for H-DDPG).
    pub graph_edges: usize,
    /// Seconds since the run started, at the end of this episode's updates.
    pub wall_seconds: f64,
    /// Mean critic loss of the updates after the episode (empty when none ran).
    pub critic_loss: Option<f32>,
    /// Mean actor loss of the updates after the episode (empty when none ran).
    pub actor_loss: Option<f32>,
}

/// One row of `evals.csv`: an evaluation ([`Runner::evaluate`]) between training episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Env steps of the run before it, collection included.
    pub env_steps: usize,
    /// Training episodes before it.
    pub episodes: usize,
    /// Its episodes.
    pub eval_episodes: usize,
    /// The fraction of them that succeeded.
    pub success_rate: f64,
    /// Their mean length in steps.
    pub mean_steps: f64,
    /// Seconds since the run started, at its end.
    pub wall_seconds: f64,
}

/// The random stream of evaluation episodes: every evaluation of a run draws the same starts
/// and goals from it, so that its curve compares like with like.
const EVAL_STREAM: u64 = 5;

/// A run in progress: the agent, its generators, the schedule, the counters and the records
/// of the episodes so far.
///
/// # Example
///
/// A tiny HGB-DDPG run on the one-dimensional env of [`GoalEnv`]'s example: five collection
/// episodes, then three training episodes of ten updates each, with a hidden layer of 16.
///
/// ```
/// use hgb_core::agent::AgentKind;
/// use hgb_core::env::GoalEnv;
/// use hgb_core::experiment::{Config, Phase, Runner};
/// use hgb_core::native::NativeBackend;
/// # use hgb_core::Rng;
/// # use hgb_core::env::{EnvError, EnvSpec, Obs, Step};
/// # use rand::RngExt;
/// # #[derive(Default)]
/// # struct Line { x: f32, goal: f32, steps: usize }
/// # impl GoalEnv for Line {
/// #     fn name(&self) -> &str { "line" }
/// #     fn spec(&self) -> EnvSpec {
/// #         EnvSpec {
/// #             obs_dim: 1, goal_dim: 1, action_dim: 1,
/// #             action_bound: 1.0, max_episode_steps: 20,
/// #         }
/// #     }
/// #     fn reset(&mut self, rng: &mut Rng) -> Result<Obs, EnvError> {
/// #         (self.x, self.goal, self.steps) = (0.0, rng.random_range(5.0..9.0), 0);
/// #         Ok(self.obs())
/// #     }
/// #     fn step(&mut self, a: &[f32]) -> Result<Step, EnvError> {
/// #         self.x = (self.x + a[0].clamp(-1.0, 1.0)).clamp(0.0, 10.0);
/// #         self.steps += 1;
/// #         let obs = self.obs();
/// #         let reward = self.compute_reward(&obs.achieved_goal, &obs.desired_goal);
/// #         let terminated = self.compute_terminated(&obs.achieved_goal, &obs.desired_goal);
/// #         Ok(Step { obs, reward, terminated, truncated: !terminated && self.steps == 20 })
/// #     }
/// #     fn compute_reward(&self, achieved: &[f32], desired: &[f32]) -> f32 {
/// #         if self.compute_terminated(achieved, desired) { 0.0 } else { -1.0 }
/// #     }
/// #     fn compute_terminated(&self, achieved: &[f32], desired: &[f32]) -> bool {
/// #         self.true_distance(achieved, desired) <= 0.5
/// #     }
/// #     fn true_distance(&self, a: &[f32], b: &[f32]) -> f32 { (a[0] - b[0]).abs() }
/// #     fn random_action(&self, rng: &mut Rng) -> Vec<f32> { vec![rng.random_range(-1.0..=1.0)] }
/// # }
/// # impl Line {
/// #     fn obs(&self) -> Obs {
/// #         let (x, goal) = (vec![self.x], vec![self.goal]);
/// #         Obs { observation: x.clone(), achieved_goal: x, desired_goal: goal }
/// #     }
/// # }
///
/// let mut config = Config::new(AgentKind::Hgb);
/// config.ddpg.hidden = vec![16];
/// config.ddpg.batch_size = 16;
/// config.experiment.collect_episodes = 5;
/// config.experiment.episodes = 3;
/// config.experiment.iterations = 10;
///
/// let mut env = Line::default();
/// let mut runner = Runner::new(NativeBackend, config, env.spec())?;
/// assert_eq!(runner.collect(&mut env)?.episodes, 5);
/// while !runner.finished() {
///     let (record, _outcome) = runner.episode(&mut env, Phase::Train)?;
///     assert!(record.steps <= 20);
/// }
/// assert_eq!(runner.records().len(), 3);
/// // every episode lasts at least 5 steps, so the buffer held a batch from the start
/// assert_eq!(runner.updates(), 3 * 10);
/// assert!(runner.agent().memory().is_some_and(|m| m.graph().node_count() > 0));
/// # Ok::<(), hgb_core::Error>(())
/// ```
#[derive(Debug)]
pub struct Runner<B: Backend> {
    config: Config,
    agent: Agent<B>,
    rngs: Rngs,
    next_episode: usize,
    updates: usize,
    collected: Option<CollectStats>,
    records: Vec<EpisodeRecord>,
    started: Instant,
    /// The episode index at which [`Runner::rebuild_graph`] last ran, so that the schedule
    /// does not rebuild the same buffer twice.
    graph_rebuilt_at: Option<usize>,
    /// The hand edits applied so far, in order.
    edits: Vec<Edit>,
    /// Hand edits scheduled for coming episodes ([`Runner::schedule`]), by episode.
    pending: Vec<Edit>,
    /// The evaluations so far.
    evals: Vec<EvalRecord>,
}

/// Everything of a run but its tensors, as a checkpoint stores it.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct RunState {
    config: Config,
    next_episode: usize,
    updates: usize,
    elapsed_seconds: f64,
    collected: Option<CollectStats>,
    records: Vec<EpisodeRecord>,
    rngs: Rngs,
    agent: AgentState,
    #[serde(default)]
    edits: Vec<Edit>,
    #[serde(default)]
    pending: Vec<Edit>,
    #[serde(default)]
    evals: Vec<EvalRecord>,
}

/// The metadata key under which a checkpoint holds its [`RunState`] as JSON.
const STATE_KEY: &str = "hgb.run_state";

impl<B: Backend> Runner<B> {
    /// A fresh run of `config` on `backend` for an env with `spec`.
    pub fn new(backend: B, config: Config, spec: crate::env::EnvSpec) -> Result<Self> {
        config.validate()?;
        let mut rngs = Rngs::new(config.experiment.seed);
        let memory = (config.agent == AgentKind::Hgb).then_some((config.sgm, config.planner));
        let agent = Agent::new(
            backend,
            spec,
            config.ddpg.clone(),
            config.noise,
            memory,
            config.distance,
            &mut rngs.init,
        )?;
        Ok(Runner {
            config,
            agent,
            rngs,
            next_episode: 0,
            updates: 0,
            collected: None,
            records: Vec::new(),
            started: Instant::now(),
            graph_rebuilt_at: None,
            edits: Vec::new(),
            pending: Vec::new(),
            evals: Vec::new(),
        })
    }

    /// Everything that decides the rest of the run, as safetensors bytes: the networks, the
    /// target networks and the optimiser moments as tensors; the config, counters, records,
    /// random generators, noise, replay buffer, graph and hand edits (applied and scheduled)
    /// as JSON in a byte blob.
    pub fn checkpoint(&self) -> Result<Vec<u8>> {
        let mut file = TensorFile::new();
        let state = RunState {
            config: self.config.clone(),
            next_episode: self.next_episode,
            updates: self.updates,
            elapsed_seconds: self.started.elapsed().as_secs_f64(),
            collected: self.collected,
            records: self.records.clone(),
            rngs: self.rngs.clone(),
            agent: self.agent.save(&mut file)?,
            edits: self.edits.clone(),
            pending: self.pending.clone(),
            evals: self.evals.clone(),
        };
        let json = serde_json::to_string(&state).map_err(Error::json("writing a run state"))?;
        // a blob, not metadata: the header is capped at 100 MB, and the graph of a run with
        // a learned distance can pass that
        file.insert_bytes(STATE_KEY, json.into_bytes());
        file.to_bytes()
    }

    /// Continues a run from [`Runner::checkpoint`] bytes, on `backend`, for an env with
    /// `spec`. Refuses a checkpoint that is damaged or does not fit `config`.
    pub fn resume(
        backend: B,
        config: Config,
        spec: crate::env::EnvSpec,
        checkpoint: &[u8],
    ) -> Result<Self> {
        let file = TensorFile::from_bytes(checkpoint).map_err(Error::in_checkpoint("its file"))?;
        // checkpoints written before the run state moved to a blob hold it in the metadata
        let json = file
            .bytes(STATE_KEY)
            .or_else(|| file.metadata(STATE_KEY).map(str::as_bytes))
            .ok_or_else(|| {
                Error::Checkpoint(format!("no `{STATE_KEY}` entry: not an hgb checkpoint"))
            })?;
        let state: RunState = serde_json::from_slice(json)
            .map_err(Error::json("reading a run state"))
            .map_err(Error::in_checkpoint("its run state"))?;
        if state.config != config {
            return Err(Error::Checkpoint(
                "the checkpoint was written with a different config than the run's config.toml"
                    .into(),
            ));
        }
        let sequential = state
            .records
            .iter()
            .enumerate()
            .all(|(i, r)| r.episode == i);
        if state.records.len() != state.next_episode || !sequential {
            return Err(Error::Checkpoint(format!(
                "{} episode records for {} episodes",
                state.records.len(),
                state.next_episode
            )));
        }
        let mut runner = Runner::new(backend, config, spec)?;
        let vetoes_stored = state.agent.vetoes.is_some();
        runner
            .agent
            .restore(state.agent, &file)
            .map_err(Error::in_checkpoint("restoring the agent"))?;
        if !state.edits.is_empty() {
            let memory = runner.agent.memory_mut().ok_or_else(|| {
                Error::Checkpoint("hand edits of the graph in a run without one".into())
            })?;
            // the restored graph has them applied; growth and rebuilds keep their vetoes,
            // which a checkpoint older than its `vetoes` field does not store
            if !vetoes_stored {
                memory
                    .sgm_mut()
                    .set_vetoes(Vetoes::of(state.edits.iter().map(|e| &e.edit)));
            }
        }
        runner.edits = state.edits;
        runner.pending = state.pending;
        runner.evals = state.evals;
        runner.rngs = state.rngs;
        runner.next_episode = state.next_episode;
        runner.updates = state.updates;
        runner.collected = state.collected;
        runner.records = state.records;
        runner.started = Instant::now()
            .checked_sub(std::time::Duration::from_secs_f64(
                state.elapsed_seconds.max(0.0),
            ))
            .unwrap_or_else(Instant::now);
        Ok(runner)
    }

    /// Continues as `kind` from here on, with the networks, optimiser, noise, replay buffer
    /// and counters as they are: a finished H-DDPG run's low-level controller continues as
    /// HGB-DDPG (the thesis's out-of-distribution protocol) with this config's SGM and
    /// planner and an empty graph, until [`Runner::rebuild_graph`] fills it from the replay
    /// buffer; HGB-DDPG continues as H-DDPG without its graph.
    pub fn switch_agent(&mut self, kind: AgentKind) {
        self.config.agent = kind;
        self.agent
            .set_memory((kind == AgentKind::Hgb).then_some((self.config.sgm, self.config.planner)));
    }

    /// Rebuilds HGB-DDPG's graph from the replay buffer now (nothing for H-DDPG), before the
    /// next episode; the schedule in [`Runner::episode`] then skips a rebuild due at the same
    /// episode, which would give the same graph again.
    pub fn rebuild_graph<E: GoalEnv + ?Sized>(&mut self, env: &E) -> Result<()> {
        self.agent.rebuild_graph(env)?;
        self.graph_rebuilt_at = Some(self.next_episode);
        Ok(())
    }

    /// Schedules hand edits for coming episodes (`hgb train --edits`): each is applied at
    /// the start of its episode, after those scheduled before it for the same episode.
    /// Refuses an edit for an episode already begun, and any edit of a run without a graph.
    pub fn schedule(&mut self, edits: Vec<Edit>) -> Result<()> {
        if edits.is_empty() {
            return Ok(());
        }
        if self.agent.memory().is_none() {
            return Err(Error::Graph(
                "an H-DDPG run has no graph to edit; edits need --agent hgb".into(),
            ));
        }
        if let Some(e) = edits.iter().find(|e| e.episode < self.next_episode) {
            return Err(Error::Graph(format!(
                "an edit for episode {} is too late: the run is at episode {}",
                e.episode, self.next_episode
            )));
        }
        for e in &edits {
            e.edit.validate(self.agent.spec().node_dim())?;
        }
        self.pending.extend(edits);
        // stable: the order within an episode is kept
        self.pending.sort_by_key(|e| e.episode);
        Ok(())
    }

    /// Applies a hand edit now, before the next episode, and logs it with that episode.
    pub fn edit<E: GoalEnv + ?Sized>(&mut self, edit: GraphEdit, env: &E) -> Result<&Edit> {
        self.agent.edit_graph(&edit, env)?;
        self.edits.push(Edit {
            episode: self.next_episode,
            edit,
        });
        Ok(&self.edits[self.edits.len() - 1])
    }

    /// Applies the scheduled edits due at the next episode ([`Runner::episode`] does it
    /// first; call it before to see them in [`Runner::edits`] before the episode runs).
    pub fn apply_due_edits<E: GoalEnv + ?Sized>(&mut self, env: &E) -> Result<()> {
        let due = self
            .pending
            .iter()
            .take_while(|e| e.episode <= self.next_episode)
            .count();
        for e in self.pending.drain(..due).collect::<Vec<_>>() {
            self.edit(e.edit, env)?;
        }
        Ok(())
    }

    /// Takes over, after a crash, the edits a killed process had written to its run's
    /// edits file (`written`, in order) past this resumed run's checkpoint: those up to
    /// the checkpoint must be the checkpoint's own; the later ones are applied again at
    /// their episodes, in place of the scheduled edits they include (every edit due at an
    /// episode up to the last one written was written).
    pub fn recover_edits(&mut self, written: Vec<Edit>) -> Result<()> {
        let logged = self.edits.len();
        if written.len() < logged || written[..logged] != self.edits[..] {
            return Err(Error::Checkpoint(format!(
                "the edits file does not begin with the checkpoint's {logged} edits"
            )));
        }
        let later: Vec<Edit> = written.into_iter().skip(logged).collect();
        if let Some(last) = later.last().map(|e| e.episode) {
            self.pending.retain(|e| e.episode > last);
            self.schedule(later)?;
        }
        Ok(())
    }

    /// The hand edits applied so far, in order.
    pub fn edits(&self) -> &[Edit] {
        &self.edits
    }

    /// The collection phase's statistics, once it has run.
    pub fn collected(&self) -> Option<CollectStats> {
        self.collected
    }

    /// The records of the training episodes so far.
    pub fn records(&self) -> &[EpisodeRecord] {
        &self.records
    }

    /// The evaluations so far.
    pub fn evals(&self) -> &[EvalRecord] {
        &self.evals
    }

    /// Leaves `idle` out of the run's clock (`wall_seconds` and the checkpoint's elapsed
    /// time): time the run spent waiting, not training, as while paused from the live page.
    pub fn idle(&mut self, idle: std::time::Duration) {
        self.started = self.started.checked_add(idle).unwrap_or(self.started);
    }

    /// Whether the training schedule is done: `experiment.episodes` episodes run, or the env
    /// steps have reached `experiment.max_env_steps`.
    pub fn finished(&self) -> bool {
        let e = &self.config.experiment;
        self.next_episode >= e.episodes
            || (e.max_env_steps > 0 && self.env_steps() >= e.max_env_steps)
    }

    /// Env steps so far: the collection phase's and the training episodes'.
    pub fn env_steps(&self) -> usize {
        self.collected.map_or(0, |c| c.steps) + self.records.iter().map(|r| r.steps).sum::<usize>()
    }

    /// Runs `experiment.eval_episodes` evaluation episodes on `env` now
    /// ([`Agent::evaluate`]: the run itself is unchanged), the same starts and goals at every
    /// evaluation of the run, and records them.
    pub fn evaluate<E: GoalEnv>(&mut self, env: &mut E) -> Result<&EvalRecord> {
        let e = &self.config.experiment;
        let mut rng = rng_for(e.seed, EVAL_STREAM);
        let outcomes = self.agent.evaluate(env, e.eval_episodes, &mut rng)?;
        let n = outcomes.len().max(1) as f64;
        self.evals.push(EvalRecord {
            env_steps: self.env_steps(),
            episodes: self.next_episode,
            eval_episodes: outcomes.len(),
            success_rate: outcomes.iter().filter(|o| o.success).count() as f64 / n,
            mean_steps: outcomes.iter().map(|o| o.steps).sum::<usize>() as f64 / n,
            wall_seconds: self.started.elapsed().as_secs_f64(),
        });
        Ok(&self.evals[self.evals.len() - 1])
    }

    /// Whether the schedule (`experiment.eval_every_steps`) asks for an evaluation now: the
    /// run's env steps have passed a multiple of it since the last one.
    fn evaluation_due(&self) -> bool {
        let every = self.config.experiment.eval_every_steps;
        let last = self.evals.last().map_or(0, |r| r.env_steps);
        every > 0 && self.env_steps() / every > last / every
    }

    /// The agent.
    pub fn agent(&self) -> &Agent<B> {
        &self.agent
    }

    /// The agent, for loading weights or editing the graph.
    pub fn agent_mut(&mut self) -> &mut Agent<B> {
        &mut self.agent
    }

    /// The config of the run.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// DDPG updates run so far.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// The index of the next training episode.
    pub fn next_episode(&self) -> usize {
        self.next_episode
    }

    /// The collection phase on `env` (the collection variant): `collect_episodes` episodes
    /// whose transitions go to the replay buffer, with no training.
    pub fn collect<E: GoalEnv>(&mut self, env: &mut E) -> Result<CollectStats> {
        let e = &self.config.experiment;
        let mut stats = CollectStats::default();
        for _ in 0..e.collect_episodes {
            let reference_actor = e.collection == CollectionProtocol::Reference
                && stats.steps >= e.reference_random_steps;
            let opts = EpisodeOptions {
                policy: if reference_actor {
                    Policy::Actor { noise: false }
                } else {
                    Policy::Random
                },
                store: true,
                plan: false,
                grow_graph: reference_actor,
                cleanup: false,
            };
            let out = self
                .agent
                .run_episode(env, opts, &mut self.rngs.episode())?;
            stats.episodes += 1;
            stats.steps += out.steps;
            stats.successes += out.success as usize;
        }
        self.collected = Some(stats);
        Ok(stats)
    }

    /// One training-phase episode on `env`: the scheduled hand edits due now are applied
    /// first, then the graph is rebuilt when the schedule says so, and in [`Phase::Train`]
    /// the DDPG updates follow; then an evaluation, when one is due
    /// (`experiment.eval_every_steps`; [`Runner::evals`] has it).
    pub fn episode<E: GoalEnv>(
        &mut self,
        env: &mut E,
        phase: Phase,
    ) -> Result<(EpisodeRecord, EpisodeOutcome)> {
        self.apply_due_edits(&*env)?;
        if self
            .next_episode
            .is_multiple_of(self.config.experiment.graph_reconstruct_freq)
            && self.graph_rebuilt_at != Some(self.next_episode)
        {
            self.rebuild_graph(&*env)?;
        }
        let e = &self.config.experiment;
        let opts = match phase {
            Phase::Train => EpisodeOptions::TRAIN,
            Phase::Frozen => EpisodeOptions {
                policy: Policy::Actor { noise: false },
                ..EpisodeOptions::TRAIN
            },
        };
        let out = self
            .agent
            .run_episode(env, opts, &mut self.rngs.episode())?;
        let losses = match phase {
            Phase::Train => {
                let iterations = match e.updates_per_step {
                    Some(r) => (out.steps as f32 * r).round() as usize,
                    None => e.iterations,
                };
                let stats = self.agent.train(iterations, &mut self.rngs.replay, &*env)?;
                self.updates += stats.updates;
                stats.mean
            }
            Phase::Frozen => None,
        };
        let graph = self.agent.memory().map(|m| m.graph());
        let record = EpisodeRecord {
            episode: self.next_episode,
            success: out.success as u8,
            ret: out.ret,
            steps: out.steps,
            graph_nodes: graph.map_or(0, |g| g.node_count()),
            graph_edges: graph.map_or(0, |g| g.edge_count()),
            wall_seconds: self.started.elapsed().as_secs_f64(),
            critic_loss: losses.map(|l| l.critic),
            actor_loss: losses.map(|l| l.actor),
        };
        self.next_episode += 1;
        self.records.push(record.clone());
        if self.evaluation_due() {
            self.evaluate(env)?;
        }
        Ok((record, out))
    }
}
