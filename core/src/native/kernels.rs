//! Dense kernels of the native backend over row-major slices; matrix products by faer.

use std::cell::RefCell;

use faer::linalg::matmul::matmul as faer_matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `dst (+)= a · b` by faer, single-threaded, leaving the vector registers clean.
///
/// faer's x86 micro-kernels (hand-written assembly) return with the upper halves of the
/// AVX-512 registers dirty, and then every SSE instruction that follows (the loops here that
/// are not multiversioned are compiled for baseline x86-64, and so is libm's `logf`) pays a
/// transition penalty until a `vzeroupper`. Measured on this machine: `distance::steps_from_q` took 439 ns a call
/// right after a product, 14.5 ns alone.
fn product(dst: MatMut<'_, f32>, accum: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>) {
    faer_matmul(dst, accum, a, b, 1.0, Par::Seq);
    clear_upper_registers();
}

#[cfg(target_arch = "x86_64")]
fn clear_upper_registers() {
    #[target_feature(enable = "avx")]
    fn zero_upper() {
        std::arch::x86_64::_mm256_zeroupper();
    }
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { zero_upper() }
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn clear_upper_registers() {}

thread_local! {
    /// Output buffers that dropped tensors left, for [`scratch`].
    static POOL: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

/// How many buffers [`POOL`] keeps (an update makes a few dozen of the sizes it keeps; at
/// batch 1024 they are up to 1 MB each, so a thread keeps at most 64 MB), and the smallest
/// it keeps (below it, a fresh allocation costs little).
const POOL_BUFFERS: usize = 64;
const POOLED_LEN: usize = 1024;

/// A buffer of `len` values for an output that is written in full before it is read: one
/// of that length that a dropped tensor left (its values stale) when there is one, else a
/// fresh one. An update then neither allocates nor zeroes its products' outputs.
fn scratch(len: usize) -> Vec<f32> {
    if len >= POOLED_LEN {
        let pooled = POOL.with_borrow_mut(|pool| {
            let i = pool.iter().position(|v| v.len() == len)?;
            Some(pool.swap_remove(i))
        });
        if let Some(values) = pooled {
            return values;
        }
    }
    vec![0.0; len]
}

/// Keeps the values of a tensor being dropped for [`scratch`], in place of the oldest kept
/// buffer when the pool is full (so that the sizes in use stay).
pub(super) fn recycle(values: Vec<f32>) {
    if values.len() >= POOLED_LEN {
        // during thread teardown the pool may be gone: the buffer is then freed
        let _ = POOL.try_with(|pool| {
            let mut pool = pool.borrow_mut();
            if pool.len() == POOL_BUFFERS {
                pool.remove(0);
            }
            pool.push(values);
        });
    }
}

/// Products with an output side this narrow (the networks' last layers, of 1 or 2 units, and
/// the actor at batch 1) run as plain dot products and axpys: faer's micro-kernels pad such
/// a side to 32 rows.
const NARROW: usize = 8;

/// The dot product of two equal-length slices, with 16 independent partial sums so that it
/// vectorises. (32 partial sums added pairwise at the end measured slower on the whole
/// update, on a Zen 5.)
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 16];
    let (ca, cb) = (a.chunks_exact(16), b.chunks_exact(16));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..16 {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f32>() + tail
}

crate::simd::simd_versions! {
    /// `x · wᵀ` into `out` (every value written) for a narrow `w: [m, k]`.
    fn narrow_matmul_t(out: &mut [f32], x: &[f32], k: usize, w: &[f32], m: usize) {
        for (row, o) in x.chunks_exact(k).zip(out.chunks_exact_mut(m)) {
            for (j, o) in o.iter_mut().enumerate() {
                *o = dot(row, &w[j * k..(j + 1) * k]);
            }
        }
    }
}

/// `x · wᵀ` for `x: [n, k]` and `w: [m, k]`, giving `[n, m]`.
pub(super) fn matmul_t(x: &[f32], n: usize, k: usize, w: &[f32], m: usize) -> Vec<f32> {
    if m <= NARROW || n <= NARROW {
        let mut out = scratch(n * m);
        narrow_matmul_t(&mut out, x, k, w, m);
        return out;
    }
    if k <= NARROW {
        // a first layer, of a few inputs: rows of axpys over `wᵀ`
        let w_t = transpose(w, m, k);
        let out = matmul(x, n, k, &w_t, m);
        recycle(w_t);
        return out;
    }
    let mut out = scratch(n * m);
    product(
        MatMut::from_row_major_slice_mut(&mut out, n, m),
        Accum::Replace,
        MatRef::from_row_major_slice(x, n, k),
        MatRef::from_row_major_slice(w, m, k).transpose(),
    );
    out
}

/// `x · wᵀ + b` for `x: [n, k]`, `w: [m, k]` and the row `b: [1, m]`; with `relu`, then
/// `max(·, 0)`, in the same pass as the bias, while the product is still in cache.
pub(super) fn linear(
    x: &[f32],
    n: usize,
    k: usize,
    w: &[f32],
    m: usize,
    b: &[f32],
    relu: bool,
) -> Vec<f32> {
    let mut out = matmul_t(x, n, k, w, m);
    if relu {
        add_row_relu_in_place(&mut out, b);
    } else {
        add_row_in_place(&mut out, b);
    }
    out
}

/// `g · w` for `g: [n, m]` and `w: [m, k]`, giving `[n, k]`.
pub(super) fn matmul(g: &[f32], n: usize, m: usize, w: &[f32], k: usize) -> Vec<f32> {
    if m <= NARROW {
        // through a last layer, of 1 or 2 units, or a first layer's forward: axpys
        let mut out = scratch(n * k);
        short_matmul(&mut out, g, m, w, k);
        return out;
    }
    if k <= NARROW {
        // into a first layer's input: dot products with the rows of `wᵀ`
        let w_t = transpose(w, m, k);
        let mut out = scratch(n * k);
        narrow_matmul_t(&mut out, g, m, &w_t, k);
        recycle(w_t);
        return out;
    }
    let mut out = scratch(n * k);
    product(
        MatMut::from_row_major_slice_mut(&mut out, n, k),
        Accum::Replace,
        MatRef::from_row_major_slice(g, n, m),
        MatRef::from_row_major_slice(w, m, k),
    );
    out
}

/// `gᵀ · x` for `g: [n, m]` and `x: [n, k]`, giving `[m, k]`.
pub(super) fn matmul_tn(g: &[f32], n: usize, m: usize, x: &[f32], k: usize) -> Vec<f32> {
    if m <= NARROW {
        let mut out = zeroed(m * k);
        narrow_matmul_tn_add(&mut out, g, m, x, k);
        return out;
    }
    if k <= NARROW {
        // a first layer's weight gradient: `(xᵀ · g)ᵀ`, with `x` the narrow side
        let mut out_t = zeroed(k * m);
        narrow_matmul_tn_add(&mut out_t, x, k, g, m);
        let out = transpose(&out_t, k, m);
        recycle(out_t);
        return out;
    }
    let mut out = scratch(m * k);
    product(
        MatMut::from_row_major_slice_mut(&mut out, m, k),
        Accum::Replace,
        MatRef::from_row_major_slice(g, n, m).transpose(),
        MatRef::from_row_major_slice(x, n, k),
    );
    out
}

crate::simd::simd_versions! {
    /// `g · w` into `out: [n, k]` (every value written) for a short inner side (`g: [n, m]`
    /// with `m` small, `w: [m, k]`): each block of [`BLOCK`] values of an output row is summed
    /// over the `m` rows of `w` in registers, then stored once.
    fn short_matmul(out: &mut [f32], g: &[f32], m: usize, w: &[f32], k: usize) {
        for (gr, o) in g.chunks_exact(m).zip(out.chunks_exact_mut(k)) {
            let mut blocks = o.chunks_exact_mut(BLOCK);
            for (b, ob) in (&mut blocks).enumerate() {
                let mut acc = [0.0f32; BLOCK];
                for (&gl, wl) in gr.iter().zip(w.chunks_exact(k)) {
                    let wb = &wl[b * BLOCK..(b + 1) * BLOCK];
                    acc.iter_mut().zip(wb).for_each(|(a, w)| *a += gl * w);
                }
                ob.copy_from_slice(&acc);
            }
            let rest = blocks.into_remainder();
            let done = k - rest.len();
            for (j, o) in rest.iter_mut().enumerate() {
                let column = gr.iter().zip(w.chunks_exact(k)).map(|(&gl, wl)| gl * wl[done + j]);
                *o = column.sum();
            }
        }
    }
}

crate::simd::simd_versions! {
    /// A ReLU's backward from its output `y`, in place: `g` where `y > 0`, else 0.
    pub(super) fn relu_backward_in_place(g: &mut [f32], y: &[f32]) {
        for (g, &y) in g.iter_mut().zip(y) {
            if y <= 0.0 {
                *g = 0.0;
            }
        }
    }
}

crate::simd::simd_versions! {
    /// [`relu_backward_in_place`] on the row-major `g` with `cols` columns, giving the column
    /// sums of the result (the gradient of the bias before the ReLU) from the same pass.
    ///
    /// The masked value is stored whole and summed from the register: written as "zero `g`
    /// where masked, then add `g`", the compiler emits a masked store and a reload of it,
    /// which the store buffer cannot forward (2.5 times as slow, on a Zen 5).
    pub(super) fn relu_backward_column_sums(g: &mut [f32], y: &[f32], cols: usize) -> Vec<f32> {
        let mut sums = vec![0.0; cols];
        for (row, y) in g.chunks_exact_mut(cols).zip(y.chunks_exact(cols)) {
            for ((g, &y), s) in row.iter_mut().zip(y).zip(sums.iter_mut()) {
                let masked = if y <= 0.0 { 0.0 } else { *g };
                *g = masked;
                *s += masked;
            }
        }
        sums
    }
}

crate::simd::simd_versions! {
    /// `acc += g`, elementwise.
    pub(super) fn add_in_place(acc: &mut [f32], g: &[f32]) {
        acc.iter_mut().zip(g).for_each(|(a, g)| *a += g);
    }
}

/// The values of an output row that [`short_matmul`] sums in registers at a time: four
/// AVX-512 vectors, eight AVX2 ones.
const BLOCK: usize = 64;

/// A buffer of `len` zeros, from the pool where it can.
fn zeroed(len: usize) -> Vec<f32> {
    let mut values = scratch(len);
    values.fill(0.0);
    values
}

/// The row-major transpose of the row-major `a: [rows, cols]`.
fn transpose(a: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = scratch(rows * cols);
    for (r, row) in a.chunks_exact(cols).enumerate() {
        for (c, &v) in row.iter().enumerate() {
            out[c * rows + r] = v;
        }
    }
    out
}

crate::simd::simd_versions! {
    /// `gᵀ · x` added into `out: [m, k]` for a narrow `g: [n, m]`: `out[j, :]` is the sum over
    /// rows `r` of `g[r, j] * x[r, :]`.
    fn narrow_matmul_tn_add(out: &mut [f32], g: &[f32], m: usize, x: &[f32], k: usize) {
        for (gr, xr) in g.chunks_exact(m).zip(x.chunks_exact(k)) {
            for (j, o) in out.chunks_exact_mut(k).enumerate() {
                let gj = gr[j];
                o.iter_mut().zip(xr).for_each(|(o, x)| *o += gj * x);
            }
        }
    }
}

crate::simd::simd_versions! {
    /// Adds the row `b` to every row of the row-major `x`.
    pub(super) fn add_row_in_place(x: &mut [f32], b: &[f32]) {
        for row in x.chunks_exact_mut(b.len()) {
            row.iter_mut().zip(b).for_each(|(v, b)| *v += b);
        }
    }
}

crate::simd::simd_versions! {
    /// Adds the row `b` to every row of the row-major `x`, then `max(·, 0)`.
    fn add_row_relu_in_place(x: &mut [f32], b: &[f32]) {
        for row in x.chunks_exact_mut(b.len()) {
            row.iter_mut()
                .zip(b)
                .for_each(|(v, b)| *v = (*v + b).max(0.0));
        }
    }
}

crate::simd::simd_versions! {
    /// The sums of each column of the row-major `g` with `cols` columns, as one row.
    pub(super) fn column_sums(g: &[f32], cols: usize) -> Vec<f32> {
        let mut out = vec![0.0; cols];
        for row in g.chunks_exact(cols) {
            out.iter_mut().zip(row).for_each(|(o, v)| *o += v);
        }
        out
    }
}

/// Row-wise log-softmax of the row-major `x` with `cols` columns: per row, the maximum, then
/// the sum of `exp(x - max)` in index order, then `x - max - ln(sum)`.
pub(super) fn log_softmax(x: &[f32], cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(x.len());
    for row in x.chunks_exact(cols) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = row.iter().map(|&v| (v - max).exp()).sum();
        let log_sum = sum.ln();
        out.extend(row.iter().map(|&v| v - max - log_sum));
    }
    out
}

