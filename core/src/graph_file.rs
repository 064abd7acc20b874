//! The graph file format (`graph.json`, the `graph` of snapshots and checkpoints): what a
//! graph was built on, its nodes and its edges, as users read and edit them.
//!
//! The format is apart from the type it holds: [`GraphFile`] is plain data, parsed by
//! [`GraphFile::from_json`] (structure only) and turned into a [`Graph`] by
//! [`GraphFile::to_graph`], the one place its content is checked. [`GraphFile::from_graph`]
//! is the way back; a graph's own file always loads.
//!
//! ```text
//! { "env": "oneline-mid", "distance": "true",
//!   "nodes": [ { "id": 0, "state": [1.0, 4.5] }, ... ],
//!   "edges": [ { "from": 0, "to": 1, "weight": 0.7 }, ... ] }
//! ```
//!
//! Node ids are the graph's ([`NodeIndex::index`]), gaps included; edges are listed in the
//! graph's edge order, each `(from, to)` at most once and never `from == to`.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::distance::DistanceKind;
use crate::error::{Error, Result};
use crate::graph::{Graph, NodeIndex};

/// One node of a [`GraphFile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeRecord {
    /// The node's id in the graph ([`NodeIndex::index`]).
    pub id: usize,
    /// The node's state: its goal, then its observation where nodes keep one
    /// ([`EnvSpec::node`](crate::env::EnvSpec::node)).
    pub state: Vec<f32>,
}

/// One edge of a [`GraphFile`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeRecord {
    /// The id of the node the edge leaves.
    pub from: usize,
    /// The id of the node the edge enters.
    pub to: usize,
    /// `d(from, to)` when the edge was made, in the unit of [`GraphFile::distance`], or a
    /// hand edit's weight; `>= 0`.
    pub weight: f32,
}

/// The JSON form of a graph (`graph.json`): what it was built on, its nodes and its edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphFile {
    /// The env variant the states come from.
    pub env: String,
    /// The distance the weights come from (`"true"`: the env's euclidean distance; `"critic"`,
    /// `"ensemble"`, `"distributional"`: learned, in steps). Planning on the graph uses it.
    pub distance: DistanceKind,
    /// The nodes, each id at most once.
    pub nodes: Vec<NodeRecord>,
    /// The edges, in the graph's edge order, each `(from, to)` at most once.
    pub edges: Vec<EdgeRecord>,
}

