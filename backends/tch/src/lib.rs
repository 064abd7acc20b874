//! hgb-tch: the [`hgb_core::tensor::Backend`] of hgb for [tch](https://github.com/LaurentMazare/tch-rs)
//! (Rust bindings to libtorch, the C++ core of PyTorch), on the CPU.
//!
//! [`TchBackend`] maps the core's few rank-2 `f32` operations onto libtorch tensors and
//! libtorch's reverse-mode autograd: a parameter made by
//! [`require_grad`](hgb_core::tensor::Backend::require_grad) is a detached tensor with
//! `requires_grad` set, and [`grads`](hgb_core::tensor::Backend::grads) runs the autograd engine
//! for exactly the leaves asked about (`torch.autograd.grad`, not `backward`: nothing is
//! accumulated into `.grad`). The tensor type [`TchTensor`] wraps a [`tch::Tensor`]; cloning it
//! is a shallow clone (a reference count), and [`TchTensor::tensor`] hands the libtorch tensor
//! to the rest of tch.
//!
//! Three of the provided methods are overridden:
//!
//! - `linear` is libtorch's `linear` (one `addmm`, the bias as the product's starting value,
//!   and a fused backward), within rounding of the provided `matmul_t` + `add_row`;
//! - `adamw_step` and `soft_update` run the core's in-place kernels
//!   ([`hgb_core::tensor::adamw_in_place`], [`hgb_core::tensor::soft_update_in_place`]) over the
//!   tensors' memory, writing fresh tensors (so every clone keeps its values): bit for bit the
//!   provided versions, in one pass instead of a dozen temporary tensors.
//!
//! One primitive is not libtorch's: `sqrt` (used by the provided optimiser only) is computed
//! in Rust over the tensor's memory, because libtorch's vectorised `f32` square root is not
//! correctly rounded (on this AVX-512 machine about one value in a thousand came out one ulp
//! off), and the provided optimiser must equal the fused one bit for bit.
//!
//! # Building
//!
//! tch 0.26 needs libtorch 2.13.0, which `scripts/setup-tch.sh` takes from PyTorch's wheel on
//! PyPI (`eval "$(scripts/setup-tch.sh)"` sets `LIBTORCH`). The build script gives this crate's
//! tests and benches an rpath to libtorch and passes the directory on to dependents as
//! `DEP_HGB_TCH_LIBDIR`: a package that links this crate into a binary (the `hgb` CLI, the
//! bench suite) needs a build script printing
//! `cargo:rustc-link-arg=-Wl,-rpath,$DEP_HGB_TCH_LIBDIR`, since a dependency's link arguments
//! do not reach its dependents' binaries (see `build.rs`). Then no binary needs
//! `LD_LIBRARY_PATH`.
//!
//! # Threads
//!
//! libtorch runs its CPU operations on an OpenMP pool (intra-op) and runs independent
//! operations of a graph on a second pool (inter-op); both are process-wide, and libtorch
//! sizes them to the number of physical cores. For the small networks of hgb one thread is
//! the fast setting: the pool's fork and join on every operation of a 64 x 256 batch costs
//! more than it saves. So the first [`TchBackend::cpu`] (or [`TchBackend::threads`]) sets both
//! pools to one thread; [`TchBackend::set_threads`] changes the intra-op pool afterwards
//! (libtorch fixes the inter-op pool once set).
//!
//! # Shapes
//!
//! Every tensor the backend makes is `[rows, cols]`, `f32`, on the CPU. Every operation checks
//! the shapes of its operands with the core's [`hgb_core::tensor::check`] before calling
//! libtorch (which would broadcast `[2, 3] + [2, 1]` where the trait asks for equal shapes), so
//! that its refusals ([`BackendError::Shape`]) are every backend's; what libtorch itself
//! refuses comes back as [`BackendError::Framework`] with `backend: "tch"`.

#![warn(missing_docs)]

mod host;
mod threads;

