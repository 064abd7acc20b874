//! hgb-burn: the [`hgb_core::tensor::Backend`] of hgb for [burn](https://burn.dev) 0.22, on
//! the CPU, with burn's autodiff.
//!
//! [`BurnBackend`] maps the core's few rank-2 `f32` operations onto burn's tensor API
//! ([`burn::Tensor<2>`](burn::Tensor), which in burn 0.22 carries no backend type: the
//! device picks the backend at run time) over one of two CPU backends:
//!
//! | constructor | [`name`](hgb_core::tensor::Backend::name) | burn backend |
//! |---|---|---|
//! | [`BurnBackend::ndarray`] | `burn-ndarray` | `burn-ndarray` (ndarray + matrixmultiply) |
//! | [`BurnBackend::flex`] | `burn-flex` | `burn-flex`, burn's newer pure-Rust CPU backend (gemm, SIMD) |
//!
//! # Gradients
//!
//! Tensors are made on the backend's plain device, without autodiff, so constants (a batch,
//! a target network's weights) cost nothing to track.
//! [`require_grad`](hgb_core::tensor::Backend::require_grad) moves a tensor onto the
//! autodiff device as a fresh leaf that keeps its gradient; an operation that mixes the two
//! treats the plain operand as a constant, and [`detach`](hgb_core::tensor::Backend::detach)
//! drops the autodiff association altogether (burn's `without_autodiff`, which leaves no graph
//! behind, rather than burn's `detach`, which keeps the tensor on the autodiff device).
//! [`grads`](hgb_core::tensor::Backend::grads) runs burn's `backward` once and reads each
//! leaf's gradient, zeros for a leaf the loss does not reach.
//!
//! # Threads
//!
//! Both burn backends use rayon's global thread pool: burn-ndarray wraps every operation in a
//! `rayon::scope` (and its matrix products in matrixmultiply's own pool), burn-flex runs its
//! large elementwise loops and matrix products on rayon. Called from a thread outside the
//! pool, each of those hands its work to a pool thread and sleeps until it is done, a round
//! trip that costs more than most of hgb's small operations. [`init_threads`] builds rayon's
//! global pool with the calling thread as one of its workers, so that operations started from
//! that thread run on it directly; call it once, at start-up, from the thread that will
//! train, before anything else uses rayon:
//!
//! ```no_run
//! hgb_core::fpu::set_flush_denormals(true);
//! hgb_burn::init_threads(1).expect("rayon's global pool is not built yet");
//! // ... train on hgb_burn::BurnBackend::flex() in this thread
//! ```
//!
//! Why it matters: outside the pool, every operation burn hands to rayon wakes a pool thread
//! and waits for it. From the workspace root, `cargo bench --features burn --bench
//! ddpg_update` measures both burn backends as the `hgb` binary runs them, and
//! `bench-suite/reports/speed/` holds the committed numbers.
//!
//! # Optimiser and soft update
//!
//! [`adamw_step`](hgb_core::tensor::Backend::adamw_step) and
//! [`soft_update`](hgb_core::tensor::Backend::soft_update) copy each tensor out once and run
//! the core's in-place kernels ([`hgb_core::tensor::adamw_in_place`],
//! [`hgb_core::tensor::soft_update_in_place`]), bit for bit the provided versions, instead of
//! building a dozen temporary burn tensors per parameter.
//!
//! # Shapes
//!
//! Every tensor the backend makes is `[rows, cols]`, `f32`. Every operation checks the shapes
//! of its operands with the core's [`hgb_core::tensor::check`] before calling burn (which
//! panics on a mismatch), so that its refusals ([`BackendError::Shape`]) are every backend's;
//! what burn itself refuses comes back as [`BackendError::Framework`] with the backend's name.
//! Tensors of one kind must not be mixed with a backend of the other kind.

#![warn(missing_docs)]

mod raw;
mod threads;

pub use threads::{ThreadsError, WorkerPool, in_pool, init_threads, init_worker_thread, threads};

/// The version of burn this crate was built against (from the build's `Cargo.lock`), e.g.
/// `0.22.1`.
pub fn version() -> &'static str {
    env!("HGB_BURN_VERSION")
}

/// One line for `hgb backends`: burn's version and the thread settings burn runs with, e.g.
/// `burn 0.22.1, rayon pool of 1 thread, training thread inside it; burn-ndarray's matrix
/// products on MATMUL_NUM_THREADS = 1`. Builds rayon's global pool with its defaults if
/// nothing has yet (see [`threads`]), so call it after [`init_threads`].
pub fn describe() -> String {
    let n = threads();
    let matmul =
        std::env::var("MATMUL_NUM_THREADS").unwrap_or_else(|_| "one per physical core".into());
    format!(
        "burn {}, rayon pool of {n} thread{}, {}; burn-ndarray's matrix products on \
         MATMUL_NUM_THREADS = {matmul}",
        version(),
        if n == 1 { "" } else { "s" },
        if in_pool() {
            "training thread inside it"
        } else {
            "training thread outside it (see hgb_burn::init_threads)"
        }
    )
}

