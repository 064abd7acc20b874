//! The goal-conditioned DDPG learner (H-DDPG's low level): actor, critic, their targets and
//! optimisers, and the update of SPEC §2.
//!
//! # Shapes
//!
//! The actor maps `[n, obs_dim + goal_dim]` to `[n, action_dim]`; a critic maps
//! `[n, obs_dim + goal_dim + action_dim]` to `[n, 1]` (a distributional critic: to `[n, T]`,
//! the logits of the distance bins `1..=T`, `T = max_episode_steps`).

use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::distance::{Critics, distributional_target, expected_bin, softmax, steps_from_q};
use crate::env::EnvSpec;
use crate::error::{Error, Result, check};
use crate::nn::{AdamConfig, AdamW, Init, Mlp, Output, scalar};
use crate::normalizer::{NormalizeConfig, Normalizer};
use crate::replay::{Batch, HerConfig};
use crate::tensor::Backend;
use crate::tensor_file::TensorFile;

/// DDPG hyperparameters (thesis Table 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpgConfig {
    /// Widths of the hidden layers of both networks.
    pub hidden: Vec<usize>,
    /// The actor's optimiser.
    pub actor_optimizer: AdamConfig,
    /// The critic's optimiser.
    pub critic_optimizer: AdamConfig,
    /// Discount factor.
    pub gamma: f32,
    /// Soft-update rate of the target networks.
    pub tau: f32,
    /// Transitions per training iteration.
    pub batch_size: usize,
    /// Transitions the replay buffer keeps.
    pub buffer_capacity: usize,
    /// How both networks' weights are drawn.
    pub init: Init,
    /// Hindsight experience replay (off when absent): `her = { strategy = "future", k = 4 }`.
    pub her: Option<HerConfig>,
    /// Running normalisation of the inputs (off when absent): `normalize = {}` takes its
    /// defaults ([`NormalizeConfig`]).
    pub normalize: Option<NormalizeConfig>,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig {
            hidden: vec![256, 256],
            actor_optimizer: AdamConfig::default(),
            critic_optimizer: AdamConfig::default(),
            gamma: 0.99,
            tau: 0.005,
            batch_size: 64,
            buffer_capacity: 10_000,
            init: Init::Pytorch,
            her: None,
            normalize: None,
        }
    }
}

impl DdpgConfig {
    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            !self.hidden.is_empty(),
            "ddpg.hidden",
            format!("{:?}", self.hidden),
            "needs at least one layer",
        )?;
        for (i, &h) in self.hidden.iter().enumerate() {
            check(
                (1..=65_536).contains(&h),
                &format!("ddpg.hidden[{i}]"),
                h,
                "must be in [1, 65536]",
            )?;
        }
        self.actor_optimizer.validate("ddpg.actor_optimizer")?;
        self.critic_optimizer.validate("ddpg.critic_optimizer")?;
        check(
            (0.0..=1.0).contains(&self.gamma),
            "ddpg.gamma",
            self.gamma,
            "must be in [0, 1]",
        )?;
        check(
            self.tau > 0.0 && self.tau <= 1.0,
            "ddpg.tau",
            self.tau,
            "must be in (0, 1]",
        )?;
        check(
            self.batch_size >= 1,
            "ddpg.batch_size",
            self.batch_size,
            "must be >= 1",
        )?;
        check(
            self.buffer_capacity >= self.batch_size,
            "ddpg.buffer_capacity",
            self.buffer_capacity,
            "must be >= ddpg.batch_size",
        )?;
        if let Some(her) = &self.her {
            her.validate()?;
        }
        if let Some(n) = &self.normalize {
            n.validate()?;
        }
        Ok(())
    }
}

/// The step counts of the optimisers (they set Adam's bias corrections); every critic of an
/// ensemble steps with each update, so one count serves them all.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OptimiserSteps {
    /// AdamW steps the actor's optimiser has taken.
    pub actor: u64,
    /// AdamW steps each critic's optimiser has taken.
    pub critic: u64,
}

/// The losses of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// The critics' mean loss, before their step: the squared TD error, or the
    /// distributional critic's cross-entropy.
    pub critic: f32,
    /// The actor's loss with the updated critics, before its step: `-mean Q(s, g, mu(s, g))`
    /// (the critics' mean Q), or the distributional critic's mean expected distance.
    pub actor: f32,
}

