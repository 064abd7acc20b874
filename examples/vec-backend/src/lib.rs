//! hgb-vec-backend: an example [`Backend`] for hgb over plain `Vec<f32>` arithmetic, built
//! outside hgb's workspace the way a new backend would start.
//!
//! [`VecBackend`] keeps each tensor as a row-major `Vec<f32>` behind an [`Rc`], so cloning a
//! tensor is a reference count, and records on a small tape ([`tape`]) how every result that
//! a gradient can flow through was made: its inputs and a backward closure. It implements the
//! trait's required methods only; the provided `linear`, `adamw_step` and `soft_update` are
//! written over them. The shape checks are the core's ([`hgb_core::tensor::check`]), so its
//! refusals are every backend's.
//!
//! Every sum runs in index order. The native backend's mean and bias gradients do the same;
//! its matrix products (faer, or 16-lane dot products) sum in other orders, which moves the
//! results by rounding only: over the suite's 200 DDPG updates the losses stay within 1.2e-4
//! relative of native's and the actions within 2.9e-2 (the bounds are 1e-2 and 0.25).
//!
//! # Shapes
//!
//! [`VecTensor`] is `[rows, cols]`, row-major.

mod kernels;
mod tape;

use std::rc::Rc;

use hgb_core::tensor::check::{self, Dims};
use hgb_core::tensor::{Backend, BackendResult};

use tape::{Backward, Node};

/// The vec backend. Stateless: every tensor carries its values and its place on the tape.
#[derive(Debug, Clone, Copy, Default)]
pub struct VecBackend;

/// A row-major `[rows, cols]` matrix of `f32`, with the tape node that made it when a
/// gradient can flow through it.
#[derive(Clone)]
pub struct VecTensor {
    rows: usize,
    cols: usize,
    data: Rc<Vec<f32>>,
    /// `None` for a constant (data, a detached tensor); a leaf or an operation otherwise.
    node: Option<Rc<Node>>,
}

impl std::fmt::Debug for VecTensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecTensor")
            .field("shape", &self.dims())
            .field("tracked", &self.node.is_some())
            .finish()
    }
}

impl VecTensor {
    /// A tensor no gradient flows through.
    fn constant((rows, cols): Dims, data: Vec<f32>) -> Self {
        VecTensor {
            rows,
            cols,
            data: Rc::new(data),
            node: None,
        }
    }

    /// The values, row-major.
    pub fn values(&self) -> &[f32] {
        &self.data
    }

    fn dims(&self) -> Dims {
        (self.rows, self.cols)
    }
}

/// The result `data` of an operation on `inputs`; when a gradient can flow through an input,
/// the result goes on the tape with `backward`, which turns the result's gradient into input
/// `i`'s.
fn record(
    dims: Dims,
    data: Vec<f32>,
    inputs: &[&VecTensor],
    backward: impl Fn(&[f32], usize) -> Vec<f32> + 'static,
) -> VecTensor {
    let mut t = VecTensor::constant(dims, data);
    if inputs.iter().any(|x| x.node.is_some()) {
        let inputs = inputs.iter().map(|&x| x.clone()).collect();
        t.node = Some(Node::op(inputs, Box::new(backward) as Backward));
    }
    t
}

/// `f` of each value.
fn map(a: &VecTensor, f: impl Fn(f32) -> f32) -> Vec<f32> {
    a.data.iter().map(|&x| f(x)).collect()
}

/// `f` of each pair of values.
fn zip(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f32) -> Vec<f32> {
    a.iter().zip(b).map(|(&x, &y)| f(x, y)).collect()
}

impl Backend for VecBackend {
    type Tensor = VecTensor;

