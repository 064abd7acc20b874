//! The memory component ([`hgb_core::memory`]) as another agent drives it: plans on a
//! hand-built graph, checked by hand; cleanup removing exactly the reported edge and keeping
//! its veto through a rebuild; distances that answer nonsense refused with the memory left as
//! it was.

use hgb_core::graph::{NodeIndex, euclidean};
use hgb_core::memory::{Memory, Route};
use hgb_core::planner::{Fallback, PlannerConfig};
use hgb_core::sgm::SgmConfig;
use hgb_core::{Error, Result};

/// A memory holding the hand-built graph
///
/// ```text
///   B(1,1) ----- C(2,1)
///   |  \           |
///   A(0,0)        D(3,0)     E(6,0) alone
///   \____________/
/// ```
///
/// with the weights: A->B 1.5, B->C 1.0, C->D 1.5, A->D 5.0, B->D 2.0 (one way each, so
/// the shortest A -> D is A, B, D at 3.5, not A, D at 5.0 nor A, B, C, D at 4.0).
fn hand_built(planner: PlannerConfig) -> (Memory, [NodeIndex; 5]) {
    let mut memory = Memory::new(SgmConfig::default(), planner).unwrap();
    let graph = memory.sgm_mut().graph_mut();
    let [a, b, c, d, e] = [[0.0, 0.0], [1.0, 1.0], [2.0, 1.0], [3.0, 0.0], [6.0, 0.0]]
        .map(|s| graph.add_node(s.to_vec()));
    for (from, to, w) in [
        (a, b, 1.5),
        (b, c, 1.0),
        (c, d, 1.5),
        (a, d, 5.0),
        (b, d, 2.0),
    ] {
        graph.set_edge(from, to, w).unwrap();
    }
    (memory, [a, b, c, d, e])
}

#[test]
fn a_plan_on_a_hand_built_graph_is_the_hand_checked_shortest_path() {
    let (mut memory, [a, b, c, d, _]) = hand_built(PlannerConfig::default());
    // start 0.3 from A, goal 0.2 from D: localised to A and D (close_enough 0.5)
    let plan = memory
        .plan(&[0.3, 0.0], &[3.0, 0.2], &euclidean)
        .unwrap()
        .unwrap();
    assert_eq!(plan.waypoints(), [a, b, d]);
    // with B -> D gone the next best is A, B, C, D (4.0 < 5.0)
    memory.sgm_mut().graph_mut().remove_edge(b, d);
    let plan = memory.plan(&[0.0, 0.0], &[3.0, 0.0], &euclidean).unwrap();
    assert_eq!(plan.unwrap().waypoints(), [a, b, c, d]);
    // no path to E: the SPEC's fallback is the goal itself (no plan) ...
    assert!(
        memory
            .plan(&[0.0, 0.0], &[6.0, 0.0], &euclidean)
            .unwrap()
            .is_none()
    );
    // ... and "nearest" heads along the graph to the reachable node nearest to E, D
    let nearest = PlannerConfig {
        fallback: Fallback::Nearest,
        ..PlannerConfig::default()
    };
    memory.set_planner(nearest).unwrap();
    let plan = memory.plan(&[0.0, 0.0], &[6.0, 0.0], &euclidean).unwrap();
    assert_eq!(plan.unwrap().waypoints(), [a, b, c, d]);
    // nothing within close_enough of the start: no plan
    assert!(
        memory
            .plan(&[0.0, 5.0], &[3.0, 0.0], &euclidean)
            .unwrap()
            .is_none()
    );
}

#[test]
fn a_route_heads_for_each_waypoint_and_reports_the_edge_it_cannot_travel() {
    let planner = PlannerConfig {
        max_tries: 2,
        ..PlannerConfig::default()
    };
    let (mut memory, [a, b, _, d, _]) = hand_built(planner);
    let mut route = Route::new();
    // the waypoint for an agent at A heading for D, under the euclidean distance
    let at_a = |route: &mut Route, memory: &mut Memory| {
        route
            .waypoint(
                memory,
                &[0.0, 0.0],
                &[3.0, 0.0],
                &euclidean,
                &euclidean,
                true,
            )
            .unwrap()
    };
    // at A: the first waypoint, A, is reached at once, so the route heads for B
    let w = at_a(&mut route, &mut memory);
    assert_eq!(w, Some(b));
    assert_eq!(route.log().first_plan.as_deref(), Some(&[a, b, d][..]));
    // an agent stuck at A: two tries are allowed, the third removes A <-> B
    for tries in 1..=3 {
        let reached = memory.reached(&route, &[0.0, 0.0], &euclidean).unwrap();
        assert_eq!(reached, Some(false));
        let removed = route
            .stepped(&mut memory, reached, true, &euclidean)
            .unwrap();
        assert_eq!(removed, if tries < 3 { vec![] } else { vec![(a, b)] });
        if tries < 3 {
            at_a(&mut route, &mut memory);
        }
    }
    assert_eq!(memory.graph().edge_weight(a, b), None);
    // the plan was dropped: the next one goes the long way, A -> D
    let w = at_a(&mut route, &mut memory);
    assert_eq!(w, Some(d));
    assert_eq!(route.log().plans, 2);
}

