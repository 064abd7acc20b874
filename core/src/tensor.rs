//! The [`Backend`] trait: the few tensor operations and the gradients the core needs.
//!
//! Everything the core computes with a neural network goes through this trait, so that one
//! implementation of the networks, the optimiser and the DDPG update serves every ML
//! framework. A backend supplies tensor storage, a handful of differentiable operations and
//! reverse-mode gradients; the core owns initialisation, AdamW, soft updates and every random
//! number, which is what makes runs comparable across backends.
//!
//! # Shapes
//!
//! Every tensor is rank 2 and holds `f32`: `[rows, cols]`, row-major when it crosses the
//! trait boundary as a slice. A batch is `[batch, features]`; a bias is `[1, features]`; a
//! scalar (a loss) is `[1, 1]`.

pub mod check;

use std::fmt::{Debug, Display};

/// What a backend reports when an operation cannot be carried out.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// Operands of incompatible shapes; `detail` names them.
    #[error("shape mismatch in {op}: {detail}")]
    Shape {
        /// The operation (`matmul_t`, `add_row`, ...).
        op: &'static str,
        /// The shapes that do not fit.
        detail: String,
    },
    /// The framework underneath refused the operation.
    #[error("{backend} backend: {message}")]
    Framework {
        /// The backend's [`Backend::name`].
        backend: &'static str,
        /// The framework's error message.
        message: String,
    },
}

/// Shorthand for the results of backend operations.
pub type BackendResult<T> = Result<T, BackendError>;

impl BackendError {
    /// The error of framework `backend` (the backend's name): `err`'s message.
    pub fn framework(backend: &'static str, err: impl Display) -> Self {
        BackendError::Framework {
            backend,
            message: err.to_string(),
        }
    }
}

/// `?` for a framework's results inside a backend: `candle_op().framework(NAME)?` maps the
/// error with [`BackendError::framework`].
pub trait FrameworkResult<T> {
    /// The value, or the error as `backend`'s [`BackendError::Framework`].
    fn framework(self, backend: &'static str) -> BackendResult<T>;
}

impl<T, E: Display> FrameworkResult<T> for Result<T, E> {
    fn framework(self, backend: &'static str) -> BackendResult<T> {
        self.map_err(|e| BackendError::framework(backend, e))
    }
}

/// The scalars of one AdamW step, bias corrections included.
///
/// The update is PyTorch's `AdamW` (decoupled weight decay), step `t` counted from 1:
///
/// ```text
/// p <- p * (1 - lr * weight_decay)
/// m <- beta1 * m + (1 - beta1) * g
/// v <- beta2 * v + (1 - beta2) * g^2
/// p <- p - (lr / bias_correction1) * m / (sqrt(v) / sqrt(bias_correction2) + eps)
/// ```
///
/// where `bias_correction_i = 1 - beta_i^t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamStep {
    /// Learning rate ([`AdamConfig::lr`](crate::nn::AdamConfig::lr), 3e-4 by default).
    pub lr: f32,
    /// Decay of the first moment estimate (0.9 by default).
    pub beta1: f32,
    /// Decay of the second moment estimate (0.999 by default).
    pub beta2: f32,
    /// Added to the denominator (1e-8 by default).
    pub eps: f32,
    /// Decoupled weight decay, scaled by `lr` (0.01 by default).
    pub weight_decay: f32,
    /// `1 - beta1^t` at step `t`.
    pub bias_correction1: f32,
    /// `1 - beta2^t` at step `t`.
    pub bias_correction2: f32,
}

