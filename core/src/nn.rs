//! Networks and their training over any [`Backend`]: linear layers, MLPs, the actor and the
//! critic, AdamW and soft updates. Written once; a backend only supplies the operations.
//!
//! # Shapes
//!
//! - a linear layer's weight is `[out, in]` and its bias `[1, out]` (stored `[out]` in
//!   safetensors, as PyTorch does);
//! - [`Mlp::forward`] maps `[batch, sizes[0]]` to `[batch, sizes.last()]`.

use std::collections::HashMap;

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::error::{Error, Result, check};
use crate::tensor::{AdamStep, Backend};
use crate::tensor_file::TensorFile;

/// What follows the last layer of an [`Mlp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// Nothing (the critic).
    Linear,
    /// `scale * tanh(x)` (the actor, scaled to the action bound).
    Tanh {
        /// The factor, the env's action bound (1.0 for PointEnv).
        scale: f32,
    },
}

/// How a linear layer's weights are drawn; its bias is uniform in `±1/sqrt(fan_in)` either way.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Init {
    /// PyTorch's `nn.Linear` (SPEC §2): uniform in `±1/sqrt(fan_in)` (Kaiming-uniform with
    /// `a = sqrt 5`).
    #[default]
    Pytorch,
    /// candle-nn's `linear`, which the thesis's reference code used: normal with standard
    /// deviation `sqrt(2 / fan_in)` (Kaiming-normal with ReLU's gain), sqrt 6 times
    /// PyTorch's spread. With PointEnv's unnormalised positions (up to 10) it starts the
    /// actor saturated in most states.
    Candle,
}

/// A fully connected network: linear layers with ReLU between them.
#[derive(Debug, Clone)]
pub struct Mlp<B: Backend> {
    sizes: Vec<usize>,
    output: Output,
    /// `[w0, b0, w1, b1, ...]`.
    params: Vec<B::Tensor>,
}

impl<B: Backend> Mlp<B> {
    /// A network with layer widths `sizes` (input first), initialised as `init` says:
    /// weights, then biases, layer by layer, drawn from `rng`. Parameters are gradient
    /// leaves.
    pub fn new(b: &B, sizes: &[usize], output: Output, init: Init, rng: &mut Rng) -> Result<Self> {
        let mut params = Vec::with_capacity(2 * sizes.len());
        for pair in sizes.windows(2) {
            let (fan_in, fan_out) = (pair[0], pair[1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let uniform = |rng: &mut Rng, n: usize| -> Vec<f32> {
                (0..n)
                    .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound)
                    .collect()
            };
            let w = match init {
                Init::Pytorch => uniform(rng, fan_out * fan_in),
                Init::Candle => {
                    let std = (2.0 / fan_in as f32).sqrt();
                    (0..fan_out * fan_in)
                        .map(|_| std * Distribution::<f32>::sample(&StandardNormal, &mut *rng))
                        .collect()
                }
            };
            let bias = uniform(rng, fan_out);
            params.push(b.require_grad(&b.from_slice(&w, fan_out, fan_in)?)?);
            params.push(b.require_grad(&b.from_slice(&bias, 1, fan_out)?)?);
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            output,
            params,
        })
    }

    /// The forward pass: `[batch, in] -> [batch, out]`.
    pub fn forward(&self, b: &B, x: &B::Tensor) -> Result<B::Tensor> {
        let layers = self.params.len() / 2;
        let mut h = x.clone();
        for i in 0..layers {
            let (w, bias) = (&self.params[2 * i], &self.params[2 * i + 1]);
            h = if i + 1 < layers {
                b.linear_relu(&h, w, bias)?
            } else {
                b.linear(&h, w, bias)?
            };
        }
        Ok(match self.output {
            Output::Linear => h,
            Output::Tanh { scale } => b.affine(&b.tanh(&h)?, scale, 0.0)?,
        })
    }

    /// The layer widths, input first.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The parameters, `[w0, b0, w1, b1, ...]`.
    pub fn params(&self) -> &[B::Tensor] {
        &self.params
    }

    /// The same network with every parameter cut from the gradient graph: gradients flow
    /// through it to its input, but none are computed for its weights.
    pub fn detached(&self, b: &B) -> Self {
        Mlp {
            sizes: self.sizes.clone(),
            output: self.output,
            params: self.params.iter().map(|p| b.detach(p)).collect(),
        }
    }

    /// The parameter names, `{prefix}.fc{i}.weight` / `.bias`, in [`Mlp::params`] order.
    pub fn param_names(&self, prefix: &str) -> Vec<String> {
        (0..self.params.len())
            .map(|i| {
                let kind = if i % 2 == 0 { "weight" } else { "bias" };
                format!("{prefix}.fc{}.{kind}", i / 2)
            })
            .collect()
    }

