//! The SGM theorem in its testable form (SPEC §3), measured: offer states to an SGM in
//! order, then compare every shortest path of G_B (all the states, an edge wherever
//! `d < max_distance`) with the path between the two ends' representatives in G_TWC (the
//! SGM's nodes, an edge wherever `d < max_distance + 2 tau`).
//!
//! For a metric, or a quasi-metric (the proof needs the triangle inequality and
//! `d(x, x) = 0`, not symmetry), no pair misses its G_TWC path and none exceeds
//! `cost + 2 k tau` for a path of `k` edges: the tests assert that. A learned distance is
//! neither, so for it the same numbers are a measurement (`hgb distance RUN` reports them).

use std::ops::Add;

use petgraph::algo::dijkstra;
use petgraph::graph::{DiGraph, NodeIndex};
use serde::Serialize;

use crate::distance::{Distance, all_pairs};
use crate::error::{Error, Result};
use crate::sgm::{Sgm, SgmConfig};

/// What [`measure`] found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathBound {
    /// States offered, in order (G_B's nodes).
    pub states: usize,
    /// Nodes the SGM kept (G_TWC's nodes).
    pub nodes: usize,
    /// Ordered pairs `a != b` with a path in G_B.
    pub pairs: usize,
    /// Of those, pairs whose representatives have no path in G_TWC.
    pub missing: usize,
    /// Of those, pairs whose G_TWC path is longer than `cost + 2 k tau` (beyond float
    /// rounding: `1e-4 (1 + bound)`).
    pub exceeded: usize,
    /// The largest `G_TWC cost - bound` over the pairs with a G_TWC path (negative: every
    /// path within its bound with room to spare); `None` without such a pair.
    pub worst_excess: Option<f32>,
}

impl PathBound {
    /// Whether the bound held for every pair.
    pub fn holds(&self) -> bool {
        self.missing == 0 && self.exceeded == 0
    }
}

/// A path's length and its edge count, ordered by length and then by edges, so that a
/// shortest path search finds, among the shortest paths, one with the fewest edges: the
/// tightest `2 k tau`.
#[derive(Debug, Clone, Copy, Default, PartialEq, PartialOrd)]
struct Walk {
    cost: f32,
    edges: u32,
}

impl Add for Walk {
    type Output = Walk;
    fn add(self, o: Walk) -> Walk {
        Walk {
            cost: self.cost + o.cost,
            edges: self.edges + o.edges,
        }
    }
}

/// The graph over `n` points with an edge `i -> j` (`i != j`) wherever `d[i][j] < cutoff`.
fn threshold_graph(d: &[Vec<f32>], cutoff: f32) -> DiGraph<(), Walk> {
    let mut g = DiGraph::new();
    let ids: Vec<NodeIndex> = d.iter().map(|_| g.add_node(())).collect();
    for (i, row) in d.iter().enumerate() {
        for (j, &w) in row.iter().enumerate() {
            if i != j && w < cutoff {
                g.add_edge(ids[i], ids[j], Walk { cost: w, edges: 1 });
            }
        }
    }
    g
}

