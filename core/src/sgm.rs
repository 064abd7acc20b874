//! Sparse Graphical Memory: the graph built online from visited states with the
//! two-way-consistency (TWC) criterion (thesis eqs. 12-13, 16).

use petgraph::stable_graph::NodeIndex;
use serde::{Deserialize, Serialize};

use crate::distance::{Distance, all_pairs};
use crate::edits::{Caps, GraphEdit, Vetoes, same};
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
    /// What a rebuild offers the graph: every state of the replay buffer (the SPEC's), or a
    /// uniform sample of every state the run has stored, collection included
    /// ([`crate::reservoir`]), which does not forget the oldest as the buffer does.
    pub rebuild_from: RebuildFrom,
    /// States the reservoir keeps (with `rebuild_from = "reservoir"`).
    pub reservoir_capacity: usize,
    /// A rebuild offers the graph's current nodes first, then the states of `rebuild_from`:
    /// with a distance that does not change (`true`) no node is forgotten (the FIFO buffer
    /// forgets the places the agent stopped visiting), and the nodes stay where they were,
    /// so that cleanup's removals counted against them (`planner.keep_removed_after`) meet
    /// the same edges again. A learned distance changes between rebuilds, and TWC under the
    /// new one can find a kept node redundant: it goes (hgb-plus with the critic on
    /// hooks-far lost about 500 of some 800 nodes in one rebuild). The edges are made anew,
    /// as in every rebuild. Off (the SPEC's): the graph is made from the states alone.
    pub rebuild_keeps_nodes: bool,
    /// With `rebuild_keeps_nodes`: how many rebuilds in a row a node is kept through while
    /// its state is not among the states the rebuild offers (it has left the buffer, or the
    /// reservoir), so that the graph can shrink again; absent (the default): kept for good.
    pub kept_node_rebuilds: Option<usize>,
    /// How close (both ways, as in TWC's test) a state must be to an end of an edge that
    /// cleanup or a hand edit removed for the removal to hold for it: its strikes, its veto
    /// and the edges a hand edit removes now. Absent (the default): `tau`. With the learned
    /// kinds' defaults `tau` equals `max_distance`, so the two ends of any two-way edge are
    /// within `tau` of each other, and a removal holds for every edge between the two
    /// neighbourhoods, which overlap: one veto cuts the edges around both ends. Below 0 (no
    /// distance is), a removal holds for the very states of its ends only: for its two
    /// nodes, through the rebuilds that keep them (`rebuild_keeps_nodes`).
    pub veto_tau: Option<f32>,
}

/// Where [`SgmConfig::rebuild_from`] takes the states of a rebuild from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RebuildFrom {
    /// Every state a transition in the replay buffer starts or ends in (the SPEC's; the
    /// default).
    #[default]
    Buffer,
    /// The reservoir's uniform sample of every state stored in the run
    /// ([`SgmConfig::reservoir_capacity`] of them).
    Reservoir,
}

impl Default for SgmConfig {
    fn default() -> Self {
        SgmConfig {
            tau: 0.4,
            max_distance: 1.0,
            knn: None,
            clip_twc: false,
            rebuild_from: RebuildFrom::Buffer,
            reservoir_capacity: 10_000,
            rebuild_keeps_nodes: false,
            kept_node_rebuilds: None,
            veto_tau: None,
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
        check(
            self.reservoir_capacity >= 1,
            "sgm.reservoir_capacity",
            self.reservoir_capacity,
            "must be >= 1",
        )?;
        if let Some(t) = self.veto_tau {
            check(t.is_finite(), "sgm.veto_tau", t, "must be finite when set")?;
        }
        if let Some(n) = self.kept_node_rebuilds {
            check(
                self.rebuild_keeps_nodes,
                "sgm.kept_node_rebuilds",
                n,
                "needs sgm.rebuild_keeps_nodes = true (without it no node is kept)",
            )?;
        }
        Ok(())
    }

    /// The threshold of a removed edge's places ([`SgmConfig::veto_tau`], else `tau`).
    pub fn veto_tau(&self) -> f32 {
        self.veto_tau.unwrap_or(self.tau)
    }
}

/// What [`Sgm::consider`] did with a state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Considered {
    /// The state became this new node.
    Added(NodeIndex),
    /// The state was redundant with this node and was not added.
    Redundant(NodeIndex),
    /// The state is the same node as one a hand edit removed, and was not added.
    Vetoed,
}

