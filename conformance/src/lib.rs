//! hgb-conformance: the conformance checks every [`Backend`] must pass, written once and run
//! by each backend's tests (`conformance_*` test names) with one line,
//! [`conformance_tests!`]. Each check panics with a message naming the backend, the operation
//! and the numbers when the backend is wrong.
//!
//! A test-support crate, apart from `hgb-core` so that what embeds the core does not link it:
//! a backend takes it as a dev-dependency. It also holds the fixed inputs the checks share
//! with the benchmarks ([`synthetic_replay`], [`probe_states`], [`ddpg_run`]).
//!
//! The checks hold a backend to the core's native backend
//! ([`hgb_core::native::NativeBackend`]): the same values, gradients and optimiser steps
//! within the tolerances each check documents, bit-identical initial weights, and DDPG losses
//! and actions that stay within [`DRIFT_BOUND_200`], [`ACTION_MEAN_BOUND_200`] and
//! [`ACTION_MAX_BOUND_200`] of native's over 200 updates.

#![warn(missing_docs)]
use hgb_core::native::NativeBackend;
use hgb_core::tensor::{AdamStep, Backend, BackendError, BackendResult};

/// Uploads a `[rows, cols]` tensor, panicking on failure (test helper).
pub fn t<B: Backend>(b: &B, data: &[f32], rows: usize, cols: usize) -> B::Tensor {
    b.from_slice(data, rows, cols)
        .unwrap_or_else(|e| panic!("{}: from_slice: {e}", b.name()))
}

/// Downloads a tensor, panicking on failure (test helper).
pub fn v<B: Backend>(b: &B, x: &B::Tensor) -> Vec<f32> {
    b.to_vec(x)
        .unwrap_or_else(|e| panic!("{}: to_vec: {e}", b.name()))
}

/// Asserts two slices agree elementwise within `tol` (absolute, plus `tol` relative).
pub fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f32) {
    assert_eq!(
        got.len(),
        want.len(),
        "{what}: length {} vs {}",
        got.len(),
        want.len()
    );
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * (1.0 + w.abs()),
            "{what}[{i}]: got {g}, want {w} (tol {tol})\n got  {got:?}\n want {want:?}"
        );
    }
}

/// Asserts `r` is the shape error of operation `op` (test helper).
#[track_caller]
pub fn assert_shape_err<T: std::fmt::Debug>(r: BackendResult<T>, op: &str) {
    match r {
        Err(BackendError::Shape { op: o, .. }) => assert_eq!(o, op),
        other => panic!("expected a shape error from {op}, got {other:?}"),
    }
}

/// Every primitive operation against hand-computed values, and shape errors refused.
pub fn check_ops<B: Backend>(b: &B) {
    let name = b.name();
    let a = t(b, &[1.0, -2.0, 3.0, -4.0, 5.0, -6.0], 2, 3);
    let c = t(b, &[0.5, 1.0, 1.5, 2.0, 2.5, 3.0], 2, 3);
    assert_eq!(b.shape(&a), (2, 3), "{name}: shape");
    assert_close(
        &format!("{name} to_vec"),
        &v(b, &a),
        &[1.0, -2.0, 3.0, -4.0, 5.0, -6.0],
        0.0,
    );

    let w = t(
        b,
        &[1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 2.0, -1.0, 0.5, -1.0, 1.0, 1.0],
        4,
        3,
    );
    let mm = b.matmul_t(&a, &w).expect("matmul_t");
    assert_eq!(b.shape(&mm), (2, 4), "{name}: matmul_t shape");
    assert_close(
        &format!("{name} matmul_t"),
        &v(b, &mm),
        &[4.0, -2.0, 5.5, 0.0, -10.0, 5.0, -16.0, 3.0],
        1e-6,
    );
    let row = t(b, &[10.0, 20.0, 30.0], 1, 3);
    assert_close(
        &format!("{name} add_row"),
        &v(b, &b.add_row(&a, &row).expect("add_row")),
        &[11.0, 18.0, 33.0, 6.0, 25.0, 24.0],
        1e-6,
    );
    let bias = t(b, &[1.0, 2.0, 3.0, 4.0], 1, 4);
    assert_close(
        &format!("{name} linear"),
        &v(b, &b.linear(&a, &w, &bias).expect("linear")),
        &[5.0, 0.0, 8.5, 4.0, -9.0, 7.0, -13.0, 7.0],
        1e-6,
    );
    assert_close(
        &format!("{name} relu"),
        &v(b, &b.relu(&a).expect("relu")),
        &[1.0, 0.0, 3.0, 0.0, 5.0, 0.0],
        0.0,
    );
    let th: Vec<f32> = [1.0f32, -2.0, 3.0, -4.0, 5.0, -6.0]
        .iter()
        .map(|x| x.tanh())
        .collect();
    assert_close(
        &format!("{name} tanh"),
        &v(b, &b.tanh(&a).expect("tanh")),
        &th,
        1e-6,
    );
    let narrow = t(b, &[7.0, 8.0], 2, 1);
    let cat = b.concat_cols(&[&a, &narrow, &c]).expect("concat_cols");
    assert_eq!(b.shape(&cat), (2, 7), "{name}: concat_cols shape");
    assert_close(
        &format!("{name} concat_cols"),
        &v(b, &cat),
        &[
            1.0, -2.0, 3.0, 7.0, 0.5, 1.0, 1.5, -4.0, 5.0, -6.0, 8.0, 2.0, 2.5, 3.0,
        ],
        0.0,
    );
    let ops: [(&str, B::Tensor, [f32; 6]); 5] = [
        (
            "add",
            b.add(&a, &c).expect("add"),
            [1.5, -1.0, 4.5, -2.0, 7.5, -3.0],
        ),
        (
            "sub",
            b.sub(&a, &c).expect("sub"),
            [0.5, -3.0, 1.5, -6.0, 2.5, -9.0],
        ),
        (
            "mul",
            b.mul(&a, &c).expect("mul"),
            [0.5, -2.0, 4.5, -8.0, 12.5, -18.0],
        ),
        (
            "affine",
            b.affine(&a, 2.0, 0.5).expect("affine"),
            [2.5, -3.5, 6.5, -7.5, 10.5, -11.5],
        ),
        (
            "div",
            b.div(&a, &c).expect("div"),
            [2.0, -2.0, 2.0, -2.0, 2.0, -2.0],
        ),
    ];
    for (op, got, want) in ops {
        assert_close(&format!("{name} {op}"), &v(b, &got), &want, 1e-6);
    }
    let sq = b.sqrt(&c).expect("sqrt");
    let want: Vec<f32> = [0.5f32, 1.0, 1.5, 2.0, 2.5, 3.0]
        .iter()
        .map(|x| x.sqrt())
        .collect();
    assert_close(&format!("{name} sqrt"), &v(b, &sq), &want, 1e-6);
    let mean = b.mean(&a).expect("mean");
    assert_eq!(b.shape(&mean), (1, 1), "{name}: mean shape");
    assert_close(&format!("{name} mean"), &v(b, &mean), &[-0.5], 1e-6);
    assert_close(
        &format!("{name} zeros"),
        &v(b, &b.zeros(2, 2).expect("zeros")),
        &[0.0; 4],
        0.0,
    );

    assert!(
        b.matmul_t(&a, &narrow).is_err(),
        "{name}: matmul_t accepted [2,3]x[2,1]ᵀ"
    );
    assert!(
        b.add(&a, &narrow).is_err(),
        "{name}: add accepted [2,3]+[2,1]"
    );
    assert!(
        b.add_row(&a, &bias).is_err(),
        "{name}: add_row accepted a [1,4] bias on [2,3]"
    );
    assert!(
        b.from_slice(&[1.0, 2.0, 3.0], 2, 2).is_err(),
        "{name}: from_slice accepted 3 values for [2,2]"
    );
}