use std::panic::{AssertUnwindSafe, catch_unwind};

use burn::tensor::{Device, Tensor, TensorData, activation};
use hgb_core::tensor::check::{self, Dims};
use hgb_core::tensor::{
    AdamStep, Backend, BackendError, BackendResult, adamw_in_place, soft_update_in_place,
};
use raw::Prim;

/// The two burn CPU backends hgb can run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BurnKind {
    /// `burn-ndarray` (burn's original CPU backend; deprecated in burn 0.22 in favour of flex).
    NdArray,
    /// `burn-flex`, burn's newer pure-Rust CPU backend.
    Flex,
}

impl BurnKind {
    /// Both kinds, in the order hgb lists them.
    pub const ALL: [BurnKind; 2] = [BurnKind::NdArray, BurnKind::Flex];

    /// The name users select the backend by: `burn-ndarray` or `burn-flex`.
    pub fn name(self) -> &'static str {
        match self {
            BurnKind::NdArray => "burn-ndarray",
            BurnKind::Flex => "burn-flex",
        }
    }

    /// The kind called `name` (`burn-ndarray` or `burn-flex`), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The burn backend, on the CPU, over burn-ndarray or burn-flex.
///
/// Cloning is cheap (a device handle).
#[derive(Debug, Clone)]
pub struct BurnBackend {
    kind: BurnKind,
    /// The plain (no autodiff) device: where tensors are made and constants live; gradient
    /// leaves live on the same device with autodiff.
    plain: Device,
}

impl BurnBackend {
    /// The backend on `kind`'s CPU device.
    pub fn new(kind: BurnKind) -> Self {
        let plain = match kind {
            // Deprecated in burn 0.22 (flex is its successor), and one of the two backends
            // hgb compares on purpose.
            #[allow(deprecated)]
            BurnKind::NdArray => Device::ndarray(),
            BurnKind::Flex => Device::flex(),
        };
        Self { kind, plain }
    }

    /// The backend on burn-ndarray (`burn-ndarray`).
    pub fn ndarray() -> Self {
        Self::new(BurnKind::NdArray)
    }

    /// The backend on burn-flex (`burn-flex`).
    pub fn flex() -> Self {
        Self::new(BurnKind::Flex)
    }

    /// Which burn backend this is.
    pub fn kind(&self) -> BurnKind {
        self.kind
    }

    /// The burn device plain (no autodiff) tensors are made on.
    pub fn device(&self) -> &Device {
        &self.plain
    }

    /// The backend primitive of `t` (see [`raw`]).
    fn prim(&self, t: Tensor<2>) -> BackendResult<Prim> {
        Prim::of(self.kind, t)
    }

    /// A plain tensor owning `data`.
    fn upload(&self, data: Vec<f32>, rows: usize, cols: usize) -> Tensor<2> {
        Tensor::from_data(TensorData::new(data, [rows, cols]), &self.plain)
    }
}

/// `[rows, cols]` of a tensor.
fn dims(t: &Tensor<2>) -> Dims {
    let [r, c] = t.dims();
    (r, c)
}

/// Refuses operands of different shapes for the elementwise operation `op`.
fn same_shape(op: &'static str, a: &Tensor<2>, b: &Tensor<2>) -> BackendResult<Dims> {
    check::same(op, dims(a), dims(b))
}

impl Backend for BurnBackend {
    type Tensor = Tensor<2>;

