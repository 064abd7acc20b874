//! The SGM theorem in its testable form (SPEC §3): with a metric distance, a shortest path of
//! `k` edges between two buffer states in G_B (edges below MAXDIST) has a counterpart between
//! their representatives in G_TWC (edges below MAXDIST + 2 tau) at most `2 k tau` longer.
//!
//! The proof needs the triangle inequality and `d(x, x) = 0` only, not symmetry, so the bound
//! holds for an asymmetric quasi-metric too, which is what a learned distance aims at: the
//! second property runs it with one (a stub whose uphill steps cost more), with and without
//! the learned kinds' clipping of the TWC test (`sgm.clip_twc`).

use petgraph::algo::{astar, dijkstra};
use petgraph::graph::{DiGraph, NodeIndex};
use proptest::prelude::*;

use hgb_core::graph::euclidean as euclid;
use hgb_core::sgm::{Considered, Sgm, SgmConfig};

/// A quasi-metric: euclidean plus half the climb in y (asymmetric; the triangle inequality
/// holds for both terms).
fn uphill(a: &[f32], b: &[f32]) -> f32 {
    euclid(a, b) + 0.5 * (b[1] - a[1]).max(0.0)
}

/// The complete graph over `points` with an edge wherever `d < cutoff`.
fn threshold_graph(
    points: &[Vec<f32>],
    cutoff: f32,
    d: fn(&[f32], &[f32]) -> f32,
) -> DiGraph<(), f32> {
    let mut g = DiGraph::new();
    let ids: Vec<NodeIndex> = points.iter().map(|_| g.add_node(())).collect();
    for (i, a) in points.iter().enumerate() {
        for (j, b) in points.iter().enumerate() {
            let d = d(a, b);
            if i != j && d < cutoff {
                g.add_edge(ids[i], ids[j], d);
            }
        }
    }
    g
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
    let max_distance = 1.0;
    let mut sgm = Sgm::new(SgmConfig {
        tau,
        max_distance,
        knn: None,
        clip_twc,
    });
    // representative of each buffer state: the node it became or was redundant with
    let rep: Vec<usize> = states
        .iter()
        .map(|s| match sgm.consider(s, &d).unwrap() {
            Considered::Added(n) | Considered::Redundant(n) => n.index(),
        })
        .collect();
    let nodes: Vec<Vec<f32>> = sgm.graph().nodes().map(|(_, s)| s.to_vec()).collect();
    // node ids are 0..n here (nothing was removed)
    prop_assert_eq!(
        sgm.graph()
            .nodes()
            .map(|(n, _)| n.index())
            .collect::<Vec<_>>(),
        (0..nodes.len()).collect::<Vec<_>>()
    );

    let g_b = threshold_graph(states, max_distance, d);
    let g_twc = threshold_graph(&nodes, max_distance + 2.0 * tau, d);
    for a in 0..states.len() {
        let twc_costs = dijkstra(&g_twc, NodeIndex::new(rep[a]), None, |e| *e.weight());
        for b in 0..states.len() {
            let Some((cost_b, path)) = astar(
                &g_b,
                NodeIndex::new(a),
                |n| n.index() == b,
                |e| *e.weight(),
                |_| 0.0,
            ) else {
                continue;
            };
            let k = (path.len() - 1) as f32;
            let twc = twc_costs.get(&NodeIndex::new(rep[b]));
            prop_assert!(
                twc.is_some(),
                "no TWC path {} -> {} for buffer path {a} -> {b}",
                rep[a],
                rep[b]
            );
            let twc = *twc.unwrap();
            prop_assert!(
                twc <= cost_b + 2.0 * k * tau + 1e-4,
                "{a} -> {b}: G_B {cost_b} over {k} edges, G_TWC {twc}, bound {}",
                cost_b + 2.0 * k * tau
            );
        }
    }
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