/// `exp` and `log_softmax` against hand-computed values: log-softmax per row, shapes kept, a
/// single column all zeros, and rows of values near +-1000 (where `exp` without the shift by
/// the row's maximum overflows or underflows) still exact.
pub fn check_exp_and_log_softmax<B: Backend>(b: &B) {
    let name = b.name();
    let x = t(b, &[0.0, 1.0, -1.0, 2.5, -20.0, 10.0], 2, 3);
    let e = b.exp(&x).expect("exp");
    assert_eq!(b.shape(&e), (2, 3), "{name}: exp shape");
    assert_close(
        &format!("{name} exp"),
        &v(b, &e),
        &[
            1.0,
            std::f32::consts::E,
            0.367_879_44,
            12.182_494,
            2.061_153_6e-9,
            22_026.465,
        ],
        1e-6,
    );

    let x = t(b, &[1.0, 2.0, 3.0, 0.0, 0.0, 0.0], 2, 3);
    let ls = b.log_softmax(&x).expect("log_softmax");
    assert_eq!(b.shape(&ls), (2, 3), "{name}: log_softmax shape");
    let ln3 = -1.098_612_3;
    assert_close(
        &format!("{name} log_softmax"),
        &v(b, &ls),
        &[-2.407_606, -1.407_606, -0.407_606, ln3, ln3, ln3],
        1e-6,
    );
    let column = t(b, &[5.0, -3.0, 0.25], 3, 1);
    assert_close(
        &format!("{name} log_softmax of one column"),
        &v(b, &b.log_softmax(&column).expect("log_softmax")),
        &[0.0; 3],
        0.0,
    );
    let large = t(b, &[1000.0, 1001.0, -1001.0, -1000.0], 2, 2);
    let got = v(b, &b.log_softmax(&large).expect("log_softmax"));
    assert!(
        got.iter().all(|x| x.is_finite()),
        "{name}: log_softmax of large values is not finite: {got:?}"
    );
    assert_close(
        &format!("{name} log_softmax of large values"),
        &got,
        &[-1.313_261_7, -0.313_261_7, -1.313_261_7, -0.313_261_7],
        1e-6,
    );
}

/// `log_softmax` refuses an empty tensor (no rows, or no columns) with a shape error.
pub fn check_log_softmax_refuses_empty<B: Backend>(b: &B) {
    for (rows, cols) in [(0, 3), (2, 0)] {
        let empty = b.zeros(rows, cols).expect("zeros");
        assert_shape_err(b.log_softmax(&empty), "log_softmax");
    }
}

/// Central finite differences (step `1e-5`, in `f64`) of `f` at `at`, one per value.
fn finite_differences(f: impl Fn(&[f64]) -> f64, at: &[f64]) -> Vec<f32> {
    let h = 1e-5;
    (0..at.len())
        .map(|j| {
            let (mut up, mut down) = (at.to_vec(), at.to_vec());
            up[j] += h;
            down[j] -= h;
            ((f(&up) - f(&down)) / (2.0 * h)) as f32
        })
        .collect()
}

/// Row-wise log-softmax of `z` with `cols` columns, in `f64` (the reference).
fn log_softmax_f64(z: &[f64], cols: usize) -> Vec<f64> {
    z.chunks_exact(cols)
        .flat_map(|row| {
            let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let log_sum = row.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
            row.iter().map(move |v| v - max - log_sum)
        })
        .collect()
}

/// `x · wᵀ` for `x: [n, k]`, `w: [m, k]`, in `f64`.
fn matmul_t_f64(x: &[f64], w: &[f64], k: usize) -> Vec<f64> {
    x.chunks_exact(k)
        .flat_map(|row| {
            w.chunks_exact(k)
                .map(move |col| row.iter().zip(col).map(|(a, b)| a * b).sum())
        })
        .collect()
}

/// The mean of `a * c`, in `f64`.
fn mean_mul_f64(a: &[f64], c: &[f32]) -> f64 {
    a.iter().zip(c).map(|(a, &c)| a * f64::from(c)).sum::<f64>() / a.len() as f64
}

/// `x` in `f64` (exactly).
fn widen(x: &[f32]) -> Vec<f64> {
    x.iter().map(|&x| f64::from(x)).collect()
}