/// The tensor operations and gradients the core needs from an ML framework.
///
/// Required methods are the primitive operations; the provided methods (`linear`,
/// `adamw_step`, `soft_update`) are written once here over the primitives and may be
/// overridden with a fused native version when that is faster, as long as the results stay
/// the same (the conformance tests hold every backend to the native one).
///
/// Gradients: [`Backend::require_grad`] makes a leaf whose gradient [`Backend::grads`] can
/// report; operations on tensors that do not (transitively) depend on such a leaf need not
/// record anything, and [`Backend::detach`] cuts a tensor from the graph.
///
/// # Example
///
/// A linear layer forward on the native backend, then the gradient of its mean output with
/// respect to the weights:
///
/// ```
/// use hgb_core::native::NativeBackend;
/// use hgb_core::tensor::Backend;
///
/// let b = NativeBackend;
/// let x = b.from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 2, 3)?; // [batch 2, in 3]
/// let w = b.from_slice(&[1.0, 0.0, -1.0, 0.5, 0.5, 0.5], 2, 3)?; // [out 2, in 3]
/// let bias = b.from_slice(&[0.5, -1.0], 1, 2)?; // [1, out 2]
/// let y = b.linear(&x, &w, &bias)?; // x · wᵀ + bias
/// assert_eq!(b.shape(&y), (2, 2));
/// assert_eq!(b.to_vec(&y)?, [-1.5, 2.0, -1.5, 6.5]);
///
/// // d mean(y) / d w[j][k] = (x[0][k] + x[1][k]) / 4, the same for both rows j
/// let w = b.require_grad(&w)?;
/// let loss = b.mean(&b.linear(&x, &w, &bias)?)?;
/// let g = b.grads(&loss, &[&w])?;
/// assert_eq!(b.to_vec(&g[0])?, [1.25, 1.75, 2.25, 1.25, 1.75, 2.25]);
/// # Ok::<(), hgb_core::tensor::BackendError>(())
/// ```
pub trait Backend: Clone + Debug {
    /// A rank-2 `f32` tensor. Cloning must be cheap (a reference count).
    type Tensor: Clone + Debug;

    /// The name users select the backend by (`native`, `candle`, ...).
    fn name(&self) -> &'static str;

    /// Copies row-major `data` into a new `[rows, cols]` tensor. (A constructor that needs the
    /// backend's device, named like candle's and tch's `from_slice`.)
    #[allow(clippy::wrong_self_convention)]
    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<Self::Tensor>;
    /// Copies a tensor out, row-major.
    fn to_vec(&self, t: &Self::Tensor) -> BackendResult<Vec<f32>>;
    /// `[rows, cols]` of a tensor.
    fn shape(&self, t: &Self::Tensor) -> (usize, usize);

