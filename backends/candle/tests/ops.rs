//! The candle backend where candle itself matters: add_row, relu and tanh on non-contiguous
//! inputs, and a non-scalar loss refused (the rest is in the conformance suite).

use hgb_candle::CandleBackend;
use hgb_conformance::{assert_close, assert_shape_err, t, v as vals};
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