/// One critic: its network, target network and optimiser.
#[derive(Debug, Clone)]
struct Critic<B: Backend> {
    net: Mlp<B>,
    target: Mlp<B>,
    opt: AdamW<B>,
}

/// Rows per forward when a learned distance is evaluated, so that the activations of a
/// large batch of pairs stay small.
const DISTANCE_CHUNK: usize = 4096;

/// Actor, critics, target networks and optimisers.
#[derive(Debug, Clone)]
pub struct Ddpg<B: Backend> {
    backend: B,
    config: DdpgConfig,
    spec: EnvSpec,
    kind: Critics,
    actor: Mlp<B>,
    actor_target: Mlp<B>,
    actor_opt: AdamW<B>,
    /// One critic, or an ensemble; the first is SPEC §2's.
    critics: Vec<Critic<B>>,
    /// The inputs' running normalisation (`ddpg.normalize`).
    normalizer: Option<Normalizer>,
}

impl<B: Backend> Ddpg<B> {
    /// Networks initialised from `rng` (the actor first, then each critic); targets are
    /// exact copies.
    pub fn new(
        backend: B,
        config: DdpgConfig,
        spec: EnvSpec,
        kind: Critics,
        rng: &mut Rng,
    ) -> Result<Self> {
        let input = spec.obs_dim + spec.goal_dim;
        let sizes = |inp: usize, out: usize| {
            let mut s = vec![inp];
            s.extend(&config.hidden);
            s.push(out);
            s
        };
        let b = &backend;
        let actor = Mlp::new(
            b,
            &sizes(input, spec.action_dim),
            Output::Tanh {
                scale: spec.action_bound,
            },
            config.init,
            rng,
        )?;
        let (count, outputs) = match kind {
            Critics::Scalar { count } => (count, 1),
            Critics::Distributional => (1, spec.max_episode_steps),
        };
        check(
            outputs >= 1,
            "max_episode_steps",
            outputs,
            "must be >= 1 for a distributional critic",
        )?;
        let critics = (0..count)
            .map(|_| {
                let net = Mlp::new(
                    b,
                    &sizes(input + spec.action_dim, outputs),
                    Output::Linear,
                    config.init,
                    rng,
                )?;
                Ok(Critic {
                    target: net.detached(b),
                    opt: AdamW::new(b, &net, config.critic_optimizer)?,
                    net,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let normalizer = config
            .normalize
            .map(|c| Normalizer::new(c, spec.obs_dim, spec.goal_dim));
        Ok(Ddpg {
            normalizer,
            actor_target: actor.detached(b),
            actor_opt: AdamW::new(b, &actor, config.actor_optimizer)?,
            actor,
            critics,
            kind,
            backend,
            config,
            spec,
        })
    }

    /// The backend the networks live on.
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// The hyperparameters.
    pub fn config(&self) -> &DdpgConfig {
        &self.config
    }

    /// The sizes of the env the networks were made for.
    pub fn spec(&self) -> EnvSpec {
        self.spec
    }

    /// The inputs' normaliser (`ddpg.normalize`).
    pub fn normalizer(&self) -> Option<&Normalizer> {
        self.normalizer.as_ref()
    }

    /// Replaces the normaliser's statistics (from a checkpoint or a run's
    /// `normalizer.json`); refuses one of other sizes, or one for a learner without.
    pub fn set_normalizer(&mut self, n: Normalizer) -> Result<()> {
        check(
            self.normalizer.is_some(),
            "normalizer",
            "given",
            "needs ddpg.normalize in the config",
        )?;
        n.validate(self.spec.obs_dim, self.spec.goal_dim)?;
        self.normalizer = Some(n);
        Ok(())
    }

    /// Takes a stored state (its observation and achieved goal) into the normaliser's
    /// statistics; nothing without one.
    pub fn observe(&mut self, observation: &[f32], achieved_goal: &[f32]) {
        if let Some(n) = &mut self.normalizer {
            n.observe(observation, achieved_goal);
        }
    }

    /// `[observation | goal]` rows as the networks take them: normalised, when the learner
    /// normalises.
    fn inputs<'a>(&self, rows: &'a [f32]) -> std::borrow::Cow<'a, [f32]> {
        match &self.normalizer {
            Some(n) => {
                let mut rows = rows.to_vec();
                n.apply(&mut rows);
                std::borrow::Cow::Owned(rows)
            }
            None => std::borrow::Cow::Borrowed(rows),
        }
    }

    /// What the critics are.
    pub fn critics_kind(&self) -> Critics {
        self.kind
    }

    /// The actor network.
    pub fn actor(&self) -> &Mlp<B> {
        &self.actor
    }

    /// The actor network, for loading weights (the targets follow with
    /// [`Ddpg::sync_targets`]).
    pub fn actor_mut(&mut self) -> &mut Mlp<B> {
        &mut self.actor
    }

    /// The (first) critic network.
    pub fn critic(&self) -> &Mlp<B> {
        &self.critics[0].net
    }

    /// The name of critic `i` in weight files: `critic`, then `critic1`, `critic2`, ...
    fn critic_name(i: usize) -> String {
        if i == 0 {
            "critic".into()
        } else {
            format!("critic{i}")
        }
    }

    /// Every critic's weights as one safetensors file (`critic.*`, `critic1.*`, ...).
    pub fn critics_to_safetensors(&self) -> Result<Vec<u8>> {
        let mut file = TensorFile::new();
        for (i, c) in self.critics.iter().enumerate() {
            c.net
                .save_into(&self.backend, &Self::critic_name(i), &mut file)?;
        }
        file.to_bytes()
    }

    /// Loads the actor's and every critic's weights (files as `hgb train` writes them) and
    /// makes the targets exact copies; nothing changes unless all of it loads.
    pub fn load_weights(&mut self, actor: &[u8], critics: &[u8]) -> Result<()> {
        let b = &self.backend;
        let mut loaded = self.clone();
        loaded.actor.load_safetensors(b, actor, "actor")?;
        let file = TensorFile::from_bytes(critics)?;
        for (i, c) in loaded.critics.iter_mut().enumerate() {
            c.net.load_from(b, &Self::critic_name(i), &file)?;
        }
        loaded.sync_targets();
        *self = loaded;
        Ok(())
    }

    /// Adds every network, target network and optimiser moment to `file` (`actor.*`,
    /// `critic.*`, `actor_target.*`, `critic_target.*`, `actor_opt.m.*`, ..., and
    /// `critic1.*` ... for an ensemble); returns the optimisers' step counts.
    pub fn save_into(&self, file: &mut TensorFile) -> Result<OptimiserSteps> {
        let b = &self.backend;
        self.actor.save_into(b, "actor", file)?;
        self.actor_target.save_into(b, "actor_target", file)?;
        self.actor_opt
            .save_into(b, &self.actor, "actor_opt", file)?;
        for (i, c) in self.critics.iter().enumerate() {
            let name = Self::critic_name(i);
            c.net.save_into(b, &name, file)?;
            c.target.save_into(b, &format!("{name}_target"), file)?;
            c.opt.save_into(b, &c.net, &format!("{name}_opt"), file)?;
        }
        Ok(OptimiserSteps {
            actor: self.actor_opt.steps(),
            critic: self.critics[0].opt.steps(),
        })
    }

    /// Restores what [`Ddpg::save_into`] wrote; nothing changes unless all of it loads.
    pub fn load_from(&mut self, file: &TensorFile, steps: OptimiserSteps) -> Result<()> {
        let b = &self.backend;
        let mut restored = self.clone();
        restored.actor.load_from(b, "actor", file)?;
        restored.actor_target.load_from(b, "actor_target", file)?;
        restored.actor_target = restored.actor_target.detached(b);
        let actor = &restored.actor;
        restored
            .actor_opt
            .load_from(b, actor, "actor_opt", file, steps.actor)?;
        for (i, c) in restored.critics.iter_mut().enumerate() {
            let name = Self::critic_name(i);
            c.net.load_from(b, &name, file)?;
            c.target.load_from(b, &format!("{name}_target"), file)?;
            c.target = c.target.detached(b);
            c.opt
                .load_from(b, &c.net, &format!("{name}_opt"), file, steps.critic)?;
        }
        *self = restored;
        Ok(())
    }

    /// Makes the target networks exact copies of the networks.
    pub fn sync_targets(&mut self) {
        let b = &self.backend;
        self.actor_target = self.actor.detached(b);
        for c in &mut self.critics {
            c.target = c.net.detached(b);
        }
    }

    /// The actor's action for a batch of `[obs, goal]` rows (row-major `[n, obs+goal]`).
    pub fn act_batch(&self, obs_goal: &[f32]) -> Result<Vec<f32>> {
        let b = &self.backend;
        let input = self.spec.obs_dim + self.spec.goal_dim;
        let x = b.from_slice(&self.inputs(obs_goal), obs_goal.len() / input, input)?;
        let a = b.to_vec(&self.actor.forward(b, &x)?)?;
        if let Some(bad) = a.iter().find(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "the actor's action".into(),
                value: *bad,
            });
        }
        Ok(a)
    }

