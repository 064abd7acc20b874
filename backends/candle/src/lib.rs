//! hgb-candle: the [`hgb_core::tensor::Backend`] of hgb for
//! [candle](https://github.com/huggingface/candle) (`candle-core`), on the CPU.
//!
//! [`CandleBackend`] maps the core's few rank-2 `f32` operations onto candle tensors and
//! candle's reverse-mode autodiff: a parameter made by
//! [`require_grad`](hgb_core::tensor::Backend::require_grad) is a candle variable
//! ([`candle_core::Var`]) and [`grads`](hgb_core::tensor::Backend::grads) runs
//! `Tensor::backward`. The tensor type is [`candle_core::Tensor`] itself, so a caller can
//! hand the tensors to the rest of candle (safetensors, `candle-nn`) without copying.
//!
//! A few operations are candle custom ops or fused loops rather than candle's own ops, for
//! speed (candle's own `relu` and `broadcast_add` and the core's provided optimiser build
//! many more temporary tensors per DDPG update; `bench-suite/reports/speed/` has what this
//! backend measures now):
//!
//! - `relu` gives the gradient `grad * (out > 0)`, zero at exactly zero input as in PyTorch
//!   and the core's native backend; candle's own `relu` passes the gradient at zero and
//!   builds four tensors to do so.
//! - `add_row` sums the rows of its gradient for the bias directly; candle's broadcast
//!   backward spends two integer divisions per element on it.
//! - `adamw_step` and `soft_update` copy each parameter out once and run the core's in-place
//!   kernels (`hgb_core::tensor::adamw_in_place`, `soft_update_in_place`), bit for bit the
//!   provided versions, instead of building a dozen temporary tensors.
//!
//! # Threads
//!
//! candle sizes its CPU thread pools from the environment when it first uses them:
//! `RAYON_NUM_THREADS` sets the threads of the matrix products (the `gemm` crate, on
//! rayon's global pool; [`CandleBackend::threads`] reports it), and `CANDLE_NUM_THREADS`
//! (falling back to `RAYON_NUM_THREADS`) candle's own spin-waiting pool, which runs the
//! larger elementwise operations. Unset, both are the number of physical cores. For the small
//! networks of hgb, 1 is the fast setting: with more threads the spinning workers fight each
//! other and the program's own rayon work for the cores (`RAYON_NUM_THREADS=2
//! CANDLE_NUM_THREADS=2 cargo bench --bench ddpg_update` from the workspace root measures
//! it against the default of one). The `hgb` binary sets these
//! variables, and the global allocator, before candle starts; a library embedding this
//! backend should do the same.
//!
//! # Shapes
//!
//! Every tensor the backend makes is `[rows, cols]`, `f32`, on the CPU, and every operation
//! checks the shapes of its operands with the core's [`hgb_core::tensor::check`] before
//! calling candle, so that its refusals ([`BackendError::Shape`]) are every backend's; what
//! candle itself refuses comes back as [`BackendError::Framework`] with `backend: "candle"`.
//!
//! [`BackendError::Shape`]: hgb_core::tensor::BackendError::Shape
//! [`BackendError::Framework`]: hgb_core::tensor::BackendError::Framework

#![warn(missing_docs)]

mod fused;

use candle_core::{DType, Device, Tensor, Var};
use hgb_core::tensor::check::{self, Dims};
use hgb_core::tensor::{
    AdamStep, Backend, BackendResult, FrameworkResult, adamw_in_place, soft_update_in_place,
};

/// The name of this backend, as users select it.
pub const NAME: &str = "candle";

/// The candle backend, on the CPU.
///
/// Cloning is cheap (the device is a handle).
#[derive(Debug, Clone)]
pub struct CandleBackend {
    device: Device,
}

impl Default for CandleBackend {
    fn default() -> Self {
        Self::cpu()
    }
}

impl CandleBackend {
    /// The backend on candle's CPU device.
    pub fn cpu() -> Self {
        Self {
            device: Device::Cpu,
        }
    }

    /// The candle device the tensors live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// How many threads candle's CPU matrix products use: `RAYON_NUM_THREADS`, else the
    /// number of physical cores (see the crate docs; 1 is the fast setting for hgb).
    pub fn threads() -> usize {
        candle_core::utils::get_num_threads()
    }
}

/// The `[rows, cols]` of a tensor for operation `op`, refusing other ranks.
fn dims(op: &'static str, t: &Tensor) -> BackendResult<Dims> {
    check::rank2(op, t.dims())
}

/// The values of a tensor, row-major.
fn values(t: &Tensor) -> BackendResult<Vec<f32>> {
    t.flatten_all()
        .and_then(|t| t.to_vec1::<f32>())
        .framework(NAME)
}

/// Refuses operands of different shapes for the elementwise operation `op`.
fn same_shape(op: &'static str, a: &Tensor, b: &Tensor) -> BackendResult<Dims> {
    check::same(op, dims(op, a)?, dims(op, b)?)
}

impl Backend for CandleBackend {
    type Tensor = Tensor;

