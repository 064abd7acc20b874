//! The high-level planner: localise the state and the goal on the graph, plan with Dijkstra,
//! and keep track of the waypoint being headed for.

use petgraph::stable_graph::NodeIndex;
use serde::{Deserialize, Serialize};

use crate::distance::Distance;
use crate::edits::Caps;
use crate::error::{Result, check};
use crate::graph::Graph;

/// Planner parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// A state is at a node (localisation, waypoint reached) within this distance.
    pub close_enough: f32,
    /// Steps allowed towards one waypoint; one more and the edge to it is removed.
    pub max_tries: usize,
    /// The reward stored for a transition that reached the waypoint it headed for.
    pub waypoint_reward: f32,
    /// Store a transition that reached its waypoint as terminated, as H-DDPG's transitions
    /// that reach their goal are. Off (SPEC §4, the reference code): `terminated` stays the
    /// env's, so the critic bootstraps from a state at its goal, where it is never trained.
    pub waypoint_terminal: bool,
    /// Keep an edge cleanup removes removed through later growth and rebuilds, as a hand
    /// edit's removal is kept, once cleanup has removed an edge between the same places
    /// (both ends the same nodes, in the TWC sense) this many times: 1 keeps every removal;
    /// more tells a wall, which fails every time, from a failure of the controller. 0, the
    /// default (SPEC §3): a rebuild makes every edge again, the ones through walls included.
    pub keep_removed_after: usize,
    /// With `keep_removed_after`, count only removals in a row: a waypoint reached along an
    /// edge clears the count of the places it joins (both ways). An edge the controller
    /// mostly travels, as through a narrow passage, then is not vetoed by failures far
    /// apart, which over a long run cut the only way to the goal; a wall's edge, never
    /// travelled, still is. Off: every removal counts.
    pub removals_in_a_row: bool,
    /// With `keep_removed_after`, the most removals kept for good at once; past it the oldest
    /// is forgotten (its edge can be made again, and cleanup removes it again if it still
    /// fails). Each is compared with every state offered to the graph, four distances each.
    /// hgb-plus on hooks-far keeps 602 over the thesis protocol (seed 0).
    pub max_kept_removals: usize,
    /// With `keep_removed_after`, the most places whose removals are counted at once; past
    /// it the oldest count is forgotten. Each costs four distances at every removal.
    /// hgb-plus on hooks-far counts 996 over the thesis protocol (seed 0).
    pub max_strikes: usize,
    /// What the agent heads for when no path joins the start node to the goal node (or no
    /// node is near the goal): the goal itself, as H-DDPG does (the SPEC's), or, along the
    /// graph, the node reachable from the start node nearest to the goal, and the goal from
    /// there.
    pub fallback: Fallback,
    /// When a waypoint counts as reached: within `close_enough` of it by the planner's
    /// distance (the SPEC's), or, `"success"`, when the env's success test says a goal at
    /// the waypoint would be achieved (`GoalEnv::compute_terminated`, the test HER's
    /// relabelling uses). The euclidean distance ignores walls, so by the SPEC's rule a node
    /// behind a wall, 0.4 away, counts as reached: the agent then heads for the next
    /// waypoint from the wrong side, fails, and cleanup removes an edge that is not at fault.
    pub reached: Reached,
}

/// [`PlannerConfig::reached`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reached {
    /// Within `close_enough` of the waypoint by the planner's distance (the SPEC's; the
    /// default).
    #[default]
    Distance,
    /// Within `close_enough` and the env's success test passes for a goal at the waypoint.
    Success,
}

/// [`PlannerConfig::fallback`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fallback {
    /// Head for the goal itself, as H-DDPG does (the SPEC's; the default).
    #[default]
    Goal,
    /// Follow the graph to the node reachable from the start node that is nearest to the
    /// goal, then head for the goal.
    Nearest,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            close_enough: 0.5,
            max_tries: 5,
            waypoint_reward: 0.0,
            waypoint_terminal: false,
            keep_removed_after: 0,
            removals_in_a_row: false,
            max_kept_removals: 1_000,
            max_strikes: 2_000,
            fallback: Fallback::Goal,
            reached: Reached::Distance,
        }
    }
}

