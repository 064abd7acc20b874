//! The native CPU backend: dense row-major `f32` matrices, matrix products by faer, and a
//! small reverse-mode tape with a hand-written backward for each operation of the trait.
//!
//! It lives inside the core so that the core's own tests, and anyone embedding the core,
//! need no ML framework, and so that every framework backend has one reference to be
//! tested against. It is single-threaded: for 256-wide networks at batch 64 one core's
//! arithmetic is the limit, and threads cost more in synchronisation than they save.
//!
//! # Shapes
//!
//! [`Tensor`] is `[rows, cols]`, row-major.

mod autodiff;
mod kernels;

use std::rc::Rc;

use crate::tensor::check::{self, Dims};
use crate::tensor::{
    AdamStep, Backend, BackendResult, adamw_soft_update_in_place, soft_update_in_place,
};
use autodiff::{Node, Op};

/// The native backend. Stateless: every tensor carries its own data and gradient record.
#[derive(Debug, Clone, Copy, Default)]
pub struct NativeBackend;

/// A dense row-major `[rows, cols]` matrix, with the record of how it was computed when a
/// gradient can flow through it.
#[derive(Clone)]
pub struct Tensor {
    rows: usize,
    cols: usize,
    data: Rc<Vec<f32>>,
    node: Option<Rc<Node>>,
}

impl std::fmt::Debug for Tensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tensor")
            .field("shape", &(self.rows, self.cols))
            .field("tracked", &self.node.is_some())
            .finish()
    }
}

impl Tensor {
    fn new(rows: usize, cols: usize, data: Vec<f32>, node: Option<Rc<Node>>) -> Self {
        debug_assert_eq!(data.len(), rows * cols);
        Tensor {
            rows,
            cols,
            data: Rc::new(data),
            node,
        }
    }

    /// The values, row-major.
    pub fn values(&self) -> &[f32] {
        &self.data
    }

    /// The same values with another gradient record.
    fn with_node(&self, node: Option<Rc<Node>>) -> Tensor {
        Tensor {
            rows: self.rows,
            cols: self.cols,
            data: self.data.clone(),
            node,
        }
    }

    fn tracked(&self) -> bool {
        self.node.is_some()
    }

    fn dims(&self) -> Dims {
        (self.rows, self.cols)
    }
}

impl Drop for Tensor {
    /// Leaves its values to the kernels' pool of output buffers when no other tensor (or
    /// gradient record) shares them.
    fn drop(&mut self) {
        if let Some(values) = Rc::get_mut(&mut self.data) {
            kernels::recycle(std::mem::take(values));
        }
    }
}

/// Builds the result of an operation, recording `op` when any input is tracked.
fn result(
    rows: usize,
    cols: usize,
    data: Vec<f32>,
    tracked: bool,
    op: impl FnOnce() -> Op,
) -> Tensor {
    let node = tracked.then(|| Node::new(op()));
    Tensor::new(rows, cols, data, node)
}

fn map(a: &Tensor, f: impl Fn(f32) -> f32) -> Vec<f32> {
    a.data.iter().map(|&x| f(x)).collect()
}

fn zip(a: &Tensor, b: &Tensor, f: impl Fn(f32, f32) -> f32) -> Vec<f32> {
    a.data
        .iter()
        .zip(b.data.iter())
        .map(|(&x, &y)| f(x, y))
        .collect()
}

impl Backend for NativeBackend {
    type Tensor = Tensor;