/// Gradients through `exp` and `log_softmax` against central finite differences of the same
/// functions computed here in `f64`, and the losses against those functions' values:
///
/// - a cross-entropy `mean(target * log_softmax(x · wᵀ))` for both `x` and `w` (one row of
///   logits near 170, whose `exp` overflows `f32` without the shift by the row's maximum);
/// - `mean(exp(x) * c)`;
/// - a softmax `mean(exp(log_softmax(z)) * c)`, one row of `z` near 1000.
pub fn check_exp_and_log_softmax_gradients<B: Backend>(b: &B) {
    let name = b.name();
    let leaf = |data: &[f32], rows, cols| b.require_grad(&t(b, data, rows, cols)).expect("leaf");
    let mean = |x: B::Tensor| b.mean(&x).expect("mean");
    let tol = 1e-4;

    // The cross-entropy of a distributional critic: [4, 2] inputs, [3, 2] weights, 3 bins.
    let xd = [0.9f32, -0.4, 0.3, 0.8, -0.7, 0.6, 150.0, -100.0];
    let wd = [0.8f32, -0.5, 0.3, 0.9, -0.6, -0.7];
    let target = [
        0.7f32,
        0.2,
        0.1,
        0.0,
        0.0,
        1.0,
        1.0 / 3.0,
        1.0 / 3.0,
        1.0 / 3.0,
        0.1,
        0.3,
        0.6,
    ];
    let (x, w) = (leaf(&xd, 4, 2), leaf(&wd, 3, 2));
    let logits = b.matmul_t(&x, &w).expect("matmul_t");
    let ls = b.log_softmax(&logits).expect("log_softmax");
    let loss = mean(b.mul(&t(b, &target, 4, 3), &ls).expect("mul"));
    let ce =
        |x: &[f64], w: &[f64]| mean_mul_f64(&log_softmax_f64(&matmul_t_f64(x, w, 2), 3), &target);
    let (x64, w64) = (widen(&xd), widen(&wd));
    assert_close(
        &format!("{name} cross-entropy loss"),
        &v(b, &loss),
        &[ce(&x64, &w64) as f32],
        tol,
    );
    let g = b.grads(&loss, &[&x, &w]).expect("grads");
    assert_close(
        &format!("{name} cross-entropy gradient of x vs finite differences"),
        &v(b, &g[0]),
        &finite_differences(|x| ce(x, &w64), &x64),
        tol,
    );
    assert_close(
        &format!("{name} cross-entropy gradient of w vs finite differences"),
        &v(b, &g[1]),
        &finite_differences(|w| ce(&x64, w), &w64),
        tol,
    );

    // exp: the gradient is c * exp(x) / n.
    let xd = [0.5f32, -1.0, 2.0, 0.0, -3.0, 1.5];
    let c = [1.0f32, -2.0, 0.5, 3.0, 1.0, -1.0];
    let x = leaf(&xd, 2, 3);
    let loss = mean(
        b.mul(&b.exp(&x).expect("exp"), &t(b, &c, 2, 3))
            .expect("mul"),
    );
    let f = |x: &[f64]| mean_mul_f64(&x.iter().map(|x| x.exp()).collect::<Vec<_>>(), &c);
    let x64 = widen(&xd);
    assert_close(
        &format!("{name} exp loss"),
        &v(b, &loss),
        &[f(&x64) as f32],
        tol,
    );
    let g = b.grads(&loss, &[&x]).expect("grads");
    assert_close(
        &format!("{name} exp gradient vs finite differences"),
        &v(b, &g[0]),
        &finite_differences(f, &x64),
        tol,
    );

    // The softmax as exp(log_softmax): both backward passes in a chain.
    let zd = [0.2f32, -0.5, 1.1, 1000.0, 1001.0, 999.5];
    let z = leaf(&zd, 2, 3);
    let softmax = b
        .exp(&b.log_softmax(&z).expect("log_softmax"))
        .expect("exp");
    let loss = mean(b.mul(&softmax, &t(b, &c, 2, 3)).expect("mul"));
    let f = |z: &[f64]| {
        let s: Vec<f64> = log_softmax_f64(z, 3).iter().map(|l| l.exp()).collect();
        mean_mul_f64(&s, &c)
    };
    let z64 = widen(&zd);
    assert_close(
        &format!("{name} softmax loss"),
        &v(b, &loss),
        &[f(&z64) as f32],
        tol,
    );
    let g = v(b, &b.grads(&loss, &[&z]).expect("grads")[0]);
    let fd = finite_differences(f, &z64);
    assert_close(
        &format!("{name} softmax gradient vs finite differences"),
        &g,
        &fd,
        tol,
    );
    assert!(
        fd.iter().all(|g| g.abs() > 1e-3),
        "{name}: the softmax test has a vanishing gradient: {fd:?}"
    );
}

/// The parameters and the fixed inputs of the function [`check_gradients`] differentiates.
struct GradProblem<B: Backend> {
    x: B::Tensor,
    params: Vec<B::Tensor>,
}

/// A small scalar function that uses every differentiable operation:
/// `mean((tanh(linear(concat(relu(linear(x, w1, b1)), x), w2, b2)) * c - (0.5 o + 0.1) + c)^2)
/// + mean(linear_relu(x, w1, b1))`, the last term left out when the hidden layer is cut.
fn composite<B: Backend>(b: &B, x: &B::Tensor, p: &[B::Tensor], cut_hidden: bool) -> B::Tensor {
    let pre = b.linear(x, &p[0], &p[1]).expect("linear");
    let mut h = b.relu(&pre).expect("relu");
    if cut_hidden {
        h = b.detach(&h);
    }
    let z = b.concat_cols(&[&h, x]).expect("concat_cols");
    let o = b
        .tanh(&b.linear(&z, &p[2], &p[3]).expect("linear"))
        .expect("tanh");
    let e = b
        .sub(
            &b.mul(&o, &p[4]).expect("mul"),
            &b.affine(&o, 0.5, 0.1).expect("affine"),
        )
        .expect("sub");
    let u = b.add(&e, &p[4]).expect("add");
    let loss = b.mean(&b.mul(&u, &u).expect("mul")).expect("mean");
    if cut_hidden {
        return loss;
    }
    let fused = b.linear_relu(x, &p[0], &p[1]).expect("linear_relu");
    b.add(&loss, &b.mean(&fused).expect("mean")).expect("add")
}

fn grad_problem<B: Backend>(b: &B) -> GradProblem<B> {
    let x = t(b, &[0.9, -0.4, 0.3, 0.8, -0.7, 0.6], 3, 2);
    let shapes: [(usize, usize, Vec<f32>); 5] = [
        (4, 2, vec![0.8, -0.5, 0.3, 0.9, -0.6, -0.7, 0.5, 0.4]),
        (1, 4, vec![0.3, 0.3, -0.1, 0.25]),
        (
            2,
            6,
            vec![
                0.4, -0.3, 0.2, 0.5, -0.6, 0.1, -0.2, 0.6, 0.3, -0.4, 0.2, 0.7,
            ],
        ),
        (1, 2, vec![0.05, -0.1]),
        (3, 2, vec![1.2, -0.8, 0.6, 1.5, -1.1, 0.9]),
    ];
    let params = shapes
        .into_iter()
        .map(|(r, c, d)| b.require_grad(&t(b, &d, r, c)).expect("require_grad"))
        .collect();
    GradProblem { x, params }
}

