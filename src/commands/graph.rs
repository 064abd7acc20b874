//! `hgb graph`: statistics and hand edits of graph files (`graph.json`, or a snapshot's
//! graph exported by `hgb view`).
//!
//! Every edit reads a file, validates it with [`GraphFile::read`], changes the graph and
//! writes a new file atomically (never the input: none edits in place). Node ids are the
//! file's: removing a node or an edge never renumbers the others, and the edges keep their
//! order, so the new file differs from the old one by exactly the edit.

use std::collections::HashSet;
use std::fmt;
use std::path::Path;

use hgb_core::distance::{Distance, DistanceKind};
use hgb_core::graph::{Graph, NodeIndex};
use hgb_core::graph_file::GraphFile;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::picture::env::EnvPicture;

/// A graph file, read and validated.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The graph.
    pub graph: Graph,
    /// The file's `env` field.
    pub env: String,
    /// The file's `distance` field.
    pub distance: DistanceKind,
}

impl Loaded {
    /// The file form of `graph` with the `env` and `distance` of this file.
    pub fn file_of(&self, graph: &Graph) -> GraphFile {
        GraphFile::from_graph(graph, &self.env, self.distance)
    }
}

/// Reads and validates a graph file, or the graph of a snapshot file
/// (`RUN/snapshots/episode-NNNN.json`: the graph as it was after that episode); a file that
/// is neither is refused with the reason it is not a valid graph, and its path.
pub fn read(path: &Path) -> Result<Loaded> {
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    let wrap = |source| Error::GraphFile {
        path: path.to_path_buf(),
        source,
    };
    let (file, graph) = match GraphFile::read(&text) {
        Ok(read) => read,
        Err(not_a_graph) => match crate::picture::snapshot::Snapshot::read(path) {
            Ok((snap, graph)) => (snap.graph, graph),
            Err(_) => return Err(wrap(not_a_graph)),
        },
    };
    Ok(Loaded {
        graph,
        env: file.env,
        distance: file.distance,
    })
}

/// Writes `graph` as a graph file at `out`, atomically, with the `env` and `distance` of
/// `like`. Refuses to write over `input` (the file the graph was read from).
pub fn write(out: &Path, input: &Path, like: &Loaded, graph: &Graph) -> Result<()> {
    if same_file(out, input) {
        return Err(Error::Edit(format!(
            "--out {} is the input file; edits never change a file in place, choose another name",
            out.display()
        )));
    }
    let file = like.file_of(graph);
    crate::run::dir::write_atomic(out, file.to_json().as_bytes())
}

/// Whether two paths name the same existing file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    a.canonicalize()
        .ok()
        .zip(b.canonicalize().ok())
        .is_some_and(|(a, b)| a == b)
}

/// An edge as it appears in reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EdgeInfo {
    pub from: usize,
    pub to: usize,
    pub weight: f32,
}

/// `min / mean / max` of some numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

impl Spread {
    fn of(values: impl IntoIterator<Item = f64>) -> Option<Spread> {
        let (mut n, mut sum, mut min, mut max) = (0usize, 0.0, f64::INFINITY, f64::NEG_INFINITY);
        for v in values {
            n += 1;
            sum += v;
            min = min.min(v);
            max = max.max(v);
        }
        (n > 0).then(|| Spread {
            min,
            mean: sum / n as f64,
            max,
        })
    }
}

impl fmt::Display for Spread {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "min {} / mean {:.2} / max {}",
            self.min, self.mean, self.max
        )
    }
}

/// What `hgb graph show` reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    pub env: String,
    pub distance: DistanceKind,
    pub nodes: usize,
    pub edges: usize,
    /// Edges whose reverse edge is missing.
    pub one_way_edges: usize,
    /// Nodes with no edge in or out.
    pub isolated_nodes: usize,
    /// Weakly connected components (direction ignored).
    pub components: usize,
    pub out_degree: Option<Spread>,
    pub in_degree: Option<Spread>,
    pub weight: Option<Spread>,
    /// The env the walls were checked against, if any.
    pub walls_of: Option<String>,
    /// The edges that cross one of its walls (with an env).
    pub crossing_walls: Option<Vec<EdgeInfo>>,
}