#[test]
fn with_cleanup_off_a_route_gives_a_waypoint_up_for_the_episode_and_keeps_the_graph() {
    let planner = PlannerConfig {
        max_tries: 2,
        ..PlannerConfig::default()
    };
    let (mut memory, [_, b, _, _, _]) = hand_built(planner);
    let edges_before = memory.graph().edge_count();
    let mut route = Route::new();
    let at_a = |route: &mut Route, memory: &mut Memory| {
        let w = route.waypoint(
            memory,
            &[0.0, 0.0],
            &[3.0, 0.0],
            &euclidean,
            &euclidean,
            false,
        );
        w.unwrap()
    };
    assert_eq!(at_a(&mut route, &mut memory), Some(b));
    // stuck at A: two tries, then the third gives B up, and nothing is removed
    for _ in 1..=3 {
        let reached = memory.reached(&route, &[0.0, 0.0], &euclidean).unwrap();
        assert_eq!(reached, Some(false));
        let removed = route.stepped(&mut memory, reached, false, &euclidean);
        assert_eq!(removed.unwrap(), vec![]);
        if route.plan().is_some() {
            assert_eq!(at_a(&mut route, &mut memory), Some(b));
        }
    }
    assert!(route.plan().is_none());
    // the rest of the episode heads for the goal: no waypoint, no plan made again
    for _ in 0..3 {
        assert_eq!(at_a(&mut route, &mut memory), None);
        let reached = memory.reached(&route, &[0.0, 0.0], &euclidean).unwrap();
        assert_eq!(reached, None);
    }
    assert_eq!(route.log().plans, 1);
    assert_eq!(memory.graph().edge_count(), edges_before);
    // a new episode plans again, the same way
    let mut next = Route::new();
    assert_eq!(at_a(&mut next, &mut memory), Some(b));
}

/// Points one unit apart on the x axis, and the memory grown from them (MAXDIST 1.5: each
/// joined to its neighbours both ways).
fn line(keep_removed_after: usize) -> (Memory, Vec<Vec<f32>>) {
    let sgm = SgmConfig {
        max_distance: 1.5,
        ..SgmConfig::default()
    };
    let planner = PlannerConfig {
        keep_removed_after,
        ..PlannerConfig::default()
    };
    let mut memory = Memory::new(sgm, planner).unwrap();
    let states: Vec<Vec<f32>> = (0..5).map(|x| vec![x as f32, 0.0]).collect();
    memory
        .rebuild(states.iter().map(|s| &s[..]), &euclidean)
        .unwrap();
    (memory, states)
}

fn edges(memory: &Memory) -> Vec<(usize, usize)> {
    let mut e: Vec<_> = memory
        .graph()
        .edges()
        .map(|(a, b, _)| (a.index(), b.index()))
        .collect();
    e.sort();
    e
}

#[test]
fn cleanup_removes_exactly_the_reported_edge_both_ways_and_its_veto_survives_a_rebuild() {
    let all: Vec<(usize, usize)> = (0..4).flat_map(|i| [(i, i + 1), (i + 1, i)]).collect();
    for keep_after in [0, 1] {
        let (mut memory, states) = line(keep_after);
        assert_eq!(edges(&memory), {
            let mut a = all.clone();
            a.sort();
            a
        });
        let (n1, n2) = (NodeIndex::new(1), NodeIndex::new(2));
        let removed = memory.failed(n1, n2, &euclidean).unwrap();
        assert_eq!(removed, [(n1, n2), (n2, n1)]);
        let mut left: Vec<(usize, usize)> = all
            .iter()
            .copied()
            .filter(|&e| e != (1, 2) && e != (2, 1))
            .collect();
        left.sort();
        assert_eq!(edges(&memory), left, "keep_removed_after = {keep_after}");
        // a rebuild from the same states makes every edge again, unless the removal is kept
        memory
            .rebuild(states.iter().map(|s| &s[..]), &euclidean)
            .unwrap();
        let mut want = if keep_after == 0 { all.clone() } else { left };
        want.sort();
        assert_eq!(edges(&memory), want, "keep_removed_after = {keep_after}");
    }
}

/// What a distance answers to a batch of this many pairs.
type Answer = fn(usize) -> Result<Vec<f32>>;

/// A distance whose every batch is `bad(pairs)`.
struct Bad {
    bad: Answer,
}

impl hgb_core::distance::Distance for Bad {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        (self.bad)(pairs.len())
    }
}

#[test]
fn a_distance_that_answers_nonsense_is_refused_and_the_memory_is_left_as_it_was() {
    let cases: [(&str, Answer); 4] = [
        ("one per pair", |n| Ok(vec![1.0; n + 1])),
        ("NaN", |n| Ok(vec![f32::NAN; n])),
        (">= 0", |n| Ok(vec![-1.0; n])),
        ("broken", |_| Err(Error::Distance("broken".into()))),
    ];
    for (what, bad) in cases {
        let (mut memory, states) = line(0);
        let before = edges(&memory);
        let d = Bad { bad };
        let err = memory.add(&[0.5, 3.0], &d).unwrap_err().to_string();
        assert!(err.contains(what), "{what}: {err}");
        let err = memory
            .rebuild(states.iter().map(|s| &s[..]), &d)
            .unwrap_err()
            .to_string();
        assert!(err.contains(what), "{what}: {err}");
        assert!(memory.plan(&[0.0, 0.0], &[4.0, 0.0], &d).is_err());
        assert_eq!(edges(&memory), before, "{what}");
        assert_eq!(memory.graph().node_count(), 5, "{what}");
        // and the memory still works with a sane distance
        assert!(memory.add(&[0.5, 3.0], &euclidean).is_ok());
        // a cleanup that counts its removals compares places with the distance
        let (mut memory, _) = line(1);
        let before = edges(&memory);
        let (n1, n2) = (NodeIndex::new(1), NodeIndex::new(2));
        let err = memory.failed(n1, n2, &d).unwrap_err().to_string();
        assert!(err.contains(what), "{what}: {err}");
        assert_eq!(edges(&memory), before, "{what}");
        assert!(memory.sgm().vetoes().is_empty(), "{what}");
    }
}