/// Gradients of a function using every differentiable operation against central finite
/// differences; a leaf the loss does not use gets zeros; `detach` stops gradients.
pub fn check_gradients<B: Backend>(b: &B) {
    let name = b.name();
    let GradProblem { x, params } = grad_problem(b);
    // The test is only meaningful away from the ReLU kink: the pre-activations are
    // designed to stay at least 0.05 from zero, and the step below moves them by < 0.01.
    let pre = v(b, &b.linear(&x, &params[0], &params[1]).expect("linear"));
    assert!(
        pre.iter().all(|p| p.abs() > 0.05),
        "{name}: test inputs too close to the ReLU kink: {pre:?}"
    );

    let unused = b
        .require_grad(&t(b, &[1.0, 2.0], 1, 2))
        .expect("require_grad");
    let loss = composite(b, &x, &params, false);
    let mut wrt: Vec<&B::Tensor> = params.iter().collect();
    wrt.push(&unused);
    let grads = b.grads(&loss, &wrt).expect("grads");
    assert_eq!(grads.len(), 6, "{name}: one gradient per leaf");
    assert_close(
        &format!("{name} gradient of an unused leaf"),
        &v(b, &grads[5]),
        &[0.0, 0.0],
        0.0,
    );

    let h = 1e-2f32;
    for (i, (p, g)) in params.iter().zip(&grads).enumerate() {
        let (rows, cols) = b.shape(p);
        assert_eq!(b.shape(g), (rows, cols), "{name}: gradient {i} shape");
        let base = v(b, p);
        let mut fd = Vec::with_capacity(base.len());
        for j in 0..base.len() {
            let eval = |delta: f32| {
                let mut moved = base.clone();
                moved[j] += delta;
                let mut ps: Vec<B::Tensor> = params.iter().map(|p| b.detach(p)).collect();
                ps[i] = t(b, &moved, rows, cols);
                v(b, &composite(b, &x, &ps, false))[0]
            };
            fd.push((eval(h) - eval(-h)) / (2.0 * h));
        }
        assert_close(
            &format!("{name} gradient of parameter {i} vs finite differences"),
            &v(b, g),
            &fd,
            2e-3,
        );
        assert!(
            v(b, g).iter().any(|g| g.abs() > 1e-3),
            "{name}: gradient {i} is all zero"
        );
    }

    let cut = composite(b, &x, &params, true);
    let cut_grads = b.grads(&cut, &[&params[0], &params[2]]).expect("grads");
    assert!(
        v(b, &cut_grads[0]).iter().all(|&g| g == 0.0),
        "{name}: detach let a gradient through"
    );
    assert_close(
        &format!("{name} gradient past a detach"),
        &v(b, &cut_grads[1]),
        &v(b, &grads[2]),
        1e-5,
    );
}

/// Gradients worked out by hand where autodiff engines differ: ReLU's gradient at exactly
/// zero is 0 (PyTorch's convention), the bias of `add_row` sums its column's gradients, and
/// `require_grad` makes a fresh leaf, also from a leaf or from an intermediate result, through
/// which no gradient flows back.
pub fn check_leaves<B: Backend>(b: &B) {
    let name = b.name();
    let leaf = |data: &[f32], rows, cols| b.require_grad(&t(b, data, rows, cols)).expect("leaf");
    let mean = |x: B::Tensor| b.mean(&x).expect("mean");

    let x = leaf(&[0., 1., -1., 2.], 1, 4);
    let g = b
        .grads(&mean(b.relu(&x).expect("relu")), &[&x])
        .expect("grads");
    assert_eq!(v(b, &g[0]), [0., 0.25, 0., 0.25], "{name}: relu's gradient");

    // loss = mean((x + bias) * c): d/dx = c / 6, d/dbias_j = sum_i c_ij / 6.
    let x = leaf(&[1., 2., 3., 4., 5., 6.], 2, 3);
    let bias = leaf(&[0.5, -1., 2.], 1, 3);
    let c = t(b, &[1., 2., 3., -4., 6., 12.], 2, 3);
    let shifted = b.add_row(&x, &bias).expect("add_row");
    let loss = mean(b.mul(&shifted, &c).expect("mul"));
    let g = b.grads(&loss, &[&x, &bias]).expect("grads");
    let want_x = [1. / 6., 2. / 6., 0.5, -4. / 6., 1., 2.];
    assert_close(
        &format!("{name} add_row's x gradient"),
        &v(b, &g[0]),
        &want_x,
        1e-6,
    );
    assert_eq!(
        b.shape(&g[1]),
        (1, 3),
        "{name}: add_row's bias gradient shape"
    );
    let want_bias = [-0.5, 8. / 6., 2.5];
    assert_close(
        &format!("{name} add_row's bias gradient"),
        &v(b, &g[1]),
        &want_bias,
        1e-6,
    );

    let w = leaf(&[1., 2.], 1, 2);
    let w2 = b.require_grad(&w).expect("require_grad");
    assert_eq!(
        v(b, &w2),
        [1., 2.],
        "{name}: a leaf made from a leaf keeps its values"
    );
    let loss = mean(b.affine(&w, 3., 0.).expect("affine"));
    let g = b.grads(&loss, &[&w, &w2]).expect("grads");
    assert_eq!(v(b, &g[0]), [1.5, 1.5], "{name}: gradient of the used leaf");
    assert_eq!(
        v(b, &g[1]),
        [0., 0.],
        "{name}: a leaf made from a leaf is a new one"
    );
    let mid = b.affine(&w, 2., 0.).expect("affine");
    let from_mid = b.require_grad(&mid).expect("require_grad");
    let loss = mean(b.mul(&from_mid, &w).expect("mul"));
    let g = b.grads(&loss, &[&w, &from_mid]).expect("grads");
    // d/dw = from_mid / 2 only: nothing flows back through `mid`.
    assert_eq!(
        v(b, &g[0]),
        [1., 2.],
        "{name}: a gradient went back through a new leaf"
    );
    assert_eq!(
        v(b, &g[1]),
        [0.5, 1.],
        "{name}: gradient of a leaf made from a result"
    );
}