use hgb_core::tensor::check::{self, Dims};
use hgb_core::tensor::{
    AdamStep, Backend, BackendError, BackendResult, FrameworkResult, adamw_in_place,
    soft_update_in_place,
};
use tch::{Device, Kind, Tensor};

/// The name of this backend, as users select it.
pub const NAME: &str = "tch";

/// The values the fused optimiser steps update at a time: 4 arrays of 8 KiB stay in L1.
const CHUNK: usize = 2048;

/// A rank-2 `f32` libtorch tensor, as the [`TchBackend`] makes them.
///
/// Cloning is a shallow clone: the clone shares the storage and the autograd history. The
/// backend never writes into a tensor it has handed out, so clones behave as values; code that
/// takes the libtorch tensor out ([`TchTensor::into_inner`]) must not write into it in place
/// either while the backend may still read it.
pub struct TchTensor(Tensor);

impl TchTensor {
    /// The libtorch tensor.
    pub fn tensor(&self) -> &Tensor {
        &self.0
    }

    /// The libtorch tensor, by value.
    pub fn into_inner(self) -> Tensor {
        self.0
    }
}

impl From<Tensor> for TchTensor {
    /// Wraps a libtorch tensor; the backend's operations check its rank, kind and device.
    fn from(t: Tensor) -> Self {
        Self(t)
    }
}

impl Clone for TchTensor {
    fn clone(&self) -> Self {
        Self(self.0.shallow_clone())
    }
}

impl std::fmt::Debug for TchTensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if !self.0.defined() {
            return write!(f, "TchTensor(undefined)");
        }
        write!(f, "TchTensor({:?}", self.0.size())?;
        if self.0.requires_grad() {
            write!(f, ", requires_grad")?;
        }
        write!(f, ")")
    }
}

/// The tch backend, on the CPU.
///
/// Cloning is cheap (the device is a value). Only the CPU is supported: the fused optimiser
/// steps work on host memory.
#[derive(Debug, Clone)]
pub struct TchBackend {
    device: Device,
}

impl Default for TchBackend {
    fn default() -> Self {
        Self::cpu()
    }
}

impl TchBackend {
    /// The backend on libtorch's CPU device.
    pub fn cpu() -> Self {
        threads::ensure_default();
        Self {
            device: Device::Cpu,
        }
    }

    /// The libtorch device the tensors live on.
    pub fn device(&self) -> Device {
        self.device
    }

    /// How many threads libtorch's CPU operations use (process-wide; 1 unless
    /// [`TchBackend::set_threads`] said otherwise; see the crate docs).
    pub fn threads() -> usize {
        threads::threads()
    }

    /// Sets how many threads libtorch's CPU operations use, for the whole process; 1, the
    /// default, is the fast setting for hgb's networks (see the crate docs). Refuses 0.
    pub fn set_threads(n: usize) -> BackendResult<()> {
        threads::set_threads(n)
    }

    /// The version of the libtorch this crate was built against and runs with (the build
    /// gives the binaries an rpath to it), as its distribution names it: `2.13.0+cu130` for
    /// PyTorch's CUDA wheel; `unknown` when the build found no version file.
    pub fn version() -> &'static str {
        env!("HGB_TCH_LIBTORCH_VERSION")
    }

    /// The options of every tensor the backend makes.
    fn options(&self) -> (Kind, Device) {
        (Kind::Float, self.device)
    }
}

/// `rows * cols` as libtorch's `i64` sizes.
fn size(op: &'static str, rows: usize, cols: usize) -> BackendResult<[i64; 2]> {
    match (i64::try_from(rows), i64::try_from(cols)) {
        (Ok(r), Ok(c)) => Ok([r, c]),
        _ => Err(BackendError::Shape {
            op,
            detail: format!("[{rows}, {cols}] is too large for libtorch"),
        }),
    }
}