impl PlannerConfig {
    /// How much of cleanup's record the vetoes hold.
    pub fn caps(&self) -> Caps {
        Caps {
            strikes: self.max_strikes,
            kept: self.max_kept_removals,
        }
    }

    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            self.close_enough > 0.0 && self.close_enough.is_finite(),
            "planner.close_enough",
            self.close_enough,
            "must be > 0",
        )?;
        check(
            self.max_tries >= 1,
            "planner.max_tries",
            self.max_tries,
            "must be >= 1",
        )?;
        check(
            self.waypoint_reward.is_finite(),
            "planner.waypoint_reward",
            self.waypoint_reward,
            "must be finite",
        )?;
        check(
            self.max_kept_removals >= 1,
            "planner.max_kept_removals",
            self.max_kept_removals,
            "must be >= 1",
        )?;
        check(
            self.max_strikes >= 1,
            "planner.max_strikes",
            self.max_strikes,
            "must be >= 1",
        )?;
        check(
            !self.removals_in_a_row || self.keep_removed_after > 0,
            "planner.removals_in_a_row",
            self.removals_in_a_row,
            "needs planner.keep_removed_after >= 1 (it counts that option's removals)",
        )
    }
}

/// A chain of waypoints to a goal, and the progress along it.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    waypoints: Vec<NodeIndex>,
    next: usize,
    tries: usize,
}

/// Where a plan would start and end: the node nearest to the state and the node nearest to
/// the goal, each `None` when no node is within `close_enough` ([`Plan::localise`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ends {
    /// The node nearest to the state.
    pub start: Option<NodeIndex>,
    /// The node nearest to the goal.
    pub goal: Option<NodeIndex>,
}

impl Plan {
    /// Plans from `state` to `goal`: [`Plan::localise`], then [`Plan::between`] the two
    /// nodes. `None` when either node or the path is missing.
    pub fn new(
        graph: &Graph,
        state: &[f32],
        goal: &[f32],
        d: &dyn Distance,
        close_enough: f32,
    ) -> Result<Option<Plan>> {
        Ok(Plan::between(
            graph,
            Plan::localise(graph, state, goal, d, close_enough)?,
        ))
    }

    /// The start node, nearest to `state` (`d(state, n)`), and the goal node, nearest to
    /// `goal` (`d(n, goal)`), each within `close_enough`; both are one batch of distances.
    pub fn localise(
        graph: &Graph,
        state: &[f32],
        goal: &[f32],
        d: &dyn Distance,
        close_enough: f32,
    ) -> Result<Ends> {
        let nodes: Vec<(NodeIndex, &[f32])> = graph.nodes().collect();
        let mut pairs: Vec<(&[f32], &[f32])> = nodes.iter().map(|&(_, n)| (state, n)).collect();
        pairs.extend(nodes.iter().map(|&(_, n)| (n, goal)));
        let ds = d.batch(&pairs)?;
        let nearest = |ds: &[f32]| {
            let mut best: Option<(NodeIndex, f32)> = None;
            for (&(n, _), &d) in nodes.iter().zip(ds) {
                if d <= close_enough && best.is_none_or(|(_, b)| d < b) {
                    best = Some((n, d));
                }
            }
            best.map(|(n, _)| n)
        };
        Ok(Ends {
            start: nearest(&ds[..nodes.len()]),
            goal: nearest(&ds[nodes.len()..]),
        })
    }

    /// The shortest path between the ends; `None` when either is missing or no path joins
    /// them.
    pub fn between(graph: &Graph, ends: Ends) -> Option<Plan> {
        let (start, goal) = (ends.start?, ends.goal?);
        graph.shortest_path(start, goal).map(|(_, waypoints)| Plan {
            waypoints,
            next: 0,
            tries: 0,
        })
    }

    /// The shortest path from the start node to the node reachable from it nearest to `goal`
    /// (`d(n, goal)`: one batch over the reachable nodes); `None` without a start node, or
    /// when the start node is itself the nearest.
    pub fn toward(
        graph: &Graph,
        ends: Ends,
        goal: &[f32],
        d: &dyn Distance,
    ) -> Result<Option<Plan>> {
        let Some(start) = ends.start else {
            return Ok(None);
        };
        let nodes: Vec<(NodeIndex, &[f32])> = graph
            .reachable(start)
            .into_iter()
            .filter_map(|n| Some((n, graph.state(n)?)))
            .collect();
        let pairs: Vec<(&[f32], &[f32])> = nodes.iter().map(|&(_, s)| (s, goal)).collect();
        let ds = d.batch(&pairs)?;
        let mut best: Option<(NodeIndex, f32)> = None;
        for (&(n, _), &dn) in nodes.iter().zip(&ds) {
            if best.is_none_or(|(_, b)| dn < b) {
                best = Some((n, dn));
            }
        }
        Ok(best.filter(|&(n, _)| n != start).and_then(|(n, _)| {
            Plan::between(
                graph,
                Ends {
                    start: Some(start),
                    goal: Some(n),
                },
            )
        }))
    }