/// The gradient of [`log_softmax`] for the output `y` and its gradient `g` (both row-major
/// with `cols` columns): `g - exp(y) * (the row sum of g)`, `exp(y)` being the softmax.
pub(super) fn log_softmax_backward(g: &[f32], y: &[f32], cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(g.len());
    for (gr, yr) in g.chunks_exact(cols).zip(y.chunks_exact(cols)) {
        let sum: f32 = gr.iter().sum();
        out.extend(gr.iter().zip(yr).map(|(&g, &y)| g - y.exp() * sum));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `a · b` for row-major `a: [n, k]`, `b: [k, m]`, summed in f64.
    fn naive(a: &[f32], b: &[f32], n: usize, k: usize, m: usize) -> Vec<f32> {
        let mut out = vec![0.0; n * m];
        for i in 0..n {
            for j in 0..m {
                let s: f64 = (0..k)
                    .map(|l| a[i * k + l] as f64 * b[l * m + j] as f64)
                    .sum();
                out[i * m + j] = s as f32;
            }
        }
        out
    }

    fn close(what: &str, got: &[f32], want: &[f32]) {
        assert_eq!(got.len(), want.len(), "{what}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-4 * (1.0 + w.abs()),
                "{what}: {g} vs {w}"
            );
        }
    }

    /// Every product agrees with the naive one whichever path its shape takes: faer, a
    /// narrow output side, a short inner side (a first layer's forward, a backward through a
    /// last layer) or a narrow input side (a first layer's gradients).
    #[test]
    fn every_path_gives_the_naive_products() {
        let value = |i: usize| ((i * 7919) % 101) as f32 / 50.0 - 1.0;
        for (n, k, m) in [
            (40, 33, 48),
            (40, 6, 100),
            (40, 33, 2),
            (40, 2, 33),
            (3, 33, 48),
        ] {
            let x: Vec<f32> = (0..n * k).map(value).collect();
            let w: Vec<f32> = (0..m * k).map(|i| value(i + 5)).collect();
            let g: Vec<f32> = (0..n * m).map(|i| value(i + 11)).collect();
            let shape = format!("n {n}, k {k}, m {m}");
            close(
                &format!("x · wᵀ, {shape}"),
                &matmul_t(&x, n, k, &w, m),
                &naive(&x, &transpose(&w, m, k), n, k, m),
            );
            close(
                &format!("g · w, {shape}"),
                &matmul(&g, n, m, &w, k),
                &naive(&g, &w, n, m, k),
            );
            close(
                &format!("gᵀ · x, {shape}"),
                &matmul_tn(&g, n, m, &x, k),
                &naive(&transpose(&g, n, m), &x, m, n, k),
            );
        }
    }

    /// Every product whose output comes from the pool overwrites it in full: with the pool
    /// holding buffers of NaN of every output size, the results are the naive products'.
    #[test]
    fn pooled_outputs_hold_no_stale_values() {
        let (n, k, m) = (40, 33, 48);
        let value = |i: usize| ((i * 7919) % 101) as f32 / 50.0 - 1.0;
        let x: Vec<f32> = (0..n * k).map(value).collect();
        let w: Vec<f32> = (0..m * k).map(|i| value(i + 5)).collect();
        let g: Vec<f32> = (0..n * m).map(|i| value(i + 11)).collect();
        let b: Vec<f32> = (0..m).map(|i| value(i + 3)).collect();
        for len in [n * m, n * k, m * k] {
            for _ in 0..4 {
                recycle(vec![f32::NAN; len]);
            }
        }
        let xwt = naive(&x, &transpose(&w, m, k), n, k, m);
        close("x · wᵀ", &matmul_t(&x, n, k, &w, m), &xwt);
        let with_bias: Vec<f32> = xwt.iter().enumerate().map(|(i, v)| v + b[i % m]).collect();
        close("linear", &linear(&x, n, k, &w, m, &b, false), &with_bias);
        let relu: Vec<f32> = with_bias.iter().map(|v| v.max(0.0)).collect();
        close("linear_relu", &linear(&x, n, k, &w, m, &b, true), &relu);
        close("g · w", &matmul(&g, n, m, &w, k), &naive(&g, &w, n, m, k));
        close(
            "gᵀ · x",
            &matmul_tn(&g, n, m, &x, k),
            &naive(&transpose(&g, n, m), &x, m, n, k),
        );
    }
}