/// One AdamW step and one soft update against the formula computed here in `f64`.
pub fn check_optimiser<B: Backend>(b: &B) {
    let name = b.name();
    let p0 = [0.5f32, -1.0, 2.0, 0.0];
    let g0 = [0.1f32, -0.2, 0.0, 3.0];
    let m0 = [0.01f32, 0.0, -0.02, 0.1];
    let v0 = [0.001f32, 0.002, 0.0, 0.5];
    let s = AdamStep {
        lr: 1e-2,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.01,
        bias_correction1: 1.0 - 0.9f32.powi(3),
        bias_correction2: 1.0 - 0.999f32.powi(3),
    };
    let mut p = b.require_grad(&t(b, &p0, 2, 2)).expect("require_grad");
    let mut m = t(b, &m0, 2, 2);
    let mut vv = t(b, &v0, 2, 2);
    b.adamw_step(&mut p, &t(b, &g0, 2, 2), &mut m, &mut vv, &s)
        .expect("adamw_step");
    let (mut want_p, mut want_m, mut want_v) = (vec![], vec![], vec![]);
    for i in 0..4 {
        let (pp, g, mm, v2) = (p0[i] as f64, g0[i] as f64, m0[i] as f64, v0[i] as f64);
        let m1 = 0.9 * mm + 0.1 * g;
        let v1 = 0.999 * v2 + 0.001 * g * g;
        let bc1 = 1.0 - 0.9f64.powi(3);
        let bc2 = 1.0 - 0.999f64.powi(3);
        let p1 = pp * (1.0 - 1e-2 * 0.01) - 1e-2 / bc1 * m1 / (v1.sqrt() / bc2.sqrt() + 1e-8);
        want_p.push(p1 as f32);
        want_m.push(m1 as f32);
        want_v.push(v1 as f32);
    }
    assert_close(&format!("{name} adamw param"), &v(b, &p), &want_p, 1e-5);
    assert_close(&format!("{name} adamw m"), &v(b, &m), &want_m, 1e-6);
    assert_close(&format!("{name} adamw v"), &v(b, &vv), &want_v, 1e-6);
    // the stepped parameter is still a leaf
    let loss = b.mean(&b.mul(&p, &p).expect("mul")).expect("mean");
    let g = b.grads(&loss, &[&p]).expect("grads");
    let want: Vec<f32> = want_p.iter().map(|x| x / 2.0).collect();
    assert_close(
        &format!("{name} gradient of a stepped parameter"),
        &v(b, &g[0]),
        &want,
        1e-5,
    );

    let mut target = t(b, &[1.0, 2.0, 3.0, 4.0], 2, 2);
    b.soft_update(&mut target, &t(b, &[5.0, 6.0, 7.0, 8.0], 2, 2), 0.25)
        .expect("soft_update");
    assert_close(
        &format!("{name} soft_update"),
        &v(b, &target),
        &[2.0, 3.0, 4.0, 5.0],
        1e-6,
    );

    // the fused step and soft update: the bits of the two calls, and the same refusals
    let t0 = [0.25f32, -3.0, 1.5, 0.125];
    let (mut p2, mut m2, mut v2) = (
        b.require_grad(&t(b, &p0, 2, 2)).expect("require_grad"),
        t(b, &m0, 2, 2),
        t(b, &v0, 2, 2),
    );
    let mut target2 = t(b, &t0, 2, 2);
    let g = t(b, &g0, 2, 2);
    b.adamw_step_soft_update(&mut p2, &g, &mut m2, &mut v2, &s, &mut target2, 0.3)
        .expect("adamw_step_soft_update");
    let mut target = t(b, &t0, 2, 2);
    b.soft_update(&mut target, &p, 0.3).expect("soft_update");
    for (what, fused, apart) in [
        ("param", &p2, &p),
        ("m", &m2, &m),
        ("v", &v2, &vv),
        ("target", &target2, &target),
    ] {
        let (fused, apart) = (v(b, fused), v(b, apart));
        assert!(
            fused
                .iter()
                .zip(&apart)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name} adamw_step_soft_update {what}: {fused:?}, apart {apart:?}"
        );
    }
    let g = b.grads(&b.mean(&p2).expect("mean"), &[&p2]).expect("grads");
    assert_eq!(
        v(b, &g[0]),
        [0.25; 4],
        "{name}: the fused step keeps a leaf"
    );
    let mut wide = t(b, &[0.0; 6], 2, 3);
    assert_shape_err(
        b.adamw_step_soft_update(
            &mut p2,
            &t(b, &g0, 2, 2),
            &mut m2,
            &mut v2,
            &s,
            &mut wide,
            0.3,
        ),
        "adamw_step_soft_update",
    );
}

/// A replay buffer of `n` synthetic PointEnv-like transitions (positions in the 10 x 10
/// arena, actions in the unit square, reward 0 and termination within 0.5 of the goal, -1
/// elsewhere), the same for every backend.
pub fn synthetic_replay(n: usize, seed: u64) -> hgb_core::replay::ReplayBuffer {
    use rand::RngExt;
    let mut rng = hgb_core::rng_for(seed, 99);
    let mut buf = hgb_core::replay::ReplayBuffer::new(n);
    for _ in 0..n {
        let mut point = || vec![rng.random::<f32>() * 10.0, rng.random::<f32>() * 10.0];
        let (s, g) = (point(), point());
        let a = vec![
            rng.random::<f32>() * 2.0 - 1.0,
            rng.random::<f32>() * 2.0 - 1.0,
        ];
        let s2: Vec<f32> = s
            .iter()
            .zip(&a)
            .map(|(x, d)| (x + d * 0.7).clamp(0.0, 10.0))
            .collect();
        let done = hgb_core::graph::euclidean(&s2, &g) <= 0.5;
        buf.push(hgb_core::replay::Transition {
            achieved_goal: s.clone(),
            next_achieved_goal: s2.clone(),
            obs: s,
            goal: g,
            action: a,
            reward: if done { 0.0 } else { -1.0 },
            next_obs: s2,
            terminated: done,
        })
        .expect("a transition of the buffer's widths");
    }
    buf
}

/// What a fixed DDPG run leaves behind: the initial parameters by name, every update's
/// losses, and the trained actor (its actions on [`probe_states`], its safetensors bytes).
pub struct DdpgRun {
    /// The actor's and the critic's parameters before the first update, by name
    /// (`actor.fc0.weight`, `critic.fc2.bias`, ...).
    pub initial: std::collections::HashMap<String, Vec<f32>>,
    /// The losses of each update, in order.
    pub losses: Vec<hgb_core::ddpg::Losses>,
    /// The trained actor's actions on [`probe_states`], row-major `[32, 2]`.
    pub actions: Vec<f32>,
    /// The trained actor as safetensors bytes (tensors named `actor.*`).
    pub actor: Vec<u8>,
}

/// A fixed batch of 32 `[obs, goal]` rows in the 10 x 10 arena, to compare actors on.
pub fn probe_states() -> Vec<f32> {
    use rand::RngExt;
    let mut rng = hgb_core::rng_for(7, 98);
    (0..32 * 4).map(|_| rng.random::<f32>() * 10.0).collect()
}