/// The statistics of `loaded`, and with an env the edges that cross its walls.
pub fn stats(loaded: &Loaded, env: Option<&EnvPicture>) -> Result<Stats> {
    let graph = &loaded.graph;
    let ids: Vec<NodeIndex> = graph.nodes().map(|(n, _)| n).collect();
    let slot = |n: NodeIndex| ids.binary_search(&n).ok();
    let mut out_deg = vec![0usize; ids.len()];
    let mut in_deg = vec![0usize; ids.len()];
    let pairs: HashSet<(NodeIndex, NodeIndex)> = graph.edges().map(|(a, b, _)| (a, b)).collect();
    let mut one_way = 0;
    for (a, b, _) in graph.edges() {
        let (Some(i), Some(j)) = (slot(a), slot(b)) else {
            continue;
        };
        out_deg[i] += 1;
        in_deg[j] += 1;
        one_way += !pairs.contains(&(b, a)) as usize;
    }
    let crossing = env.map(|env| crossing_walls(graph, env)).transpose()?;
    Ok(Stats {
        env: loaded.env.clone(),
        distance: loaded.distance,
        nodes: graph.node_count(),
        edges: graph.edge_count(),
        one_way_edges: one_way,
        isolated_nodes: (0..ids.len())
            .filter(|&i| out_deg[i] == 0 && in_deg[i] == 0)
            .count(),
        components: graph.weak_components(),
        out_degree: Spread::of(out_deg.iter().map(|&d| d as f64)),
        in_degree: Spread::of(in_deg.iter().map(|&d| d as f64)),
        weight: Spread::of(graph.edges().map(|(_, _, w)| f64::from(w))),
        walls_of: env.map(|e| e.name.clone()),
        crossing_walls: crossing,
    })
}

impl fmt::Display for Stats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "graph of {} (distance {}): {} nodes, {} edges ({} one-way)",
            self.env, self.distance, self.nodes, self.edges, self.one_way_edges
        )?;
        if let (Some(o), Some(i)) = (&self.out_degree, &self.in_degree) {
            writeln!(f, "out-degree {o}")?;
            writeln!(f, "in-degree  {i}")?;
        }
        if let Some(w) = &self.weight {
            writeln!(
                f,
                "weights    min {:.3} / mean {:.3} / max {:.3}",
                w.min, w.mean, w.max
            )?;
        }
        writeln!(
            f,
            "{} isolated nodes, {} weakly connected components",
            self.isolated_nodes, self.components
        )?;
        match (&self.walls_of, &self.crossing_walls) {
            (Some(env), Some(edges)) => {
                writeln!(f, "edges crossing a wall of {env}: {}", edges.len())?;
                for e in edges {
                    writeln!(f, "  {} -> {}  weight {}", e.from, e.to, e.weight)?;
                }
            }
            _ => writeln!(
                f,
                "(pass --env VARIANT to list the edges that cross its walls)"
            )?,
        }
        Ok(())
    }
}

/// A node's state as a point of `env`; refuses a graph whose states are not 2-D.
/// For each edge of `graph`, in [`Graph::edges`] order (the file's), whether its straight
/// segment, between its nodes' first two numbers (their `(x, y)`), meets a wall of `env`
/// ([`EnvPicture::crosses`]); refuses a graph whose states have fewer than two numbers.
/// `hgb graph`, `hgb render` and `hgb view` all mark the crossing edges by it.
pub fn wall_crossings(graph: &Graph, env: &EnvPicture) -> Result<Vec<bool>> {
    env.crossings(graph)
}

/// The edges whose straight segment meets a wall of `env` ([`wall_crossings`]), in the
/// file's order.
pub fn crossing_walls(graph: &Graph, env: &EnvPicture) -> Result<Vec<EdgeInfo>> {
    let crossing = wall_crossings(graph, env)?;
    Ok(graph
        .edges()
        .zip(crossing)
        .filter(|&(_, crosses)| crosses)
        .map(|((a, b, weight), _)| EdgeInfo {
            from: a.index(),
            to: b.index(),
            weight,
        })
        .collect())
}

fn node(graph: &Graph, id: usize) -> Result<NodeIndex> {
    let n = NodeIndex::new(id);
    match graph.state(n) {
        Some(_) => Ok(n),
        None => Err(Error::Edit(format!("the graph has no node {id}"))),
    }
}

