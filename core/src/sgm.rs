//! Sparse Graphical Memory: the graph built online from visited states with the
//! two-way-consistency (TWC) criterion (thesis eqs. 12-13, 16).

use petgraph::stable_graph::NodeIndex;
use serde::{Deserialize, Serialize};

use crate::distance::{Distance, all_pairs};
use crate::error::{Error, Result, check};
use crate::graph::Graph;

/// SGM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SgmConfig {
    /// TWC threshold: a state within `tau` of a node in both directions is redundant.
    pub tau: f32,
    /// Edges are added only with a weight below this (MAXDIST).
    pub max_distance: f32,
    /// Keep only each node's `knn` lowest-weight out-edges (SGM's k-NN filter); off if
    /// absent.
    pub knn: Option<usize>,
    /// Compare distances clipped at `max_distance + 2 tau` in the TWC test (the learned
    /// kinds' default): far apart, a learned distance is too noisy for `|d(n, w) - d(s, w)|`
    /// to say anything, and SoRB and SGM trust it only up to MAXDIST. Clipped, the test is
    /// still the SPEC's over every node `w`, and the path bound still holds (a clipped
    /// quasi-metric is one, and no edge of G_B or G_TWC is longer than the clip). Off: the
    /// SPEC's rule on the raw distance.
    pub clip_twc: bool,
}

impl Default for SgmConfig {
    fn default() -> Self {
        SgmConfig {
            tau: 0.4,
            max_distance: 1.0,
            knn: None,
            clip_twc: false,
        }
    }
}

impl SgmConfig {
    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            self.tau >= 0.0 && self.tau.is_finite(),
            "sgm.tau",
            self.tau,
            "must be >= 0 and finite",
        )?;
        check(
            self.max_distance > 0.0,
            "sgm.max_distance",
            self.max_distance,
            "must be > 0",
        )?;
        if let Some(k) = self.knn {
            check(k >= 1, "sgm.knn", k, "must be >= 1 when set")?;
        }
        Ok(())
    }
}

/// What [`Sgm::consider`] did with a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Considered {
    /// The state became this new node.
    Added(NodeIndex),
    /// The state was redundant with this node and was not added.
    Redundant(NodeIndex),
}

/// The distances between the graph's nodes, kept as the graph grows so that a candidate
/// costs one batch of `2 N + 1` distances (to and from every node, and to itself) however
/// the TWC test goes. `d[i][j] = d(node i, node j)` in the order of `ids`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DistanceTable {
    /// The node ids, in [`Graph::nodes`] order.
    pub ids: Vec<usize>,
    /// Row `i`: the distances from node `i` to every node.
    pub d: Vec<Vec<f32>>,
}

impl DistanceTable {
    /// Whether the table is the one of `graph`'s nodes.
    fn fits(&self, graph: &Graph) -> bool {
        self.ids.len() == graph.node_count()
            && self.d.iter().all(|row| row.len() == self.ids.len())
            && graph
                .nodes()
                .zip(&self.ids)
                .all(|((n, _), &id)| n.index() == id)
    }

    /// The table of `graph` under `d`, in one batch.
    fn of(graph: &Graph, d: &dyn Distance) -> Result<Self> {
        let (ids, states): (Vec<usize>, Vec<&[f32]>) =
            graph.nodes().map(|(n, s)| (n.index(), s)).unzip();
        Ok(DistanceTable {
            ids,
            d: all_pairs(&states, d)?,
        })
    }
}

/// The graph and the rule that grows it.
#[derive(Debug, Clone, Default)]
pub struct Sgm {
    config: SgmConfig,
    graph: Graph,
    /// The node-to-node distances of `graph`; `None` when an edit made them unknown.
    table: Option<DistanceTable>,
}

impl Sgm {
    /// An empty memory.
    pub fn new(config: SgmConfig) -> Self {
        Sgm {
            config,
            graph: Graph::new(),
            table: Some(DistanceTable::default()),
        }
    }

    /// A memory holding an existing (say, hand-edited) graph; its node-to-node distances
    /// are computed when the next state is offered.
    pub fn with_graph(config: SgmConfig, graph: Graph) -> Self {
        Sgm {
            config,
            graph,
            table: None,
        }
    }

    /// The parameters.
    pub fn config(&self) -> &SgmConfig {
        &self.config
    }