/// Offers `states` in order to a fresh SGM with `config` under `d` and measures the bound.
/// G_B needs `d` between every two states: one batch of `states.len()^2` distances; G_TWC
/// takes the node-to-node distances the SGM keeps.
pub fn measure(states: &[Vec<f32>], config: SgmConfig, d: &dyn Distance) -> Result<PathBound> {
    let mut sgm = Sgm::new(config);
    let mut rep = Vec::with_capacity(states.len());
    for s in states {
        let n = sgm.consider(s, d)?.node().ok_or_else(|| {
            Error::Graph("a fresh SGM, without hand edits, vetoed a state".into())
        })?;
        rep.push(n);
    }
    let nodes: Vec<NodeIndex> = sgm.graph().nodes().map(|(n, _)| n).collect();
    let position = |n: NodeIndex| {
        nodes
            .iter()
            .position(|&m| m == n)
            .ok_or_else(|| Error::Graph(format!("node {} is not in the graph", n.index())))
    };
    let rep: Vec<usize> = rep.into_iter().map(position).collect::<Result<_>>()?;
    let state_refs: Vec<&[f32]> = states.iter().map(Vec::as_slice).collect();
    let tau = config.tau;
    let g_b = threshold_graph(&all_pairs(&state_refs, d)?, config.max_distance);
    // the node-to-node distances the SGM kept as it grew, in node order
    let table = sgm
        .table()
        .ok_or_else(|| Error::Graph("the SGM lost its distance table".into()))?;
    let g_twc = threshold_graph(table.rows(), config.max_distance + 2.0 * tau);
    let mut out = PathBound {
        states: states.len(),
        nodes: nodes.len(),
        pairs: 0,
        missing: 0,
        exceeded: 0,
        worst_excess: None,
    };
    let twc_from: Vec<_> = (0..nodes.len())
        .map(|r| dijkstra(&g_twc, NodeIndex::new(r), None, |e| *e.weight()))
        .collect();
    for a in 0..states.len() {
        let walks = dijkstra(&g_b, NodeIndex::new(a), None, |e| *e.weight());
        for (b, walk) in walks {
            if b.index() == a {
                continue;
            }
            out.pairs += 1;
            let Some(twc) = twc_from[rep[a]].get(&NodeIndex::new(rep[b.index()])) else {
                out.missing += 1;
                continue;
            };
            let bound = walk.cost + 2.0 * walk.edges as f32 * tau;
            let excess = twc.cost - bound;
            if excess > 1e-4 * (1.0 + bound) {
                out.exceeded += 1;
            }
            out.worst_excess = Some(out.worst_excess.map_or(excess, |w: f32| w.max(excess)));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::euclidean;

    fn line(n: usize, step: f32) -> Vec<Vec<f32>> {
        (0..n).map(|i| vec![i as f32 * step, 0.0]).collect()
    }

    fn config() -> SgmConfig {
        SgmConfig {
            tau: 0.4,
            max_distance: 1.0,
            knn: None,
            clip_twc: false,
            ..SgmConfig::default()
        }
    }

    /// Eleven states 0.25 apart on a line, euclidean: the SGM keeps a tau-net (0, 0.5, ...,
    /// 2.5), G_B is connected, and every TWC path is within its bound.
    #[test]
    fn euclidean_states_on_a_line_keep_the_bound_with_room() {
        let states = line(11, 0.25);
        let b = measure(&states, config(), &euclidean).unwrap();
        assert!(b.holds(), "{b:?}");
        assert_eq!(b.states, 11);
        // a tau-net of step 0.25 with tau 0.4: 0, 0.5, 1.0, 1.5, 2.0, 2.5
        assert_eq!(b.nodes, 6);
        // G_B is connected (0.25 < 1): every ordered pair of distinct states
        assert_eq!(b.pairs, 11 * 10);
        assert_eq!(b.missing, 0);
        // a representative is within 0.25 of its state and G_TWC hops reach 1.8: the TWC
        // path is never longer than the G_B one, so the worst excess is negative
        assert!(b.worst_excess.unwrap() < 0.0, "{b:?}");
    }

    /// A distance that breaks the triangle inequality: euclidean but for a short cut of 0.5
    /// between A = (0.3, 0) and B = (5, 0). Offered O = (0, 0), A, B: A is redundant with O
    /// (0.3 from it both ways), B is a node; G_B has O -> A -> B (0.8 over 2 edges), but
    /// G_TWC has no edge between O and B (5 apart, not < 1.8): the measurement says so.
    #[test]
    fn a_distance_without_the_triangle_inequality_breaks_the_bound() {
        let short_cut = |a: &[f32], b: &[f32]| {
            let ends = [a[0], b[0]];
            if ends == [0.3, 5.0] || ends == [5.0, 0.3] {
                0.5
            } else {
                euclidean(a, b)
            }
        };
        let states = vec![vec![0.0, 0.0], vec![0.3, 0.0], vec![5.0, 0.0]];
        let b = measure(&states, config(), &short_cut).unwrap();
        assert_eq!(b.nodes, 2);
        // every ordered pair is connected in G_B; O <-> B and A <-> B lose their TWC path
        assert_eq!(b.pairs, 6);
        assert_eq!(b.missing, 4, "{b:?}");
        assert!(!b.holds());
    }
}
