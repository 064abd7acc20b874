//! The gradient tape of the native backend: each tracked tensor points at the [`Node`] that
//! made it, and [`backward`] walks those nodes from the loss in reverse creation order.

use std::cell::Cell;
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

use super::{Tensor, kernels};

thread_local! {
    static NEXT_ID: Cell<u64> = const { Cell::new(0) };
}

/// How a tracked tensor was computed: the operation and its inputs.
pub(super) enum Op {
    /// A parameter: gradients stop and are reported here.
    Leaf,
    MatmulT(Tensor, Tensor),
    /// `x · wᵀ + b`: input, weight, bias.
    Linear(Tensor, Tensor, Tensor),
    /// `max(x · wᵀ + b, 0)`: input, weight, bias and the output values (the mask).
    LinearRelu(Tensor, Tensor, Tensor, Rc<Vec<f32>>),
    AddRow(Tensor, Tensor),
    /// The input and the output values (the mask is `output > 0`).
    Relu(Tensor, Rc<Vec<f32>>),
    /// The input and the output values (the derivative is `1 - output^2`).
    Tanh(Tensor, Rc<Vec<f32>>),
    /// The input and the output values (the derivative is the output).
    Exp(Tensor, Rc<Vec<f32>>),
    /// The input and the output values (the softmax is `exp(output)`).
    LogSoftmax(Tensor, Rc<Vec<f32>>),
    ConcatCols(Vec<Tensor>),
    Add(Tensor, Tensor),
    Sub(Tensor, Tensor),
    Mul(Tensor, Tensor),
    /// The input and its scale (the shift has no gradient).
    Affine(Tensor, f32),
    Mean(Tensor),
}

impl Drop for Op {
    /// Leaves the output values it kept to the kernels' pool of output buffers, when it was
    /// the last to hold them (as a [`Tensor`] does).
    fn drop(&mut self) {
        if let Op::LinearRelu(.., out)
        | Op::Relu(_, out)
        | Op::Tanh(_, out)
        | Op::Exp(_, out)
        | Op::LogSoftmax(_, out) = self
            && let Some(values) = Rc::get_mut(out)
        {
            kernels::recycle(std::mem::take(values));
        }
    }
}

/// One recorded operation. Ids grow with creation, so every node's inputs have smaller ids
/// than the node itself, which makes descending id order a topological order.
pub(super) struct Node {
    id: u64,
    op: Op,
}

impl Node {
    pub(super) fn new(op: Op) -> Rc<Node> {
        let id = NEXT_ID.with(|n| {
            let id = n.get();
            n.set(id + 1);
            id
        });
        Rc::new(Node { id, op })
    }

    pub(super) fn id(&self) -> u64 {
        self.id
    }

    fn inputs(&self) -> Vec<&Tensor> {
        match &self.op {
            Op::Leaf => vec![],
            Op::MatmulT(a, b)
            | Op::AddRow(a, b)
            | Op::Add(a, b)
            | Op::Sub(a, b)
            | Op::Mul(a, b) => {
                vec![a, b]
            }
            Op::Relu(a, _)
            | Op::Tanh(a, _)
            | Op::Exp(a, _)
            | Op::LogSoftmax(a, _)
            | Op::Affine(a, _)
            | Op::Mean(a) => vec![a],
            Op::ConcatCols(parts) => parts.iter().collect(),
            Op::Linear(x, w, b) | Op::LinearRelu(x, w, b, _) => vec![x, w, b],
        }
    }
}

/// Gradients of the `[1, 1]` tensor `loss` for every leaf it depends on, by leaf node id.
pub(super) fn backward(loss: &Tensor) -> HashMap<u64, Vec<f32>> {
    let mut leaves = HashMap::new();
    let Some(root) = &loss.node else {
        return leaves;
    };
    let mut order = Vec::new();
    let mut seen = HashSet::new();
    let mut stack = vec![root.clone()];
    while let Some(node) = stack.pop() {
        if !seen.insert(node.id) {
            continue;
        }
        stack.extend(node.inputs().into_iter().filter_map(|t| t.node.clone()));
        order.push(node);
    }
    order.sort_unstable_by_key(|n| std::cmp::Reverse(n.id));

    let mut grads: HashMap<u64, Vec<f32>> = HashMap::new();
    grads.insert(root.id, vec![1.0]);
    for node in order {
        let Some(g) = grads.remove(&node.id) else {
            continue;
        };
        if let Op::Leaf = node.op {
            leaves.insert(node.id, g);
            continue;
        }
        propagate(&node.op, g, &mut grads);
    }
    leaves
}