    /// The graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// The graph, for edits (hand edits, a loaded graph); the node-to-node distances are
    /// computed again when the next state is offered.
    pub fn graph_mut(&mut self) -> &mut Graph {
        self.table = None;
        &mut self.graph
    }

    /// Removes the edge `from -> to` (cleanup), keeping the node-to-node distances.
    pub fn remove_edge(&mut self, from: NodeIndex, to: NodeIndex) -> bool {
        self.graph.remove_edge(from, to)
    }

    /// The node-to-node distances as they stand (for a checkpoint); `None` when an edit made
    /// them unknown.
    pub fn table(&self) -> Option<&DistanceTable> {
        self.table.as_ref()
    }

    /// Restores the node-to-node distances of a checkpoint, refusing a table that is not the
    /// graph's.
    pub fn set_table(&mut self, table: DistanceTable) -> Result<()> {
        if !table.fits(&self.graph) {
            return Err(Error::Graph(format!(
                "a distance table over {} nodes does not fit the graph's {}",
                table.ids.len(),
                self.graph.node_count()
            )));
        }
        self.table = Some(table);
        Ok(())
    }

    /// Offers a state: it is added unless some node `n` is TWC-redundant with it, that is
    /// `C_out(n, s) = max_w |d(n, w) - d(s, w)| <= tau` and
    /// `C_in(n, s) = max_w |d(w, n) - d(w, s)| <= tau` with `w` over all nodes (`n`
    /// included). A new node gets the edges `s -> n` and `n -> s` whose weight `d` is below
    /// `max_distance`, then the k-NN filter if it is on.
    ///
    /// The distances from `s` to every node, from every node to `s` and from `s` to itself
    /// are one batch; the node-to-node ones come from the table kept with the graph.
    pub fn consider(&mut self, s: &[f32], d: &dyn Distance) -> Result<Considered> {
        let table = match self.table.take() {
            Some(t) if t.fits(&self.graph) => t,
            _ => DistanceTable::of(&self.graph, d)?,
        };
        let tau = self.config.tau;
        let clip = if self.config.clip_twc {
            self.config.max_distance + 2.0 * tau
        } else {
            f32::INFINITY
        };
        // a - b after clipping both at `clip` (exactly a - b when off)
        let diff = |a: f32, b: f32| (a.min(clip) - b.min(clip)).abs();
        let nodes: Vec<(NodeIndex, &[f32])> = self.graph.nodes().collect();
        let n = nodes.len();
        let mut pairs: Vec<(&[f32], &[f32])> = Vec::with_capacity(2 * n + 1);
        pairs.extend(nodes.iter().map(|&(_, w)| (s, w)));
        pairs.extend(nodes.iter().map(|&(_, w)| (w, s)));
        pairs.push((s, s));
        let ds = match d.batch(&pairs) {
            Ok(ds) => ds,
            Err(e) => {
                self.table = Some(table);
                return Err(e);
            }
        };
        let (from_s, to_s) = (&ds[..n], &ds[n..2 * n]);
        for (i, &(node, _)) in nodes.iter().enumerate() {
            // w = n first: with a metric it decides alone, and it rejects most nodes cheaply.
            let self_d = table.d[i][i];
            if diff(self_d, from_s[i]) > tau || diff(self_d, to_s[i]) > tau {
                continue;
            }
            let redundant = (0..n).all(|j| {
                diff(table.d[i][j], from_s[j]) <= tau && diff(table.d[j][i], to_s[j]) <= tau
            });
            if redundant {
                self.table = Some(table);
                return Ok(Considered::Redundant(node));
            }
        }
        let ids: Vec<NodeIndex> = nodes.iter().map(|&(id, _)| id).collect();
        let (from_s, to_s, self_s) = (from_s.to_vec(), to_s.to_vec(), ds[2 * n]);
        let new = self.graph.add_node(s.to_vec());
        let mut table = table;
        for (row, &to) in table.d.iter_mut().zip(&to_s) {
            row.push(to);
        }
        let mut row = from_s.clone();
        row.push(self_s);
        table.d.push(row);
        table.ids.push(new.index());
        self.table = Some(table);
        let max = self.config.max_distance;
        for (i, &node) in ids.iter().enumerate() {
            // Weights are distances (finite, >= 0 for a sane d); set_edge refuses others.
            if from_s[i] < max {
                let _ = self.graph.set_edge(new, node, from_s[i]);
            }
            if to_s[i] < max {
                let _ = self.graph.set_edge(node, new, to_s[i]);
                self.keep_nearest(node);
            }
        }
        self.keep_nearest(new);
        Ok(Considered::Added(new))
    }