    /// The actor's action for one observation and goal.
    pub fn act(&self, obs: &[f32], goal: &[f32]) -> Result<Vec<f32>> {
        let mut x = Vec::with_capacity(obs.len() + goal.len());
        x.extend_from_slice(obs);
        x.extend_from_slice(goal);
        self.act_batch(&x)
    }

    /// The learned distance in steps for each `(from, to)` pair of graph nodes
    /// ([`EnvSpec::node`]; `to` may be a bare goal): the critic's input is the observation
    /// of `from` and the goal of `to`. With the actor's action `mu(from, to)`, the steps to
    /// go of each critic's Q ([`steps_from_q`], clipped to `[0, max_episode_steps]`), the
    /// largest over an ensemble; or the distributional critic's expected bin. One forward
    /// per 4096 pairs (`DISTANCE_CHUNK`).
    pub fn distances(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        let mut out = Vec::with_capacity(pairs.len());
        for chunk in pairs.chunks(DISTANCE_CHUNK) {
            out.extend(self.distance_chunk(chunk)?);
        }
        if let Some(bad) = out.iter().find(|d| !d.is_finite()) {
            return Err(Error::NonFinite {
                what: "the critic's distance".into(),
                value: *bad,
            });
        }
        Ok(out)
    }

    fn distance_chunk(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        let b = &self.backend;
        let spec = &self.spec;
        let (node, goal) = (spec.node_dim(), spec.goal_dim);
        let width = spec.obs_dim + goal;
        let mut rows = Vec::with_capacity(pairs.len() * width);
        for (from, to) in pairs {
            if from.len() != node || (to.len() != node && to.len() != goal) {
                return Err(Error::Graph(format!(
                    "a distance from a state of dimension {} to one of dimension {}: this \
                     env's graph nodes have {node} numbers (goals {goal})",
                    from.len(),
                    to.len()
                )));
            }
            rows.extend_from_slice(spec.node_observation(from));
            rows.extend_from_slice(spec.node_goal(to));
        }
        let n = pairs.len();
        if let Some(norm) = &self.normalizer {
            norm.apply(&mut rows);
        }
        let x = b.from_slice(&rows, n, width)?;
        let mu = self.actor.forward(b, &x)?;
        let xa = b.concat_cols(&[&x, &mu])?;
        let max = self.spec.max_episode_steps as f32;
        match self.kind {
            Critics::Scalar { .. } => {
                let mut d = vec![0.0f32; n];
                for c in &self.critics {
                    let q = b.to_vec(&c.net.forward(b, &xa)?)?;
                    for (d, q) in d.iter_mut().zip(q) {
                        if q.is_nan() {
                            return Err(Error::NonFinite {
                                what: "the critic's Q".into(),
                                value: q,
                            });
                        }
                        *d = d.max(steps_from_q(q, self.config.gamma, max));
                    }
                }
                Ok(d)
            }
            Critics::Distributional => {
                let logits = b.to_vec(&self.critics[0].net.forward(b, &xa)?)?;
                let bins = self.spec.max_episode_steps;
                Ok(logits
                    .chunks(bins)
                    .map(|row| expected_bin(&softmax(row)))
                    .collect())
            }
        }
    }