/// Adds `g` into the gradient of `t`, when `t` is tracked (else leaves `g` to the pool).
fn accumulate(grads: &mut HashMap<u64, Vec<f32>>, t: &Tensor, g: Vec<f32>) {
    let Some(node) = &t.node else {
        kernels::recycle(g);
        return;
    };
    match grads.get_mut(&node.id) {
        Some(acc) => {
            kernels::add_in_place(acc, &g);
            kernels::recycle(g);
        }
        None => {
            grads.insert(node.id, g);
        }
    }
}

/// For `out = x·wᵀ`: `dx = g·w`, `dw = gᵀ·x`.
fn matmul_t_backward(x: &Tensor, w: &Tensor, g: &[f32], grads: &mut HashMap<u64, Vec<f32>>) {
    if x.tracked() {
        let dx = kernels::matmul(g, x.rows, w.rows, &w.data, w.cols);
        accumulate(grads, x, dx);
    }
    if w.tracked() {
        let dw = kernels::matmul_tn(g, x.rows, w.rows, &x.data, x.cols);
        accumulate(grads, w, dw);
    }
}

/// For a row `b` broadcast over the rows of the output: the column sums of `g`.
fn bias_backward(b: &Tensor, g: &[f32], grads: &mut HashMap<u64, Vec<f32>>) {
    if b.tracked() {
        accumulate(grads, b, kernels::column_sums(g, b.cols));
    }
}

/// The vector-Jacobian products of one operation for its output's gradient `g`, which it
/// reuses in place where it can (an elementwise operation's input gradient is its output's,
/// transformed).
fn propagate(op: &Op, mut g: Vec<f32>, grads: &mut HashMap<u64, Vec<f32>>) {
    match op {
        Op::Leaf => {}
        Op::MatmulT(x, w) => matmul_t_backward(x, w, &g, grads),
        Op::Linear(x, w, b) => {
            matmul_t_backward(x, w, &g, grads);
            bias_backward(b, &g, grads);
        }
        Op::LinearRelu(x, w, b, out) => {
            if b.tracked() {
                let db = kernels::relu_backward_column_sums(&mut g, out, b.cols);
                accumulate(grads, b, db);
            } else {
                kernels::relu_backward_in_place(&mut g, out);
            }
            matmul_t_backward(x, w, &g, grads);
        }
        Op::AddRow(x, b) => {
            bias_backward(b, &g, grads);
            return accumulate(grads, x, g);
        }
        Op::Relu(x, out) => {
            kernels::relu_backward_in_place(&mut g, out);
            return accumulate(grads, x, g);
        }
        Op::Tanh(x, out) => {
            g.iter_mut()
                .zip(out.iter())
                .for_each(|(g, &y)| *g *= 1.0 - y * y);
            return accumulate(grads, x, g);
        }
        Op::Exp(x, out) => {
            g.iter_mut().zip(out.iter()).for_each(|(g, &y)| *g *= y);
            return accumulate(grads, x, g);
        }
        Op::LogSoftmax(x, out) => {
            accumulate(grads, x, kernels::log_softmax_backward(&g, out, x.cols));
        }
        Op::ConcatCols(parts) => {
            let total: usize = parts.iter().map(|p| p.cols).sum();
            let mut offset = 0;
            for p in parts {
                if p.tracked() {
                    let mut dp = Vec::with_capacity(p.rows * p.cols);
                    for r in 0..p.rows {
                        dp.extend_from_slice(&g[r * total + offset..r * total + offset + p.cols]);
                    }
                    accumulate(grads, p, dp);
                }
                offset += p.cols;
            }
        }
        Op::Add(a, b) => {
            accumulate(grads, a, g.clone());
            return accumulate(grads, b, g);
        }
        Op::Sub(a, b) => {
            accumulate(grads, a, g.clone());
            g.iter_mut().for_each(|v| *v = -*v);
            return accumulate(grads, b, g);
        }
        Op::Mul(a, b) => {
            if a.tracked() {
                let da = g.iter().zip(b.data.iter()).map(|(g, y)| g * y).collect();
                accumulate(grads, a, da);
            }
            if b.tracked() {
                g.iter_mut().zip(a.data.iter()).for_each(|(g, x)| *g *= x);
                return accumulate(grads, b, g);
            }
        }
        Op::Affine(a, scale) => {
            g.iter_mut().for_each(|v| *v *= scale);
            return accumulate(grads, a, g);
        }
        Op::Mean(a) => {
            let n = a.data.len() as f32;
            accumulate(grads, a, vec![g[0] / n; a.data.len()]);
        }
    }
    kernels::recycle(g);
}