/// `updates` DDPG updates from seed `seed` on the synthetic replay buffer, with the SPEC's
/// default networks.
pub fn ddpg_run<B: Backend>(b: &B, seed: u64, updates: usize) -> DdpgRun {
    use hgb_core::ddpg::{Ddpg, DdpgConfig};
    let mut ddpg = Ddpg::new(
        b.clone(),
        DdpgConfig::default(),
        point_spec(),
        hgb_core::distance::Critics::Scalar { count: 1 },
        &mut hgb_core::rng_for(seed, 0),
    )
    .unwrap_or_else(|e| panic!("{}: Ddpg::new: {e}", b.name()));
    let initial =
        hgb_core::nn::named_values(b, &[("actor", ddpg.actor()), ("critic", ddpg.critic())])
            .unwrap_or_else(|e| panic!("{}: reading weights: {e}", b.name()));
    let replay = synthetic_replay(2_000, seed);
    let mut rng = hgb_core::rng_for(seed, 4);
    let losses = (0..updates)
        .map(|i| {
            let batch = replay
                .sample(64, &mut rng, None)
                .ok()
                .flatten()
                .expect("the buffer holds a batch");
            ddpg.update(&batch)
                .unwrap_or_else(|e| panic!("{}: update {i}: {e}", b.name()))
        })
        .collect();
    let actions = ddpg
        .act_batch(&probe_states())
        .unwrap_or_else(|e| panic!("{}: actions: {e}", b.name()));
    let actor = ddpg
        .actor()
        .to_safetensors(b, "actor")
        .unwrap_or_else(|e| panic!("{}: saving the actor: {e}", b.name()));
    DdpgRun {
        initial,
        losses,
        actions,
        actor,
    }
}

fn point_spec() -> hgb_core::env::EnvSpec {
    hgb_core::env::EnvSpec {
        obs_dim: 2,
        goal_dim: 2,
        action_dim: 2,
        action_bound: 1.0,
        max_episode_steps: 100,
    }
}

fn relative(x: f32, y: f32) -> f32 {
    (x - y).abs() / y.abs().max(1e-6)
}

/// The same seed gives bit-identical initial weights on `b` and on the native backend, and
/// the first 20 updates' critic and actor losses agree within 1e-4 relative.
pub fn check_ddpg_matches_native<B: Backend>(b: &B) {
    let name = b.name();
    let run_b = ddpg_run(b, 42, 20);
    let run_n = ddpg_run(&NativeBackend, 42, 20);
    assert_eq!(run_b.initial.len(), run_n.initial.len());
    for (param, values) in &run_n.initial {
        let got = &run_b.initial[param];
        assert!(
            got.iter()
                .zip(values)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name}: initial `{param}` differs from native"
        );
    }
    for (i, (lb, ln)) in run_b.losses.iter().zip(&run_n.losses).enumerate() {
        for (what, x, y) in [
            ("critic", lb.critic, ln.critic),
            ("actor", lb.actor, ln.actor),
        ] {
            let rel = relative(x, y);
            assert!(
                rel <= 1e-4,
                "{name}: update {i} {what} loss {x} vs native {y} (relative {rel:.2e})"
            );
        }
    }
}

/// `updates` updates of a learner with `critics` (an ensemble, a distributional critic) from
/// seed `seed` on the synthetic replay buffer, and then its learned distance between the
/// first and the second half of each [`probe_states`] row.
fn critics_run<B: Backend>(
    b: &B,
    critics: hgb_core::distance::Critics,
    seed: u64,
    updates: usize,
) -> (Vec<hgb_core::ddpg::Losses>, Vec<f32>) {
    use hgb_core::ddpg::{Ddpg, DdpgConfig};
    let config = DdpgConfig {
        hidden: vec![64, 64],
        ..DdpgConfig::default()
    };
    let mut ddpg = Ddpg::new(
        b.clone(),
        config,
        point_spec(),
        critics,
        &mut hgb_core::rng_for(seed, 0),
    )
    .unwrap_or_else(|e| panic!("{}: Ddpg::new: {e}", b.name()));
    let replay = synthetic_replay(2_000, seed);
    let mut rng = hgb_core::rng_for(seed, 4);
    let losses = (0..updates)
        .map(|i| {
            let batch = replay
                .sample(64, &mut rng, None)
                .ok()
                .flatten()
                .expect("a batch");
            ddpg.update(&batch)
                .unwrap_or_else(|e| panic!("{}: update {i}: {e}", b.name()))
        })
        .collect();
    let probes = probe_states();
    let pairs: Vec<(&[f32], &[f32])> = probes.chunks(4).map(|r| (&r[..2], &r[2..])).collect();
    let d = ddpg
        .distances(&pairs)
        .unwrap_or_else(|e| panic!("{}: distances: {e}", b.name()));
    (losses, d)
}

/// An ensemble of 3 critics and a distributional critic train on every backend as on
/// native: the first 10 updates' losses and then the learned distances within 1e-4
/// relative (the new ops, `exp` and `log_softmax`, in the update and in the distance).
pub fn check_learned_critics_match_native<B: Backend>(b: &B) {
    use hgb_core::distance::Critics;
    let name = b.name();
    for critics in [Critics::Scalar { count: 3 }, Critics::Distributional] {
        let (lb, db) = critics_run(b, critics, 9, 10);
        let (ln, dn) = critics_run(&NativeBackend, critics, 9, 10);
        for (i, (x, y)) in lb.iter().zip(&ln).enumerate() {
            for (what, x, y) in [("critic", x.critic, y.critic), ("actor", x.actor, y.actor)] {
                let rel = relative(x, y);
                assert!(
                    rel <= 1e-4,
                    "{name}, {critics:?}: update {i} {what} loss {x} vs native {y} ({rel:.2e})"
                );
            }
        }
        for (k, (x, y)) in db.iter().zip(&dn).enumerate() {
            let rel = relative(*x, *y);
            assert!(
                rel <= 1e-4 || (x - y).abs() <= 1e-4,
                "{name}, {critics:?}: distance {k}: {x} vs native {y} ({rel:.2e})"
            );
        }
    }
}

/// The bound on the relative difference from the native backend's losses over 200 updates.
///
/// Backends sum matrix products in different orders, so their weights differ by rounding
/// (about 1e-7 relative) from the first update on; Adam divides by the square root of its
/// second moment, which amplifies such differences where a gradient is near zero, and the
/// critic's targets feed its own outputs back, so the difference grows with the updates
/// instead of staying at rounding. Measured on the synthetic buffer (seed 42), the largest
/// relative difference (printed by the test, per window of updates) is at rounding, below
/// 1e-6, for 100 updates, and 1.2e-4 over updates 100-200 for candle; 1e-2 leaves a wide
/// margin for other backends, CPUs and library versions while still failing on a real error
/// (a wrong gradient or optimiser step moves the losses by far more than 1e-2).
pub const DRIFT_BOUND_200: f32 = 1e-2;