    fn name(&self) -> &'static str {
        NAME
    }

    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<Tensor> {
        check::len(data.len(), rows, cols)?;
        Tensor::from_slice(data, (rows, cols), &self.device).framework(NAME)
    }

    fn to_vec(&self, t: &Tensor) -> BackendResult<Vec<f32>> {
        dims("to_vec", t)?;
        values(t)
    }

    /// `[rows, cols]`; a tensor of another rank (made outside this backend) reports its first
    /// dimension as the rows and the rest as the columns, a scalar `(1, 1)`.
    fn shape(&self, t: &Tensor) -> (usize, usize) {
        match *t.dims() {
            [r, c] => (r, c),
            [] => (1, 1),
            [c] => (1, c),
            [r, ref rest @ ..] => (r, rest.iter().product()),
        }
    }

    fn matmul_t(&self, x: &Tensor, w: &Tensor) -> BackendResult<Tensor> {
        check::matmul_t(dims("matmul_t", x)?, dims("matmul_t", w)?)?;
        x.matmul(&w.t().framework(NAME)?).framework(NAME)
    }

    fn add_row(&self, x: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::add_row(dims("add_row", x)?, dims("add_row", b)?)?;
        fused::add_row(x, b).framework(NAME)
    }

    fn relu(&self, x: &Tensor) -> BackendResult<Tensor> {
        dims("relu", x)?;
        fused::relu(x).framework(NAME)
    }

    fn tanh(&self, x: &Tensor) -> BackendResult<Tensor> {
        dims("tanh", x)?;
        x.tanh().framework(NAME)
    }

    fn exp(&self, x: &Tensor) -> BackendResult<Tensor> {
        dims("exp", x)?;
        x.exp().framework(NAME)
    }

    /// candle-core's own operations (this crate does not depend on candle-nn): the row's
    /// maximum, detached (the result does not depend on it, so no gradient is lost), then
    /// `shifted - ln(sum(exp(shifted)))`, which candle's autodiff differentiates.
    fn log_softmax(&self, x: &Tensor) -> BackendResult<Tensor> {
        check::nonempty("log_softmax", dims("log_softmax", x)?)?;
        let max = x.max_keepdim(1).framework(NAME)?.detach();
        let shifted = x.broadcast_sub(&max).framework(NAME)?;
        let log_sum = shifted
            .exp()
            .and_then(|e| e.sum_keepdim(1))
            .and_then(|s| s.log())
            .framework(NAME)?;
        shifted.broadcast_sub(&log_sum).framework(NAME)
    }

    fn concat_cols(&self, parts: &[&Tensor]) -> BackendResult<Tensor> {
        let shapes = parts
            .iter()
            .map(|p| dims("concat_cols", p))
            .collect::<BackendResult<Vec<_>>>()?;
        check::concat_cols(&shapes)?;
        Tensor::cat(parts, 1).framework(NAME)
    }

    fn add(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        same_shape("add", a, b)?;
        a.add(b).framework(NAME)
    }

    fn sub(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        same_shape("sub", a, b)?;
        a.sub(b).framework(NAME)
    }

    fn mul(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        same_shape("mul", a, b)?;
        a.mul(b).framework(NAME)
    }

    fn affine(&self, a: &Tensor, scale: f32, shift: f32) -> BackendResult<Tensor> {
        dims("affine", a)?;
        a.affine(f64::from(scale), f64::from(shift)).framework(NAME)
    }

    fn mean(&self, a: &Tensor) -> BackendResult<Tensor> {
        check::nonempty("mean", dims("mean", a)?)?;
        a.mean_all()
            .framework(NAME)?
            .reshape((1, 1))
            .framework(NAME)
    }

    fn sqrt(&self, a: &Tensor) -> BackendResult<Tensor> {
        dims("sqrt", a)?;
        a.sqrt().framework(NAME)
    }

    fn div(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        same_shape("div", a, b)?;
        a.div(b).framework(NAME)
    }

    fn detach(&self, t: &Tensor) -> Tensor {
        t.detach()
    }

    fn require_grad(&self, t: &Tensor) -> BackendResult<Tensor> {
        dims("require_grad", t)?;
        // `detach` first: a tensor that already is a variable would come back as itself,
        // and the fresh leaf must not keep an old graph alive.
        Ok(Var::from_tensor(&t.detach()).framework(NAME)?.into_inner())
    }

    fn grads(&self, loss: &Tensor, wrt: &[&Tensor]) -> BackendResult<Vec<Tensor>> {
        check::loss("grads", dims("grads", loss)?)?;
        let store = loss.backward().framework(NAME)?;
        wrt.iter()
            .map(|w| match store.get(w) {
                Some(g) => g.contiguous().framework(NAME),
                None => Tensor::zeros(w.shape(), DType::F32, &self.device).framework(NAME),
            })
            .collect()
    }

    fn zeros(&self, rows: usize, cols: usize) -> BackendResult<Tensor> {
        Tensor::zeros((rows, cols), DType::F32, &self.device).framework(NAME)
    }

    fn adamw_step(
        &self,
        param: &mut Tensor,
        grad: &Tensor,
        m: &mut Tensor,
        v: &mut Tensor,
        s: &AdamStep,
    ) -> BackendResult<()> {
        let op = "adamw_step";
        let shape = check::adamw_step(
            dims(op, param)?,
            dims(op, grad)?,
            dims(op, m)?,
            dims(op, v)?,
        )?;
        let (mut p, mut new_m, mut new_v) = (values(param)?, values(m)?, values(v)?);
        adamw_in_place(&mut p, &mut new_m, &mut new_v, &values(grad)?, s);
        *m = Tensor::from_vec(new_m, shape, &self.device).framework(NAME)?;
        *v = Tensor::from_vec(new_v, shape, &self.device).framework(NAME)?;
        *param = Var::from_vec(p, shape, &self.device)
            .framework(NAME)?
            .into_inner();
        Ok(())
    }

    fn soft_update(&self, target: &mut Tensor, source: &Tensor, tau: f32) -> BackendResult<()> {
        let shape = same_shape("soft_update", target, source)?;
        let mut t = values(target)?;
        soft_update_in_place(&mut t, &values(source)?, tau);
        *target = Tensor::from_vec(t, shape, &self.device).framework(NAME)?;
        Ok(())
    }
}