impl Considered {
    /// The node that stands for the state: the new one or the one it was redundant with.
    pub fn node(self) -> Option<NodeIndex> {
        match self {
            Considered::Added(n) | Considered::Redundant(n) => Some(n),
            Considered::Vetoed => None,
        }
    }
}

/// The distances between the graph's nodes, kept as the graph grows so that a candidate
/// costs one batch of `2 N + 1` distances (to and from every node, and to itself) however
/// the TWC test goes. `d[i][j] = d(node i, node j)` in the order of `ids`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DistanceTable {
    /// The node ids, in [`Graph::nodes`] order.
    ids: Vec<usize>,
    /// Row `i`: the distances from node `i` to every node.
    d: Vec<Vec<f32>>,
    /// `d[i][i]`, side by side: the TWC test reads every node's first, and a row each is a
    /// cache miss each (most of an offer's time in a 1,000-node memory).
    diag: Vec<f32>,
}

impl DistanceTable {
    /// The table of the nodes `ids` with the rows `d` (`d[i][j] = d(node i, node j)`).
    pub fn new(ids: Vec<usize>, d: Vec<Vec<f32>>) -> Self {
        let diag = d
            .iter()
            .enumerate()
            .map(|(i, row)| row.get(i).copied().unwrap_or(f32::NAN))
            .collect();
        DistanceTable { ids, d, diag }
    }

    /// The node ids, in [`Graph::nodes`] order.
    pub fn ids(&self) -> &[usize] {
        &self.ids
    }

    /// Row `i`: the distances from node `i` to every node.
    pub fn rows(&self) -> &[Vec<f32>] {
        &self.d
    }

    /// Whether the table is the one of `graph`'s nodes.
    fn fits(&self, graph: &Graph) -> bool {
        self.ids.len() == graph.node_count()
            && self.diag.len() == self.ids.len()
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
        Ok(DistanceTable::new(ids, all_pairs(&states, d)?))
    }
}

/// The graph and the rule that grows it.
#[derive(Debug, Clone, Default)]
pub struct Sgm {
    config: SgmConfig,
    graph: Graph,
    /// The node-to-node distances of `graph`; `None` when an edit made them unknown.
    table: Option<DistanceTable>,
    /// What hand edits keep out of the graph, or in it ([`crate::edits`]).
    vetoes: Vetoes,
    /// With [`SgmConfig::kept_node_rebuilds`]: the nodes kept by the rebuilds in a row that
    /// did not offer their states, and how many (nodes not named: none).
    unseen: Unseen,
}

/// Nodes (their states) and the rebuilds in a row that kept them without offering them.
pub type Unseen = Vec<(Vec<f32>, usize)>;

/// A state's bits, to find it among others exactly.
fn bits(state: &[f32]) -> Vec<u32> {
    state.iter().map(|x| x.to_bits()).collect()
}

impl Sgm {
    /// An empty memory.
    pub fn new(config: SgmConfig) -> Self {
        Sgm {
            config,
            graph: Graph::new(),
            table: Some(DistanceTable::default()),
            vetoes: Vetoes::default(),
            unseen: Unseen::new(),
        }
    }