    fn name(&self) -> &'static str {
        self.kind.name()
    }

    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<Tensor<2>> {
        check::len(data.len(), rows, cols)?;
        Ok(self.upload(data.to_vec(), rows, cols))
    }

    fn to_vec(&self, t: &Tensor<2>) -> BackendResult<Vec<f32>> {
        Ok(self.prim(t.clone())?.slice()?.to_vec())
    }

    fn shape(&self, t: &Tensor<2>) -> (usize, usize) {
        dims(t)
    }

    fn matmul_t(&self, x: &Tensor<2>, w: &Tensor<2>) -> BackendResult<Tensor<2>> {
        check::matmul_t(dims(x), dims(w))?;
        Ok(x.clone().matmul(w.clone().transpose()))
    }

    fn add_row(&self, x: &Tensor<2>, b: &Tensor<2>) -> BackendResult<Tensor<2>> {
        check::add_row(dims(x), dims(b))?;
        Ok(x.clone().add(b.clone()))
    }

    fn relu(&self, x: &Tensor<2>) -> BackendResult<Tensor<2>> {
        Ok(activation::relu(x.clone()))
    }

    fn tanh(&self, x: &Tensor<2>) -> BackendResult<Tensor<2>> {
        Ok(x.clone().tanh())
    }

    fn exp(&self, x: &Tensor<2>) -> BackendResult<Tensor<2>> {
        Ok(x.clone().exp())
    }

    /// burn's `log_softmax` over the columns (the max-shifted log-sum-exp, the max detached).
    fn log_softmax(&self, x: &Tensor<2>) -> BackendResult<Tensor<2>> {
        check::nonempty("log_softmax", dims(x))?;
        Ok(activation::log_softmax(x.clone(), 1))
    }

    fn concat_cols(&self, parts: &[&Tensor<2>]) -> BackendResult<Tensor<2>> {
        check::concat_cols(&parts.iter().map(|p| dims(p)).collect::<Vec<_>>())?;
        if let [only] = parts {
            return Ok((*only).clone());
        }
        Ok(Tensor::cat(parts.iter().map(|p| (*p).clone()).collect(), 1))
    }

    fn add(&self, a: &Tensor<2>, b: &Tensor<2>) -> BackendResult<Tensor<2>> {
        same_shape("add", a, b)?;
        Ok(a.clone().add(b.clone()))
    }

    fn sub(&self, a: &Tensor<2>, b: &Tensor<2>) -> BackendResult<Tensor<2>> {
        same_shape("sub", a, b)?;
        Ok(a.clone().sub(b.clone()))
    }

    fn mul(&self, a: &Tensor<2>, b: &Tensor<2>) -> BackendResult<Tensor<2>> {
        same_shape("mul", a, b)?;
        Ok(a.clone().mul(b.clone()))
    }

    fn affine(&self, a: &Tensor<2>, scale: f32, shift: f32) -> BackendResult<Tensor<2>> {
        // Two roundings, as `a * scale + shift` in f32 (the core's in-place kernels rely on
        // this, `+ 0.0` included).
        Ok(a.clone().mul_scalar(scale).add_scalar(shift))
    }

    fn mean(&self, a: &Tensor<2>) -> BackendResult<Tensor<2>> {
        check::nonempty("mean", dims(a))?;
        Ok(a.clone().mean().reshape([1, 1]))
    }

    fn sqrt(&self, a: &Tensor<2>) -> BackendResult<Tensor<2>> {
        Ok(a.clone().sqrt())
    }

    fn div(&self, a: &Tensor<2>, b: &Tensor<2>) -> BackendResult<Tensor<2>> {
        same_shape("div", a, b)?;
        Ok(a.clone().div(b.clone()))
    }

    fn detach(&self, t: &Tensor<2>) -> Tensor<2> {
        t.clone().without_autodiff()
    }

    fn require_grad(&self, t: &Tensor<2>) -> BackendResult<Tensor<2>> {
        // Off the autodiff device and back: a fresh leaf, whatever `t` was.
        Ok(t.clone().without_autodiff().autodiff().require_grad())
    }

    fn grads(&self, loss: &Tensor<2>, wrt: &[&Tensor<2>]) -> BackendResult<Vec<Tensor<2>>> {
        check::loss("grads", dims(loss))?;
        let zeros = |t: &Tensor<2>| Tensor::<2>::zeros(t.dims(), &self.plain);
        if !(loss.is_autodiff() && loss.is_tracked()) {
            // The loss depends on no leaf.
            return Ok(wrt.iter().map(|t| zeros(t)).collect());
        }
        // burn panics where a backward cannot run (its graph consumed by an earlier one).
        let grads = catch_unwind(AssertUnwindSafe(|| loss.backward())).map_err(|panic| {
            let why = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("backward panicked");
            BackendError::framework(self.kind.name(), format!("backward: {why}"))
        })?;
        Ok(wrt
            .iter()
            .map(|t| t.grad(&grads).unwrap_or_else(|| zeros(t)))
            .collect())
    }

    fn zeros(&self, rows: usize, cols: usize) -> BackendResult<Tensor<2>> {
        Ok(Tensor::zeros([rows, cols], &self.plain))
    }

    fn adamw_step(
        &self,
        param: &mut Tensor<2>,
        grad: &Tensor<2>,
        m: &mut Tensor<2>,
        v: &mut Tensor<2>,
        s: &AdamStep,
    ) -> BackendResult<()> {
        check::adamw_step(dims(param), dims(grad), dims(m), dims(v))?;
        // Taken out of the caller's tensors, so that each is written in place when nothing
        // else holds it (the optimiser is the only holder of its moments).
        let mut p = self.prim(param.extract())?;
        let mut mm = self.prim(m.extract())?;
        let mut vv = self.prim(v.extract())?;
        let g = self.prim(grad.clone())?;
        adamw_in_place(
            p.slice_mut()?,
            mm.slice_mut()?,
            vv.slice_mut()?,
            g.slice()?,
            s,
        );
        *m = mm.into_tensor();
        *v = vv.into_tensor();
        *param = p.into_tensor().autodiff().require_grad();
        Ok(())
    }

    fn soft_update(
        &self,
        target: &mut Tensor<2>,
        source: &Tensor<2>,
        tau: f32,
    ) -> BackendResult<()> {
        same_shape("soft_update", target, source)?;
        let mut t = self.prim(target.extract())?;
        let src = self.prim(source.clone())?;
        soft_update_in_place(t.slice_mut()?, src.slice()?, tau);
        *target = t.into_tensor();
        Ok(())
    }
}
