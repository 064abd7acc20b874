//! The agent's map: a weighted directed graph whose nodes are states, with the queries the
//! planner needs (nearest node, shortest path) and the file format users read and edit.
//!
//! Node ids are stable: removing a node or an edge never renumbers the others, so ids in an
//! exported file stay valid for hand edits.

use petgraph::stable_graph::{EdgeIndex, StableDiGraph};
use petgraph::visit::{EdgeRef, IntoEdgeReferences};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A node's id (`NodeIndex::new(id)`, `.index()`): the `id` of `graph.json`.
pub use petgraph::stable_graph::NodeIndex;

/// A distance between two states, `d(from, to)`; it may be asymmetric.
pub type Distance<'a> = dyn Fn(&[f32], &[f32]) -> f32 + 'a;

/// The euclidean distance between two states of the same dimension.
pub fn euclidean(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// A weighted directed graph over states.
#[derive(Debug, Clone, Default)]
pub struct Graph {
    inner: StableDiGraph<Vec<f32>, f32>,
}

/// One node of a [`GraphFile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeRecord {
    pub id: usize,
    pub state: Vec<f32>,
}

/// One edge of a [`GraphFile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeRecord {
    pub from: usize,
    pub to: usize,
    pub weight: f32,
}

/// The JSON form of a graph (`graph.json`): what it was built on, its nodes and its edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphFile {
    /// The env variant the states come from.
    pub env: String,
    /// The distance function the weights come from (`true`: the env's euclidean distance).
    pub distance: String,
    pub nodes: Vec<NodeRecord>,
    pub edges: Vec<EdgeRecord>,
}