/// The bounds on the differences of the actions from the native backend's after 200
/// updates: on average over the 64 components of [`probe_states`], and at most.
///
/// Actions drift more than the losses. Measured for candle: the largest difference stays at
/// rounding (1e-7) for 50 updates, is 3e-5 after 100, then jumps to 1.2e-2 by update 125 and
/// grows to 5.1e-2 at 200. The jump is Adam's: for a weight whose gradient is near zero,
/// AdamW's step is about `lr * sign(g)` whatever `|g|`, so rounding that flips the sign of a
/// near-zero gradient moves the weight a full step the other way, and a first-layer weight
/// multiplies positions up to 10. Such drift is real: the native backend against itself
/// with one matrix-product output in seven moved by one rounding step differs by 0.12 at
/// most after 200 updates. Measured mean / largest differences: candle 4.6e-3 / 5.1e-2,
/// burn-ndarray 9.6e-3 / 0.12, burn-flex 1.1e-2 / 0.10. The bounds are that rounding floor
/// with about a 2x margin (1e-2 on average, the number first asked for, is the floor itself);
/// the 20-update loss check is what catches a wrong gradient.
pub const ACTION_MEAN_BOUND_200: f32 = 2.5e-2;

/// See [`ACTION_MEAN_BOUND_200`].
pub const ACTION_MAX_BOUND_200: f32 = 0.25;

/// Over 200 updates the per-update losses stay within [`DRIFT_BOUND_200`] of native (the
/// drift is printed, per window of updates), and the trained actors' actions on
/// [`probe_states`] agree within [`ACTION_MEAN_BOUND_200`] on average and
/// [`ACTION_MAX_BOUND_200`] at most.
pub fn check_long_run_drift<B: Backend>(b: &B) {
    let name = b.name();
    let run_b = ddpg_run(b, 42, 200);
    let run_n = ddpg_run(&NativeBackend, 42, 200);
    let mut line = format!("{name}: largest relative loss difference from native, by updates:");
    let mut worst = 0.0f32;
    for (lo, hi) in [(0, 20), (20, 50), (50, 100), (100, 200)] {
        let (mut critic, mut actor) = (0.0f32, 0.0f32);
        for (lb, ln) in run_b.losses[lo..hi].iter().zip(&run_n.losses[lo..hi]) {
            critic = critic.max(relative(lb.critic, ln.critic));
            actor = actor.max(relative(lb.actor, ln.actor));
        }
        worst = worst.max(critic).max(actor);
        line += &format!(" [{lo},{hi}) critic {critic:.1e} actor {actor:.1e};");
    }
    let last = (run_b.losses[199], run_n.losses[199]);
    let diffs: Vec<f32> = run_b
        .actions
        .iter()
        .zip(&run_n.actions)
        .map(|(x, y)| (x - y).abs())
        .collect();
    let mean_diff = diffs.iter().sum::<f32>() / diffs.len() as f32;
    let max_diff = diffs.iter().fold(0.0f32, |m, d| m.max(*d));
    line += &format!(
        " after 200: critic {} (native {}), actor {} (native {}); actions differ by {mean_diff:.1e} on average, {max_diff:.1e} at most",
        last.0.critic, last.1.critic, last.0.actor, last.1.actor
    );
    println!("{line}");
    assert!(
        worst <= DRIFT_BOUND_200,
        "{name}: losses drifted {worst:.2e} relative from native within 200 updates (bound {DRIFT_BOUND_200:.0e})"
    );
    assert!(
        mean_diff <= ACTION_MEAN_BOUND_200 && max_diff <= ACTION_MAX_BOUND_200,
        "{name}: actions after 200 updates differ from native by {mean_diff:.2e} on average (bound {ACTION_MEAN_BOUND_200:.1e}), {max_diff:.2e} at most (bound {ACTION_MAX_BOUND_200:.2})\n got  {:?}\n want {:?}",
        run_b.actions,
        run_n.actions
    );
}

/// An actor saved to safetensors by `from` loads in `to` and gives the same actions on
/// [`probe_states`] within 1e-5.
pub fn check_actor_transfer<F: Backend, T: Backend>(from: &F, to: &T) {
    use hgb_core::ddpg::{Ddpg, DdpgConfig};
    let trained = ddpg_run(from, 3, 20);
    let mut ddpg = Ddpg::new(
        to.clone(),
        DdpgConfig::default(),
        point_spec(),
        hgb_core::distance::Critics::Scalar { count: 1 },
        &mut hgb_core::rng_for(11, 0),
    )
    .unwrap_or_else(|e| panic!("{}: Ddpg::new: {e}", to.name()));
    ddpg.actor_mut()
        .load_safetensors(to, &trained.actor, "actor")
        .unwrap_or_else(|e| panic!("{} loading {}'s actor: {e}", to.name(), from.name()));
    let actions = ddpg
        .act_batch(&probe_states())
        .unwrap_or_else(|e| panic!("{}: actions: {e}", to.name()));
    assert_close(
        &format!("{}'s actor run on {}", from.name(), to.name()),
        &actions,
        &trained.actions,
        1e-5,
    );
}

/// [`check_actor_transfer`] from `b` to the native backend and back.
pub fn check_actor_transfer_with_native<B: Backend>(b: &B) {
    check_actor_transfer(b, &NativeBackend);
    check_actor_transfer(&NativeBackend, b);
}

/// `B` with every provided method at its default: what a backend's overrides must equal.
#[derive(Debug, Clone)]
pub struct Defaults<B>(pub B);