    /// One training iteration: a step of each critic (on its TD error, or the
    /// distributional cross-entropy), an actor step through detached copies of the updated
    /// critics (so no critic weight gradients are computed), then soft updates of every
    /// target.
    pub fn update(&mut self, batch: &Batch) -> Result<Losses> {
        let b = &self.backend;
        let n = batch.len;
        let input = self.spec.obs_dim + self.spec.goal_dim;
        let s = b.from_slice(&self.inputs(&batch.obs_goal), n, input)?;
        let a = b.from_slice(&batch.action, n, self.spec.action_dim)?;
        let s2 = b.from_slice(&self.inputs(&batch.next_obs_goal), n, input)?;
        let a2 = self.actor_target.forward(b, &s2)?;
        let s2a2 = b.concat_cols(&[&s2, &a2])?;
        let sa = b.concat_cols(&[&s, &a])?;

        let mut critic_loss = 0.0;
        let (gamma, tau) = (self.config.gamma, self.config.tau);
        let kind = self.kind;
        let bins = self.spec.max_episode_steps;
        for c in &mut self.critics {
            // Each loss and its gradients are computed in a block of their own, so that the
            // graph is gone, and the parameters unshared, by the time the optimiser steps.
            let (loss, grads) = {
                let loss = match kind {
                    Critics::Scalar { .. } => {
                        let r = b.from_slice(&batch.reward, n, 1)?;
                        let not_done = b.from_slice(&batch.not_done, n, 1)?;
                        let q2 = c.target.forward(b, &s2a2)?;
                        let discounted = b.affine(&b.mul(&not_done, &q2)?, gamma, 0.0)?;
                        let y = b.detach(&b.add(&r, &discounted)?);
                        let q = c.net.forward(b, &sa)?;
                        let td = b.sub(&q, &y)?;
                        b.mean(&b.mul(&td, &td)?)?
                    }
                    Critics::Distributional => {
                        let next = b.to_vec(&c.target.forward(b, &s2a2)?)?;
                        let mut target = Vec::with_capacity(n * bins);
                        for (row, &nd) in next.chunks(bins).zip(&batch.not_done) {
                            target.extend(distributional_target(&softmax(row), nd == 0.0));
                        }
                        let target = b.from_slice(&target, n, bins)?;
                        let logp = b.log_softmax(&c.net.forward(b, &sa)?)?;
                        // cross-entropy summed over bins, mean over rows
                        b.affine(&b.mean(&b.mul(&target, &logp)?)?, -(bins as f32), 0.0)?
                    }
                };
                let wrt: Vec<&B::Tensor> = c.net.params().iter().collect();
                (scalar(b, &loss, "the critic loss")?, b.grads(&loss, &wrt)?)
            };
            // The critic's target moves with it: nothing below reads a critic's target.
            c.opt
                .step_and_soft_update(b, &mut c.net, &grads, &mut c.target, tau)?;
            critic_loss += loss;
        }
        critic_loss /= self.critics.len() as f32;

        let (actor_loss, grads) = {
            let mu = self.actor.forward(b, &s)?;
            let smu = b.concat_cols(&[&s, &mu])?;
            let loss = match kind {
                Critics::Scalar { count: 1 } => {
                    let q = self.critics[0].net.detached(b).forward(b, &smu)?;
                    b.affine(&b.mean(&q)?, -1.0, 0.0)?
                }
                Critics::Scalar { count } => {
                    let mut sum: Option<B::Tensor> = None;
                    for c in &self.critics {
                        let q = b.mean(&c.net.detached(b).forward(b, &smu)?)?;
                        sum = Some(match sum {
                            None => q,
                            Some(s) => b.add(&s, &q)?,
                        });
                    }
                    let sum = sum.expect("an ensemble has critics");
                    b.affine(&sum, -1.0 / count as f32, 0.0)?
                }
                Critics::Distributional => {
                    let logits = self.critics[0].net.detached(b).forward(b, &smu)?;
                    let p = b.exp(&b.log_softmax(&logits)?)?;
                    let steps: Vec<f32> =
                        (0..n).flat_map(|_| (1..=bins).map(|j| j as f32)).collect();
                    let steps = b.from_slice(&steps, n, bins)?;
                    b.affine(&b.mean(&b.mul(&p, &steps)?)?, bins as f32, 0.0)?
                }
            };
            let wrt: Vec<&B::Tensor> = self.actor.params().iter().collect();
            (scalar(b, &loss, "the actor loss")?, b.grads(&loss, &wrt)?)
        };
        self.actor_opt.step_and_soft_update(
            b,
            &mut self.actor,
            &grads,
            &mut self.actor_target,
            tau,
        )?;
        Ok(Losses {
            critic: critic_loss,
            actor: actor_loss,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::q_from_steps;
    use crate::native::NativeBackend;

    fn spec(max_episode_steps: usize) -> EnvSpec {
        EnvSpec {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
            action_bound: 1.0,
            max_episode_steps,
        }
    }

    /// A learner with one hidden layer of 2 whose critics are set by hand.
    fn learner(kind: Critics, steps: usize) -> Ddpg<NativeBackend> {
        let config = DdpgConfig {
            hidden: vec![2],
            ..DdpgConfig::default()
        };
        Ddpg::new(
            NativeBackend,
            config,
            spec(steps),
            kind,
            &mut crate::rng_for(0, 0),
        )
        .unwrap()
    }

    /// Sets critic `i` to `[w0 (2 x in), b0 (2), w1 (out x 2), b1 (out)]`.
    fn set_critic(d: &mut Ddpg<NativeBackend>, i: usize, w0: &[f32], w1: &[f32], b1: &[f32]) {
        let out = b1.len();
        let mut file = TensorFile::new();
        file.insert("c.fc0.weight", vec![2, w0.len() / 2], w0.to_vec());
        file.insert("c.fc0.bias", vec![2], vec![0.0, 0.0]);
        file.insert("c.fc1.weight", vec![out, 2], w1.to_vec());
        file.insert("c.fc1.bias", vec![out], b1.to_vec());
        d.critics[i]
            .net
            .load_from(&NativeBackend, "c", &file)
            .unwrap();
    }

    /// Hidden unit 0 is `relu(gx - x)`: the x-coordinate still to go.
    const TO_GO: [f32; 12] = [-1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

    #[test]
    fn a_hand_set_critic_gives_the_formulas_distances() {
        // Q = -(x still to go): d = ln(1 - 0.01 (gx - x)) / ln 0.99, clipped to [0, 100]
        let mut d = learner(Critics::Scalar { count: 1 }, 100);
        set_critic(&mut d, 0, &TO_GO, &[-1.0, 0.0], &[0.0]);
        let (s, near, far, behind) = ([1.0f32, 2.0], [4.0f32, 9.0], [51.0f32, 0.0], [0.0f32, 2.0]);
        let got = d
            .distances(&[(&s, &near), (&s, &far), (&s, &behind), (&near, &s)])
            .unwrap();
        let want = |dx: f32| (1.0 - 0.01 * dx).ln() / 0.99f32.ln();
        assert!((got[0] - want(3.0)).abs() < 1e-4, "{got:?}");
        assert!((got[1] - want(50.0)).abs() < 1e-3, "{got:?}");
        // 99 to go is ln(0.01) / ln(0.99) = 458 steps: clipped to the horizon
        assert_eq!(
            d.distances(&[(&[0.0, 0.0], &[99.0, 0.0])]).unwrap()[0],
            100.0
        );
        assert_eq!(got[2], 0.0, "nothing to go: Q = 0");
        assert_eq!(got[3], 0.0, "the pair's order is (from, to)");
        // Q at 10 steps gives 10 steps
        set_critic(&mut d, 0, &TO_GO, &[0.0, 0.0], &[q_from_steps(10.0, 0.99)]);
        assert!((d.distances(&[(&s, &near)]).unwrap()[0] - 10.0).abs() < 1e-3);
    }

    #[test]
    fn an_ensemble_takes_the_largest_distance() {
        let mut d = learner(Critics::Scalar { count: 2 }, 100);
        set_critic(&mut d, 0, &TO_GO, &[-1.0, 0.0], &[0.0]);
        set_critic(&mut d, 1, &TO_GO, &[-2.0, 0.0], &[0.0]);
        let (s, g) = ([1.0f32, 2.0], [4.0f32, 9.0]);
        let got = d.distances(&[(&s, &g), (&g, &s)]).unwrap();
        let want = (1.0 - 0.01 * 6.0f32).ln() / 0.99f32.ln();
        assert!((got[0] - want).abs() < 1e-4, "{got:?}");
        assert_eq!(got[1], 0.0);
        // and the other way round: the first critic the pessimist
        set_critic(&mut d, 0, &TO_GO, &[-3.0, 0.0], &[0.0]);
        let want = (1.0 - 0.01 * 9.0f32).ln() / 0.99f32.ln();
        assert!((d.distances(&[(&s, &g)]).unwrap()[0] - want).abs() < 1e-4);
    }

    #[test]
    fn the_distributional_distance_is_the_expected_bin() {
        // logits [0, ln 2, 0, 0]: p = [1, 2, 1, 1] / 5, expected bin 1.2 + ... = 2.4
        let mut d = learner(Critics::Distributional, 4);
        set_critic(
            &mut d,
            0,
            &[0.0; 12],
            &[0.0; 8],
            &[0.0, 2f32.ln(), 0.0, 0.0],
        );
        let (s, g) = ([1.0f32, 2.0], [4.0f32, 9.0]);
        let got = d.distances(&[(&s, &g)]).unwrap();
        assert!((got[0] - 2.4).abs() < 1e-5, "{got:?}");
    }

    #[test]
    fn nodes_that_keep_observations_give_the_critic_the_observation_of_from() {
        // observations (x, y, vx), goals (x, y): a node is (gx, gy, x, y, vx); the critic's
        // input is [x, y, vx, goal x, goal y, a0, a1]; hidden 0 = relu(goal x - x), hidden
        // 1 = relu(vx), Q = -(hidden 0) - (hidden 1)
        let config = DdpgConfig {
            hidden: vec![2],
            ..DdpgConfig::default()
        };
        let spec = EnvSpec {
            obs_dim: 3,
            ..spec(100)
        };
        assert_eq!(spec.node_dim(), 5);
        let mut d = Ddpg::new(
            NativeBackend,
            config,
            spec,
            Critics::Scalar { count: 1 },
            &mut crate::rng_for(0, 0),
        )
        .unwrap();
        #[rustfmt::skip]
        let w0 = [
            -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0,
        ];
        set_critic(&mut d, 0, &w0, &[-1.0, -1.0], &[0.0]);
        // the goal part of `from` (9, 9) and the observation part of `to` are not read
        let from = [9.0f32, 9.0, 1.0, 2.0, 3.0];
        let (to_node, to_goal) = ([4.0f32, 9.0, 7.0, 7.0, 7.0], [4.0f32, 9.0]);
        let got = d
            .distances(&[(&from, &to_node), (&from, &to_goal)])
            .unwrap();
        let want = (1.0 - 0.01 * 6.0f32).ln() / 0.99f32.ln();
        assert!((got[0] - want).abs() < 1e-4, "{got:?}");
        assert_eq!(got[0], got[1]);
        // a bare goal is not a node to measure from
        let e = d.distances(&[(&to_goal, &to_node)]).unwrap_err();
        assert!(e.to_string().contains("graph nodes have 5 numbers"), "{e}");
    }

    #[test]
    fn every_kind_of_critic_trains_and_saves_under_its_names() {
        let replay = {
            let mut r = crate::replay::ReplayBuffer::new(100);
            for i in 0..100 {
                let x = (i % 10) as f32;
                r.push(crate::replay::Transition {
                    obs: vec![x, 1.0],
                    achieved_goal: vec![x, 1.0],
                    goal: vec![5.0, 5.0],
                    action: vec![0.5, 0.5],
                    reward: if i % 7 == 0 { 0.0 } else { -1.0 },
                    next_obs: vec![x + 0.5, 1.5],
                    next_achieved_goal: vec![x + 0.5, 1.5],
                    terminated: i % 7 == 0,
                })
                .unwrap();
            }
            r
        };
        for kind in [
            Critics::Scalar { count: 1 },
            Critics::Scalar { count: 3 },
            Critics::Distributional,
        ] {
            let mut d = learner(kind, 10);
            let mut rng = crate::rng_for(1, 4);
            for _ in 0..5 {
                let l = d
                    .update(&replay.sample(16, &mut rng, None).unwrap().unwrap())
                    .unwrap();
                assert!(
                    l.critic.is_finite() && l.actor.is_finite(),
                    "{kind:?}: {l:?}"
                );
            }
            let mut file = TensorFile::new();
            d.save_into(&mut file).unwrap();
            let names: Vec<&str> = file.names().collect();
            let count = match kind {
                Critics::Scalar { count } => count,
                Critics::Distributional => 1,
            };
            for i in 0..count {
                let name = Ddpg::<NativeBackend>::critic_name(i);
                assert!(names.contains(&format!("{name}_target.fc0.weight").as_str()));
            }
            let mut back = learner(kind, 10);
            back.load_weights(
                &d.actor().to_safetensors(&NativeBackend, "actor").unwrap(),
                &d.critics_to_safetensors().unwrap(),
            )
            .unwrap();
            let pairs: [(&[f32], &[f32]); 1] = [(&[1.0, 1.0], &[5.0, 5.0])];
            assert_eq!(
                d.distances(&pairs).unwrap(),
                back.distances(&pairs).unwrap()
            );
        }
    }
}
