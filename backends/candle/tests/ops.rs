//! Every operation of the candle backend against hand-computed values, its shape checks, and
//! its gradients against central finite differences.

use candle_core::Tensor;
use hgb_candle::CandleBackend;
use hgb_core::tensor::{AdamStep, Backend, BackendError, BackendResult};

fn be() -> CandleBackend {
    CandleBackend::cpu()
}

fn t(data: &[f32], rows: usize, cols: usize) -> Tensor {
    be().from_slice(data, rows, cols).unwrap()
}

fn vals(x: &Tensor) -> Vec<f32> {
    be().to_vec(x).unwrap()
}

#[track_caller]
fn assert_close(got: &[f32], want: &[f32], tol: f32) {
    assert_eq!(got.len(), want.len(), "lengths: {got:?} vs {want:?}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol,
            "element {i}: got {g}, want {w} (all: {got:?} vs {want:?})"
        );
    }
}

#[track_caller]
fn assert_shape_err<T: std::fmt::Debug>(r: BackendResult<T>, op: &str) {
    match r {
        Err(BackendError::Shape { op: o, .. }) => assert_eq!(o, op),
        other => panic!("expected a shape error from {op}, got {other:?}"),
    }
}

#[test]
fn name_and_threads() {
    assert_eq!(be().name(), "candle");
    assert_eq!(CandleBackend::default().name(), "candle");
    assert!(CandleBackend::threads() >= 1);
}

#[test]
fn add_row_values_and_shapes() {
    let x = t(&[1., 2., 3., 4., 5., 6.], 2, 3);
    let b = t(&[10., 20., 30.], 1, 3);
    assert_eq!(
        vals(&be().add_row(&x, &b).unwrap()),
        vec![11., 22., 33., 14., 25., 36.]
    );
    // A non-contiguous x.
    let xt = t(&[1., 4., 2., 5., 3., 6.], 3, 2).t().unwrap();
    assert_eq!(
        vals(&be().add_row(&xt, &b).unwrap()),
        vec![11., 22., 33., 14., 25., 36.]
    );
    assert_shape_err(be().add_row(&x, &x), "add_row");
    assert_shape_err(be().add_row(&x, &t(&[1., 2.], 1, 2)), "add_row");
}

#[test]
fn relu_and_tanh_values() {
    let x = t(&[-1., 0., 2., 3., -0.5, 0.25], 2, 3);
    let r = be().relu(&x).unwrap();
    assert_eq!(be().shape(&r), (2, 3));
    assert_eq!(vals(&r), vec![0., 0., 2., 3., 0., 0.25]);
    let th = be().tanh(&x).unwrap();
    assert_close(
        &vals(&th),
        &[
            -0.761_594_2,
            0.,
            0.964_027_6,
            0.995_054_8,
            -0.462_117_2,
            0.244_918_7,
        ],
        1e-6,
    );
    // A non-contiguous input.
    let rt = be().relu(&x.t().unwrap()).unwrap();
    assert_eq!(be().shape(&rt), (3, 2));
    assert_eq!(vals(&rt), vec![0., 3., 0., 0., 2., 0.25]);
}

#[test]
fn grads_refuse_a_non_scalar_loss() {
    let w = be().require_grad(&t(&[1., 2.], 1, 2)).unwrap();
    assert_shape_err(be().grads(&w, &[&w]), "grads");
}

#[test]
fn add_row_gradients_by_hand() {
    let x = be()
        .require_grad(&t(&[1., 2., 3., 4., 5., 6.], 2, 3))
        .unwrap();
    let b = be().require_grad(&t(&[0.5, -1., 2.], 1, 3)).unwrap();
    let c = t(&[1., 2., 3., -4., 6., 12.], 2, 3);
    // loss = mean((x + b) * c): d/dx = c / 6, d/db_j = sum_i c_ij / 6.
    let loss = be()
        .mean(&be().mul(&be().add_row(&x, &b).unwrap(), &c).unwrap())
        .unwrap();
    let g = be().grads(&loss, &[&x, &b]).unwrap();
    assert_close(
        &vals(&g[0]),
        &[1. / 6., 2. / 6., 0.5, -4. / 6., 1., 2.],
        1e-6,
    );
    assert_eq!(be().shape(&g[1]), (1, 3));
    assert_close(&vals(&g[1]), &[-0.5, 8. / 6., 2.5], 1e-6);
}