/// Removes the edge `from -> to` (and `to -> from` too with `both`); returns the edges
/// removed. Refuses an edge that is not there, naming the reverse edge when that one is.
pub fn remove_edge(graph: &mut Graph, from: usize, to: usize, both: bool) -> Result<Vec<EdgeInfo>> {
    let (a, b) = (node(graph, from)?, node(graph, to)?);
    let Some(weight) = graph.edge_weight(a, b) else {
        let hint = if graph.edge_weight(b, a).is_some() {
            format!(" (the edge {to} -> {from} is; edges are directed)")
        } else {
            String::new()
        };
        return Err(Error::Edit(format!(
            "there is no edge {from} -> {to}{hint}"
        )));
    };
    graph.remove_edge(a, b);
    let mut removed = vec![EdgeInfo { from, to, weight }];
    if both && let Some(w) = graph.edge_weight(b, a) {
        graph.remove_edge(b, a);
        removed.push(EdgeInfo {
            from: to,
            to: from,
            weight: w,
        });
    }
    Ok(removed)
}

/// Adds the edge `from -> to` with `weight`, by default `d(from, to)`, `d` being the
/// distance the graph's weights come from. Refuses an edge that is already there, a loop,
/// and a weight that is not finite and >= 0.
pub fn add_edge(
    graph: &mut Graph,
    from: usize,
    to: usize,
    weight: Option<f32>,
    d: &dyn Distance,
) -> Result<EdgeInfo> {
    let (a, b) = (node(graph, from)?, node(graph, to)?);
    if a == b {
        return Err(Error::Edit(format!("an edge {from} -> {from} is a loop")));
    }
    if let Some(w) = graph.edge_weight(a, b) {
        return Err(Error::Edit(format!(
            "the edge {from} -> {to} already exists (weight {w}); remove it first to change it"
        )));
    }
    let weight = match weight {
        Some(w) => w,
        None => {
            let (sa, sb) = (graph.state(a), graph.state(b));
            match sa.zip(sb) {
                Some((x, y)) => d.one(x, y)?,
                None => f32::NAN,
            }
        }
    };
    graph.set_edge(a, b, weight)?;
    Ok(EdgeInfo { from, to, weight })
}

/// Removes node `id` and its edges; returns how many edges went with it. The other nodes
/// keep their ids.
pub fn remove_node(graph: &mut Graph, id: usize) -> Result<usize> {
    let n = node(graph, id)?;
    let edges = graph.edges().filter(|&(a, b, _)| a == n || b == n).count();
    graph.remove_node(n);
    Ok(edges)
}

