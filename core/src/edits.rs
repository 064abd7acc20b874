//! Hand edits of HGB-DDPG's graph while it trains, and the vetoes that keep them.
//!
//! An edit names nodes by their states, not their ids: a rebuild makes new nodes (and ids)
//! from the replay buffer, and an edit must outlive it. Two states are *the same node* when
//! they are equal or within `tau` of each other both ways, `d(a, b) <= tau` and
//! `d(b, a) <= tau`: SGM's own test of redundancy, with the one node as the only witness.
//! A removed node then stays removed: no state that is the same node as it becomes a node
//! again, by growth or rebuild. A removed edge `a -> b` stays removed: no edge `u -> v` is
//! made with `u` the same node as `a` and `v` the same node as `b`, where for a removed
//! edge's ends (and cleanup's strikes) "the same" is within `sgm.veto_tau` when it is set
//! ([`crate::sgm::SgmConfig::veto_tau`]). An added edge is made
//! at once, and again after every rebuild, between the nodes its two states are the same
//! as (the nearest such); cleanup can still remove it when the agent fails on it.

use serde::{Deserialize, Serialize};

use crate::distance::Distance;
use crate::error::{Error, Result};

/// One change to the graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum GraphEdit {
    /// Removes `from -> to`, and `to -> from` too when `both`, and keeps them out.
    RemoveEdge {
        /// A state of the edge's start node.
        from: Vec<f32>,
        /// A state of the edge's end node.
        to: Vec<f32>,
        /// Remove the reverse edge too (default `false`).
        #[serde(default)]
        both: bool,
    },
    /// Adds `from -> to` with `weight`, or the graph's distance between the two nodes when
    /// absent.
    AddEdge {
        /// A state of the edge's start node.
        from: Vec<f32>,
        /// A state of the edge's end node.
        to: Vec<f32>,
        /// The edge's weight, finite and `>= 0`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        weight: Option<f32>,
    },
    /// Removes the node at `state` with its edges, and keeps it out.
    RemoveNode {
        /// A state of the node.
        state: Vec<f32>,
    },
}

impl GraphEdit {
    /// The states the edit names.
    pub fn states(&self) -> Vec<&[f32]> {
        match self {
            GraphEdit::RemoveEdge { from, to, .. } | GraphEdit::AddEdge { from, to, .. } => {
                vec![from, to]
            }
            GraphEdit::RemoveNode { state } => vec![state],
        }
    }

    /// Refuses states that are not of dimension `dim` or not finite, and a weight that is
    /// negative or not finite.
    pub fn validate(&self, dim: usize) -> Result<()> {
        for s in self.states() {
            if s.len() != dim {
                return Err(Error::Graph(format!(
                    "an edit names a state of dimension {}, but the graph's states have {dim}",
                    s.len()
                )));
            }
            if s.iter().any(|x| !x.is_finite()) {
                return Err(Error::Graph(format!(
                    "an edit names the state {s:?}, which is not finite"
                )));
            }
        }
        if let GraphEdit::AddEdge {
            weight: Some(w), ..
        } = self
            && !(w.is_finite() && *w >= 0.0)
        {
            return Err(Error::Graph(format!(
                "an added edge's weight must be finite and >= 0, not {w}"
            )));
        }
        Ok(())
    }
}

/// An edit as a run applies it: before the training episode `episode` (0-based), after the
/// one before it. A line of `edits.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Edit {
    /// The training episode (0-based) the edit is applied before.
    pub episode: usize,
    /// The change.
    #[serde(flatten)]
    pub edit: GraphEdit,
}

/// Parses `edits.jsonl`: one [`Edit`] per line, episodes in order; blank lines are skipped.
/// A line that does not parse is refused with its number.
pub fn parse_jsonl(text: &str) -> Result<Vec<Edit>> {
    let mut edits: Vec<Edit> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let edit: Edit = serde_json::from_str(line).map_err(|e| {
            Error::Graph(format!("line {} of the edits is not an edit: {e}", i + 1))
        })?;
        if let Some(last) = edits.last()
            && edit.episode < last.episode
        {
            return Err(Error::Graph(format!(
                "line {} of the edits is for episode {}, after one for episode {}: the \
                 episodes must not decrease",
                i + 1,
                edit.episode,
                last.episode
            )));
        }
        edits.push(edit);
    }
    Ok(edits)
}