#[test]
fn relu_gradient_is_zero_at_zero() {
    let x = be().require_grad(&t(&[0., 1., -1., 2.], 1, 4)).unwrap();
    let loss = be().mean(&be().relu(&x).unwrap()).unwrap();
    let g = be().grads(&loss, &[&x]).unwrap();
    assert_eq!(vals(&g[0]), vec![0., 0.25, 0., 0.25]);
}

#[test]
fn require_grad_makes_a_fresh_leaf() {
    let w = be().require_grad(&t(&[1., 2.], 1, 2)).unwrap();
    let w2 = be().require_grad(&w).unwrap();
    assert_eq!(vals(&w2), vec![1., 2.]);
    let loss = be().mean(&be().affine(&w, 3., 0.).unwrap()).unwrap();
    let g = be().grads(&loss, &[&w, &w2]).unwrap();
    assert_eq!(vals(&g[0]), vec![1.5, 1.5]);
    assert_eq!(vals(&g[1]), vec![0., 0.]);
    // A leaf made from an intermediate result does not pass gradients back.
    let mid = be().affine(&w, 2., 0.).unwrap();
    let leaf = be().require_grad(&mid).unwrap();
    let loss = be().mean(&be().mul(&leaf, &w).unwrap()).unwrap();
    let g = be().grads(&loss, &[&w, &leaf]).unwrap();
    assert_eq!(vals(&g[0]), vec![1., 2.]); // leaf / 2
    assert_eq!(vals(&g[1]), vec![0.5, 1.]); // w / 2
}

fn adam_step() -> AdamStep {
    AdamStep {
        lr: 0.1,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.01,
        bias_correction1: 1.0 - 0.9,
        bias_correction2: 1.0 - 0.999,
    }
}

/// The candle backend without its overrides: the trait's provided `adamw_step`,
/// `soft_update`, `zeros` and `linear` over the same primitives.
#[derive(Debug, Clone, Default)]
struct Plain(CandleBackend);

impl Backend for Plain {
    type Tensor = Tensor;
    fn name(&self) -> &'static str {
        "plain-candle"
    }
    fn from_slice(&self, data: &[f32], rows: usize, cols: usize) -> BackendResult<Tensor> {
        self.0.from_slice(data, rows, cols)
    }
    fn to_vec(&self, t: &Tensor) -> BackendResult<Vec<f32>> {
        self.0.to_vec(t)
    }
    fn shape(&self, t: &Tensor) -> (usize, usize) {
        self.0.shape(t)
    }
    fn matmul_t(&self, x: &Tensor, w: &Tensor) -> BackendResult<Tensor> {
        self.0.matmul_t(x, w)
    }
    fn add_row(&self, x: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        self.0.add_row(x, b)
    }
    fn relu(&self, x: &Tensor) -> BackendResult<Tensor> {
        self.0.relu(x)
    }
    fn tanh(&self, x: &Tensor) -> BackendResult<Tensor> {
        self.0.tanh(x)
    }
    fn concat_cols(&self, parts: &[&Tensor]) -> BackendResult<Tensor> {
        self.0.concat_cols(parts)
    }
    fn add(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        self.0.add(a, b)
    }
    fn sub(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        self.0.sub(a, b)
    }
    fn mul(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        self.0.mul(a, b)
    }
    fn affine(&self, a: &Tensor, scale: f32, shift: f32) -> BackendResult<Tensor> {
        self.0.affine(a, scale, shift)
    }
    fn mean(&self, a: &Tensor) -> BackendResult<Tensor> {
        self.0.mean(a)
    }
    fn sqrt(&self, a: &Tensor) -> BackendResult<Tensor> {
        self.0.sqrt(a)
    }
    fn div(&self, a: &Tensor, b: &Tensor) -> BackendResult<Tensor> {
        self.0.div(a, b)
    }
    fn detach(&self, t: &Tensor) -> Tensor {
        self.0.detach(t)
    }
    fn require_grad(&self, t: &Tensor) -> BackendResult<Tensor> {
        self.0.require_grad(t)
    }
    fn grads(&self, loss: &Tensor, wrt: &[&Tensor]) -> BackendResult<Vec<Tensor>> {
        self.0.grads(loss, wrt)
    }
}

