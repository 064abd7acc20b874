//! What the conformance checks leave to each backend: tch's shape checks, gradients of
//! leaves libtorch would refuse, non-contiguous tensors from libtorch, value semantics of
//! shallow clones across the fused optimiser steps, the thread setting and the version.

use hgb_conformance::{assert_shape_err, t, v as vals};
use hgb_core::tensor::{AdamStep, Backend, BackendError};
use hgb_tch::{TchBackend, TchTensor};

fn be() -> TchBackend {
    TchBackend::cpu()
}

/// `x` transposed by libtorch: the same values as a `[cols, rows]` view, not contiguous.
fn transposed(x: &TchTensor) -> TchTensor {
    let view = TchTensor::from(x.tensor().f_tr().unwrap());
    assert!(!view.tensor().is_contiguous());
    view
}

#[test]
fn name_device_and_debug() {
    assert_eq!(be().name(), "tch");
    assert_eq!(TchBackend::default().name(), "tch");
    assert_eq!(be().device(), tch::Device::Cpu);
    let w = be().require_grad(&t(&be(), &[1., 2.], 1, 2)).unwrap();
    assert_eq!(format!("{w:?}"), "TchTensor([1, 2], requires_grad)");
}

#[test]
fn one_thread_by_default_and_set_threads() {
    let _b = be();
    assert_eq!(TchBackend::threads(), 1);
    assert_eq!(tch::get_num_threads(), 1);
    assert_eq!(tch::get_num_interop_threads(), 1);
    TchBackend::set_threads(2).unwrap();
    assert_eq!(TchBackend::threads(), 2);
    assert!(matches!(
        TchBackend::set_threads(0),
        Err(BackendError::Framework { backend: "tch", .. })
    ));
    assert_eq!(TchBackend::threads(), 2);
    TchBackend::set_threads(1).unwrap();
    assert_eq!(TchBackend::threads(), 1);
    // A second backend does not reset what was set.
    TchBackend::set_threads(2).unwrap();
    let _again = TchBackend::cpu();
    assert_eq!(TchBackend::threads(), 2);
    TchBackend::set_threads(1).unwrap();
}

#[test]
fn version_is_the_libtorch_tch_needs() {
    let v = TchBackend::version();
    assert!(
        v == "2.13.0" || v.starts_with("2.13.0+"),
        "libtorch version {v:?}"
    );
}

#[test]
fn shape_checks_refuse_what_libtorch_would_broadcast() {
    let a = t(&be(), &[1., 2., 3., 4., 5., 6.], 2, 3);
    let col = t(&be(), &[1., 2.], 2, 1);
    let row = t(&be(), &[1., 2., 3.], 1, 3);
    assert_shape_err(be().add(&a, &col), "add");
    assert_shape_err(be().sub(&a, &row), "sub");
    assert_shape_err(be().mul(&row, &a), "mul");
    assert_shape_err(be().div(&a, &col), "div");
    assert_shape_err(be().add_row(&a, &col), "add_row");
    assert_shape_err(be().linear(&a, &a, &row), "linear");
    assert_shape_err(be().linear(&a, &t(&be(), &[1.; 6], 2, 3), &row), "linear");
    assert_shape_err(be().concat_cols(&[&a, &row]), "concat_cols");
    assert_shape_err(be().concat_cols(&[]), "concat_cols");
    assert_shape_err(be().mean(&be().zeros(0, 3).unwrap()), "mean");
    let mut p = a.clone();
    let (mut m, mut v) = (a.clone(), row.clone());
    let s = AdamStep {
        lr: 1e-3,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.0,
        bias_correction1: 0.1,
        bias_correction2: 0.001,
    };
    assert_shape_err(
        be().adamw_step(&mut p, &a, &mut m, &mut v, &s),
        "adamw_step",
    );
    assert_shape_err(be().soft_update(&mut p, &row, 0.5), "soft_update");
    let vector = TchTensor::from(tch::Tensor::from_slice(&[1f32, 2., 3.]));
    assert_shape_err(be().relu(&vector), "relu");
    assert_eq!(be().shape(&vector), (1, 3));
}