    /// All waypoints, start node first.
    pub fn waypoints(&self) -> &[NodeIndex] {
        &self.waypoints
    }

    /// The waypoint being headed for; `None` once every waypoint is reached.
    pub fn current(&self) -> Option<NodeIndex> {
        self.waypoints.get(self.next).copied()
    }

    /// The waypoint before the current one (the source of the edge being travelled).
    pub fn previous(&self) -> Option<NodeIndex> {
        self.next
            .checked_sub(1)
            .and_then(|i| self.waypoints.get(i).copied())
    }

    /// Steps spent heading for the current waypoint.
    pub fn tries(&self) -> usize {
        self.tries
    }

    /// Advances past every waypoint that `state` is within `close_enough` of
    /// (`d(state, w)`), resetting the try counter when it advances. Returns how many it
    /// passed.
    pub fn skip_reached(
        &mut self,
        graph: &Graph,
        state: &[f32],
        d: &dyn Distance,
        close_enough: f32,
    ) -> Result<usize> {
        let start = self.next;
        while let Some(w) = self.current().and_then(|w| graph.state(w)) {
            if d.one(state, w)? > close_enough {
                break;
            }
            self.next += 1;
        }
        if self.next > start {
            self.tries = 0;
        }
        Ok(self.next - start)
    }

    /// The edges along which the last `passed` waypoints were reached (what
    /// [`Plan::skip_reached`] returned), each `(waypoint before, waypoint)`; the plan's first
    /// waypoint has none.
    pub fn passed_edges(&self, passed: usize) -> Vec<(NodeIndex, NodeIndex)> {
        (self.next.saturating_sub(passed).max(1)..self.next)
            .map(|i| (self.waypoints[i - 1], self.waypoints[i]))
            .collect()
    }

