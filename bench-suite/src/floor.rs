//! The arithmetic floor of a DDPG update: the update's ten 256-wide matrix products, through
//! faer on one thread, into buffers allocated once, and nothing else.
//!
//! One update (SPEC §2's 256 x 256 networks, batch `n`) is 98% these products: the critic
//! step runs three forward second layers (target actor, target critic, critic) and the
//! critic's backward through its second layer (weight and input gradients); the actor step
//! runs two forward second layers (actor, critic), the input gradient through the critic's
//! second layer and the actor's backward through its own (weight and input gradients). Five
//! `x · wᵀ`, three `g · w` and two `gᵀ · x`, in the layouts the native backend uses. The
//! first and last layers (4 or 6 inputs, 1 or 2 outputs) are left out. An update can go no
//! faster than this on the machine as it is at that moment; a backend's update time over the
//! floor's, measured in the same run, says how far it is from it.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::RngExt;

/// The hidden width of SPEC §2's networks.
const WIDTH: usize = 256;

/// The operands and outputs of one update's products at one batch size.
pub struct Floor {
    batch: usize,
    /// Activations `[batch, 256]`, a layer's weights `[256, 256]`, an output's gradient
    /// `[batch, 256]`.
    x: Vec<f32>,
    w: Vec<f32>,
    g: Vec<f32>,
    /// A layer's output and input gradient `[batch, 256]`, and a weight gradient `[256, 256]`.
    y: Vec<f32>,
    dx: Vec<f32>,
    dw: Vec<f32>,
}

impl Floor {
    /// Operands uniform in [-1, 1] (no zeros or denormals to make a product cheaper).
    pub fn new(batch: usize) -> Floor {
        let mut rng = hgb_core::rng_for(0, 6);
        let mut uniform =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random::<f32>() * 2.0 - 1.0).collect() };
        Floor {
            batch,
            x: uniform(batch * WIDTH),
            w: uniform(WIDTH * WIDTH),
            g: uniform(batch * WIDTH),
            y: vec![0.0; batch * WIDTH],
            dx: vec![0.0; batch * WIDTH],
            dw: vec![0.0; WIDTH * WIDTH],
        }
    }

    pub fn batch(&self) -> usize {
        self.batch
    }

    /// One update's ten products.
    pub fn products(&mut self) {
        let n = self.batch;
        let x = MatRef::from_row_major_slice(&self.x, n, WIDTH);
        let w = MatRef::from_row_major_slice(&self.w, WIDTH, WIDTH);
        let g = MatRef::from_row_major_slice(&self.g, n, WIDTH);
        for _ in 0..5 {
            let y = MatMut::from_row_major_slice_mut(&mut self.y, n, WIDTH);
            matmul(y, Accum::Replace, x, w.transpose(), 1.0, Par::Seq);
        }
        for _ in 0..3 {
            let dx = MatMut::from_row_major_slice_mut(&mut self.dx, n, WIDTH);
            matmul(dx, Accum::Replace, g, w, 1.0, Par::Seq);
        }
        for _ in 0..2 {
            let dw = MatMut::from_row_major_slice_mut(&mut self.dw, WIDTH, WIDTH);
            matmul(dw, Accum::Replace, g.transpose(), x, 1.0, Par::Seq);
        }
        std::hint::black_box((&self.y, &self.dx, &self.dw));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The products compute what they claim: entries of `x · wᵀ`, `g · w` and `gᵀ · x`
    /// against sums written out.
    #[test]
    fn the_products_are_the_updates_products() {
        let mut f = Floor::new(3);
        f.products();
        let at = |m: &[f32], r: usize, c: usize| m[r * WIDTH + c] as f64;
        let close = |a: f32, b: f64| (a as f64 - b).abs() < 1e-4 * (1.0 + b.abs());
        for (r, c) in [(0, 0), (2, 255), (1, 17)] {
            let xwt: f64 = (0..WIDTH).map(|k| at(&f.x, r, k) * at(&f.w, c, k)).sum();
            assert!(close(f.y[r * WIDTH + c], xwt), "x · wᵀ at {r}, {c}");
            let gw: f64 = (0..WIDTH).map(|k| at(&f.g, r, k) * at(&f.w, k, c)).sum();
            assert!(close(f.dx[r * WIDTH + c], gw), "g · w at {r}, {c}");
            let gtx: f64 = (0..3).map(|k| at(&f.g, k, r) * at(&f.x, k, c)).sum();
            assert!(close(f.dw[r * WIDTH + c], gtx), "gᵀ · x at {r}, {c}");
        }
    }
}