/// `edits` as `edits.jsonl` lines, each ending in a newline.
pub fn to_jsonl(edits: &[Edit]) -> Result<String> {
    let mut text = String::new();
    for e in edits {
        text.push_str(&serde_json::to_string(e).map_err(Error::json("writing an edit"))?);
        text.push('\n');
    }
    Ok(text)
}

/// How much of cleanup's record [`Vetoes`] holds: at most `strikes` counts
/// ([`Vetoes::strikes`]) and `kept` removals kept for good ([`Vetoes::kept`]), the oldest
/// forgotten past each (`planner.max_strikes`, `planner.max_kept_removals`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Caps {
    /// Strikes counted at once.
    pub strikes: usize,
    /// Removals kept for good at once.
    pub kept: usize,
}

/// The standing consequences of the edits so far, which the SGM keeps as it grows and
/// rebuilds the graph.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Vetoes {
    /// The states of removed nodes.
    pub nodes: Vec<Vec<f32>>,
    /// Removed edges, `(from, to)`.
    pub edges: Vec<(Vec<f32>, Vec<f32>)>,
    /// Added edges, `(from, to, weight)`.
    pub added: Vec<(Vec<f32>, Vec<f32>, Option<f32>)>,
    /// Cleanup's removals counted towards a veto (`planner.keep_removed_after`): `(from, to,
    /// times)`, the states of the first removal between those places; oldest first, at most
    /// [`Caps::strikes`] (each costs four distances at every removal, and a long run removes
    /// edges between ever new places).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub strikes: Vec<(Vec<f32>, Vec<f32>, usize)>,
    /// Cleanup's removals kept for good (`planner.keep_removed_after`), `(from, to)`, oldest
    /// first, at most [`Caps::kept`]: each is compared with every candidate node, and past
    /// the cap the oldest is forgotten (its edge may be made again, and cleanup removes it again
    /// if it is still infeasible). Hand edits' removals (`edges`) are never forgotten.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kept: Vec<(Vec<f32>, Vec<f32>)>,
}

