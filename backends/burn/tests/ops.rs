//! What the conformance suite does not cover, on both kinds: names, refusals, gradients at
//! the edges (no leaf reached, a consumed graph), and that the in-place optimiser and soft
//! update never write into values another tensor still holds.

use hgb_burn::{BurnBackend, BurnKind};
use hgb_conformance::{assert_shape_err, t, v as vals};
use hgb_core::tensor::{AdamStep, Backend, BackendError};

fn both() -> [BurnBackend; 2] {
    [BurnBackend::ndarray(), BurnBackend::flex()]
}

#[test]
fn names_and_kinds() {
    assert_eq!(BurnBackend::ndarray().name(), "burn-ndarray");
    assert_eq!(BurnBackend::flex().name(), "burn-flex");
    for kind in BurnKind::ALL {
        assert_eq!(BurnKind::from_name(kind.name()), Some(kind));
        assert_eq!(BurnBackend::new(kind).kind(), kind);
    }
    assert_eq!(BurnKind::from_name("burn"), None);
}

#[test]
fn shape_refusals() {
    for b in both() {
        let x = t(&b, &[1., 2., 3., 4., 5., 6.], 2, 3);
        assert_shape_err(b.add_row(&x, &x), "add_row");
        assert_shape_err(b.add_row(&x, &t(&b, &[1., 2.], 1, 2)), "add_row");
        assert_shape_err(b.sub(&x, &t(&b, &[1., 2.], 1, 2)), "sub");
        assert_shape_err(b.mul(&x, &t(&b, &[1., 2.], 2, 1)), "mul");
        assert_shape_err(b.div(&x, &t(&b, &[1., 2.], 2, 1)), "div");
        assert_shape_err(b.concat_cols(&[]), "concat_cols");
        assert_shape_err(b.concat_cols(&[&x, &t(&b, &[1.], 1, 1)]), "concat_cols");
        let w = b.require_grad(&t(&b, &[1., 2.], 1, 2)).unwrap();
        assert_shape_err(b.grads(&w, &[&w]), "grads");
        let mut p = w.clone();
        let (mut m, mut v) = (b.zeros(1, 2).unwrap(), b.zeros(1, 2).unwrap());
        let s = step(1);
        assert_shape_err(b.adamw_step(&mut p, &x, &mut m, &mut v, &s), "adamw_step");
        assert_shape_err(b.soft_update(&mut p, &x, 0.5), "soft_update");
    }
}

#[test]
fn concat_of_one_and_views() {
    for b in both() {
        let x = t(&b, &[1., 2., 3., 4., 5., 6.], 2, 3);
        assert_eq!(vals(&b, &b.concat_cols(&[&x]).unwrap()), vals(&b, &x));
        // A transposed view (a caller may hand over any burn tensor) reads back row-major.
        assert_eq!(
            vals(&b, &x.clone().transpose()),
            vec![1., 4., 2., 5., 3., 6.]
        );
    }
}

#[test]
fn a_loss_that_reaches_no_leaf_has_zero_gradients() {
    for b in both() {
        let w = b.require_grad(&t(&b, &[1., 2.], 1, 2)).unwrap();
        let c = t(&b, &[3., 4.], 1, 2);
        let loss = b.mean(&b.mul(&c, &c).unwrap()).unwrap();
        let g = b.grads(&loss, &[&w, &c]).unwrap();
        assert_eq!(vals(&b, &g[0]), vec![0., 0.]);
        assert_eq!(vals(&b, &g[1]), vec![0., 0.]);
        // A detached leaf is a constant too.
        let loss = b.mean(&b.mul(&b.detach(&w), &c).unwrap()).unwrap();
        assert_eq!(vals(&b, &b.grads(&loss, &[&w]).unwrap()[0]), vec![0., 0.]);
    }
}