    /// The shapes of the parameters as files store them: weights `[out, in]`, biases `[out]`.
    fn file_shapes(&self, b: &B) -> Vec<(usize, usize, Vec<usize>)> {
        self.params
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let (rows, cols) = b.shape(p);
                let shape = if i % 2 == 1 {
                    vec![cols]
                } else {
                    vec![rows, cols]
                };
                (rows, cols, shape)
            })
            .collect()
    }

    /// Adds the parameters to `file`, named by `prefix` (`actor.fc0.weight`, ...).
    pub fn save_into(&self, b: &B, prefix: &str, file: &mut TensorFile) -> Result<()> {
        let shapes = self.file_shapes(b);
        for ((name, p), (_, _, shape)) in self
            .param_names(prefix)
            .into_iter()
            .zip(&self.params)
            .zip(shapes)
        {
            file.insert(name, shape, b.to_vec(p)?);
        }
        Ok(())
    }

    /// Replaces the parameters with those in `file` under `prefix`; every name must be
    /// present with this network's shape and finite values, or nothing changes.
    pub fn load_from(&mut self, b: &B, prefix: &str, file: &TensorFile) -> Result<()> {
        let mut loaded = Vec::with_capacity(self.params.len());
        for (name, (rows, cols, shape)) in self
            .param_names(prefix)
            .into_iter()
            .zip(self.file_shapes(b))
        {
            let values = file.get(&name, &shape)?;
            loaded.push(b.require_grad(&b.from_slice(values, rows, cols)?)?);
        }
        self.params = loaded;
        Ok(())
    }

    /// The parameters as safetensors bytes, named by `prefix`.
    pub fn to_safetensors(&self, b: &B, prefix: &str) -> Result<Vec<u8>> {
        let mut file = TensorFile::new();
        self.save_into(b, prefix, &mut file)?;
        file.to_bytes()
    }

    /// Replaces the parameters with those in safetensors `bytes` under `prefix`.
    pub fn load_safetensors(&mut self, b: &B, bytes: &[u8], prefix: &str) -> Result<()> {
        self.load_from(b, prefix, &TensorFile::from_bytes(bytes)?)
    }
}

/// AdamW hyperparameters (PyTorch's `AdamW`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f32,
    /// Decay of the first moment estimate.
    pub beta1: f32,
    /// Decay of the second moment estimate.
    pub beta2: f32,
    /// Added to the denominator (PyTorch's default; burn's is 1e-5).
    pub eps: f32,
    /// Decoupled weight decay.
    pub weight_decay: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 3e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.01,
        }
    }
}

impl AdamConfig {
    /// Refuses values out of range; `field` prefixes the names in messages.
    pub fn validate(&self, field: &str) -> Result<()> {
        check(
            self.lr > 0.0 && self.lr.is_finite(),
            &format!("{field}.lr"),
            self.lr,
            "must be > 0",
        )?;
        for (name, beta) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            check(
                (0.0..1.0).contains(&beta),
                &format!("{field}.{name}"),
                beta,
                "must be in [0, 1)",
            )?;
        }
        check(
            self.eps > 0.0,
            &format!("{field}.eps"),
            self.eps,
            "must be > 0",
        )?;
        check(
            self.weight_decay >= 0.0 && self.weight_decay.is_finite(),
            &format!("{field}.weight_decay"),
            self.weight_decay,
            "must be >= 0",
        )
    }
}

/// AdamW state for one network: the step count and the two moment estimates per parameter.
#[derive(Debug, Clone)]
pub struct AdamW<B: Backend> {
    config: AdamConfig,
    step: u64,
    m: Vec<B::Tensor>,
    v: Vec<B::Tensor>,
}

impl<B: Backend> AdamW<B> {
    /// Zero moments shaped like `net`'s parameters.
    pub fn new(b: &B, net: &Mlp<B>, config: AdamConfig) -> Result<Self> {
        let zeros = || -> Result<Vec<B::Tensor>> {
            net.params
                .iter()
                .map(|p| {
                    let (r, c) = b.shape(p);
                    Ok(b.zeros(r, c)?)
                })
                .collect()
        };
        Ok(AdamW {
            config,
            step: 0,
            m: zeros()?,
            v: zeros()?,
        })
    }