/// Removes every edge that crosses a wall of `env` (the oracle cleanup); returns them.
pub fn prune_walls(graph: &mut Graph, env: &EnvPicture) -> Result<Vec<EdgeInfo>> {
    let crossing = crossing_walls(graph, env)?;
    for e in &crossing {
        graph.remove_edge(NodeIndex::new(e.from), NodeIndex::new(e.to));
    }
    Ok(crossing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hgb_core::graph::euclidean;
    use hgb_envs::{Point, PointEnv};

    /// Nodes either side of oneline's wall (0, 5)-(8, 5), and beyond its end at x = 8.
    fn hand_graph() -> Graph {
        let mut g = Graph::new();
        for s in [
            [1.0, 4.7], // 0: below the wall
            [1.0, 5.3], // 1: above it
            [1.6, 4.7], // 2: below
            [8.4, 4.8], // 3: right of the wall's end
            [8.4, 5.2], // 4: right of the wall's end
            [7.4, 4.8], // 5: below, near the end (5 -> 4 meets the wall at x = 7.9)
        ] {
            g.add_node(s.to_vec());
        }
        let n = NodeIndex::new;
        for (a, b) in [
            (0, 1),
            (1, 0),
            (0, 2),
            (2, 0),
            (2, 1),
            (3, 4),
            (4, 3),
            (5, 4),
            (4, 5),
        ] {
            let w = euclidean(g.state(n(a)).unwrap(), g.state(n(b)).unwrap());
            g.set_edge(n(a), n(b), w).unwrap();
        }
        g
    }

    fn pairs(g: &Graph) -> Vec<(usize, usize)> {
        g.edges().map(|(a, b, _)| (a.index(), b.index())).collect()
    }

    #[test]
    fn prune_walls_removes_exactly_the_edges_that_cross_a_wall() {
        let env = PointEnv::variant("oneline-far").unwrap();
        let picture = EnvPicture::of(&env);
        let mut g = hand_graph();
        let before = pairs(&g);
        let removed = prune_walls(&mut g, &picture).unwrap();
        let removed: Vec<(usize, usize)> = removed.iter().map(|e| (e.from, e.to)).collect();
        // the oracle: every edge whose segment crosses_wall, and only those
        let state = |i: usize| {
            Point::from_f32_slice(hand_graph().state(NodeIndex::new(i)).unwrap()).unwrap()
        };
        let want: Vec<(usize, usize)> = before
            .iter()
            .copied()
            .filter(|&(a, b)| env.crosses_wall(state(a), state(b)))
            .collect();
        assert_eq!(removed, want);
        assert_eq!(removed, vec![(0, 1), (1, 0), (2, 1), (5, 4), (4, 5)]);
        let kept: Vec<(usize, usize)> = before.into_iter().filter(|e| !want.contains(e)).collect();
        assert_eq!(pairs(&g), kept);
        assert!(crossing_walls(&g, &picture).unwrap().is_empty());
        // on an env without walls nothing crosses
        let empty = EnvPicture::of(&PointEnv::variant("empty-far").unwrap());
        assert!(prune_walls(&mut hand_graph(), &empty).unwrap().is_empty());
    }

    #[test]
    fn edits_change_exactly_what_they_name() {
        let mut g = hand_graph();
        let removed = remove_edge(&mut g, 0, 2, false).unwrap();
        assert_eq!(removed.len(), 1);
        assert_eq!(g.edge_count(), hand_graph().edge_count() - 1);
        assert!(
            g.edge_weight(NodeIndex::new(2), NodeIndex::new(0))
                .is_some()
        );
        let err = remove_edge(&mut g, 0, 2, false).unwrap_err().to_string();
        assert!(
            err.contains("no edge 0 -> 2") && err.contains("2 -> 0 is"),
            "{err}"
        );
        assert_eq!(remove_edge(&mut g, 3, 4, true).unwrap().len(), 2);
        assert!(
            remove_edge(&mut g, 0, 9, false)
                .unwrap_err()
                .to_string()
                .contains("no node 9")
        );

        let added = add_edge(&mut g, 0, 2, None, &euclidean).unwrap();
        assert!((added.weight - 0.6).abs() < 1e-6);
        let err = add_edge(&mut g, 0, 2, Some(1.0), &euclidean)
            .unwrap_err()
            .to_string();
        assert!(err.contains("already exists"), "{err}");
        for bad in [f32::NAN, -1.0] {
            let err = add_edge(&mut g, 3, 5, Some(bad), &euclidean)
                .unwrap_err()
                .to_string();
            assert!(err.contains("must be finite and >= 0"), "{err}");
        }
        assert!(
            add_edge(&mut g, 3, 3, None, &euclidean)
                .unwrap_err()
                .to_string()
                .contains("loop")
        );

        let edges = g.edge_count();
        assert_eq!(remove_node(&mut g, 4).unwrap(), 2);
        assert_eq!(g.edge_count(), edges - 2);
        let ids: Vec<usize> = g.nodes().map(|(n, _)| n.index()).collect();
        assert_eq!(ids, vec![0, 1, 2, 3, 5]);
    }

    #[test]
    fn stats_count_degrees_components_and_crossings() {
        let loaded = Loaded {
            graph: hand_graph(),
            env: "oneline-far".into(),
            distance: DistanceKind::True,
        };
        let env = EnvPicture::of(&PointEnv::variant("oneline-far").unwrap());
        let s = stats(&loaded, Some(&env)).unwrap();
        assert_eq!((s.nodes, s.edges, s.one_way_edges), (6, 9, 1));
        assert_eq!((s.isolated_nodes, s.components), (0, 2));
        let out = s.out_degree.unwrap();
        assert_eq!((out.min, out.max), (1.0, 2.0));
        assert!((out.mean - 1.5).abs() < 1e-12);
        assert_eq!(s.crossing_walls.as_ref().unwrap().len(), 5);
        let text = s.to_string();
        assert!(
            text.contains("edges crossing a wall of oneline-far: 5"),
            "{text}"
        );
        assert!(text.contains("2 -> 1"), "{text}");
        let plain = stats(&loaded, None).unwrap();
        assert!(plain.crossing_walls.is_none());
        assert!(plain.to_string().contains("--env"));
    }
}