    /// `x · wᵀ`: `[n, k] x [m, k] -> [n, m]` (weights are stored `[out, in]`, as in PyTorch).
    fn matmul_t(&self, x: &Self::Tensor, w: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// `x + b` with the row `b: [1, m]` broadcast over the rows of `x: [n, m]`.
    fn add_row(&self, x: &Self::Tensor, b: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `max(x, 0)`.
    fn relu(&self, x: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `tanh(x)`.
    fn tanh(&self, x: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `exp(x)`; its gradient is `g * exp(x)`, the output times the incoming
    /// gradient.
    fn exp(&self, x: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Row-wise log-softmax over the columns of `x: [n, m] -> [n, m]`:
    /// `y_ij = x_ij - max_k x_ik - ln(sum_k exp(x_ik - max_k x_ik))`, computed with the row's
    /// maximum subtracted first so that large values do not overflow. Its gradient is
    /// `dx_ij = g_ij - softmax_ij * sum_k g_ik`. An empty `x` (`n` or `m` zero) is refused
    /// ([`check::nonempty`]).
    fn log_softmax(&self, x: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Concatenation along columns: `[n, a], [n, b], ... -> [n, a + b + ...]`.
    fn concat_cols(&self, parts: &[&Self::Tensor]) -> BackendResult<Self::Tensor>;
    /// Elementwise `a + b` (same shapes).
    fn add(&self, a: &Self::Tensor, b: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `a - b` (same shapes).
    fn sub(&self, a: &Self::Tensor, b: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `a * b` (same shapes).
    fn mul(&self, a: &Self::Tensor, b: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `a * scale + shift`.
    fn affine(&self, a: &Self::Tensor, scale: f32, shift: f32) -> BackendResult<Self::Tensor>;
    /// The mean of all elements, as `[1, 1]`.
    fn mean(&self, a: &Self::Tensor) -> BackendResult<Self::Tensor>;

    /// Elementwise `sqrt(a)`; used by the optimiser only, never differentiated.
    fn sqrt(&self, a: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Elementwise `a / b`; used by the optimiser only, never differentiated.
    fn div(&self, a: &Self::Tensor, b: &Self::Tensor) -> BackendResult<Self::Tensor>;

    /// The same values, cut from the gradient graph.
    fn detach(&self, t: &Self::Tensor) -> Self::Tensor;
    /// The same values as a leaf whose gradient [`Backend::grads`] can report.
    fn require_grad(&self, t: &Self::Tensor) -> BackendResult<Self::Tensor>;
    /// Reverse-mode gradients of the `[1, 1]` tensor `loss` with respect to each of `wrt`
    /// (leaves made by [`Backend::require_grad`]), in order; a leaf the loss does not depend
    /// on gets zeros.
    fn grads(&self, loss: &Self::Tensor, wrt: &[&Self::Tensor])
    -> BackendResult<Vec<Self::Tensor>>;

    /// A `[rows, cols]` tensor of zeros.
    fn zeros(&self, rows: usize, cols: usize) -> BackendResult<Self::Tensor> {
        self.from_slice(&vec![0.0; rows * cols], rows, cols)
    }

    /// A linear layer: `x · wᵀ + b`.
    fn linear(
        &self,
        x: &Self::Tensor,
        w: &Self::Tensor,
        b: &Self::Tensor,
    ) -> BackendResult<Self::Tensor> {
        self.add_row(&self.matmul_t(x, w)?, b)
    }

    /// A hidden layer: `max(x · wᵀ + b, 0)`. A backend may fuse it (native does: the ReLU
    /// runs in place on the product, and its backward masks the gradient before the linear
    /// layer's), giving the same values as `relu(linear(x, w, b))`.
    fn linear_relu(
        &self,
        x: &Self::Tensor,
        w: &Self::Tensor,
        b: &Self::Tensor,
    ) -> BackendResult<Self::Tensor> {
        self.relu(&self.linear(x, w, b)?)
    }

    /// One AdamW step on one parameter (see [`AdamStep`] for the formula). `param` stays a
    /// gradient leaf; `m` and `v` are the first and second moment estimates.
    fn adamw_step(
        &self,
        param: &mut Self::Tensor,
        grad: &Self::Tensor,
        m: &mut Self::Tensor,
        v: &mut Self::Tensor,
        s: &AdamStep,
    ) -> BackendResult<()> {
        let p = self.affine(&self.detach(param), 1.0 - s.lr * s.weight_decay, 0.0)?;
        let g = self.detach(grad);
        *m = self.add(
            &self.affine(m, s.beta1, 0.0)?,
            &self.affine(&g, 1.0 - s.beta1, 0.0)?,
        )?;
        *v = self.add(
            &self.affine(v, s.beta2, 0.0)?,
            &self.affine(&self.mul(&g, &g)?, 1.0 - s.beta2, 0.0)?,
        )?;
        let denom = self.affine(&self.sqrt(v)?, 1.0 / s.bias_correction2.sqrt(), s.eps)?;
        let step = self.affine(&self.div(m, &denom)?, -s.lr / s.bias_correction1, 0.0)?;
        *param = self.require_grad(&self.add(&p, &step)?)?;
        Ok(())
    }

    /// [`Backend::adamw_step`] on `param`, then [`Backend::soft_update`] of `target` towards
    /// the stepped `param`, with the same values as the two calls; a backend may fuse them
    /// into one pass over the parameter (native does).
    #[allow(clippy::too_many_arguments)]
    fn adamw_step_soft_update(
        &self,
        param: &mut Self::Tensor,
        grad: &Self::Tensor,
        m: &mut Self::Tensor,
        v: &mut Self::Tensor,
        s: &AdamStep,
        target: &mut Self::Tensor,
        tau: f32,
    ) -> BackendResult<()> {
        // refused before anything is stepped
        check::same(
            "adamw_step_soft_update",
            self.shape(target),
            self.shape(param),
        )?;
        self.adamw_step(param, grad, m, v, s)?;
        self.soft_update(target, param, tau)
    }

    /// Polyak averaging of a target parameter: `target <- tau * source + (1 - tau) * target`.
    fn soft_update(
        &self,
        target: &mut Self::Tensor,
        source: &Self::Tensor,
        tau: f32,
    ) -> BackendResult<()> {
        *target = self.add(
            &self.affine(&self.detach(source), tau, 0.0)?,
            &self.affine(target, 1.0 - tau, 0.0)?,
        )?;
        Ok(())
    }
}

/// AdamW's per-value formula for one step (see [`AdamStep`]), with the step's scalars worked
/// out once.
struct AdamValues {
    b1: f32,
    c1: f32,
    b2: f32,
    c2: f32,
    decay: f32,
    inv_sqrt_bc2: f32,
    step: f32,
    eps: f32,
}

impl AdamValues {
    fn new(s: &AdamStep) -> AdamValues {
        AdamValues {
            b1: s.beta1,
            c1: 1.0 - s.beta1,
            b2: s.beta2,
            c2: 1.0 - s.beta2,
            decay: 1.0 - s.lr * s.weight_decay,
            inv_sqrt_bc2: 1.0 / s.bias_correction2.sqrt(),
            step: -s.lr / s.bias_correction1,
            eps: s.eps,
        }
    }

    /// The provided [`Backend::adamw_step`] on one value: the same `f32` operations in the
    /// same order (including `affine`'s `+ 0.0`).
    #[inline(always)]
    fn apply(&self, p: &mut f32, m: &mut f32, v: &mut f32, g: f32) {
        let m1 = (*m * self.b1 + 0.0) + (g * self.c1 + 0.0);
        let v1 = (*v * self.b2 + 0.0) + ((g * g) * self.c2 + 0.0);
        *m = m1;
        *v = v1;
        let denom = v1.sqrt() * self.inv_sqrt_bc2 + self.eps;
        *p = (*p * self.decay + 0.0) + ((m1 / denom) * self.step + 0.0);
    }
}

/// The provided [`Backend::soft_update`] on one value, bit for bit.
#[inline(always)]
fn soft_update_value(target: f32, source: f32, tau: f32, keep: f32) -> f32 {
    (source * tau + 0.0) + (target * keep + 0.0)
}

crate::simd::simd_versions! {
    /// The provided [`Backend::adamw_step`] as one in-place pass over raw values, for backends
    /// that can reach their tensors' memory, bit for bit the provided one.
    pub fn adamw_in_place(p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32], s: &AdamStep) {
        let adam = AdamValues::new(s);
        // the slices walked in lockstep, so that the loop vectorises
        for (((p, m), v), &g) in p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
            adam.apply(p, m, v, g);
        }
    }
}

crate::simd::simd_versions! {
    /// The provided [`Backend::soft_update`] as one in-place pass over raw values, bit for bit.
    pub fn soft_update_in_place(target: &mut [f32], source: &[f32], tau: f32) {
        let keep = 1.0 - tau;
        for (t, &s) in target.iter_mut().zip(source) {
            *t = soft_update_value(*t, s, tau, keep);
        }
    }
}

crate::simd::simd_versions! {
    /// [`adamw_in_place`] then [`soft_update_in_place`] of `target` towards the stepped `p`, in
    /// one pass (each parameter is read once for both), bit for bit the two.
    pub fn adamw_soft_update_in_place(
        p: &mut [f32],
        m: &mut [f32],
        v: &mut [f32],
        g: &[f32],
        s: &AdamStep,
        target: &mut [f32],
        tau: f32,
    ) {
        let adam = AdamValues::new(s);
        let keep = 1.0 - tau;
        let values = p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g);
        for ((((p, m), v), &g), t) in values.zip(target.iter_mut()) {
            adam.apply(p, m, v, g);
            *t = soft_update_value(*t, *p, tau, keep);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framework_errors_name_the_backend_and_keep_the_message() {
        let e = BackendError::framework("candle", "unexpected dtype");
        assert!(matches!(
            &e,
            BackendError::Framework { backend: "candle", message } if message == "unexpected dtype"
        ));
        assert_eq!(e.to_string(), "candle backend: unexpected dtype");
        let r: Result<(), std::fmt::Error> = Err(std::fmt::Error);
        assert_eq!(
            r.framework("tch").unwrap_err().to_string(),
            format!("tch backend: {}", std::fmt::Error)
        );
        assert_eq!(Ok::<_, std::fmt::Error>(3).framework("tch").unwrap(), 3);
    }
}