    fn name(&self) -> &'static str {
        "vec"
    }

    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<VecTensor> {
        check::len(data.len(), rows, cols)?;
        Ok(VecTensor::constant((rows, cols), data.to_vec()))
    }

    fn to_vec(&self, t: &VecTensor) -> BackendResult<Vec<f32>> {
        Ok(t.data.to_vec())
    }

    fn shape(&self, t: &VecTensor) -> Dims {
        t.dims()
    }

    fn matmul_t(&self, x: &VecTensor, w: &VecTensor) -> BackendResult<VecTensor> {
        let (n, m) = check::matmul_t(x.dims(), w.dims())?;
        let k = x.cols;
        let out = kernels::matmul_t(&x.data, &w.data, n, k, m);
        let (xd, wd) = (x.data.clone(), w.data.clone());
        Ok(record((n, m), out, &[x, w], move |g, i| match i {
            // out = x · wᵀ: dx = g · w, dw = gᵀ · x
            0 => kernels::matmul(g, &wd, n, m, k),
            _ => kernels::matmul_tn(g, &xd, n, m, k),
        }))
    }

    fn add_row(&self, x: &VecTensor, b: &VecTensor) -> BackendResult<VecTensor> {
        let dims = check::add_row(x.dims(), b.dims())?;
        let out = kernels::add_row(&x.data, &b.data);
        let cols = x.cols;
        Ok(record(dims, out, &[x, b], move |g, i| match i {
            0 => g.to_vec(),
            _ => kernels::column_sums(g, cols),
        }))
    }

    fn relu(&self, x: &VecTensor) -> BackendResult<VecTensor> {
        let out = map(x, |v| v.max(0.0));
        let y = out.clone();
        // The gradient at exactly zero is 0, as in PyTorch.
        Ok(record(x.dims(), out, &[x], move |g, _| {
            zip(g, &y, |g, y| if y > 0.0 { g } else { 0.0 })
        }))
    }

    fn tanh(&self, x: &VecTensor) -> BackendResult<VecTensor> {
        let out = map(x, f32::tanh);
        let y = out.clone();
        Ok(record(x.dims(), out, &[x], move |g, _| {
            zip(g, &y, |g, y| g * (1.0 - y * y))
        }))
    }

    fn exp(&self, x: &VecTensor) -> BackendResult<VecTensor> {
        let out = map(x, f32::exp);
        let y = out.clone();
        Ok(record(x.dims(), out, &[x], move |g, _| {
            zip(g, &y, |g, y| g * y)
        }))
    }

    fn log_softmax(&self, x: &VecTensor) -> BackendResult<VecTensor> {
        let dims = check::nonempty("log_softmax", x.dims())?;
        let out = kernels::log_softmax(&x.data, x.cols);
        let (y, cols) = (out.clone(), x.cols);
        Ok(record(dims, out, &[x], move |g, _| {
            kernels::log_softmax_backward(g, &y, cols)
        }))
    }

    fn concat_cols(&self, parts: &[&VecTensor]) -> BackendResult<VecTensor> {
        let dims: Vec<Dims> = parts.iter().map(|p| p.dims()).collect();
        let (rows, total) = check::concat_cols(&dims)?;
        let mut out = Vec::with_capacity(rows * total);
        for r in 0..rows {
            for p in parts {
                out.extend_from_slice(&p.data[r * p.cols..(r + 1) * p.cols]);
            }
        }
        // Part i's gradient: its columns of each row of g.
        let widths: Vec<usize> = parts.iter().map(|p| p.cols).collect();
        Ok(record((rows, total), out, parts, move |g, i| {
            let offset: usize = widths[..i].iter().sum();
            let mut dp = Vec::with_capacity(rows * widths[i]);
            for r in 0..rows {
                let start = r * total + offset;
                dp.extend_from_slice(&g[start..start + widths[i]]);
            }
            dp
        }))
    }

    fn add(&self, a: &VecTensor, b: &VecTensor) -> BackendResult<VecTensor> {
        let dims = check::same("add", a.dims(), b.dims())?;
        let out = zip(&a.data, &b.data, |x, y| x + y);
        Ok(record(dims, out, &[a, b], |g, _| g.to_vec()))
    }

    fn sub(&self, a: &VecTensor, b: &VecTensor) -> BackendResult<VecTensor> {
        let dims = check::same("sub", a.dims(), b.dims())?;
        let out = zip(&a.data, &b.data, |x, y| x - y);
        Ok(record(dims, out, &[a, b], |g, i| match i {
            0 => g.to_vec(),
            _ => g.iter().map(|v| -v).collect(),
        }))
    }

    fn mul(&self, a: &VecTensor, b: &VecTensor) -> BackendResult<VecTensor> {
        let dims = check::same("mul", a.dims(), b.dims())?;
        let out = zip(&a.data, &b.data, |x, y| x * y);
        let (ad, bd) = (a.data.clone(), b.data.clone());
        Ok(record(dims, out, &[a, b], move |g, i| match i {
            0 => zip(g, &bd, |g, y| g * y),
            _ => zip(g, &ad, |g, x| g * x),
        }))
    }

    fn affine(&self, a: &VecTensor, scale: f32, shift: f32) -> BackendResult<VecTensor> {
        // Two roundings, `x * scale` then `+ shift`: the provided optimiser relies on it.
        let out = map(a, |x| x * scale + shift);
        Ok(record(a.dims(), out, &[a], move |g, _| {
            g.iter().map(|v| v * scale).collect()
        }))
    }

    fn mean(&self, a: &VecTensor) -> BackendResult<VecTensor> {
        check::nonempty("mean", a.dims())?;
        let n = a.data.len();
        let sum: f32 = a.data.iter().sum();
        Ok(record((1, 1), vec![sum / n as f32], &[a], move |g, _| {
            vec![g[0] / n as f32; n]
        }))
    }

    fn sqrt(&self, a: &VecTensor) -> BackendResult<VecTensor> {
        // Never differentiated (the optimiser's only), so nothing goes on the tape.
        Ok(VecTensor::constant(a.dims(), map(a, f32::sqrt)))
    }

    fn div(&self, a: &VecTensor, b: &VecTensor) -> BackendResult<VecTensor> {
        let dims = check::same("div", a.dims(), b.dims())?;
        Ok(VecTensor::constant(
            dims,
            zip(&a.data, &b.data, |x, y| x / y),
        ))
    }

    fn detach(&self, t: &VecTensor) -> VecTensor {
        VecTensor {
            node: None,
            ..t.clone()
        }
    }

    fn require_grad(&self, t: &VecTensor) -> BackendResult<VecTensor> {
        Ok(VecTensor {
            node: Some(Node::leaf()),
            ..t.clone()
        })
    }

    fn grads(&self, loss: &VecTensor, wrt: &[&VecTensor]) -> BackendResult<Vec<VecTensor>> {
        check::loss("grads", loss.dims())?;
        let leaves = tape::backward(loss);
        Ok(wrt
            .iter()
            .map(|t| {
                let grad = t.node.as_ref().and_then(|n| leaves.get(&n.id()).cloned());
                let grad = grad.unwrap_or_else(|| vec![0.0; t.data.len()]);
                VecTensor::constant(t.dims(), grad)
            })
            .collect())
    }
}