    /// Drops `n`'s out-edges beyond its `knn` lowest-weight ones (ties: lower target id kept).
    fn keep_nearest(&mut self, n: NodeIndex) {
        let Some(k) = self.config.knn else { return };
        let mut out = self.graph.out_edges(n);
        if out.len() <= k {
            return;
        }
        out.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.1.cmp(&b.1)));
        for (e, _, _) in out.into_iter().skip(k) {
            self.graph.remove_edge_id(e);
        }
    }

    /// Rebuilds the graph from scratch by offering `states` in order (edges removed by
    /// cleanup come back). A state equal to the one offered just before it is skipped: the
    /// graph has not changed since, so it would be redundant again (a transition's end is
    /// the next one's start).
    pub fn rebuild<'s>(
        &mut self,
        states: impl IntoIterator<Item = &'s [f32]>,
        d: &dyn Distance,
    ) -> Result<()> {
        self.graph.clear();
        self.table = Some(DistanceTable::default());
        let mut previous: Option<&[f32]> = None;
        for s in states {
            if previous != Some(s) {
                self.consider(s, d)?;
            }
            previous = Some(s);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::euclidean as euclid;

    #[test]
    fn twc_with_euclidean_distance_is_the_tau_net_rule() {
        let mut rng = crate::rng_for(11, 0);
        use rand::RngExt;
        let mut sgm = Sgm::new(SgmConfig::default());
        let mut kept: Vec<Vec<f32>> = Vec::new();
        for _ in 0..3000 {
            let s = vec![rng.random::<f32>() * 10.0, rng.random::<f32>() * 10.0];
            let nearest = kept
                .iter()
                .map(|k| euclid(k, &s))
                .fold(f32::INFINITY, f32::min);
            let got = sgm.consider(&s, &euclid).unwrap();
            match got {
                Considered::Added(_) => {
                    assert!(nearest > 0.4, "added {s:?} at {nearest} from a node");
                    kept.push(s);
                }
                Considered::Redundant(n) => {
                    assert!(
                        nearest <= 0.4,
                        "refused {s:?} with nearest node {nearest} away"
                    );
                    assert!(euclid(sgm.graph().state(n).unwrap(), &s) <= 0.4);
                }
            }
        }
        assert_eq!(sgm.graph().node_count(), kept.len());
        // every edge is below MAXDIST and every pair below MAXDIST has its edge
        let nodes: Vec<_> = sgm.graph().nodes().map(|(n, s)| (n, s.to_vec())).collect();
        let mut pairs = 0;
        for (a, sa) in &nodes {
            for (b, sb) in &nodes {
                let close = a != b && euclid(sa, sb) < 1.0;
                assert_eq!(sgm.graph().edge_weight(*a, *b).is_some(), close);
                pairs += close as usize;
            }
        }
        assert_eq!(sgm.graph().edge_count(), pairs);
    }

    /// An asymmetric distance on the line: going right costs 1 per unit, going left 2.
    fn uphill(a: &[f32], b: &[f32]) -> f32 {
        let dx = b[0] - a[0];
        if dx >= 0.0 { dx } else { -2.0 * dx }
    }

    #[test]
    fn twc_with_an_asymmetric_distance_matches_the_hand_computation() {
        // tau = 0.4, MAXDIST = 1.45; nodes are offered in the order 0, 1, 0.3, 0.15, 0.75.
        // 1 vs node 0: w = 0: |d(0,0) - d(1,0)| = |0 - 2| > 0.4 -> added.
        // 0.3 vs 0: |0 - d(0.3,0)| = 0.6 > 0.4; vs 1: |0 - d(0.3,1)| = 0.7 > 0.4 -> added.
        // 0.15 vs node 0, over w = 0, 1, 0.3:
        //   C_out = max(|0 - 0.3|, |1 - 0.85|, |0.3 - 0.15|) = 0.3
        //   C_in  = max(|0 - 0.15|, |2 - 1.7|, |0.6 - 0.3|) = 0.3  -> redundant with 0.
        // 0.75 vs 0: |0 - d(0.75,0)| = 1.5; vs 1: |0 - d(1,0.75)| = 0.5; vs 0.3:
        //   |0 - d(0.75,0.3)| = 0.9 -> added.
        let config = SgmConfig {
            max_distance: 1.45,
            ..SgmConfig::default()
        };
        let mut sgm = Sgm::new(config);
        let node = NodeIndex::new;
        for (x, want) in [
            (0.0, Considered::Added(node(0))),
            (1.0, Considered::Added(node(1))),
            (0.3, Considered::Added(node(2))),
            (0.15, Considered::Redundant(node(0))),
            (0.75, Considered::Added(node(3))),
        ] {
            assert_eq!(sgm.consider(&[x], &uphill).unwrap(), want, "offering {x}");
        }
        // Every directed pair with d < 1.45, and only those:
        // 0->1 1.0, 1->0 2.0 (none); 0->0.3 0.3, 0.3->0 0.6; 1->0.3 1.4, 0.3->1 0.7;
        // 0->0.75 0.75, 0.75->0 1.5 (none); 1->0.75 0.5, 0.75->1 0.25;
        // 0.3->0.75 0.45, 0.75->0.3 0.9.
        let want = [
            (0, 1, 1.0),
            (0, 2, 0.3),
            (2, 0, 0.6),
            (1, 2, 1.4),
            (2, 1, 0.7),
            (0, 3, 0.75),
            (1, 3, 0.5),
            (3, 1, 0.25),
            (2, 3, 0.45),
            (3, 2, 0.9),
        ];
        assert_eq!(sgm.graph().edge_count(), want.len());
        for (a, b, w) in want {
            let got = sgm.graph().edge_weight(node(a), node(b));
            assert!(
                got.is_some_and(|g| (g - w).abs() < 1e-6),
                "edge {a}->{b}: {got:?}, want {w}"
            );
        }
    }

    #[test]
    fn clipped_twc_ignores_disagreement_beyond_the_clip() {
        // d = |dx| but 10x beyond x = 5: node 0 and candidate 0.3 disagree about node 8
        // (|d(0, 8) - d(0.3, 8)| = 3) unless both are clipped at 1 + 2 * 0.4 = 1.8.
        let d = |a: &[f32], b: &[f32]| {
            let far = a[0] > 5.0 || b[0] > 5.0;
            (a[0] - b[0]).abs() * if far { 10.0 } else { 1.0 }
        };
        for (clip_twc, want) in [(false, false), (true, true)] {
            let mut sgm = Sgm::new(SgmConfig {
                clip_twc,
                ..SgmConfig::default()
            });
            sgm.consider(&[0.0], &d).unwrap();
            sgm.consider(&[8.0], &d).unwrap();
            let got = sgm.consider(&[0.3], &d).unwrap();
            assert_eq!(
                matches!(got, Considered::Redundant(_)),
                want,
                "clip {clip_twc}"
            );
        }
    }

    #[test]
    fn the_knn_filter_keeps_the_lowest_out_edges() {
        let config = SgmConfig {
            tau: 0.1,
            max_distance: 10.0,
            knn: Some(2),
            clip_twc: false,
        };
        let mut sgm = Sgm::new(config);
        for x in [0.0, 1.0, 3.0, 6.0] {
            sgm.consider(&[x, 0.0], &euclid).unwrap();
        }
        for (n, _) in sgm.graph().nodes() {
            assert!(sgm.graph().out_edges(n).len() <= 2);
        }
        // node 0 keeps 1 (1.0) and 3 (3.0), not 6; node 6 keeps 3 (3.0) and 1 (5.0).
        let targets = |i: usize| {
            let mut t: Vec<usize> = sgm
                .graph()
                .out_edges(NodeIndex::new(i))
                .iter()
                .map(|e| e.1.index())
                .collect();
            t.sort();
            t
        };
        assert_eq!(targets(0), vec![1, 2]);
        assert_eq!(targets(3), vec![1, 2]);
    }

    #[test]
    fn rebuild_restores_removed_edges() {
        let mut sgm = Sgm::new(SgmConfig::default());
        let states = [[0.0f32, 0.0], [0.6, 0.0], [1.2, 0.0]];
        sgm.rebuild(states.iter().map(|s| s.as_slice()), &euclid)
            .unwrap();
        let before = sgm.graph().edge_count();
        assert_eq!(before, 4);
        assert!(
            sgm.graph_mut()
                .remove_edge(NodeIndex::new(0), NodeIndex::new(1))
        );
        sgm.rebuild(states.iter().map(|s| s.as_slice()), &euclid)
            .unwrap();
        assert_eq!(sgm.graph().edge_count(), before);
    }
}