/// The `[rows, cols]` of a tensor for operation `op`, refusing other ranks.
fn dims(op: &'static str, t: &TchTensor) -> BackendResult<Dims> {
    if !t.0.defined() {
        return Err(BackendError::Shape {
            op,
            detail: "an undefined tensor".into(),
        });
    }
    let size = t.0.size();
    let Ok(shape) = size
        .iter()
        .map(|&s| usize::try_from(s))
        .collect::<Result<Vec<_>, _>>()
    else {
        return Err(BackendError::Shape {
            op,
            detail: format!("negative sizes {size:?}"),
        });
    };
    check::rank2(op, &shape)
}

/// Refuses operands of different shapes for the elementwise operation `op`.
fn same_shape(op: &'static str, a: &TchTensor, b: &TchTensor) -> BackendResult<Dims> {
    check::same(op, dims(op, a)?, dims(op, b)?)
}

impl Backend for TchBackend {
    type Tensor = TchTensor;

    fn name(&self) -> &'static str {
        NAME
    }

    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<TchTensor> {
        check::len(data.len(), rows, cols)?;
        let shape = size("from_slice", rows, cols)?;
        Ok(TchTensor(
            Tensor::f_from_slice(data)
                .framework(NAME)?
                .f_view(shape)
                .framework(NAME)?,
        ))
    }

    fn to_vec(&self, t: &TchTensor) -> BackendResult<Vec<f32>> {
        let (r, c) = dims("to_vec", t)?;
        let n = r * c;
        let mut out = vec![0f32; n];
        t.0.f_copy_data(&mut out, n).framework(NAME)?;
        Ok(out)
    }

    /// `[rows, cols]`; a tensor of another rank (made outside this backend) reports its first
    /// dimension as the rows and the rest as the columns, a scalar `(1, 1)`.
    fn shape(&self, t: &TchTensor) -> (usize, usize) {
        if !t.0.defined() {
            return (0, 0);
        }
        let d: Vec<usize> =
            t.0.size()
                .into_iter()
                .map(|s| usize::try_from(s).unwrap_or(0))
                .collect();
        match *d {
            [r, c] => (r, c),
            [] => (1, 1),
            [c] => (1, c),
            [r, ref rest @ ..] => (r, rest.iter().product()),
        }
    }

    fn matmul_t(&self, x: &TchTensor, w: &TchTensor) -> BackendResult<TchTensor> {
        check::matmul_t(dims("matmul_t", x)?, dims("matmul_t", w)?)?;
        Ok(TchTensor(
            x.0.f_mm(&w.0.f_tr().framework(NAME)?).framework(NAME)?,
        ))
    }

    fn add_row(&self, x: &TchTensor, b: &TchTensor) -> BackendResult<TchTensor> {
        check::add_row(dims("add_row", x)?, dims("add_row", b)?)?;
        Ok(TchTensor(x.0.f_add(&b.0).framework(NAME)?))
    }

    fn relu(&self, x: &TchTensor) -> BackendResult<TchTensor> {
        dims("relu", x)?;
        Ok(TchTensor(x.0.f_relu().framework(NAME)?))
    }

    fn tanh(&self, x: &TchTensor) -> BackendResult<TchTensor> {
        dims("tanh", x)?;
        Ok(TchTensor(x.0.f_tanh().framework(NAME)?))
    }

    fn exp(&self, x: &TchTensor) -> BackendResult<TchTensor> {
        dims("exp", x)?;
        Ok(TchTensor(x.0.f_exp().framework(NAME)?))
    }

    fn log_softmax(&self, x: &TchTensor) -> BackendResult<TchTensor> {
        check::nonempty("log_softmax", dims("log_softmax", x)?)?;
        Ok(TchTensor(
            x.0.f_log_softmax(1, Kind::Float).framework(NAME)?,
        ))
    }

    fn concat_cols(&self, parts: &[&TchTensor]) -> BackendResult<TchTensor> {
        let shapes = parts
            .iter()
            .map(|p| dims("concat_cols", p))
            .collect::<BackendResult<Vec<_>>>()?;
        check::concat_cols(&shapes)?;
        let inner: Vec<&Tensor> = parts.iter().map(|p| &p.0).collect();
        Ok(TchTensor(Tensor::f_cat(&inner, 1).framework(NAME)?))
    }

    fn add(&self, a: &TchTensor, b: &TchTensor) -> BackendResult<TchTensor> {
        same_shape("add", a, b)?;
        Ok(TchTensor(a.0.f_add(&b.0).framework(NAME)?))
    }

    fn sub(&self, a: &TchTensor, b: &TchTensor) -> BackendResult<TchTensor> {
        same_shape("sub", a, b)?;
        Ok(TchTensor(a.0.f_sub(&b.0).framework(NAME)?))
    }

    fn mul(&self, a: &TchTensor, b: &TchTensor) -> BackendResult<TchTensor> {
        same_shape("mul", a, b)?;
        Ok(TchTensor(a.0.f_mul(&b.0).framework(NAME)?))
    }

    /// `a * scale + shift` as two libtorch operations, each rounded to `f32` (libtorch applies
    /// a scalar operand in the tensor's precision), so `+ 0.0` is a real addition, as the
    /// provided optimiser expects.
    fn affine(&self, a: &TchTensor, scale: f32, shift: f32) -> BackendResult<TchTensor> {
        dims("affine", a)?;
        let mut y = a.0.f_mul_scalar(f64::from(scale)).framework(NAME)?;
        // In place on the fresh product: the product's backward does not need its output.
        let _ = y.f_add_scalar_(f64::from(shift)).framework(NAME)?;
        Ok(TchTensor(y))
    }

    fn mean(&self, a: &TchTensor) -> BackendResult<TchTensor> {
        check::nonempty("mean", dims("mean", a)?)?;
        Ok(TchTensor(
            a.0.f_mean(Kind::Float)
                .framework(NAME)?
                .f_view([1, 1])
                .framework(NAME)?,
        ))
    }

    /// Computed here, not by libtorch: libtorch's vectorised `sqrt` is not correctly rounded
    /// (about one value in a thousand is one ulp off), and the provided optimiser's results
    /// must equal the fused one's bit for bit. Never differentiated, so no graph is lost.
    fn sqrt(&self, a: &TchTensor) -> BackendResult<TchTensor> {
        let (r, c) = dims("sqrt", a)?;
        let values: Vec<f32> = host::Host::new("sqrt", &a.0)?
            .values()
            .iter()
            .map(|x| x.sqrt())
            .collect();
        self.from_slice(&values, r, c)
    }

    fn div(&self, a: &TchTensor, b: &TchTensor) -> BackendResult<TchTensor> {
        same_shape("div", a, b)?;
        Ok(TchTensor(a.0.f_div(&b.0).framework(NAME)?))
    }

    fn detach(&self, t: &TchTensor) -> TchTensor {
        // `detach` only makes a new tensor header over the same storage; libtorch cannot
        // refuse it for a defined tensor. An undefined one (which this backend never makes)
        // stays as it is.
        match t.0.f_detach() {
            Ok(d) => TchTensor(d),
            Err(_) => t.clone(),
        }
    }

    fn require_grad(&self, t: &TchTensor) -> BackendResult<TchTensor> {
        dims("require_grad", t)?;
        // `detach` first: the fresh leaf must not keep an old graph alive, nor pass gradients
        // back into it.
        let mut leaf = t.0.f_detach().framework(NAME)?;
        let _ = leaf.f_requires_grad_(true).framework(NAME)?;
        Ok(TchTensor(leaf))
    }

    fn grads(&self, loss: &TchTensor, wrt: &[&TchTensor]) -> BackendResult<Vec<TchTensor>> {
        check::loss("grads", dims("grads", loss)?)?;
        let mut out: Vec<Option<Tensor>> = wrt.iter().map(|_| None).collect();
        // libtorch refuses inputs that do not require gradients, and a loss that does not;
        // their gradients are zeros, as are those of leaves the loss does not reach (which
        // the engine answers with undefined tensors).
        let asked: Vec<usize> = (0..wrt.len())
            .filter(|&i| wrt[i].0.requires_grad())
            .collect();
        if loss.0.requires_grad() && !asked.is_empty() {
            let inputs: Vec<&Tensor> = asked.iter().map(|&i| &wrt[i].0).collect();
            // keep_graph: parts of the graph may be differentiated again for another loss,
            // as on the other backends.
            let gs = Tensor::f_run_backward(&[&loss.0], &inputs, true, false).framework(NAME)?;
            for (&i, g) in asked.iter().zip(gs) {
                if g.defined() {
                    out[i] = Some(g);
                }
            }
        }
        out.into_iter()
            .zip(wrt)
            .map(|(g, w)| match g {
                Some(g) => Ok(TchTensor(g)),
                None => {
                    let (r, c) = dims("grads", w)?;
                    self.zeros(r, c)
                }
            })
            .collect()
    }

    fn zeros(&self, rows: usize, cols: usize) -> BackendResult<TchTensor> {
        let shape = size("zeros", rows, cols)?;
        Ok(TchTensor(
            Tensor::f_zeros(shape, self.options()).framework(NAME)?,
        ))
    }

    fn linear(&self, x: &TchTensor, w: &TchTensor, b: &TchTensor) -> BackendResult<TchTensor> {
        let op = "linear";
        check::linear(dims(op, x)?, dims(op, w)?, dims(op, b)?)?;
        Ok(TchTensor(x.0.f_linear(&w.0, Some(&b.0)).framework(NAME)?))
    }

    fn adamw_step(
        &self,
        param: &mut TchTensor,
        grad: &TchTensor,
        m: &mut TchTensor,
        v: &mut TchTensor,
        s: &AdamStep,
    ) -> BackendResult<()> {
        let op = "adamw_step";
        let (r, c) = check::adamw_step(
            dims(op, param)?,
            dims(op, grad)?,
            dims(op, m)?,
            dims(op, v)?,
        )?;
        let shape = size("adamw_step", r, c)?;
        let (old_p, old_m) = (
            host::Host::new("adamw_step", &param.0)?,
            host::Host::new("adamw_step", &m.0)?,
        );
        let (old_v, g) = (
            host::Host::new("adamw_step", &v.0)?,
            host::Host::new("adamw_step", &grad.0)?,
        );
        let (mut new_p, mut new_m, mut new_v) = (
            host::Fresh::new(shape)?,
            host::Fresh::new(shape)?,
            host::Fresh::new(shape)?,
        );
        // Chunk by chunk, so that each chunk is updated in place while it is in cache; the
        // kernel is elementwise, so chunking does not change a bit.
        let chunks = old_p
            .values()
            .chunks(CHUNK)
            .zip(old_m.values().chunks(CHUNK))
            .zip(old_v.values().chunks(CHUNK))
            .zip(g.values().chunks(CHUNK));
        for (((p, m), v), g) in chunks {
            adamw_in_place(
                new_p.next_chunk(p)?,
                new_m.next_chunk(m)?,
                new_v.next_chunk(v)?,
                g,
                s,
            );
        }
        let mut p = new_p.into_tensor()?;
        let _ = p.f_requires_grad_(true).framework(NAME)?;
        *param = TchTensor(p);
        *m = TchTensor(new_m.into_tensor()?);
        *v = TchTensor(new_v.into_tensor()?);
        Ok(())
    }

    fn soft_update(
        &self,
        target: &mut TchTensor,
        source: &TchTensor,
        tau: f32,
    ) -> BackendResult<()> {
        let (r, c) = same_shape("soft_update", target, source)?;
        let shape = size("soft_update", r, c)?;
        let old = host::Host::new("soft_update", &target.0)?;
        let src = host::Host::new("soft_update", &source.0)?;
        let mut t = host::Fresh::new(shape)?;
        for (old, src) in old.values().chunks(CHUNK).zip(src.values().chunks(CHUNK)) {
            soft_update_in_place(t.next_chunk(old)?, src, tau);
        }
        *target = TchTensor(t.into_tensor()?);
        Ok(())
    }
}