#[test]
fn a_second_backward_through_the_same_graph_is_an_error_not_a_panic() {
    for b in both() {
        let w = b.require_grad(&t(&b, &[1., 2.], 1, 2)).unwrap();
        let loss = b.mean(&b.tanh(&b.mul(&w, &w).unwrap()).unwrap()).unwrap();
        assert!(b.grads(&loss, &[&w]).is_ok());
        match b.grads(&loss, &[&w]) {
            Err(BackendError::Framework { backend, .. }) => assert_eq!(backend, b.name()),
            other => panic!("{}: expected a framework error, got {other:?}", b.name()),
        }
        // The leaf itself is still usable.
        let loss = b.mean(&b.affine(&w, 2., 0.).unwrap()).unwrap();
        assert_eq!(vals(&b, &b.grads(&loss, &[&w]).unwrap()[0]), vec![1., 1.]);
    }
}

fn step(t: i32) -> AdamStep {
    AdamStep {
        lr: 1e-2,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
        weight_decay: 0.01,
        bias_correction1: 1.0 - 0.9f32.powi(t),
        bias_correction2: 1.0 - 0.999f32.powi(t),
    }
}

#[test]
fn in_place_updates_leave_shared_values_alone() {
    for b in both() {
        let p0 = [0.5, -1., 2., 0.];
        let mut p = b.require_grad(&t(&b, &p0, 2, 2)).unwrap();
        let mut m = t(&b, &[0.1, 0.2, 0.3, 0.4], 2, 2);
        let mut v = t(&b, &[0.01, 0.02, 0.03, 0.04], 2, 2);
        let g = t(&b, &[1., 1., -1., 0.], 2, 2);
        let (p_before, m_before, v_before, g_before) = (p.clone(), m.clone(), v.clone(), g.clone());
        // a detached copy, as the DDPG actor loss holds of the critic
        let p_detached = b.detach(&p);
        b.adamw_step(&mut p, &g, &mut m, &mut v, &step(1)).unwrap();
        assert_ne!(
            vals(&b, &p),
            p0.to_vec(),
            "{}: the step moved nothing",
            b.name()
        );
        assert_eq!(vals(&b, &p_before), p0.to_vec(), "{}", b.name());
        assert_eq!(vals(&b, &p_detached), p0.to_vec(), "{}", b.name());
        assert_eq!(
            vals(&b, &m_before),
            vec![0.1, 0.2, 0.3, 0.4],
            "{}",
            b.name()
        );
        assert_eq!(vals(&b, &v_before), vec![0.01, 0.02, 0.03, 0.04]);
        assert_eq!(vals(&b, &g_before), vec![1., 1., -1., 0.]);

        // the gradient is the parameter's own (aliasing in every position)
        let mut q = b.require_grad(&t(&b, &p0, 2, 2)).unwrap();
        let q_grad = b.detach(&q);
        let mut mm = q_grad.clone();
        let mut vv = q_grad.clone();
        b.adamw_step(&mut q, &q_grad, &mut mm, &mut vv, &step(1))
            .unwrap();
        assert_eq!(vals(&b, &q_grad), p0.to_vec(), "{}", b.name());

        let mut target = t(&b, &[1., 2., 3., 4.], 2, 2);
        let target_before = target.clone();
        b.soft_update(&mut target, &target_before, 0.5).unwrap();
        assert_eq!(vals(&b, &target), vec![1., 2., 3., 4.]);
        b.soft_update(&mut target, &p_before, 0.5).unwrap();
        assert_eq!(vals(&b, &target_before), vec![1., 2., 3., 4.]);
        assert_eq!(vals(&b, &target), vec![0.75, 0.5, 2.5, 2.0]);
        assert_eq!(vals(&b, &p_before), p0.to_vec());
    }
}

#[test]
fn the_stepped_parameter_is_a_leaf_of_the_autodiff_device() {
    for b in both() {
        let mut p = b.require_grad(&t(&b, &[1., 2.], 1, 2)).unwrap();
        let (mut m, mut v) = (b.zeros(1, 2).unwrap(), b.zeros(1, 2).unwrap());
        let g = t(&b, &[0.5, 0.5], 1, 2);
        b.adamw_step(&mut p, &g, &mut m, &mut v, &step(1)).unwrap();
        assert!(p.is_require_grad(), "{}", b.name());
        assert!(!m.is_autodiff() && !v.is_autodiff(), "{}", b.name());
    }
}