impl Vetoes {
    /// The vetoes of `edits`, in order.
    pub fn of<'e>(edits: impl IntoIterator<Item = &'e GraphEdit>) -> Self {
        let mut v = Vetoes::default();
        for e in edits {
            v.record(e);
        }
        v
    }

    /// Adds the veto of `edit`. A later edit undoes an earlier opposite one of the same
    /// states: adding an edge lifts its removal, and removing an edge drops its addition.
    pub fn record(&mut self, edit: &GraphEdit) {
        match edit {
            GraphEdit::RemoveEdge { from, to, both } => {
                let mut pairs = vec![(from.clone(), to.clone())];
                if *both {
                    pairs.push((to.clone(), from.clone()));
                }
                self.added
                    .retain(|(f, t, _)| !pairs.iter().any(|(a, b)| a == f && b == t));
                self.edges.extend(pairs);
            }
            GraphEdit::AddEdge { from, to, weight } => {
                self.edges.retain(|(f, t)| !(f == from && t == to));
                self.kept.retain(|(f, t)| !(f == from && t == to));
                self.added.push((from.clone(), to.clone(), *weight));
            }
            GraphEdit::RemoveNode { state } => self.nodes.push(state.clone()),
        }
    }

    /// Forbids the edge `from -> to` (a cleanup's removal kept for good), once; past `cap`
    /// of them, the oldest is forgotten.
    pub fn forbid_edge(&mut self, from: &[f32], to: &[f32], cap: usize) {
        if !self.removed_edges().any(|(f, t)| f == from && t == to) {
            if self.kept.len() >= cap {
                self.kept.remove(0);
            }
            self.kept.push((from.to_vec(), to.to_vec()));
        }
    }

    /// Every removed edge that stays out: the hand edits' (`edges`), then cleanup's kept
    /// ones (`kept`).
    pub fn removed_edges(&self) -> impl Iterator<Item = &(Vec<f32>, Vec<f32>)> {
        self.edges.iter().chain(&self.kept)
    }

    /// Counts a removal of the edge `from -> to` against the strike of the same places (both
    /// ends the same as its ends: equal, or within `tau` both ways under `d`), or a new one
    /// (past `cap` of them, the oldest is forgotten); returns that strike's count.
    pub fn strike(
        &mut self,
        from: &[f32],
        to: &[f32],
        tau: f32,
        cap: usize,
        d: &dyn Distance,
    ) -> Result<usize> {
        Ok(match self.find_strike(from, to, tau, d)? {
            Some(i) => {
                self.strikes[i].2 += 1;
                self.strikes[i].2
            }
            None => {
                if self.strikes.len() >= cap {
                    self.strikes.remove(0);
                }
                self.strikes.push((from.to_vec(), to.to_vec(), 1));
                1
            }
        })
    }

    /// Drops the strike of the places `from -> to` joins, if any (the edge was travelled:
    /// `planner.removals_in_a_row`); returns whether there was one.
    pub fn clear_strike(
        &mut self,
        from: &[f32],
        to: &[f32],
        tau: f32,
        d: &dyn Distance,
    ) -> Result<bool> {
        let found = self.find_strike(from, to, tau, d)?;
        if let Some(i) = found {
            self.strikes.remove(i);
        }
        Ok(found.is_some())
    }

    /// The strike of the same places as `from -> to`: both ends the same as its ends (equal,
    /// or within `tau` both ways under `d`). One batch of four distances per strike.
    fn find_strike(
        &self,
        from: &[f32],
        to: &[f32],
        tau: f32,
        d: &dyn Distance,
    ) -> Result<Option<usize>> {
        if self.strikes.is_empty() {
            return Ok(None);
        }
        let pairs: Vec<(&[f32], &[f32])> = self
            .strikes
            .iter()
            .flat_map(|(f, t, _)| [(f.as_slice(), from), (from, f), (t.as_slice(), to), (to, t)])
            .collect();
        let ds = d.batch(&pairs)?;
        Ok(self.strikes.iter().enumerate().position(|(i, (f, t, _))| {
            let k = &ds[4 * i..4 * i + 4];
            same(f, from, k[0], k[1], tau) && same(t, to, k[2], k[3], tau)
        }))
    }

    /// Whether there are none (and no strike is counted).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
            && self.edges.is_empty()
            && self.kept.is_empty()
            && self.added.is_empty()
            && self.strikes.is_empty()
    }

    /// The states a candidate node is compared with: the removed nodes, then each removed
    /// edge's `from` and `to` ([`Vetoes::removed_edges`]).
    pub(crate) fn anchors(&self) -> Vec<&[f32]> {
        let mut a: Vec<&[f32]> = self.nodes.iter().map(Vec::as_slice).collect();
        for (from, to) in self.removed_edges() {
            a.push(from);
            a.push(to);
        }
        a
    }
}