impl GraphFile {
    /// Parses `graph.json` text (structure only; [`GraphFile::to_graph`] checks the content).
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
            Error::GraphJson { hint, source: e }
        })
    }

    /// The pretty JSON text of the file.
    pub fn to_json(&self) -> String {
        // A GraphFile is plain data (strings, integers, floats, lists): serialising it
        // cannot fail, and serde_json writes non-finite floats as null.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parses and checks `graph.json` text: the file and its graph.
    pub fn read(text: &str) -> Result<(Self, Graph)> {
        let file = GraphFile::from_json(text)?;
        let graph = file.to_graph()?;
        Ok((file, graph))
    }

    /// The file form of `graph`, built on `env` with weights from `distance`: nodes in id
    /// order, edges in the graph's edge order.
    pub fn from_graph(graph: &Graph, env: &str, distance: DistanceKind) -> Self {
        GraphFile {
            env: env.to_string(),
            distance,
            nodes: graph
                .nodes()
                .map(|(n, s)| NodeRecord {
                    id: n.index(),
                    state: s.to_vec(),
                })
                .collect(),
            edges: graph
                .edges()
                .map(|(a, b, w)| EdgeRecord {
                    from: a.index(),
                    to: b.index(),
                    weight: w,
                })
                .collect(),
        }
    }

    /// The graph the file holds, keeping the file's node ids and edge order. Refuses
    /// duplicate ids, states of differing dimension or with non-finite values, edges between
    /// unknown ids, self-loops, an edge listed twice, and NaN or negative weights; the
    /// message names the node or edge (edge entries count from 0 in `edges`).
    pub fn to_graph(&self) -> Result<Graph> {
        let mut graph = Graph::new();
        let Some(max_id) = self.nodes.iter().map(|n| n.id).max() else {
            if let Some(e) = self.edges.first() {
                return Err(Error::Graph(format!(
                    "edge {} -> {} in a graph with no nodes",
                    e.from, e.to
                )));
            }
            return Ok(graph);
        };
        if max_id > 10 * self.nodes.len() + 1_000_000 {
            return Err(Error::Graph(format!(
                "node id {max_id} is implausibly large for {} nodes",
                self.nodes.len()
            )));
        }
        let dim = self.nodes[0].state.len();
        let mut present = vec![false; max_id + 1];
        for node in &self.nodes {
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
        for node in &self.nodes {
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
        // The entry where each (from, to) was first listed.
        let mut listed: HashMap<(usize, usize), usize> = HashMap::with_capacity(self.edges.len());
        for (entry, e) in self.edges.iter().enumerate() {
            for id in [e.from, e.to] {
                if id > max_id || !present[id] {
                    return Err(Error::Graph(format!(
                        "edge {} -> {} names unknown node {id}",
                        e.from, e.to
                    )));
                }
            }
            if e.from == e.to {
                return Err(Error::Graph(format!(
                    "edge {} -> {} is a self-loop (entry {entry})",
                    e.from, e.to
                )));
            }
            if let Some(first) = listed.insert((e.from, e.to), entry) {
                return Err(Error::Graph(format!(
                    "edge {} -> {} appears twice (entries {first} and {entry})",
                    e.from, e.to
                )));
            }
            graph.set_edge(NodeIndex::new(e.from), NodeIndex::new(e.to), e.weight)?;
        }
        Ok(graph)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::tests::hand_graph;

    fn n(i: usize) -> NodeIndex {
        NodeIndex::new(i)
    }

    fn file_of(g: &Graph) -> GraphFile {
        GraphFile::from_graph(g, "e", DistanceKind::True)
    }

    #[test]
    fn file_round_trip_keeps_ids_after_removal() {
        let mut g = hand_graph();
        g.remove_node(n(1));
        let file = GraphFile::from_graph(&g, "empty-mid", DistanceKind::True);
        assert_eq!(
            file.nodes.iter().map(|r| r.id).collect::<Vec<_>>(),
            vec![0, 2, 3, 4]
        );
        let back = file.to_graph().unwrap();
        assert_eq!(
            GraphFile::from_graph(&back, "empty-mid", DistanceKind::True),
            file
        );
        assert_eq!(
            back.shortest_path(n(0), n(3)),
            Some((2.0, vec![n(0), n(4), n(2), n(3)]))
        );
    }

    #[test]
    fn the_field_names_and_their_order_are_the_format() {
        let mut g = Graph::new();
        let a = g.add_node(vec![1.0, 2.0]);
        let b = g.add_node(vec![3.0, 4.0]);
        g.set_edge(a, b, 0.5).unwrap();
        let text = serde_json::to_string(&GraphFile::from_graph(
            &g,
            "oneline-mid",
            DistanceKind::Critic,
        ))
        .unwrap();
        assert_eq!(
            text,
            r#"{"env":"oneline-mid","distance":"critic","nodes":[{"id":0,"state":[1.0,2.0]},{"id":1,"state":[3.0,4.0]}],"edges":[{"from":0,"to":1,"weight":0.5}]}"#
        );
        let (file, back) = GraphFile::read(&text).unwrap();
        assert_eq!(file.env, "oneline-mid");
        assert_eq!(file.distance, DistanceKind::Critic);
        // the distance is typed: a name that is no kind is refused, naming the kinds
        let e = GraphFile::read(&text.replace("critic", "oracle")).unwrap_err();
        let e = format!("{:#}", anyhow::Error::new(e));
        assert!(
            e.contains("unknown variant `oracle`") && e.contains("ensemble"),
            "{e}"
        );
        assert_eq!(back.edge_weight(a, b), Some(0.5));
    }

    #[test]
    fn truncated_or_malformed_json_is_refused() {
        let text = file_of(&hand_graph()).to_json();
        assert!(GraphFile::read(&text).is_ok());
        // with its source, as the CLI prints it: the parser's message names the field
        let err = |text: &str| {
            format!(
                "{:#}",
                anyhow::Error::new(GraphFile::read(text).unwrap_err())
            )
        };
        for cut in [0, 1, text.len() / 2, text.len() - 2] {
            let e = err(&text[..cut]);
            assert!(e.contains("not a valid graph file"), "{e}");
        }
        let e = err(&text.replace("\"weight\"", "\"cost\""));
        assert!(e.contains("cost"), "{e}");
        let e = err(&text.replacen("0.5", "null", 1));
        assert!(e.contains("not a valid graph file"), "{e}");
        for bad in ["NaN", "Infinity", "-Infinity"] {
            let e = err(&text.replacen("0.5", bad, 1));
            assert!(
                e.contains(&format!("{bad} is not a number in JSON")),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn invalid_files_are_refused_with_the_reason() {
        let good = file_of(&hand_graph());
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
                (f, "node id 0 appears twice")
            },
        ];
        for (file, want) in cases {
            let err = file.to_graph().unwrap_err().to_string();
            assert!(err.contains(want), "{err:?} should mention {want:?}");
        }
    }

    /// The hand graph's file with the edge `from -> to` inserted at entry `at`.
    fn with_edge(at: usize, from: usize, to: usize) -> GraphFile {
        let mut f = file_of(&hand_graph());
        f.edges.insert(
            at,
            EdgeRecord {
                from,
                to,
                weight: 0.25,
            },
        );
        f
    }

    #[test]
    fn an_edge_listed_twice_or_a_self_loop_is_refused_naming_the_entries() {
        let edges = file_of(&hand_graph()).edges;
        assert_eq!((edges[5].from, edges[5].to), (4, 2));
        // entry 5 is 4 -> 2: listed again at the end (entry 7), or before it (entry 1)
        for (f, want) in [
            (
                with_edge(7, 4, 2),
                "edge 4 -> 2 appears twice (entries 5 and 7)",
            ),
            (
                with_edge(1, 4, 2),
                "edge 4 -> 2 appears twice (entries 1 and 6)",
            ),
            (with_edge(2, 3, 3), "edge 3 -> 3 is a self-loop (entry 2)"),
        ] {
            let err = f.to_graph().unwrap_err().to_string();
            assert!(err.contains(want), "{err:?} should mention {want:?}");
        }
        // the reverse of an edge is another edge
        assert_eq!(with_edge(7, 2, 4).to_graph().unwrap().edge_count(), 8);
    }
}
