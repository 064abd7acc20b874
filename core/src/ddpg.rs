//! The goal-conditioned DDPG learner (H-DDPG's low level): actor, critic, their targets and
//! optimisers, and the update of SPEC §2.
//!
//! # Shapes
//!
//! The actor maps `[n, obs_dim + goal_dim]` to `[n, action_dim]`; the critic maps
//! `[n, obs_dim + goal_dim + action_dim]` to `[n, 1]`.

use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::env::EnvSpec;
use crate::error::{Result, check};
use crate::nn::{AdamConfig, AdamW, Init, Mlp, Output, scalar};
use crate::replay::Batch;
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
        )
    }
}

/// The step counts of the two optimisers (they set Adam's bias corrections).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OptimiserSteps {
    pub actor: u64,
    pub critic: u64,
}

/// The losses of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// Mean squared TD error, before the step.
    pub critic: f32,
    /// `-mean Q(s, g, mu(s, g))` with the updated critic, before the actor's step.
    pub actor: f32,
}

/// Actor, critic, target networks and optimisers.
#[derive(Debug, Clone)]
pub struct Ddpg<B: Backend> {
    backend: B,
    config: DdpgConfig,
    spec: EnvSpec,
    actor: Mlp<B>,
    critic: Mlp<B>,
    actor_target: Mlp<B>,
    critic_target: Mlp<B>,
    actor_opt: AdamW<B>,
    critic_opt: AdamW<B>,
}

