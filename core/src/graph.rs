//! The agent's map: a weighted directed graph whose nodes are states, with the queries the
//! planner needs (nearest node, shortest path). Its file form (`graph.json`) is
//! [`crate::graph_file`].
//!
//! Node ids are stable: removing a node or an edge never renumbers the others, so ids in an
//! exported file stay valid for hand edits. A graph holds each edge `from -> to` at most once
//! and no self-loop.

use std::sync::atomic::{AtomicU64, Ordering};

use petgraph::stable_graph::{EdgeIndex, StableDiGraph};
use petgraph::unionfind::UnionFind;
use petgraph::visit::{EdgeRef, IntoEdgeReferences, NodeIndexable};

use crate::error::{Error, Result};

/// A node's id (`NodeIndex::new(id)`, `.index()`): the `id` of `graph.json`.
pub use petgraph::stable_graph::NodeIndex;

/// The euclidean distance between two states of the same dimension.
pub fn euclidean(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// The next [`Graph::stamp`]; 0 is every empty graph's, fresh from `Graph::new`.
static NEXT_STAMP: AtomicU64 = AtomicU64::new(1);

/// A weighted directed graph over states.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    inner: StableDiGraph<Vec<f32>, f32>,
    stamp: u64,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// Nodes held.
    pub fn node_count(&self) -> usize {
        self.inner.node_count()
    }

    /// Edges held.
    pub fn edge_count(&self) -> usize {
        self.inner.edge_count()
    }

    /// A number that changes with every change to the graph, to one no graph of the process
    /// had before (a clone keeps it until either changes): a result computed from the graph,
    /// such as that no path joins two nodes, holds while the stamp is the same.
    pub fn stamp(&self) -> u64 {
        self.stamp
    }

    fn touch(&mut self) {
        self.stamp = NEXT_STAMP.fetch_add(1, Ordering::Relaxed);
    }

    /// Removes every node and edge; ids start again from 0.
    pub fn clear(&mut self) {
        self.inner.clear();
        self.touch();
    }

    /// Adds a node and returns its id.
    pub fn add_node(&mut self, state: Vec<f32>) -> NodeIndex {
        self.touch();
        self.inner.add_node(state)
    }

    /// The state of a node, if it exists.
    pub fn state(&self, n: NodeIndex) -> Option<&[f32]> {
        self.inner.node_weight(n).map(Vec::as_slice)
    }

    /// Node ids with their states, in id order.
    pub fn nodes(&self) -> impl Iterator<Item = (NodeIndex, &[f32])> {
        self.inner
            .node_indices()
            .map(|n| (n, self.inner[n].as_slice()))
    }

    /// Edges as `(from, to, weight)`, in edge-id order.
    pub fn edges(&self) -> impl Iterator<Item = (NodeIndex, NodeIndex, f32)> + '_ {
        (&self.inner)
            .edge_references()
            .map(|e| (e.source(), e.target(), *e.weight()))
    }

    /// Adds the edge `from -> to` (replacing its weight if it exists). Refuses a self-loop
    /// and a weight that is not finite and >= 0.
    pub fn set_edge(&mut self, from: NodeIndex, to: NodeIndex, weight: f32) -> Result<()> {
        self.check_edge(from, to, weight)?;
        self.touch();
        self.inner.update_edge(from, to, weight);
        Ok(())
    }

    /// [`Graph::set_edge`] for an edge that does not exist yet, as when one end was just
    /// added: without set_edge's search for it, which walks all of `from`'s out-edges.
    pub(crate) fn add_new_edge(
        &mut self,
        from: NodeIndex,
        to: NodeIndex,
        weight: f32,
    ) -> Result<()> {
        self.check_edge(from, to, weight)?;
        debug_assert!(
            self.inner.find_edge(from, to).is_none(),
            "{from:?} -> {to:?} exists"
        );
        self.touch();
        self.inner.add_edge(from, to, weight);
        Ok(())
    }

    /// Refuses an edge `from -> to` with a missing end, a self-loop, or a weight that is not
    /// finite and >= 0.
    fn check_edge(&self, from: NodeIndex, to: NodeIndex, weight: f32) -> Result<()> {
        for n in [from, to] {
            if !self.inner.contains_node(n) {
                return Err(Error::Graph(format!("no node {}", n.index())));
            }
        }
        if from == to {
            return Err(Error::Graph(format!(
                "edge {} -> {} is a self-loop",
                from.index(),
                to.index()
            )));
        }
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(Error::Graph(format!(
                "edge {} -> {}: weight {weight} must be finite and >= 0",
                from.index(),
                to.index()
            )));
        }
        Ok(())
    }

    /// The weight of `from -> to`, if that edge exists.
    pub fn edge_weight(&self, from: NodeIndex, to: NodeIndex) -> Option<f32> {
        self.inner
            .find_edge(from, to)
            .and_then(|e| self.inner.edge_weight(e).copied())
    }

    /// Removes `from -> to`; returns whether it existed.
    pub fn remove_edge(&mut self, from: NodeIndex, to: NodeIndex) -> bool {
        match self.inner.find_edge(from, to) {
            Some(e) => {
                self.touch();
                self.inner.remove_edge(e).is_some()
            }
            None => false,
        }
    }

    /// Removes a node and its edges; returns whether it existed.
    pub fn remove_node(&mut self, n: NodeIndex) -> bool {
        let removed = self.inner.remove_node(n).is_some();
        if removed {
            self.touch();
        }
        removed
    }

    /// Out-edges of `n` as `(edge, target, weight)`.
    pub(crate) fn out_edges(&self, n: NodeIndex) -> Vec<(EdgeIndex, NodeIndex, f32)> {
        self.inner
            .edges(n)
            .map(|e| (e.id(), e.target(), *e.weight()))
            .collect()
    }

    pub(crate) fn remove_edge_id(&mut self, e: EdgeIndex) {
        self.touch();
        self.inner.remove_edge(e);
    }

    /// The node minimising `score(node state)`, if that minimum is `<= within`; ties go to
    /// the lowest id.
    pub fn nearest(&self, score: impl Fn(&[f32]) -> f32, within: f32) -> Option<NodeIndex> {
        let mut best: Option<(NodeIndex, f32)> = None;
        for (n, s) in self.nodes() {
            let d = score(s);
            if d <= within && best.is_none_or(|(_, b)| d < b) {
                best = Some((n, d));
            }
        }
        best.map(|(n, _)| n)
    }

    /// The shortest path `from -> to` by total weight (Dijkstra: petgraph's A* with a zero
    /// heuristic), as its cost and its nodes, both ends included.
    pub fn shortest_path(&self, from: NodeIndex, to: NodeIndex) -> Option<(f32, Vec<NodeIndex>)> {
        if !self.inner.contains_node(from) || !self.inner.contains_node(to) {
            return None;
        }
        petgraph::algo::astar(&self.inner, from, |n| n == to, |e| *e.weight(), |_| 0.0)
    }

    /// The nodes reachable from `from` along edges (`from` first, then in breadth-first
    /// order); empty when `from` is not a node.
    pub fn reachable(&self, from: NodeIndex) -> Vec<NodeIndex> {
        if !self.inner.contains_node(from) {
            return Vec::new();
        }
        let mut bfs = petgraph::visit::Bfs::new(&self.inner, from);
        let mut found = Vec::new();
        while let Some(n) = bfs.next(&self.inner) {
            found.push(n);
        }
        found
    }

    /// The number of weakly connected components (edge directions ignored; an isolated node
    /// is a component of its own).
    pub fn weak_components(&self) -> usize {
        // petgraph's `algo::connected_components` wants compact node indices, which a
        // StableGraph with removed nodes lacks: the same union-find over the node bound,
        // counting one component per node and one fewer per merge.
        let mut sets = UnionFind::new(self.inner.node_bound());
        let mut components = self.node_count();
        for e in self.inner.edge_references() {
            components -= sets.union(e.source().index(), e.target().index()) as usize;
        }
        components
    }

    /// The dimension of the node states (0 for an empty graph).
    pub fn state_dim(&self) -> usize {
        self.nodes().next().map_or(0, |(_, s)| s.len())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn n(i: usize) -> NodeIndex {
        NodeIndex::new(i)
    }

    /// The hand-checked graph:
    ///
    /// ```text
    /// 0 -1-> 1 -1-> 2 -1-> 3
    /// 0 ------2.5-------> 3      (direct)
    /// 0 -0.5-> 4 -0.5-> 2        (0-4-2-3 = 2.0 beats 0-3 = 2.5 and 0-1-2-3 = 3.0)
    /// 3 -0.1-> 0                 (one-way back edge)
    /// ```
    pub(crate) fn hand_graph() -> Graph {
        let mut g = Graph::new();
        for i in 0..5 {
            g.add_node(vec![i as f32, 0.0]);
        }
        for (a, b, w) in [
            (0, 1, 1.0),
            (1, 2, 1.0),
            (2, 3, 1.0),
            (0, 3, 2.5),
            (0, 4, 0.5),
            (4, 2, 0.5),
            (3, 0, 0.1),
        ] {
            g.set_edge(n(a), n(b), w).unwrap();
        }
        g
    }

    #[test]
    fn dijkstra_finds_the_hand_checked_shortest_paths() {
        let g = hand_graph();
        let check = |a: usize, b: usize, cost: f32, path: &[usize]| {
            let (c, p) = g.shortest_path(n(a), n(b)).expect("a path");
            assert!((c - cost).abs() < 1e-6, "{a}->{b}: cost {c}, want {cost}");
            assert_eq!(
                p,
                path.iter().map(|&i| n(i)).collect::<Vec<_>>(),
                "{a}->{b}"
            );
        };
        check(0, 3, 2.0, &[0, 4, 2, 3]);
        check(3, 2, 1.1, &[3, 0, 4, 2]);
        check(2, 2, 0.0, &[2]);
        check(1, 4, 2.6, &[1, 2, 3, 0, 4]);
        check(4, 1, 2.6, &[4, 2, 3, 0, 1]);
        let mut cut = g.clone();
        assert!(cut.remove_edge(n(3), n(0)));
        assert_eq!(cut.shortest_path(n(3), n(0)), None);
        assert!(!cut.remove_edge(n(3), n(0)));
    }

    #[test]
    fn every_change_and_only_a_change_gives_the_graph_a_stamp_no_graph_had() {
        let mut g = hand_graph();
        let mut seen = vec![Graph::new().stamp(), g.stamp()];
        let mut changed = |g: &Graph, what: &str| {
            assert!(
                !seen.contains(&g.stamp()),
                "{what}: stamp {} again",
                g.stamp()
            );
            seen.push(g.stamp());
        };
        let copy = g.clone();
        assert_eq!(copy.stamp(), g.stamp(), "a clone keeps the stamp");
        let new = g.add_node(vec![9.0, 0.0]);
        changed(&g, "add_node");
        g.add_new_edge(new, n(0), 1.0).unwrap();
        changed(&g, "add_new_edge");
        g.set_edge(n(0), new, 1.0).unwrap();
        changed(&g, "set_edge");
        g.set_edge(n(0), new, 2.0).unwrap();
        changed(&g, "set_edge's new weight");
        assert!(g.remove_edge(n(0), new));
        changed(&g, "remove_edge");
        let (e, _, _) = g.out_edges(new)[0];
        g.remove_edge_id(e);
        changed(&g, "remove_edge_id");
        assert!(g.remove_node(new));
        changed(&g, "remove_node");

        let before = g.stamp();
        assert!(!g.remove_edge(n(0), n(2)), "no such edge");
        assert!(!g.remove_node(new), "no such node");
        assert!(g.set_edge(n(1), n(1), 1.0).is_err());
        assert!(g.add_new_edge(n(1), n(2), f32::NAN).is_err());
        let _ = (
            g.shortest_path(n(0), n(3)),
            g.reachable(n(1)),
            g.weak_components(),
        );
        assert_eq!(g.stamp(), before, "no change, no new stamp");

        let mut copy = copy;
        copy.clear();
        changed(&copy, "clear, on the clone");
    }

    #[test]
    fn nearest_respects_the_radius_and_prefers_low_ids_on_ties() {
        let g = hand_graph();
        let d = |s: &[f32]| (s[0] - 1.5).abs();
        assert_eq!(g.nearest(d, 0.5), Some(n(1)));
        assert_eq!(g.nearest(d, 0.4), None);
    }

    #[test]
    fn weak_components_ignore_direction_and_count_isolated_nodes() {
        let mut g = hand_graph();
        assert_eq!(g.weak_components(), 1);
        // 3 -> 0 is one-way: it alone still joins 3 to the rest
        let lone = g.add_node(vec![9.0, 9.0]);
        assert_eq!(g.weak_components(), 2);
        let other = g.add_node(vec![9.5, 9.0]);
        g.set_edge(other, lone, 0.5).unwrap();
        assert_eq!(g.weak_components(), 2);
        // removing node 2 leaves 0-1, 0-3, 0-4 joined through 0; ids keep their gap
        g.remove_node(n(2));
        assert_eq!(g.weak_components(), 2);
        g.remove_node(n(0));
        assert_eq!(g.weak_components(), 4); // 1, 3, 4 apart, and the pair
        assert_eq!(Graph::new().weak_components(), 0);
    }

    #[test]
    fn set_edge_refuses_a_self_loop() {
        let mut g = hand_graph();
        let err = g.set_edge(n(2), n(2), 0.0).unwrap_err().to_string();
        assert!(err.contains("edge 2 -> 2 is a self-loop"), "{err}");
        assert_eq!(g.edge_count(), 7);
    }
}