impl GraphFile {
    /// Parses `graph.json` text (structure only; [`Graph::from_file`] checks the content).
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| {
            // JSON has no NaN or infinity; say so when that is what stopped the parser.
            let line = text.lines().nth(e.line().saturating_sub(1)).unwrap_or("");
            let start = e.column().saturating_sub(3);
            let near: String = line.chars().skip(start).take(12).collect();
            let hint = ["-Infinity", "Infinity", "NaN"]
                .iter()
                .find(|w| near.contains(*w))
                .map_or(String::new(), |w| {
                    format!(" ({w} is not a number in JSON: weights and states must be finite)")
                });
            Error::Graph(format!("not a valid graph file: {e}{hint}"))
        })
    }

    /// The pretty JSON text of the file.
    pub fn to_json(&self) -> String {
        // A GraphFile is plain data (strings, integers, floats, lists): serialising it
        // cannot fail, and serde_json writes non-finite floats as null.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

impl Graph {
    /// Reads and validates `graph.json` text.
    pub fn from_json(text: &str) -> Result<Self> {
        Graph::from_file(&GraphFile::from_json(text)?)
    }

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

    /// Removes every node and edge; ids start again from 0.
    pub fn clear(&mut self) {
        self.inner.clear();
    }

    /// Adds a node and returns its id.
    pub fn add_node(&mut self, state: Vec<f32>) -> NodeIndex {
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

    /// Adds the edge `from -> to` (replacing its weight if it exists).
    pub fn set_edge(&mut self, from: NodeIndex, to: NodeIndex, weight: f32) -> Result<()> {
        for n in [from, to] {
            if !self.inner.contains_node(n) {
                return Err(Error::Graph(format!("no node {}", n.index())));
            }
        }
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(Error::Graph(format!(
                "edge {} -> {}: weight {weight} must be finite and >= 0",
                from.index(),
                to.index()
            )));
        }
        self.inner.update_edge(from, to, weight);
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
            Some(e) => self.inner.remove_edge(e).is_some(),
            None => false,
        }
    }

    /// Removes a node and its edges; returns whether it existed.
    pub fn remove_node(&mut self, n: NodeIndex) -> bool {
        self.inner.remove_node(n).is_some()
    }

    /// Out-edges of `n` as `(edge, target, weight)`.
    pub(crate) fn out_edges(&self, n: NodeIndex) -> Vec<(EdgeIndex, NodeIndex, f32)> {
        self.inner
            .edges(n)
            .map(|e| (e.id(), e.target(), *e.weight()))
            .collect()
    }

    pub(crate) fn remove_edge_id(&mut self, e: EdgeIndex) {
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

    /// The JSON-ready form of the graph.
    pub fn to_file(&self, env: &str, distance: &str) -> GraphFile {
        GraphFile {
            env: env.to_string(),
            distance: distance.to_string(),
            nodes: self
                .nodes()
                .map(|(n, s)| NodeRecord {
                    id: n.index(),
                    state: s.to_vec(),
                })
                .collect(),
            edges: self
                .edges()
                .map(|(a, b, w)| EdgeRecord {
                    from: a.index(),
                    to: b.index(),
                    weight: w,
                })
                .collect(),
        }
    }

    /// Builds a graph from its file form, keeping the file's node ids. Refuses duplicate
    /// ids, states of differing dimension or with non-finite values, edges between unknown
    /// ids, and NaN or negative weights.
    pub fn from_file(file: &GraphFile) -> Result<Self> {
        let mut graph = Graph::new();
        let Some(max_id) = file.nodes.iter().map(|n| n.id).max() else {
            if let Some(e) = file.edges.first() {
                return Err(Error::Graph(format!(
                    "edge {} -> {} in a graph with no nodes",
                    e.from, e.to
                )));
            }
            return Ok(graph);
        };
        if max_id > 10 * file.nodes.len() + 1_000_000 {
            return Err(Error::Graph(format!(
                "node id {max_id} is implausibly large for {} nodes",
                file.nodes.len()
            )));
        }
        let dim = file.nodes[0].state.len();
        let mut present = vec![false; max_id + 1];
        for node in &file.nodes {
            if present[node.id] {
                return Err(Error::Graph(format!("node id {} appears twice", node.id)));
            }
            present[node.id] = true;
            if node.state.len() != dim || dim == 0 {
                return Err(Error::Graph(format!(
                    "node {} has a state of dimension {}, expected {dim} (nonzero)",
                    node.id,
                    node.state.len()
                )));
            }
            if node.state.iter().any(|x| !x.is_finite()) {
                return Err(Error::Graph(format!(
                    "node {} has a non-finite state {:?}",
                    node.id, node.state
                )));
            }
        }
        // Fill ids 0..=max_id in order, then drop the gaps, so that every id is kept.
        let mut states: Vec<Option<&Vec<f32>>> = vec![None; max_id + 1];
        for node in &file.nodes {
            states[node.id] = Some(&node.state);
        }
        for s in &states {
            graph.add_node(s.cloned().unwrap_or_default());
        }
        for (id, s) in states.iter().enumerate() {
            if s.is_none() {
                graph.remove_node(NodeIndex::new(id));
            }
        }
        for e in &file.edges {
            for id in [e.from, e.to] {
                if id > max_id || !present[id] {
                    return Err(Error::Graph(format!(
                        "edge {} -> {} names unknown node {id}",
                        e.from, e.to
                    )));
                }
            }
            graph.set_edge(NodeIndex::new(e.from), NodeIndex::new(e.to), e.weight)?;
        }
        Ok(graph)
    }

    /// The dimension of the node states (0 for an empty graph).
    pub fn state_dim(&self) -> usize {
        self.nodes().next().map_or(0, |(_, s)| s.len())
    }
}

#[cfg(test)]
mod tests {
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
    fn hand_graph() -> Graph {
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
    fn nearest_respects_the_radius_and_prefers_low_ids_on_ties() {
        let g = hand_graph();
        let d = |s: &[f32]| (s[0] - 1.5).abs();
        assert_eq!(g.nearest(d, 0.5), Some(n(1)));
        assert_eq!(g.nearest(d, 0.4), None);
    }

    #[test]
    fn file_round_trip_keeps_ids_after_removal() {
        let mut g = hand_graph();
        g.remove_node(n(1));
        let file = g.to_file("empty-mid", "true");
        assert_eq!(
            file.nodes.iter().map(|r| r.id).collect::<Vec<_>>(),
            vec![0, 2, 3, 4]
        );
        let back = Graph::from_file(&file).unwrap();
        assert_eq!(back.to_file("empty-mid", "true"), file);
        assert_eq!(
            back.shortest_path(n(0), n(3)),
            Some((2.0, vec![n(0), n(4), n(2), n(3)]))
        );
    }

    #[test]
    fn truncated_or_malformed_json_is_refused() {
        let text = hand_graph().to_file("e", "true").to_json();
        assert!(Graph::from_json(&text).is_ok());
        for cut in [0, 1, text.len() / 2, text.len() - 2] {
            let err = Graph::from_json(&text[..cut]).unwrap_err().to_string();
            assert!(err.contains("not a valid graph file"), "{err}");
        }
        let err = Graph::from_json(&text.replace("\"weight\"", "\"cost\""))
            .unwrap_err()
            .to_string();
        assert!(err.contains("cost"), "{err}");
        let err = Graph::from_json(&text.replacen("0.5", "null", 1))
            .unwrap_err()
            .to_string();
        assert!(err.contains("not a valid graph file"), "{err}");
        for bad in ["NaN", "Infinity", "-Infinity"] {
            let err = Graph::from_json(&text.replacen("0.5", bad, 1))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(&format!("{bad} is not a number in JSON")),
                "{bad}: {err}"
            );
        }
    }

    #[test]
    fn invalid_files_are_refused_with_the_reason() {
        let good = hand_graph().to_file("e", "true");
        let cases: Vec<(GraphFile, &str)> = vec![
            {
                let mut f = good.clone();
                f.edges.push(EdgeRecord {
                    from: 0,
                    to: 9,
                    weight: 1.0,
                });
                (f, "unknown node 9")
            },
            {
                let mut f = good.clone();
                f.edges[0].weight = f32::NAN;
                (f, "must be finite")
            },
            {
                let mut f = good.clone();
                f.edges[0].weight = -1.0;
                (f, "must be finite and >= 0")
            },
            {
                let mut f = good.clone();
                f.nodes[2].state = vec![1.0, 2.0, 3.0];
                (f, "dimension 3, expected 2")
            },
            {
                let mut f = good.clone();
                f.nodes[1].id = 0;
                (f, "appears twice")
            },
        ];
        for (file, want) in cases {
            let err = Graph::from_file(&file).unwrap_err().to_string();
            assert!(err.contains(want), "{err:?} should mention {want:?}");
        }
    }
}
