//! The SGM theorem in its testable form (SPEC §3), through `sgm_bound::measure`: with a
//! metric distance, a shortest path of
//! `k` edges between two buffer states in G_B (edges below MAXDIST) has a counterpart between
//! their representatives in G_TWC (edges below MAXDIST + 2 tau) at most `2 k tau` longer.
//!
//! The proof needs the triangle inequality and `d(x, x) = 0` only, not symmetry, so the bound
//! holds for an asymmetric quasi-metric too, which is what a learned distance aims at: the
//! second property runs it with one (a stub whose uphill steps cost more), with and without
//! the learned kinds' clipping of the TWC test (`sgm.clip_twc`).

use proptest::prelude::*;

use hgb_core::graph::euclidean as euclid;
use hgb_core::sgm::SgmConfig;
use hgb_core::sgm_bound::measure;

/// A quasi-metric: euclidean plus half the climb in y (asymmetric; the triangle inequality
/// holds for both terms).
fn uphill(a: &[f32], b: &[f32]) -> f32 {
    euclid(a, b) + 0.5 * (b[1] - a[1]).max(0.0)
}

fn points(max: usize) -> impl Strategy<Value = Vec<Vec<f32>>> {
    prop::collection::vec(prop::collection::vec(0.0f32..4.0, 2), 2..max)
}

/// Checks the bound for `states` offered in order to an SGM with `d`.
fn check_bound(
    states: &[Vec<f32>],
    tau: f32,
    d: fn(&[f32], &[f32]) -> f32,
    clip_twc: bool,
) -> Result<(), TestCaseError> {
    let config = SgmConfig {
        tau,
        max_distance: 1.0,
        knn: None,
        clip_twc,
        ..SgmConfig::default()
    };
    let bound = measure(states, config, &d).unwrap();
    prop_assert_eq!(bound.states, states.len());
    prop_assert!(bound.holds(), "{:?}", bound);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn twc_paths_are_at_most_2k_tau_longer(states in points(60), tau in 0.1f32..0.6) {
        check_bound(&states, tau, euclid, false)?;
    }

    #[test]
    fn the_bound_holds_for_an_asymmetric_quasi_metric(
        states in points(60),
        tau in 0.1f32..0.6,
        clip_twc: bool,
    ) {
        // clipped as the learned kinds clip, and not
        check_bound(&states, tau, uphill, clip_twc)?;
    }
}