impl<B: Backend> Ddpg<B> {
    /// Networks initialised from `rng` (actor first, then critic); targets are exact copies.
    pub fn new(backend: B, config: DdpgConfig, spec: EnvSpec, rng: &mut Rng) -> Result<Self> {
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
        let critic = Mlp::new(
            b,
            &sizes(input + spec.action_dim, 1),
            Output::Linear,
            config.init,
            rng,
        )?;
        Ok(Ddpg {
            actor_target: actor.detached(b),
            critic_target: critic.detached(b),
            actor_opt: AdamW::new(b, &actor, config.actor_optimizer)?,
            critic_opt: AdamW::new(b, &critic, config.critic_optimizer)?,
            actor,
            critic,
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

    /// The actor network.
    pub fn actor(&self) -> &Mlp<B> {
        &self.actor
    }

    /// The critic network.
    pub fn critic(&self) -> &Mlp<B> {
        &self.critic
    }

    /// Mutable access to both networks (for loading weights); targets follow via
    /// [`Ddpg::sync_targets`].
    pub fn networks_mut(&mut self) -> (&mut Mlp<B>, &mut Mlp<B>) {
        (&mut self.actor, &mut self.critic)
    }

    /// Adds every network, target network and optimiser moment to `file` (`actor.*`,
    /// `critic.*`, `actor_target.*`, `critic_target.*`, `actor_opt.m.*`, ...); returns the
    /// optimisers' step counts.
    pub fn save_into(&self, file: &mut TensorFile) -> Result<OptimiserSteps> {
        let b = &self.backend;
        for (prefix, net) in self.networks() {
            net.save_into(b, prefix, file)?;
        }
        self.actor_opt
            .save_into(b, &self.actor, "actor_opt", file)?;
        self.critic_opt
            .save_into(b, &self.critic, "critic_opt", file)?;
        Ok(OptimiserSteps {
            actor: self.actor_opt.steps(),
            critic: self.critic_opt.steps(),
        })
    }

    /// Restores what [`Ddpg::save_into`] wrote; nothing changes unless all of it loads.
    pub fn load_from(&mut self, file: &TensorFile, steps: OptimiserSteps) -> Result<()> {
        let b = &self.backend;
        let mut restored = self.clone();
        restored.actor.load_from(b, "actor", file)?;
        restored.critic.load_from(b, "critic", file)?;
        restored.actor_target.load_from(b, "actor_target", file)?;
        restored.critic_target.load_from(b, "critic_target", file)?;
        restored.actor_target = restored.actor_target.detached(b);
        restored.critic_target = restored.critic_target.detached(b);
        let (actor, critic) = (&restored.actor, &restored.critic);
        restored
            .actor_opt
            .load_from(b, actor, "actor_opt", file, steps.actor)?;
        restored
            .critic_opt
            .load_from(b, critic, "critic_opt", file, steps.critic)?;
        *self = restored;
        Ok(())
    }

    fn networks(&self) -> [(&'static str, &Mlp<B>); 4] {
        [
            ("actor", &self.actor),
            ("critic", &self.critic),
            ("actor_target", &self.actor_target),
            ("critic_target", &self.critic_target),
        ]
    }

    /// Makes the target networks exact copies of the networks.
    pub fn sync_targets(&mut self) {
        self.actor_target = self.actor.detached(&self.backend);
        self.critic_target = self.critic.detached(&self.backend);
    }

    /// The actor's action for a batch of `[obs, goal]` rows (row-major `[n, obs+goal]`).
    pub fn act_batch(&self, obs_goal: &[f32]) -> Result<Vec<f32>> {
        let b = &self.backend;
        let input = self.spec.obs_dim + self.spec.goal_dim;
        let x = b.from_slice(obs_goal, obs_goal.len() / input, input)?;
        let a = b.to_vec(&self.actor.forward(b, &x)?)?;
        if let Some(bad) = a.iter().find(|v| !v.is_finite()) {
            return Err(crate::error::Error::NonFinite {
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

    /// One training iteration: a critic step on the TD error, an actor step on
    /// `-Q(s, g, mu(s, g))` through a detached copy of the updated critic (so no critic weight
    /// gradients are computed), then soft updates of both targets.
    pub fn update(&mut self, batch: &Batch) -> Result<Losses> {
        let b = &self.backend;
        let n = batch.len;
        let input = self.spec.obs_dim + self.spec.goal_dim;
        let s = b.from_slice(&batch.obs_goal, n, input)?;
        let a = b.from_slice(&batch.action, n, self.spec.action_dim)?;
        let r = b.from_slice(&batch.reward, n, 1)?;
        let not_done = b.from_slice(&batch.not_done, n, 1)?;
        let s2 = b.from_slice(&batch.next_obs_goal, n, input)?;

        // Each loss and its gradients are computed in a block of their own, so that the
        // graph is gone, and the parameters unshared, by the time the optimiser steps.
        let (critic_loss, grads) = {
            let a2 = self.actor_target.forward(b, &s2)?;
            let q2 = self
                .critic_target
                .forward(b, &b.concat_cols(&[&s2, &a2])?)?;
            let discounted = b.affine(&b.mul(&not_done, &q2)?, self.config.gamma, 0.0)?;
            let y = b.detach(&b.add(&r, &discounted)?);
            let q = self.critic.forward(b, &b.concat_cols(&[&s, &a])?)?;
            let td = b.sub(&q, &y)?;
            let loss = b.mean(&b.mul(&td, &td)?)?;
            let wrt: Vec<&B::Tensor> = self.critic.params().iter().collect();
            (scalar(b, &loss, "the critic loss")?, b.grads(&loss, &wrt)?)
        };
        self.critic_opt.step(b, &mut self.critic, &grads)?;

        let (actor_loss, grads) = {
            let critic = self.critic.detached(b);
            let mu = self.actor.forward(b, &s)?;
            let q = critic.forward(b, &b.concat_cols(&[&s, &mu])?)?;
            let loss = b.affine(&b.mean(&q)?, -1.0, 0.0)?;
            let wrt: Vec<&B::Tensor> = self.actor.params().iter().collect();
            (scalar(b, &loss, "the actor loss")?, b.grads(&loss, &wrt)?)
        };
        self.actor_opt.step(b, &mut self.actor, &grads)?;

        self.actor_target
            .soft_update_from(b, &self.actor, self.config.tau)?;
        self.critic_target
            .soft_update_from(b, &self.critic, self.config.tau)?;
        Ok(Losses {
            critic: critic_loss,
            actor: actor_loss,
        })
    }
}