#[test]
fn non_contiguous_tensors_from_libtorch() {
    let x = t(&be(), &[1., 2., 3., 4., 5., 6.], 2, 3);
    let xt = transposed(&x);
    assert_eq!(be().shape(&xt), (3, 2));
    assert_eq!(vals(&be(), &xt), vec![1., 4., 2., 5., 3., 6.]);
    let b = t(&be(), &[10., 20.], 1, 2);
    assert_eq!(
        vals(&be(), &be().add_row(&xt, &b).unwrap()),
        vec![11., 24., 12., 25., 13., 26.]
    );
    // The fused optimiser steps read non-contiguous operands too.
    let mut target = t(&be(), &[0.; 6], 3, 2);
    be().soft_update(&mut target, &xt, 0.5).unwrap();
    assert_eq!(vals(&be(), &target), vec![0.5, 2., 1., 2.5, 1.5, 3.]);
}

#[test]
fn gradients_of_leaves_libtorch_would_refuse_are_zeros() {
    let w = be().require_grad(&t(&be(), &[1., 2.], 1, 2)).unwrap();
    let plain = t(&be(), &[3., 4.], 1, 2);
    // A loss that depends on no leaf at all.
    let constant = be().mean(&plain).unwrap();
    let g = be().grads(&constant, &[&w, &plain]).unwrap();
    assert_eq!(vals(&be(), &g[0]), vec![0., 0.]);
    assert_eq!(vals(&be(), &g[1]), vec![0., 0.]);
    // A leaf that is not a gradient leaf, next to one that is.
    let loss = be().mean(&be().mul(&w, &plain).unwrap()).unwrap();
    let g = be().grads(&loss, &[&plain, &w, &w]).unwrap();
    assert_eq!(vals(&be(), &g[0]), vec![0., 0.]);
    assert_eq!(vals(&be(), &g[1]), vec![1.5, 2.]);
    assert_eq!(vals(&be(), &g[2]), vec![1.5, 2.]);
    assert!(!g[1].tensor().requires_grad());
    // The graph is kept: the same loss can be differentiated again.
    let again = be().grads(&loss, &[&w]).unwrap();
    assert_eq!(vals(&be(), &again[0]), vec![1.5, 2.]);
    assert_shape_err(be().grads(&w, &[&w]), "grads");
}

#[test]
fn fused_steps_leave_clones_alone() {
    let p0 = [0.5f32, -1., 2., 0.25];
    let mut p = be().require_grad(&t(&be(), &p0, 2, 2)).unwrap();
    let (mut m, mut v) = (be().zeros(2, 2).unwrap(), be().zeros(2, 2).unwrap());
    let (p_before, m_before) = (p.clone(), m.clone());
    let s = AdamStep {
        lr: 1e-2,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.01,
        bias_correction1: 0.1,
        bias_correction2: 0.001,
    };
    let g = t(&be(), &[0.1, -0.2, 0.0, 3.0], 2, 2);
    be().adamw_step(&mut p, &g, &mut m, &mut v, &s).unwrap();
    assert_eq!(vals(&be(), &p_before), p0.to_vec());
    assert_eq!(vals(&be(), &m_before), vec![0.; 4]);
    assert_ne!(vals(&be(), &p), p0.to_vec());
    assert!(p.tensor().requires_grad());
    assert!(p.tensor().is_leaf());
    let mut target = t(&be(), &[1., 2., 3., 4.], 2, 2);
    let target_before = target.clone();
    be().soft_update(&mut target, &p_before, 0.5).unwrap();
    assert_eq!(vals(&be(), &target_before), vec![1., 2., 3., 4.]);
    assert!(!target.tensor().requires_grad());
}

#[test]
fn sqrt_is_correctly_rounded() {
    // Enough values that libtorch's own vectorised square root would be off somewhere.
    let values: Vec<f32> = (0..20_000)
        .map(|i| (i as f32 * 0.618_034).fract() * 10f32.powi(i % 9 - 4))
        .collect();
    let got = vals(&be(), &be().sqrt(&t(&be(), &values, 100, 200)).unwrap());
    for (x, g) in values.iter().zip(&got) {
        assert_eq!(g.to_bits(), x.sqrt().to_bits(), "sqrt({x:e})");
    }
}