    /// One step on every parameter of `net` with `grads` (in [`Mlp::params`] order), then the
    /// soft update of `target` towards the stepped `net` (Polyak averaging,
    /// `target <- tau * net + (1 - tau) * target`), parameter by parameter through
    /// [`Backend::adamw_step_soft_update`] (one pass over each where the backend fuses them).
    pub fn step_and_soft_update(
        &mut self,
        b: &B,
        net: &mut Mlp<B>,
        grads: &[B::Tensor],
        target: &mut Mlp<B>,
        tau: f32,
    ) -> Result<()> {
        self.step += 1;
        let c = &self.config;
        let s = AdamStep {
            lr: c.lr,
            beta1: c.beta1,
            beta2: c.beta2,
            eps: c.eps,
            weight_decay: c.weight_decay,
            bias_correction1: 1.0 - c.beta1.powi(self.step as i32),
            bias_correction2: 1.0 - c.beta2.powi(self.step as i32),
        };
        let params = net.params.iter_mut().zip(&mut target.params);
        for ((((p, t), g), m), v) in params.zip(grads).zip(&mut self.m).zip(&mut self.v) {
            b.adamw_step_soft_update(p, g, m, v, &s, t, tau)?;
        }
        Ok(())
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Adds the moment estimates to `file` as `{prefix}.m.*` and `{prefix}.v.*`, shaped like
    /// `net`'s parameters.
    pub fn save_into(
        &self,
        b: &B,
        net: &Mlp<B>,
        prefix: &str,
        file: &mut TensorFile,
    ) -> Result<()> {
        for (kind, moments) in [("m", &self.m), ("v", &self.v)] {
            let names = net.param_names(&format!("{prefix}.{kind}"));
            for ((name, t), (_, _, shape)) in names.into_iter().zip(moments).zip(net.file_shapes(b))
            {
                file.insert(name, shape, b.to_vec(t)?);
            }
        }
        Ok(())
    }

    /// Restores the moment estimates saved by [`AdamW::save_into`] and the step count.
    pub fn load_from(
        &mut self,
        b: &B,
        net: &Mlp<B>,
        prefix: &str,
        file: &TensorFile,
        step: u64,
    ) -> Result<()> {
        let load = |kind: &str| -> Result<Vec<B::Tensor>> {
            let names = net.param_names(&format!("{prefix}.{kind}"));
            names
                .into_iter()
                .zip(net.file_shapes(b))
                .map(|(name, (rows, cols, shape))| {
                    Ok(b.from_slice(file.get(&name, &shape)?, rows, cols)?)
                })
                .collect()
        };
        let (m, v) = (load("m")?, load("v")?);
        self.m = m;
        self.v = v;
        self.step = step;
        Ok(())
    }
}

/// Reads the single value of a `[1, 1]` tensor, refusing NaN and infinity.
pub fn scalar<B: Backend>(b: &B, t: &B::Tensor, what: &str) -> Result<f32> {
    let value = b.to_vec(t)?.first().copied().unwrap_or(f32::NAN);
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NonFinite {
            what: what.to_string(),
            value,
        })
    }
}

/// Named parameter values of several networks, for comparing backends.
pub fn named_values<B: Backend>(
    b: &B,
    nets: &[(&str, &Mlp<B>)],
) -> Result<HashMap<String, Vec<f32>>> {
    let mut out = HashMap::new();
    for (prefix, net) in nets {
        for (name, p) in net.param_names(prefix).into_iter().zip(net.params()) {
            out.insert(name, b.to_vec(p)?);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::native::NativeBackend;

    /// Mean, standard deviation and largest magnitude of all the weights, then of all the
    /// biases, of `net`.
    fn spread(net: &Mlp<NativeBackend>) -> [(f64, f64, f32); 2] {
        [0, 1].map(|k| {
            let xs: Vec<f32> = net
                .params()
                .iter()
                .skip(k)
                .step_by(2)
                .flat_map(|p| NativeBackend.to_vec(p).unwrap())
                .collect();
            let n = xs.len() as f64;
            let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
            let var = xs
                .iter()
                .map(|&x| (f64::from(x) - mean).powi(2))
                .sum::<f64>()
                / n;
            let max = xs.iter().fold(0f32, |m, x| m.max(x.abs()));
            (mean, var.sqrt(), max)
        })
    }

    #[test]
    fn initialisations_have_their_spread() {
        // one layer of fan-in 256: PyTorch's weights are uniform in ±1/16 (std 1/16/sqrt 3),
        // candle's normal with std sqrt(2/256); biases uniform in ±1/16 for both
        let make = |init| {
            Mlp::new(
                &NativeBackend,
                &[256, 256],
                Output::Linear,
                init,
                &mut crate::rng_for(3, 0),
            )
            .unwrap()
        };
        let [(wm, ws, wmax), (_, bs, bmax)] = spread(&make(Init::Pytorch));
        assert!(
            wm.abs() < 1e-3 && (ws - 1.0 / 16.0 / 3f64.sqrt()).abs() < 1e-3,
            "{wm} {ws}"
        );
        assert!(wmax <= 1.0 / 16.0 && bmax <= 1.0 / 16.0);
        let [(cm, cs, cmax), (_, cbs, cbmax)] = spread(&make(Init::Candle));
        assert!(
            cm.abs() < 1e-3 && (cs - (2.0f64 / 256.0).sqrt()).abs() < 1e-3,
            "{cm} {cs}"
        );
        assert!(
            cmax > 1.0 / 16.0 * 4.0,
            "normal tails reach beyond 4 bounds: {cmax}"
        );
        assert!(
            cbmax <= 1.0 / 16.0 && (cbs - bs).abs() < 5e-3,
            "{cbs} vs {bs}"
        );
    }
}
