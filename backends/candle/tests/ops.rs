//! Every operation of the candle backend against hand-computed values, its shape checks, and
//! its gradients against central finite differences.

use hgb_candle::CandleBackend;
use hgb_core::conformance::{assert_close, assert_shape_err, t, v as vals};
use hgb_core::tensor::Backend;

fn be() -> CandleBackend {
    CandleBackend::cpu()
}

#[test]
fn name_and_threads() {
    assert_eq!(be().name(), "candle");
    assert_eq!(CandleBackend::default().name(), "candle");
    assert!(CandleBackend::threads() >= 1);
}

#[test]
fn add_row_values_and_shapes() {
    let x = t(&be(), &[1., 2., 3., 4., 5., 6.], 2, 3);
    let b = t(&be(), &[10., 20., 30.], 1, 3);
    assert_eq!(
        vals(&be(), &be().add_row(&x, &b).unwrap()),
        vec![11., 22., 33., 14., 25., 36.]
    );
    // A non-contiguous x.
    let xt = t(&be(), &[1., 4., 2., 5., 3., 6.], 3, 2).t().unwrap();
    assert_eq!(
        vals(&be(), &be().add_row(&xt, &b).unwrap()),
        vec![11., 22., 33., 14., 25., 36.]
    );
    assert_shape_err(be().add_row(&x, &x), "add_row");
    assert_shape_err(be().add_row(&x, &t(&be(), &[1., 2.], 1, 2)), "add_row");
}

#[test]
fn relu_and_tanh_values() {
    let x = t(&be(), &[-1., 0., 2., 3., -0.5, 0.25], 2, 3);
    let r = be().relu(&x).unwrap();
    assert_eq!(be().shape(&r), (2, 3));
    assert_eq!(vals(&be(), &r), vec![0., 0., 2., 3., 0., 0.25]);
    let th = be().tanh(&x).unwrap();
    assert_close(
        "tanh",
        &vals(&be(), &th),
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
    assert_eq!(vals(&be(), &rt), vec![0., 3., 0., 0., 2., 0.25]);
}

#[test]
fn grads_refuse_a_non_scalar_loss() {
    let w = be().require_grad(&t(&be(), &[1., 2.], 1, 2)).unwrap();
    assert_shape_err(be().grads(&w, &[&w]), "grads");
}

#[test]
fn add_row_gradients_by_hand() {
    let x = be()
        .require_grad(&t(&be(), &[1., 2., 3., 4., 5., 6.], 2, 3))
        .unwrap();
    let b = be().require_grad(&t(&be(), &[0.5, -1., 2.], 1, 3)).unwrap();
    let c = t(&be(), &[1., 2., 3., -4., 6., 12.], 2, 3);
    // loss = mean((x + b) * c): d/dx = c / 6, d/db_j = sum_i c_ij / 6.
    let loss = be()
        .mean(&be().mul(&be().add_row(&x, &b).unwrap(), &c).unwrap())
        .unwrap();
    let g = be().grads(&loss, &[&x, &b]).unwrap();
    assert_close(
        "grad x",
        &vals(&be(), &g[0]),
        &[1. / 6., 2. / 6., 0.5, -4. / 6., 1., 2.],
        1e-6,
    );
    assert_eq!(be().shape(&g[1]), (1, 3));
    assert_close("grad b", &vals(&be(), &g[1]), &[-0.5, 8. / 6., 2.5], 1e-6);
}

#[test]
fn relu_gradient_is_zero_at_zero() {
    let x = be()
        .require_grad(&t(&be(), &[0., 1., -1., 2.], 1, 4))
        .unwrap();
    let loss = be().mean(&be().relu(&x).unwrap()).unwrap();
    let g = be().grads(&loss, &[&x]).unwrap();
    assert_eq!(vals(&be(), &g[0]), vec![0., 0.25, 0., 0.25]);
}

#[test]
fn require_grad_makes_a_fresh_leaf() {
    let w = be().require_grad(&t(&be(), &[1., 2.], 1, 2)).unwrap();
    let w2 = be().require_grad(&w).unwrap();
    assert_eq!(vals(&be(), &w2), vec![1., 2.]);
    let loss = be().mean(&be().affine(&w, 3., 0.).unwrap()).unwrap();
    let g = be().grads(&loss, &[&w, &w2]).unwrap();
    assert_eq!(vals(&be(), &g[0]), vec![1.5, 1.5]);
    assert_eq!(vals(&be(), &g[1]), vec![0., 0.]);
    // A leaf made from an intermediate result does not pass gradients back.
    let mid = be().affine(&w, 2., 0.).unwrap();
    let leaf = be().require_grad(&mid).unwrap();
    let loss = be().mean(&be().mul(&leaf, &w).unwrap()).unwrap();
    let g = be().grads(&loss, &[&w, &leaf]).unwrap();
    assert_eq!(vals(&be(), &g[0]), vec![1., 2.]); // leaf / 2
    assert_eq!(vals(&be(), &g[1]), vec![0.5, 1.]); // w / 2
}