    /// A memory holding an existing (say, hand-edited) graph; its node-to-node distances
    /// are computed when the next state is offered.
    pub fn with_graph(config: SgmConfig, graph: Graph) -> Self {
        Sgm {
            config,
            graph,
            table: None,
            vetoes: Vetoes::default(),
            unseen: Unseen::new(),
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

    /// Removes node `n` and its edges, keeping the node-to-node distances of the others.
    pub fn remove_node(&mut self, n: NodeIndex) -> bool {
        if let Some(t) = &mut self.table
            && let Some(i) = t.ids.iter().position(|&id| id == n.index())
        {
            t.ids.remove(i);
            t.d.remove(i);
            t.diag.remove(i);
            for row in &mut t.d {
                row.remove(i);
            }
        }
        self.graph.remove_node(n)
    }

    /// Removes the `edges` (cleanup), in order, and counts each removal against the places
    /// it joins: once cleanup has removed an edge between the same two places `keep_after`
    /// times, it stays removed through the growth and rebuilds to come, as a hand edit's
    /// removal does (`planner.keep_removed_after`). Returns the edges that were there. On an
    /// error (of the distance the places are compared with) nothing has changed.
    pub fn remove_edges_counted(
        &mut self,
        edges: &[(NodeIndex, NodeIndex)],
        keep_after: usize,
        caps: Caps,
        d: &dyn Distance,
    ) -> Result<Vec<(NodeIndex, NodeIndex)>> {
        let mut vetoes = self.vetoes.clone();
        let mut removed = Vec::new();
        for &(from, to) in edges {
            let (Some(a), Some(b)) = (self.graph.state(from), self.graph.state(to)) else {
                continue;
            };
            if self.graph.edge_weight(from, to).is_none() || removed.contains(&(from, to)) {
                continue;
            }
            if vetoes.strike(a, b, self.config.veto_tau(), caps.strikes, d)? >= keep_after {
                vetoes.forbid_edge(a, b, caps.kept);
            }
            removed.push((from, to));
        }
        self.vetoes = vetoes;
        for &(from, to) in &removed {
            self.graph.remove_edge(from, to);
        }
        Ok(removed)
    }

    /// Clears the count of cleanup's removals between the places the edge `from -> to`
    /// joins, both ways: the edge was travelled (`planner.removals_in_a_row`).
    pub fn clear_strikes(
        &mut self,
        from: NodeIndex,
        to: NodeIndex,
        d: &dyn Distance,
    ) -> Result<()> {
        let (Some(a), Some(b)) = (self.graph.state(from), self.graph.state(to)) else {
            return Ok(());
        };
        let tau = self.config.veto_tau();
        self.vetoes.clear_strike(a, b, tau, d)?;
        self.vetoes.clear_strike(b, a, tau, d)?;
        Ok(())
    }

    /// The standing vetoes of the hand edits so far (and of the cleanups kept for good).
    pub fn vetoes(&self) -> &Vetoes {
        &self.vetoes
    }

    /// Sets the vetoes without applying them (a resumed run's graph already has them).
    pub fn set_vetoes(&mut self, vetoes: Vetoes) {
        self.vetoes = vetoes;
    }

    /// The nodes the last rebuilds kept without offering their states, with how many rebuilds
    /// in a row did so ([`SgmConfig::kept_node_rebuilds`]), in the graph's node order.
    pub fn unseen(&self) -> &Unseen {
        &self.unseen
    }

    /// Sets what [`Sgm::unseen`] returns (a resumed run's).
    pub fn set_unseen(&mut self, unseen: Unseen) {
        self.unseen = unseen;
    }

    /// Applies a hand edit to the graph now and keeps its veto for the growth and rebuilds
    /// to come (the rules are [`crate::edits`]'s). The edit's states must be of the graph's
    /// dimension ([`GraphEdit::validate`]).
    pub fn edit(&mut self, edit: &GraphEdit, d: &dyn Distance) -> Result<()> {
        match edit {
            GraphEdit::RemoveNode { state } => {
                for (n, _) in self.same_nodes(state, self.config.tau, d)? {
                    self.remove_node(n);
                }
            }
            GraphEdit::RemoveEdge { from, to, both } => {
                let tau = self.config.veto_tau();
                let us = self.same_nodes(from, tau, d)?;
                let vs = self.same_nodes(to, tau, d)?;
                for &(u, _) in &us {
                    for &(v, _) in &vs {
                        self.graph.remove_edge(u, v);
                        if *both {
                            self.graph.remove_edge(v, u);
                        }
                    }
                }
            }
            GraphEdit::AddEdge { from, to, weight } => self.add_edge(from, to, *weight, d)?,
        }
        self.vetoes.record(edit);
        Ok(())
    }

    /// The nodes that are the same node as `state` (equal, or within `tau` both ways), each
    /// with `max(d(n, state), d(state, n))`, in id order: one batch of `2 N` distances.
    fn same_nodes(
        &self,
        state: &[f32],
        tau: f32,
        d: &dyn Distance,
    ) -> Result<Vec<(NodeIndex, f32)>> {
        let nodes: Vec<(NodeIndex, &[f32])> = self.graph.nodes().collect();
        let mut pairs: Vec<(&[f32], &[f32])> = nodes.iter().map(|&(_, w)| (w, state)).collect();
        pairs.extend(nodes.iter().map(|&(_, w)| (state, w)));
        let ds = d.batch(&pairs)?;
        let n = nodes.len();
        Ok(nodes
            .iter()
            .enumerate()
            .filter(|&(i, &(_, w))| same(w, state, ds[i], ds[n + i], tau))
            .map(|(i, &(id, _))| (id, ds[i].max(ds[n + i])))
            .collect())
    }

    /// Adds `from -> to` between the nodes the two states are the same as (the nearest of
    /// each; nothing when either has none, or both are the one node), weighted `weight` or
    /// the distance between those nodes.
    fn add_edge(
        &mut self,
        from: &[f32],
        to: &[f32],
        weight: Option<f32>,
        d: &dyn Distance,
    ) -> Result<()> {
        let nearest = |v: Vec<(NodeIndex, f32)>| {
            v.into_iter()
                .reduce(|a, b| if b.1 < a.1 { b } else { a })
                .map(|(n, _)| n)
        };
        let (Some(a), Some(b)) = (
            nearest(self.same_nodes(from, self.config.tau, d)?),
            nearest(self.same_nodes(to, self.config.tau, d)?),
        ) else {
            return Ok(());
        };
        if a == b {
            return Ok(());
        }
        let w = match weight {
            Some(w) => w,
            None => {
                let (sa, sb) = (self.graph.state(a), self.graph.state(b));
                let (Some(sa), Some(sb)) = (sa, sb) else {
                    return Ok(());
                };
                d.one(sa, sb)?
            }
        };
        self.graph.set_edge(a, b, w)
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
        // with hand edits, the states they name: to and from each (none without edits)
        let anchors = self.vetoes.anchors();
        pairs.extend(anchors.iter().map(|&a| (s, a)));
        pairs.extend(anchors.iter().map(|&a| (a, s)));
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
            let self_d = table.diag[i];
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
        let na = anchors.len();
        // removed nodes are the same node within tau; a removed edge's ends within veto_tau
        let removed_nodes = self.vetoes.nodes.len();
        let near: Vec<bool> = (0..na)
            .map(|k| {
                same(
                    s,
                    anchors[k],
                    ds[2 * n + 1 + k],
                    ds[2 * n + 1 + na + k],
                    if k < removed_nodes {
                        tau
                    } else {
                        self.config.veto_tau()
                    },
                )
            })
            .collect();
        if near[..removed_nodes].contains(&true) {
            self.table = Some(table);
            return Ok(Considered::Vetoed);
        }
        let (out_ok, in_ok) = match self.allowed_edges(&nodes, from_s, to_s, &near, d) {
            Ok(ok) => ok,
            Err(e) => {
                self.table = Some(table);
                return Err(e);
            }
        };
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
        table.diag.push(self_s);
        table.ids.push(new.index());
        self.table = Some(table);
        let max = self.config.max_distance;
        for (i, &node) in ids.iter().enumerate() {
            // Weights are distances (finite, >= 0 for a sane d); the graph refuses others.
            if from_s[i] < max && out_ok[i] {
                let _ = self.graph.add_new_edge(new, node, from_s[i]);
            }
            if to_s[i] < max && in_ok[i] {
                let _ = self.graph.add_new_edge(node, new, to_s[i]);
                self.keep_nearest(node);
            }
        }
        self.keep_nearest(new);
        Ok(Considered::Added(new))
    }

    /// Which of a candidate `s`'s edges the removed edges leave: `(out_ok, in_ok)`, whether
    /// `s -> node i` and `node i -> s` may be made. `near[k]` says whether `s` is the same
    /// node as anchor `k` ([`Vetoes::anchors`]). Only when `s` is the same node as one end of
    /// a removed edge does this cost a batch: the other end against the nodes within
    /// `max_distance` of `s`.
    fn allowed_edges(
        &self,
        nodes: &[(NodeIndex, &[f32])],
        from_s: &[f32],
        to_s: &[f32],
        near: &[bool],
        d: &dyn Distance,
    ) -> Result<(Vec<bool>, Vec<bool>)> {
        let n = nodes.len();
        let (mut out_ok, mut in_ok) = (vec![true; n], vec![true; n]);
        let first = self.vetoes.nodes.len();
        // (node i, is it s's out-edge, the state node i must not be the same node as)
        let mut checks: Vec<(usize, bool, &[f32])> = Vec::new();
        let max = self.config.max_distance;
        for (j, (from, to)) in self.vetoes.removed_edges().enumerate() {
            let (near_from, near_to) = (near[first + 2 * j], near[first + 2 * j + 1]);
            if !(near_from || near_to) {
                continue;
            }
            for i in 0..n {
                if near_from && from_s[i] < max {
                    checks.push((i, true, to.as_slice()));
                }
                if near_to && to_s[i] < max {
                    checks.push((i, false, from.as_slice()));
                }
            }
        }
        if checks.is_empty() {
            return Ok((out_ok, in_ok));
        }
        let pairs: Vec<(&[f32], &[f32])> = checks
            .iter()
            .flat_map(|&(i, _, t)| [(nodes[i].1, t), (t, nodes[i].1)])
            .collect();
        let ds = d.batch(&pairs)?;
        for (k, &(i, out, t)) in checks.iter().enumerate() {
            if same(
                nodes[i].1,
                t,
                ds[2 * k],
                ds[2 * k + 1],
                self.config.veto_tau(),
            ) {
                if out {
                    out_ok[i] = false;
                } else {
                    in_ok[i] = false;
                }
            }
        }
        Ok((out_ok, in_ok))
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

    /// Rebuilds the graph from scratch by offering `states` in order, after the current
    /// nodes with `rebuild_keeps_nodes` (edges removed by cleanup come back; hand edits'
    /// vetoes hold, and their added edges are made again), less those kept through
    /// `kept_node_rebuilds` rebuilds already without their states among `states`. A state
    /// equal to the one offered just before it is skipped: the graph has not changed since,
    /// so it would be redundant again (a transition's end is the next one's start).
    pub fn rebuild<'s>(
        &mut self,
        states: impl IntoIterator<Item = &'s [f32]>,
        d: &dyn Distance,
    ) -> Result<()> {
        let states: Vec<&[f32]> = states.into_iter().collect();
        let (kept, unseen) = self.kept_by_a_rebuild(&states);
        self.graph.clear();
        self.table = Some(DistanceTable::default());
        for s in &kept {
            self.consider(s, d)?;
        }
        let mut previous: Option<&[f32]> = None;
        for s in states {
            if previous != Some(s) {
                self.consider(s, d)?;
            }
            previous = Some(s);
        }
        for (from, to, weight) in self.vetoes.added.clone() {
            self.add_edge(&from, &to, weight, d)?;
        }
        // a kept node the rebuild found redundant is gone, and so is its count (nothing to
        // look up without kept_node_rebuilds: no counts)
        if !unseen.is_empty() {
            let nodes: std::collections::HashSet<Vec<u32>> =
                self.graph.nodes().map(|(_, s)| bits(s)).collect();
            self.unseen = unseen
                .into_iter()
                .filter(|(s, _)| nodes.contains(&bits(s)))
                .collect();
        } else {
            self.unseen = unseen;
        }
        Ok(())
    }

    /// The nodes a rebuild offering `states` keeps, in the graph's order, and those of them
    /// not among `states` with the rebuilds in a row that kept them so (this one included).
    fn kept_by_a_rebuild(&self, states: &[&[f32]]) -> (Vec<Vec<f32>>, Unseen) {
        if !self.config.rebuild_keeps_nodes {
            return (Vec::new(), Unseen::new());
        }
        let nodes = self.graph.nodes().map(|(_, s)| s.to_vec());
        let Some(limit) = self.config.kept_node_rebuilds else {
            return (nodes.collect(), Unseen::new());
        };
        let offered: std::collections::HashSet<Vec<u32>> = states.iter().map(|s| bits(s)).collect();
        let before: std::collections::HashMap<Vec<u32>, usize> =
            self.unseen.iter().map(|(s, n)| (bits(s), *n)).collect();
        let mut unseen = Unseen::new();
        let kept = nodes
            .filter(|s| {
                let key = bits(s);
                if offered.contains(&key) {
                    return true;
                }
                let n = before.get(&key).copied().unwrap_or(0) + 1;
                if n > limit {
                    return false;
                }
                unseen.push((s.clone(), n));
                true
            })
            .collect();
        (kept, unseen)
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
                Considered::Vetoed => panic!("vetoed {s:?} with no hand edits"),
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

    /// An SGM (tau 0.4, max_distance 1) grown from points on the x axis.
    fn line(xs: &[f32]) -> Sgm {
        let mut sgm = Sgm::new(SgmConfig::default());
        rebuild(&mut sgm, xs);
        sgm
    }

    /// The edges as `(from x, to x, weight)`, sorted.
    fn edges(sgm: &Sgm) -> Vec<(f32, f32, f32)> {
        let x = |n| sgm.graph().state(n).unwrap()[0];
        let mut e: Vec<_> = sgm
            .graph()
            .edges()
            .map(|(a, b, w)| (x(a), x(b), w))
            .collect();
        e.sort_by(|a, b| a.partial_cmp(b).unwrap());
        e
    }

    fn rebuild(sgm: &mut Sgm, xs: &[f32]) {
        let states: Vec<Vec<f32>> = xs.iter().map(|&x| vec![x]).collect();
        sgm.rebuild(states.iter().map(Vec::as_slice), &euclid)
            .unwrap();
    }

    #[test]
    fn a_removed_edge_stays_out_through_a_rebuild_onto_nearby_states() {
        let mut sgm = line(&[0.0, 0.5, 1.0, 1.5]);
        assert_eq!(edges(&sgm).len(), 6);
        let edit = GraphEdit::RemoveEdge {
            from: vec![0.5],
            to: vec![1.0],
            both: false,
        };
        sgm.edit(&edit, &euclid).unwrap();
        let without = [
            (0.0, 0.5, 0.5),
            (0.5, 0.0, 0.5),
            (1.0, 0.5, 0.5),
            (1.0, 1.5, 0.5),
            (1.5, 1.0, 0.5),
        ];
        assert_eq!(edges(&sgm), without);
        // new nodes 1/16 from the old ones (exact in binary) are the same nodes (tau 0.4):
        // still no 0.5625 -> 1.0625
        rebuild(&mut sgm, &[0.0625, 0.5625, 1.0625, 1.5625]);
        let shifted: Vec<_> = without
            .iter()
            .map(|&(a, b, w)| (a + 0.0625, b + 0.0625, w))
            .collect();
        let got = edges(&sgm);
        assert_eq!(got.len(), shifted.len(), "{got:?}");
        for (g, s) in got.iter().zip(&shifted) {
            assert!(
                (g.0 - s.0).abs() < 1e-6 && (g.1 - s.1).abs() < 1e-6,
                "{got:?}"
            );
        }
        // far from both ends, the same pair of distances makes its edges
        rebuild(&mut sgm, &[3.0, 3.5]);
        assert_eq!(edges(&sgm), [(3.0, 3.5, 0.5), (3.5, 3.0, 0.5)]);
    }

    #[test]
    fn a_removed_edge_holds_for_the_states_within_veto_tau_of_its_ends() {
        let edit = GraphEdit::RemoveEdge {
            from: vec![0.5],
            to: vec![1.0],
            both: false,
        };
        let with_veto_tau = |t: f32| {
            let mut sgm = Sgm::new(SgmConfig {
                veto_tau: Some(t),
                ..SgmConfig::default()
            });
            rebuild(&mut sgm, &[0.0, 0.5, 1.0, 1.5]);
            sgm.edit(&edit, &euclid).unwrap();
            sgm
        };
        // Wider than the nodes' spacing (0.5), the places of 0.5 -> 1.0 are {0, 0.5, 1} and
        // {0.5, 1, 1.5}: one removal takes every edge among them, both ways, but two.
        let wide = with_veto_tau(0.6);
        assert_eq!(edges(&wide), [(0.5, 0.0, 0.5), (1.5, 1.0, 0.5)]);
        // Narrower than the shift of the rebuild's states (1/16), the removal holds for its
        // nodes only: 0.5625 -> 1.0625 is made again (tau alone, 0.4, keeps it out).
        let mut narrow = with_veto_tau(0.05);
        assert_eq!(edges(&narrow).len(), 5);
        rebuild(&mut narrow, &[0.0625, 0.5625, 1.0625, 1.5625]);
        assert_eq!(edges(&narrow).len(), 6);
        assert!(edges(&narrow).contains(&(0.5625, 1.0625, 0.5)));
        // Below 0, for the very states only: a rebuild onto them keeps the edge out, one
        // onto states a 1/1024 away does not.
        let mut exact = with_veto_tau(-1.0);
        rebuild(&mut exact, &[0.0, 0.5, 1.0, 1.5]);
        assert!(!edges(&exact).contains(&(0.5, 1.0, 0.5)));
        assert_eq!(edges(&exact).len(), 5);
        rebuild(&mut exact, &[0.0, 0.5 - 1.0 / 1024.0, 1.0, 1.5]);
        assert_eq!(edges(&exact).len(), 6);
        let nan = SgmConfig {
            veto_tau: Some(f32::NAN),
            ..SgmConfig::default()
        };
        let message = nan.validate().unwrap_err().to_string();
        assert!(message.contains("sgm.veto_tau"), "{message}");
    }

    #[test]
    fn the_kept_table_is_the_graph_s_after_growth_and_a_removed_node() {
        // d(s, s) = s: every node's own distance differs, as a learned one's does
        let d = |a: &[f32], b: &[f32]| (a[0] - b[0]).abs() + a[0];
        let mut sgm = Sgm::new(SgmConfig::default());
        for x in [1.0, 2.0, 3.0, 4.0] {
            assert!(matches!(sgm.consider(&[x], &d), Ok(Considered::Added(_))));
        }
        let third = sgm.graph().nodes().nth(2).map(|(n, _)| n).unwrap();
        assert!(sgm.remove_node(third));
        assert!(matches!(sgm.consider(&[5.0], &d), Ok(Considered::Added(_))));
        // the new node took the removed one's index: the table keeps its own order
        let table = sgm.table().unwrap();
        let x = |id: usize| sgm.graph().state(NodeIndex::new(id)).unwrap()[0];
        let xs: Vec<f32> = table.ids().iter().map(|&id| x(id)).collect();
        assert_eq!(xs, [1.0, 2.0, 4.0, 5.0]);
        for (i, row) in table.rows().iter().enumerate() {
            let want: Vec<f32> = xs.iter().map(|&b| d(&[xs[i]], &[b])).collect();
            assert_eq!(*row, want, "row {i}");
        }
        assert_eq!(table.diag, xs, "d(s, s) = s");
    }

    #[test]
    fn a_removed_node_goes_with_its_edges_and_no_state_near_it_comes_back() {
        let mut sgm = line(&[0.0, 0.5, 1.0, 1.5]);
        sgm.edit(&GraphEdit::RemoveNode { state: vec![1.0] }, &euclid)
            .unwrap();
        assert_eq!(
            edges(&sgm),
            [(0.0, 0.5, 0.5), (0.5, 0.0, 0.5)],
            "1.5 is 1.0 from 0.5: no edge (max_distance 1)"
        );
        // the kept distance table is still the graph's
        let table = sgm.table().unwrap().clone();
        assert_eq!(table, DistanceTable::of(sgm.graph(), &euclid).unwrap());
        assert_eq!(sgm.consider(&[0.95], &euclid).unwrap(), Considered::Vetoed);
        assert!(matches!(
            sgm.consider(&[1.45], &euclid).unwrap(),
            Considered::Redundant(_)
        ));
        rebuild(&mut sgm, &[0.0, 0.5, 1.0, 1.5, 1.05, 2.0]);
        let xs: Vec<f32> = sgm.graph().nodes().map(|(_, s)| s[0]).collect();
        assert_eq!(xs, [0.0, 0.5, 1.5, 2.0]);
    }

    #[test]
    fn an_added_edge_is_made_again_after_a_rebuild_and_an_opposite_edit_undoes_it() {
        let mut sgm = line(&[0.0, 0.5, 1.0, 1.5]);
        let add = GraphEdit::AddEdge {
            from: vec![0.0],
            to: vec![1.5],
            weight: None,
        };
        sgm.edit(&add, &euclid).unwrap();
        assert!(edges(&sgm).contains(&(0.0, 1.5, 1.5)));
        rebuild(&mut sgm, &[0.1, 0.6, 1.1, 1.6]);
        assert!(edges(&sgm).contains(&(0.1, 1.6, 1.5)), "{:?}", edges(&sgm));
        // a given weight is kept as given
        let heavy = GraphEdit::AddEdge {
            from: vec![0.1],
            to: vec![1.1],
            weight: Some(7.0),
        };
        sgm.edit(&heavy, &euclid).unwrap();
        assert!(edges(&sgm).contains(&(0.1, 1.1, 7.0)));
        let remove = GraphEdit::RemoveEdge {
            from: vec![0.0],
            to: vec![1.5],
            both: false,
        };
        sgm.edit(&remove, &euclid).unwrap();
        rebuild(&mut sgm, &[0.0, 0.5, 1.0, 1.5]);
        let e = edges(&sgm);
        assert!(!e.iter().any(|&(a, b, _)| a == 0.0 && b == 1.5), "{e:?}");
        assert!(e.contains(&(0.0, 1.0, 7.0)), "{e:?}");
    }

    #[test]
    fn without_edits_the_candidate_batch_is_unchanged() {
        use std::cell::RefCell;
        let sizes = RefCell::new(Vec::new());
        let counting = |pairs: &[(&[f32], &[f32])]| {
            sizes.borrow_mut().push(pairs.len());
            pairs.iter().map(|(a, b)| euclid(a, b)).collect::<Vec<_>>()
        };
        struct Counting<F>(F);
        impl<F: Fn(&[(&[f32], &[f32])]) -> Vec<f32>> Distance for Counting<F> {
            fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
                Ok((self.0)(pairs))
            }
        }
        let d = Counting(counting);
        let mut sgm = Sgm::new(SgmConfig::default());
        for x in [0.0, 0.5, 1.0] {
            sgm.consider(&[x], &d).unwrap();
        }
        assert_eq!(*sizes.borrow(), [1, 3, 5]);
        sgm.edit(&GraphEdit::RemoveNode { state: vec![5.0] }, &d)
            .unwrap();
        sizes.borrow_mut().clear();
        sgm.consider(&[1.5], &d).unwrap();
        assert_eq!(*sizes.borrow(), [7 + 2]);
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
            ..SgmConfig::default()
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
    fn a_rebuild_that_keeps_nodes_forgets_none_and_remakes_their_edges() {
        // 2.0 is not among the rebuild's states: the SPEC's rebuild loses it
        let mut plain = line(&[0.0, 0.5, 1.0, 1.5, 2.0]);
        rebuild(&mut plain, &[0.0, 0.5, 1.0]);
        assert_eq!(plain.graph().node_count(), 3);
        let mut keeping = Sgm::new(SgmConfig {
            rebuild_keeps_nodes: true,
            ..Default::default()
        });
        rebuild(&mut keeping, &[0.0, 0.5, 1.0, 1.5, 2.0]);
        let all = edges(&keeping);
        assert_eq!(all.len(), 8, "{all:?}");
        keeping.remove_edge(NodeIndex::new(3), NodeIndex::new(4));
        // the old nodes first, in place; a new state (3.0) adds a node; 0.25 is redundant
        rebuild(&mut keeping, &[0.0, 0.25, 3.0]);
        let xs: Vec<f32> = keeping.graph().nodes().map(|(_, s)| s[0]).collect();
        assert_eq!(xs, [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]);
        // the removed edge is made again, and 2.0 <-> 3.0 (weight 1.0) is not below MAXDIST
        assert_eq!(edges(&keeping), all);
    }

    #[test]
    fn a_kept_node_goes_after_its_rebuilds_without_its_state_and_a_seen_one_starts_again() {
        let mut sgm = Sgm::new(SgmConfig {
            rebuild_keeps_nodes: true,
            kept_node_rebuilds: Some(2),
            ..Default::default()
        });
        let xs = |sgm: &Sgm| -> Vec<f32> { sgm.graph().nodes().map(|(_, s)| s[0]).collect() };
        rebuild(&mut sgm, &[0.0, 0.5, 1.0, 1.5]);
        assert!(sgm.unseen().is_empty());
        // 1.0 and 1.5 left the states: kept through two rebuilds, counted
        rebuild(&mut sgm, &[0.0, 0.5]);
        assert_eq!(xs(&sgm), [0.0, 0.5, 1.0, 1.5]);
        assert_eq!(sgm.unseen(), &vec![(vec![1.0], 1), (vec![1.5], 1)]);
        // 1.5 comes back among the states: its count starts again
        rebuild(&mut sgm, &[0.0, 0.5, 1.5]);
        assert_eq!(xs(&sgm), [0.0, 0.5, 1.0, 1.5]);
        assert_eq!(sgm.unseen(), &vec![(vec![1.0], 2)]);
        // a third rebuild without 1.0: gone
        rebuild(&mut sgm, &[0.0, 0.5]);
        assert_eq!(xs(&sgm), [0.0, 0.5, 1.5]);
        assert_eq!(sgm.unseen(), &vec![(vec![1.5], 1)]);
        // without the limit, as before: kept for good, nothing counted
        let mut forever = Sgm::new(SgmConfig {
            rebuild_keeps_nodes: true,
            ..Default::default()
        });
        rebuild(&mut forever, &[0.0, 0.5, 1.0]);
        for _ in 0..5 {
            rebuild(&mut forever, &[0.0]);
        }
        assert_eq!(xs(&forever), [0.0, 0.5, 1.0]);
        assert!(forever.unseen().is_empty());
        let bad = SgmConfig {
            kept_node_rebuilds: Some(2),
            ..Default::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("sgm.kept_node_rebuilds"), "{err}");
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
