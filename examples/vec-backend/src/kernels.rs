//! The arithmetic of the vec backend over row-major slices: plain loops, each sum taken in
//! index order.

/// `x · wᵀ` for `x: [n, k]` and `w: [m, k]`, giving `[n, m]`: one dot product per entry.
pub(crate) fn matmul_t(x: &[f32], w: &[f32], n: usize, k: usize, m: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n * m);
    for i in 0..n {
        let row = &x[i * k..(i + 1) * k];
        for j in 0..m {
            let col = &w[j * k..(j + 1) * k];
            out.push(row.iter().zip(col).map(|(a, b)| a * b).sum());
        }
    }
    out
}

/// `g · w` for `g: [n, m]` and `w: [m, k]`, giving `[n, k]`.
pub(crate) fn matmul(g: &[f32], w: &[f32], n: usize, m: usize, k: usize) -> Vec<f32> {
    let mut out = vec![0.0; n * k];
    for i in 0..n {
        let o = &mut out[i * k..(i + 1) * k];
        for j in 0..m {
            let gij = g[i * m + j];
            o.iter_mut()
                .zip(&w[j * k..(j + 1) * k])
                .for_each(|(o, w)| *o += gij * w);
        }
    }
    out
}

/// `gᵀ · x` for `g: [n, m]` and `x: [n, k]`, giving `[m, k]`.
pub(crate) fn matmul_tn(g: &[f32], x: &[f32], n: usize, m: usize, k: usize) -> Vec<f32> {
    let mut out = vec![0.0; m * k];
    for i in 0..n {
        let row = &x[i * k..(i + 1) * k];
        for j in 0..m {
            let gij = g[i * m + j];
            out[j * k..(j + 1) * k]
                .iter_mut()
                .zip(row)
                .for_each(|(o, x)| *o += gij * x);
        }
    }
    out
}

/// `x` with the row `b` added to each of its rows.
pub(crate) fn add_row(x: &[f32], b: &[f32]) -> Vec<f32> {
    let cols = b.len();
    (0..x.len()).map(|i| x[i] + b[i % cols]).collect()
}

/// The sum of each column of the row-major `g` with `cols` columns, as one row.
pub(crate) fn column_sums(g: &[f32], cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; cols];
    for (i, v) in g.iter().enumerate() {
        out[i % cols] += v;
    }
    out
}

/// Row-wise log-softmax of the row-major `x` with `cols` columns: per row, the maximum, the
/// sum of `exp(x - max)` in index order, then `x - max - ln(sum)`.
pub(crate) fn log_softmax(x: &[f32], cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(x.len());
    for row in x.chunks_exact(cols) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = row.iter().map(|&v| (v - max).exp()).sum();
        let log_sum = sum.ln();
        out.extend(row.iter().map(|&v| v - max - log_sum));
    }
    out
}

/// The gradient of [`log_softmax`] from its output `y` and the output's gradient `g`:
/// `g - softmax * (the row sum of g)`, where `softmax = exp(y)`.
pub(crate) fn log_softmax_backward(g: &[f32], y: &[f32], cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(g.len());
    for (gr, yr) in g.chunks_exact(cols).zip(y.chunks_exact(cols)) {
        let sum: f32 = gr.iter().sum();
        out.extend(gr.iter().zip(yr).map(|(&g, &y)| g - y.exp() * sum));
    }
    out
}