    fn name(&self) -> &'static str {
        "native"
    }

    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<Tensor> {
        check::len(data.len(), rows, cols)?;
        Ok(Tensor::new(rows, cols, data.to_vec(), None))
    }

    fn to_vec(&self, t: &Tensor) -> BackendResult<Vec<f32>> {
        Ok(t.data.to_vec())
    }

    fn shape(&self, t: &Tensor) -> (usize, usize) {
        (t.rows, t.cols)
    }

    fn matmul_t(&self, x: &Tensor, w: &Tensor) -> BackendResult<Tensor> {
        check::matmul_t(x.dims(), w.dims())?;
        let out = kernels::matmul_t(&x.data, x.rows, x.cols, &w.data, w.rows);
        Ok(result(
            x.rows,
            w.rows,
            out,
            x.tracked() || w.tracked(),
            || Op::MatmulT(x.clone(), w.clone()),
        ))
    }

    fn add_row(&self, x: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::add_row(x.dims(), b.dims())?;
        let mut out = x.data.to_vec();
        kernels::add_row_in_place(&mut out, &b.data);
        Ok(result(
            x.rows,
            x.cols,
            out,
            x.tracked() || b.tracked(),
            || Op::AddRow(x.clone(), b.clone()),
        ))
    }

    fn relu(&self, x: &Tensor) -> BackendResult<Tensor> {
        let out = map(x, |v| v.max(0.0));
        let tracked = x.tracked();
        let data = Rc::new(out);
        let node = tracked.then(|| Node::new(Op::Relu(x.clone(), data.clone())));
        Ok(Tensor {
            rows: x.rows,
            cols: x.cols,
            data,
            node,
        })
    }

    fn tanh(&self, x: &Tensor) -> BackendResult<Tensor> {
        let data = Rc::new(map(x, f32::tanh));
        let node = x
            .tracked()
            .then(|| Node::new(Op::Tanh(x.clone(), data.clone())));
        Ok(Tensor {
            rows: x.rows,
            cols: x.cols,
            data,
            node,
        })
    }

    fn exp(&self, x: &Tensor) -> BackendResult<Tensor> {
        let data = Rc::new(map(x, f32::exp));
        let node = x
            .tracked()
            .then(|| Node::new(Op::Exp(x.clone(), data.clone())));
        Ok(Tensor {
            rows: x.rows,
            cols: x.cols,
            data,
            node,
        })
    }

    fn log_softmax(&self, x: &Tensor) -> BackendResult<Tensor> {
        check::nonempty("log_softmax", x.dims())?;
        let data = Rc::new(kernels::log_softmax(&x.data, x.cols));
        let node = x
            .tracked()
            .then(|| Node::new(Op::LogSoftmax(x.clone(), data.clone())));
        Ok(Tensor {
            rows: x.rows,
            cols: x.cols,
            data,
            node,
        })
    }

    fn concat_cols(&self, parts: &[&Tensor]) -> BackendResult<Tensor> {
        let dims: Vec<Dims> = parts.iter().map(|p| p.dims()).collect();
        let (rows, cols) = check::concat_cols(&dims)?;
        let mut out = Vec::with_capacity(rows * cols);
        for r in 0..rows {
            for p in parts {
                out.extend_from_slice(&p.data[r * p.cols..(r + 1) * p.cols]);
            }
        }
        let tracked = parts.iter().any(|p| p.tracked());
        Ok(result(rows, cols, out, tracked, || {
            Op::ConcatCols(parts.iter().map(|&p| p.clone()).collect())
        }))
    }

    fn add(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::same("add", a.dims(), b.dims())?;
        Ok(result(
            a.rows,
            a.cols,
            zip(a, b, |x, y| x + y),
            a.tracked() || b.tracked(),
            || Op::Add(a.clone(), b.clone()),
        ))
    }

    fn sub(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::same("sub", a.dims(), b.dims())?;
        Ok(result(
            a.rows,
            a.cols,
            zip(a, b, |x, y| x - y),
            a.tracked() || b.tracked(),
            || Op::Sub(a.clone(), b.clone()),
        ))
    }

    fn mul(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::same("mul", a.dims(), b.dims())?;
        Ok(result(
            a.rows,
            a.cols,
            zip(a, b, |x, y| x * y),
            a.tracked() || b.tracked(),
            || Op::Mul(a.clone(), b.clone()),
        ))
    }

    fn affine(&self, a: &Tensor, scale: f32, shift: f32) -> BackendResult<Tensor> {
        Ok(result(
            a.rows,
            a.cols,
            map(a, |x| x * scale + shift),
            a.tracked(),
            || Op::Affine(a.clone(), scale),
        ))
    }

    fn mean(&self, a: &Tensor) -> BackendResult<Tensor> {
        check::nonempty("mean", a.dims())?;
        let n = a.data.len();
        let sum: f32 = a.data.iter().sum();
        Ok(result(1, 1, vec![sum / n as f32], a.tracked(), || {
            Op::Mean(a.clone())
        }))
    }

    fn sqrt(&self, a: &Tensor) -> BackendResult<Tensor> {
        Ok(Tensor::new(a.rows, a.cols, map(a, f32::sqrt), None))
    }

    fn div(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::same("div", a.dims(), b.dims())?;
        Ok(Tensor::new(a.rows, a.cols, zip(a, b, |x, y| x / y), None))
    }

    fn detach(&self, t: &Tensor) -> Tensor {
        t.with_node(None)
    }

    fn require_grad(&self, t: &Tensor) -> BackendResult<Tensor> {
        Ok(t.with_node(Some(Node::new(Op::Leaf))))
    }

    fn grads(&self, loss: &Tensor, wrt: &[&Tensor]) -> BackendResult<Vec<Tensor>> {
        check::loss("grads", loss.dims())?;
        let mut store = autodiff::backward(loss);
        Ok(wrt
            .iter()
            .map(|t| {
                let grad = t
                    .node
                    .as_ref()
                    .and_then(|n| store.remove(&n.id()))
                    .unwrap_or_else(|| vec![0.0; t.rows * t.cols]);
                Tensor::new(t.rows, t.cols, grad, None)
            })
            .collect())
    }

    /// Fused: the bias is added in one pass over the product.
    fn linear(&self, x: &Tensor, w: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::linear(x.dims(), w.dims(), b.dims())?;
        let out = kernels::linear(&x.data, x.rows, x.cols, &w.data, w.rows, &b.data, false);
        let tracked = x.tracked() || w.tracked() || b.tracked();
        Ok(result(x.rows, w.rows, out, tracked, || {
            Op::Linear(x.clone(), w.clone(), b.clone())
        }))
    }

    /// Fused: the bias and the ReLU in one pass over the product, while it is still in cache.
    fn linear_relu(&self, x: &Tensor, w: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        check::linear(x.dims(), w.dims(), b.dims())?;
        let out = kernels::linear(&x.data, x.rows, x.cols, &w.data, w.rows, &b.data, true);
        let data = Rc::new(out);
        let node = (x.tracked() || w.tracked() || b.tracked()).then(|| {
            Node::new(Op::LinearRelu(
                x.clone(),
                w.clone(),
                b.clone(),
                data.clone(),
            ))
        });
        Ok(Tensor {
            rows: x.rows,
            cols: w.rows,
            data,
            node,
        })
    }

    fn zeros(&self, rows: usize, cols: usize) -> BackendResult<Tensor> {
        Ok(Tensor::new(rows, cols, vec![0.0; rows * cols], None))
    }

    /// Fused: one in-place pass over each parameter (when nothing else holds the buffers)
    /// steps it and moves its target, bit for bit the provided version. (`adamw_step` alone,
    /// which the core's optimiser no longer calls, is the provided one.)
    fn adamw_step_soft_update(
        &self,
        param: &mut Tensor,
        grad: &Tensor,
        m: &mut Tensor,
        v: &mut Tensor,
        s: &AdamStep,
        target: &mut Tensor,
        tau: f32,
    ) -> BackendResult<()> {
        let dims = check::adamw_step(param.dims(), grad.dims(), m.dims(), v.dims())?;
        check::same("adamw_step_soft_update", target.dims(), dims)?;
        adamw_soft_update_in_place(
            Rc::make_mut(&mut param.data).as_mut_slice(),
            Rc::make_mut(&mut m.data).as_mut_slice(),
            Rc::make_mut(&mut v.data).as_mut_slice(),
            &grad.data,
            s,
            Rc::make_mut(&mut target.data).as_mut_slice(),
            tau,
        );
        param.node = Some(Node::new(Op::Leaf));
        target.node = None;
        Ok(())
    }

    fn soft_update(&self, target: &mut Tensor, source: &Tensor, tau: f32) -> BackendResult<()> {
        check::same("soft_update", target.dims(), source.dims())?;
        soft_update_in_place(
            Rc::make_mut(&mut target.data).as_mut_slice(),
            &source.data,
            tau,
        );
        target.node = None;
        Ok(())
    }
}