impl<B: Backend> Backend for Defaults<B> {
    type Tensor = B::Tensor;
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<B::Tensor> {
        self.0.from_slice(data, rows, cols)
    }
    fn to_vec(&self, t: &B::Tensor) -> BackendResult<Vec<f32>> {
        self.0.to_vec(t)
    }
    fn shape(&self, t: &B::Tensor) -> (usize, usize) {
        self.0.shape(t)
    }
    fn matmul_t(&self, x: &B::Tensor, w: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.matmul_t(x, w)
    }
    fn add_row(&self, x: &B::Tensor, b: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.add_row(x, b)
    }
    fn relu(&self, x: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.relu(x)
    }
    fn tanh(&self, x: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.tanh(x)
    }
    fn exp(&self, x: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.exp(x)
    }
    fn log_softmax(&self, x: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.log_softmax(x)
    }
    fn concat_cols(&self, parts: &[&B::Tensor]) -> BackendResult<B::Tensor> {
        self.0.concat_cols(parts)
    }
    fn add(&self, a: &B::Tensor, b: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.add(a, b)
    }
    fn sub(&self, a: &B::Tensor, b: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.sub(a, b)
    }
    fn mul(&self, a: &B::Tensor, b: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.mul(a, b)
    }
    fn affine(&self, a: &B::Tensor, scale: f32, shift: f32) -> BackendResult<B::Tensor> {
        self.0.affine(a, scale, shift)
    }
    fn mean(&self, a: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.mean(a)
    }
    fn sqrt(&self, a: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.sqrt(a)
    }
    fn div(&self, a: &B::Tensor, b: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.div(a, b)
    }
    fn detach(&self, t: &B::Tensor) -> B::Tensor {
        self.0.detach(t)
    }
    fn require_grad(&self, t: &B::Tensor) -> BackendResult<B::Tensor> {
        self.0.require_grad(t)
    }
    fn grads(&self, loss: &B::Tensor, wrt: &[&B::Tensor]) -> BackendResult<Vec<B::Tensor>> {
        self.0.grads(loss, wrt)
    }
}

/// The backend's `linear`, `linear_relu`, `adamw_step` and `soft_update` (overridden or not)
/// against the provided versions over its own primitives: `linear` and `linear_relu` within
/// rounding, the optimiser steps
/// bit for bit over five steps with moments that go through zero.
pub fn check_overrides_match_defaults<B: Backend>(b: &B) {
    let name = b.name();
    let plain = Defaults(b.clone());
    let (r, c) = (7, 13);
    let values = |seed: u64, scale: f32| -> Vec<f32> {
        use rand::RngExt;
        let mut rng = hgb_core::rng_for(seed, 7);
        (0..r * c)
            .map(|i| {
                if i % 11 == 3 {
                    0.0
                } else {
                    (rng.random::<f32>() * 2.0 - 1.0) * scale
                }
            })
            .collect()
    };
    let x = t(b, &values(1, 1.0)[..5 * c], 5, c);
    let w = t(b, &values(2, 0.5), r, c);
    let bias = t(b, &values(3, 0.5)[..r], 1, r);
    assert_close(
        &format!("{name} linear"),
        &v(b, &b.linear(&x, &w, &bias).expect("linear")),
        &v(b, &plain.linear(&x, &w, &bias).expect("linear")),
        1e-6,
    );
    assert_close(
        &format!("{name} linear_relu"),
        &v(b, &b.linear_relu(&x, &w, &bias).expect("linear_relu")),
        &v(b, &plain.linear_relu(&x, &w, &bias).expect("linear_relu")),
        1e-6,
    );
    let bits = |x: &B::Tensor| -> Vec<u32> { v(b, x).iter().map(|x| x.to_bits()).collect() };
    let mut p_o = b
        .require_grad(&t(b, &values(4, 1.5), r, c))
        .expect("require_grad");
    let mut p_d = p_o.clone();
    let (mut m_o, mut v_o) = (b.zeros(r, c).expect("zeros"), b.zeros(r, c).expect("zeros"));
    let (mut m_d, mut v_d) = (m_o.clone(), v_o.clone());
    let mut tgt_o = t(b, &values(5, 1.0), r, c);
    let mut tgt_d = tgt_o.clone();
    for step in 1..=5 {
        let g = t(b, &values(10 + step as u64, 0.01 * step as f32), r, c);
        let s = AdamStep {
            lr: 3e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.01,
            bias_correction1: 1.0 - 0.9f32.powi(step),
            bias_correction2: 1.0 - 0.999f32.powi(step),
        };
        b.adamw_step(&mut p_o, &g, &mut m_o, &mut v_o, &s)
            .expect("adamw_step");
        plain
            .adamw_step(&mut p_d, &g, &mut m_d, &mut v_d, &s)
            .expect("adamw_step");
        assert_eq!(
            bits(&p_o),
            bits(&p_d),
            "{name}: parameter after AdamW step {step}"
        );
        assert_eq!(
            bits(&m_o),
            bits(&m_d),
            "{name}: first moment after step {step}"
        );
        assert_eq!(
            bits(&v_o),
            bits(&v_d),
            "{name}: second moment after step {step}"
        );
        b.soft_update(&mut tgt_o, &p_o, 0.005).expect("soft_update");
        plain
            .soft_update(&mut tgt_d, &p_d, 0.005)
            .expect("soft_update");
        assert_eq!(
            bits(&tgt_o),
            bits(&tgt_d),
            "{name}: target after step {step}"
        );
    }
}

/// Defines the conformance tests of a backend, one `#[test]` per check, each named
/// `conformance_<check>`; call it inside a module named after the backend, so that the tests
/// read `candle::conformance_ops` and `cargo test conformance` runs exactly them:
///
/// ```text
/// mod candle {
///     hgb_conformance::conformance_tests!(hgb_candle::CandleBackend::cpu());
/// }
/// ```
#[macro_export]
macro_rules! conformance_tests {
    ($backend:expr) => {
        #[test]
        fn conformance_ops() {
            $crate::check_ops(&$backend);
        }

        #[test]
        fn conformance_gradients() {
            $crate::check_gradients(&$backend);
        }

        #[test]
        fn conformance_exp_and_log_softmax() {
            $crate::check_exp_and_log_softmax(&$backend);
        }

        #[test]
        fn conformance_log_softmax_refuses_empty() {
            $crate::check_log_softmax_refuses_empty(&$backend);
        }

        #[test]
        fn conformance_exp_and_log_softmax_gradients() {
            $crate::check_exp_and_log_softmax_gradients(&$backend);
        }

        #[test]
        fn conformance_leaves() {
            $crate::check_leaves(&$backend);
        }

        #[test]
        fn conformance_optimiser() {
            $crate::check_optimiser(&$backend);
        }

        #[test]
        fn conformance_overrides_match_defaults() {
            $crate::check_overrides_match_defaults(&$backend);
        }

        #[test]
        fn conformance_ddpg_losses_match_native() {
            $crate::check_ddpg_matches_native(&$backend);
        }

        #[test]
        fn conformance_learned_critics_match_native() {
            $crate::check_learned_critics_match_native(&$backend);
        }

        #[test]
        fn conformance_drift_over_200_updates() {
            $crate::check_long_run_drift(&$backend);
        }

        #[test]
        fn conformance_actor_safetensors_to_and_from_native() {
            $crate::check_actor_transfer_with_native(&$backend);
        }
    };
}