/// Whether `a` and `b` are the same node: equal, or within `tau` both ways (`ab = d(a, b)`,
/// `ba = d(b, a)`).
pub(crate) fn same(a: &[f32], b: &[f32], ab: f32, ba: f32, tau: f32) -> bool {
    a == b || (ab <= tau && ba <= tau)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_edit_is_one_json_line_and_reads_back() {
        let edits = vec![
            Edit {
                episode: 3,
                edit: GraphEdit::RemoveEdge {
                    from: vec![1.5, 2.0],
                    to: vec![0.1, 0.3],
                    both: true,
                },
            },
            Edit {
                episode: 3,
                edit: GraphEdit::AddEdge {
                    from: vec![1.5, 2.0],
                    to: vec![4.0, 4.25],
                    weight: None,
                },
            },
            Edit {
                episode: 9,
                edit: GraphEdit::RemoveNode {
                    state: vec![0.1, 0.3],
                },
            },
        ];
        let text = to_jsonl(&edits).unwrap();
        assert_eq!(
            text.lines().next().unwrap(),
            r#"{"episode":3,"op":"remove_edge","from":[1.5,2.0],"to":[0.1,0.3],"both":true}"#
        );
        assert_eq!(text.lines().count(), 3);
        assert_eq!(parse_jsonl(&text).unwrap(), edits);
    }

    #[test]
    fn bad_lines_are_refused_with_their_number() {
        let good = r#"{"episode":2,"op":"remove_node","state":[1.0,1.0]}"#;
        let cases = [
            (
                format!("{good}\n{{\"episode\":3,\"op\":\"explode\"}}"),
                "line 2",
            ),
            (
                format!("{good}\n{{\"episode\":1,\"op\":\"remove_node\",\"state\":[0.0,0.0]}}"),
                "must not decrease",
            ),
            (format!("\n{good}\n{{\"episode\":3"), "line 3"),
        ];
        for (text, want) in cases {
            let err = parse_jsonl(&text).unwrap_err().to_string();
            assert!(err.contains(want), "{err}");
        }
    }

    #[test]
    fn validation_refuses_wrong_dimensions_non_finite_states_and_bad_weights() {
        let add = |w| GraphEdit::AddEdge {
            from: vec![0.0, 0.0],
            to: vec![1.0, 1.0],
            weight: w,
        };
        assert!(add(None).validate(2).is_ok());
        assert!(add(Some(0.0)).validate(2).is_ok());
        for bad in [Some(-1.0), Some(f32::NAN), Some(f32::INFINITY)] {
            let err = add(bad).validate(2).unwrap_err().to_string();
            assert!(err.contains("weight"), "{err}");
        }
        assert!(
            add(None)
                .validate(3)
                .unwrap_err()
                .to_string()
                .contains("dimension 2")
        );
        let nan = GraphEdit::RemoveNode {
            state: vec![f32::NAN, 0.0],
        };
        assert!(
            nan.validate(2)
                .unwrap_err()
                .to_string()
                .contains("not finite")
        );
    }

    #[test]
    fn vetoes_record_both_directions_of_a_two_way_removal() {
        let v = Vetoes::of(&[
            GraphEdit::RemoveEdge {
                from: vec![0.0],
                to: vec![1.0],
                both: true,
            },
            GraphEdit::RemoveNode { state: vec![5.0] },
        ]);
        assert_eq!(
            v.edges,
            vec![(vec![0.0], vec![1.0]), (vec![1.0], vec![0.0])]
        );
        assert_eq!(
            v.anchors(),
            vec![&[5.0][..], &[0.0], &[1.0], &[1.0], &[0.0]]
        );
    }

    #[test]
    fn cleanup_s_record_keeps_the_newest_up_to_its_caps_and_hand_edits_for_good() {
        let d = |a: &[f32], b: &[f32]| (a[0] - b[0]).abs();
        let x = |v: f32| vec![v];
        let mut v = Vetoes::default();
        v.record(&GraphEdit::RemoveEdge {
            from: x(0.0),
            to: x(1.0),
            both: false,
        });
        // three places struck, two counted at most: the oldest (10 -> 11) is forgotten
        for a in [10.0, 20.0, 30.0] {
            assert_eq!(v.strike(&[a], &[a + 1.0], 0.1, 2, &d).unwrap(), 1);
        }
        let struck: Vec<f32> = v.strikes.iter().map(|(f, _, _)| f[0]).collect();
        assert_eq!(struck, [20.0, 30.0]);
        assert_eq!(
            v.strike(&[10.0], &[11.0], 0.1, 2, &d).unwrap(),
            1,
            "counted anew"
        );
        assert_eq!(v.strike(&[30.0], &[31.0], 0.1, 2, &d).unwrap(), 2);
        // three removals kept, two at most: the oldest goes, the hand edit's stays
        for a in [10.0, 20.0, 30.0] {
            v.forbid_edge(&[a], &[a + 1.0], 2);
        }
        v.forbid_edge(&[0.0], &[1.0], 2); // the hand edit's own: already out
        let out: Vec<f32> = v.removed_edges().map(|(f, _)| f[0]).collect();
        assert_eq!(out, [0.0, 20.0, 30.0]);
    }

    #[test]
    fn a_later_opposite_edit_lifts_an_earlier_one() {
        let (a, b) = (vec![0.0], vec![1.0]);
        let remove = GraphEdit::RemoveEdge {
            from: a.clone(),
            to: b.clone(),
            both: true,
        };
        let add = GraphEdit::AddEdge {
            from: a.clone(),
            to: b.clone(),
            weight: Some(2.0),
        };
        let v = Vetoes::of([&remove, &add]);
        assert_eq!(v.edges, vec![(b.clone(), a.clone())]);
        assert_eq!(v.added, vec![(a.clone(), b.clone(), Some(2.0))]);
        let v = Vetoes::of([&add, &remove]);
        assert!(v.added.is_empty());
        assert_eq!(v.edges.len(), 2);
    }
}