    /// Counts one more step towards the current waypoint, returning the count.
    pub fn count_try(&mut self) -> usize {
        self.tries += 1;
        self.tries
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::euclidean as euclid;

    /// Nodes on a line at x = 0, 1, 2, 3 with edges both ways between neighbours.
    fn line() -> Graph {
        let mut g = Graph::new();
        let ids: Vec<_> = (0..4).map(|i| g.add_node(vec![i as f32, 0.0])).collect();
        for w in ids.windows(2) {
            g.set_edge(w[0], w[1], 1.0).unwrap();
            g.set_edge(w[1], w[0], 1.0).unwrap();
        }
        g
    }

    #[test]
    fn plans_between_the_nearest_nodes_and_advances_on_arrival() {
        let g = line();
        let mut plan = Plan::new(&g, &[0.2, 0.1], &[3.3, 0.0], &euclid, 0.5)
            .unwrap()
            .unwrap();
        let ids: Vec<usize> = plan.waypoints().iter().map(|n| n.index()).collect();
        assert_eq!(ids, vec![0, 1, 2, 3]);
        assert_eq!(plan.skip_reached(&g, &[0.2, 0.1], &euclid, 0.5).unwrap(), 1);
        assert_eq!(plan.current().map(|n| n.index()), Some(1));
        assert_eq!(plan.previous().map(|n| n.index()), Some(0));
        assert_eq!(plan.count_try(), 1);
        assert_eq!(plan.count_try(), 2);
        // 1.4 is within 0.5 of node 1 and not of node 2: one waypoint passed, tries reset
        assert_eq!(plan.skip_reached(&g, &[1.4, 0.0], &euclid, 0.5).unwrap(), 1);
        assert_eq!(
            (plan.current().map(|n| n.index()), plan.tries()),
            (Some(2), 0)
        );
        assert_eq!(
            plan.skip_reached(&g, &[1.45, 0.0], &euclid, 0.5).unwrap(),
            0
        );
        // only the current waypoint counts: 3.0 is at node 3 but far from node 2
        assert_eq!(plan.skip_reached(&g, &[3.0, 0.0], &euclid, 0.5).unwrap(), 0);
        assert_eq!(plan.skip_reached(&g, &[2.1, 0.0], &euclid, 0.5).unwrap(), 1);
        assert_eq!(plan.current().map(|n| n.index()), Some(3));
        assert_eq!(plan.skip_reached(&g, &[2.9, 0.0], &euclid, 0.5).unwrap(), 1);
        assert_eq!(plan.current(), None);
        // a state within reach of several waypoints in a row passes all of them at once
        let mut plan = Plan::new(&g, &[0.2, 0.1], &[3.3, 0.0], &euclid, 0.5)
            .unwrap()
            .unwrap();
        assert_eq!(plan.skip_reached(&g, &[1.0, 0.0], &euclid, 1.1).unwrap(), 3);
        assert_eq!(plan.current().map(|n| n.index()), Some(3));
    }

    #[test]
    fn without_a_path_the_fallback_plans_to_the_reachable_node_nearest_the_goal() {
        let mut g = line();
        g.remove_edge(NodeIndex::new(1), NodeIndex::new(2));
        let ends = Plan::localise(&g, &[0.1, 0.0], &[3.0, 0.0], &euclid, 0.5).unwrap();
        assert!(Plan::between(&g, ends).is_none());
        // from node 0, nodes 0 and 1 are reachable; 1 is nearer to the goal
        let plan = Plan::toward(&g, ends, &[3.0, 0.0], &euclid)
            .unwrap()
            .unwrap();
        let ids: Vec<usize> = plan.waypoints().iter().map(|n| n.index()).collect();
        assert_eq!(ids, vec![0, 1]);
        // the goal behind the start: the start is the nearest, no plan; no start, no plan
        assert!(
            Plan::toward(&g, ends, &[-2.0, 0.0], &euclid)
                .unwrap()
                .is_none()
        );
        let lost = Ends {
            start: None,
            goal: ends.goal,
        };
        assert!(
            Plan::toward(&g, lost, &[3.0, 0.0], &euclid)
                .unwrap()
                .is_none()
        );
        // one way only: 2 reaches 1 and 0, 0 does not reach 2
        let reach = |n: usize| {
            let mut r: Vec<usize> = g
                .reachable(NodeIndex::new(n))
                .iter()
                .map(|n| n.index())
                .collect();
            r.sort_unstable();
            r
        };
        assert_eq!((reach(0), reach(2)), (vec![0, 1], vec![0, 1, 2, 3]));
        assert_eq!(g.reachable(NodeIndex::new(2))[0], NodeIndex::new(2));
        assert!(g.reachable(NodeIndex::new(9)).is_empty());
    }

    #[test]
    fn no_plan_without_a_close_node_or_a_path() {
        let mut g = line();
        let ends = |s: &[f32], goal: &[f32]| {
            let e = Plan::localise(&g, s, goal, &euclid, 0.5).unwrap();
            (e.start.map(|n| n.index()), e.goal.map(|n| n.index()))
        };
        // 0.6 from node 0 is too far; 4.0 is 1.0 from node 3; 2.6 is nearest to node 3
        assert_eq!(ends(&[0.0, 0.6], &[3.0, 0.0]), (None, Some(3)));
        assert_eq!(ends(&[0.0, 0.0], &[4.0, 0.0]), (Some(0), None));
        assert_eq!(ends(&[1.3, 0.0], &[2.6, 0.0]), (Some(1), Some(3)));
        assert!(
            Plan::new(&g, &[0.0, 0.6], &[3.0, 0.0], &euclid, 0.5)
                .unwrap()
                .is_none()
        );
        assert!(
            Plan::new(&g, &[0.0, 0.0], &[4.0, 0.0], &euclid, 0.5)
                .unwrap()
                .is_none()
        );
        g.remove_edge(NodeIndex::new(1), NodeIndex::new(2));
        assert!(
            Plan::new(&g, &[0.0, 0.0], &[3.0, 0.0], &euclid, 0.5)
                .unwrap()
                .is_none()
        );
        assert!(
            Plan::new(&g, &[3.0, 0.0], &[0.0, 0.0], &euclid, 0.5)
                .unwrap()
                .is_some()
        );
    }
}