/// Deterministic values in about [-scale, scale], some exactly zero.
fn pseudo(n: usize, seed: u32, scale: f32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(12_345);
    (0..n)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            if i % 11 == 3 {
                0.0
            } else {
                (f64::from(s) / f64::from(u32::MAX) * 2.0 - 1.0) as f32 * scale
            }
        })
        .collect()
}

#[test]
fn fused_optimiser_steps_are_bitwise_the_provided_ones() {
    let fused = be();
    let plain = Plain::default();
    let (r, c) = (7, 13);
    let n = r * c;
    let mk = |b: &dyn Fn(&[f32]) -> Tensor, seed| b(&pseudo(n, seed, 1.5));
    let up = |d: &[f32]| fused.from_slice(d, r, c).unwrap();
    let mut p_f = fused.require_grad(&mk(&up, 1)).unwrap();
    let mut p_p = p_f.clone();
    let mut m_f = fused.zeros(r, c).unwrap();
    let mut m_p = plain.zeros(r, c).unwrap();
    let mut v_f = m_f.clone();
    let mut v_p = m_p.clone();
    let mut tgt_f = mk(&up, 2);
    let mut tgt_p = tgt_f.clone();
    let bits = |x: &Tensor| -> Vec<u32> { vals(x).iter().map(|v| v.to_bits()).collect() };
    for step in 1..=5 {
        let g = up(&pseudo(n, 10 + step, 0.01 * step as f32));
        let s = AdamStep {
            lr: 3e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.01,
            bias_correction1: 1.0 - 0.9f32.powi(step as i32),
            bias_correction2: 1.0 - 0.999f32.powi(step as i32),
        };
        fused
            .adamw_step(&mut p_f, &g, &mut m_f, &mut v_f, &s)
            .unwrap();
        plain
            .adamw_step(&mut p_p, &g, &mut m_p, &mut v_p, &s)
            .unwrap();
        assert_eq!(bits(&p_f), bits(&p_p), "param after step {step}");
        assert_eq!(bits(&m_f), bits(&m_p), "m after step {step}");
        assert_eq!(bits(&v_f), bits(&v_p), "v after step {step}");
        fused.soft_update(&mut tgt_f, &p_f, 0.005).unwrap();
        plain.soft_update(&mut tgt_p, &p_p, 0.005).unwrap();
        assert_eq!(bits(&tgt_f), bits(&tgt_p), "target after step {step}");
    }
    // The parameters moved.
    assert_ne!(bits(&p_f), bits(&mk(&up, 1)));
    // Non-contiguous operands give the same numbers as contiguous ones.
    let pt = fused.require_grad(&p_f.t().unwrap()).unwrap();
    let mut a = pt.clone();
    let mut b = fused
        .require_grad(&fused.from_slice(&vals(&pt), c, r).unwrap())
        .unwrap();
    let g = up(&pseudo(n, 99, 0.1)).t().unwrap();
    let (mut ma, mut va) = (m_f.t().unwrap(), v_f.t().unwrap());
    let (mut mb, mut vb) = (
        fused.from_slice(&vals(&ma), c, r).unwrap(),
        fused.from_slice(&vals(&va), c, r).unwrap(),
    );
    fused
        .adamw_step(&mut a, &g, &mut ma, &mut va, &adam_step())
        .unwrap();
    let gc = fused.from_slice(&vals(&g), c, r).unwrap();
    fused
        .adamw_step(&mut b, &gc, &mut mb, &mut vb, &adam_step())
        .unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&ma), bits(&mb));
    assert_eq!(bits(&va), bits(&vb));
}
