//! Exact geodesic (shortest wall-avoiding path) lengths among zero-thickness walls.
//!
//! The shortest path between two points among segment walls is a polyline that bends only at
//! wall endpoints, so it is a shortest path in the visibility graph over the two points and
//! every wall endpoint. Walls have zero thickness: a path may touch a wall's free end and turn
//! round it, and it may run along a wall. What it may not do is get from one side of a wall
//! to the other except round a free end.
//!
//! The rule, made exact:
//! - A straight piece `P -> Q` is blocked when it *properly* crosses a wall: the two meet at
//!   one point interior to both and are not collinear.
//! - Where walls meet at a point (the corner of an L, a wall ending on another, a wall
//!   ending on the arena's border), the walls through that point cut its neighbourhood into
//!   angular *sectors*, and a path may not pass from one sector to another through the point.
//!   So every wall endpoint is split into one graph node per sector, and a piece that ends
//!   there is joined to the sector its direction lies in. A piece that passes *through* a
//!   junction (a wall endpoint in its open interior) is blocked when walls leave the junction
//!   strictly on both of its sides.
//! - A piece that runs along a wall has a side: its left lane and its right lane are joined
//!   separately, to the sectors left and right of the wall at each end, and a lane is blocked
//!   when a wall leaves a junction on its way on that side.
//!
//! The graph among the wall endpoints is built once ([`Geodesic::new`]), with the distances
//! between all its nodes (Dijkstra from each, petgraph); a query ([`Geodesic::length`]) then
//! only joins its two points to the nodes they see.

use std::cmp::Ordering;

use petgraph::graph::{NodeIndex, UnGraph};

use crate::geometry::{Point, Segment};

/// Geodesic lengths among a set of walls; see the [module docs](self).
#[derive(Debug, Clone)]
pub struct Geodesic {
    /// The walls, zero-length ones left out.
    walls: Vec<Segment>,
    /// Every distinct wall endpoint.
    vertices: Vec<Vertex>,
    /// The first graph node of each vertex; its sectors are the nodes that follow.
    first_node: Vec<usize>,
    /// The number of graph nodes (sectors of all vertices).
    nodes: usize,
    /// Shortest distances between graph nodes, `nodes x nodes`, row-major.
    between: Vec<f64>,
}

/// A point and the directions of the walls that leave it, sorted counter-clockwise.
#[derive(Debug, Clone)]
struct Vertex {
    point: Point,
    rays: Vec<Point>,
}

impl Vertex {
    fn new(point: Point, walls: &[Segment]) -> Self {
        let mut rays: Vec<Point> = Vec::new();
        let mut add = |r: Point| {
            if !rays.iter().any(|&q| same_direction(q, r)) {
                rays.push(r);
            }
        };
        for wall in walls {
            if point == wall.from {
                add(wall.to - point);
            } else if point == wall.to {
                add(wall.from - point);
            } else if on_open_segment(point, wall) {
                add(wall.from - point);
                add(wall.to - point);
            }
        }
        rays.sort_by(|&a, &b| angle_cmp(a, b));
        Self { point, rays }
    }

    /// The number of sectors (at least one: a point no wall touches has one, the whole
    /// neighbourhood).
    fn sectors(&self) -> usize {
        self.rays.len().max(1)
    }

    /// The sectors on the left (counter-clockwise) and on the right (clockwise) of direction
    /// `d` leaving the vertex; the same one unless `d` runs along a wall. Sector `i` lies
    /// between rays `i` and `i + 1` (counter-clockwise).
    fn sides(&self, d: Point) -> (usize, usize) {
        let k = self.rays.len();
        if k <= 1 {
            return (0, 0);
        }
        if let Some(j) = self.rays.iter().position(|&r| same_direction(r, d)) {
            return (j, (j + k - 1) % k);
        }
        let below = self
            .rays
            .iter()
            .filter(|&&r| angle_cmp(r, d) == Ordering::Less)
            .count();
        let s = (below + k - 1) % k;
        (s, s)
    }
}

/// Which lanes of a straight piece are open: `(left, right)`.
type Lanes = (bool, bool);

impl Geodesic {
    /// The geodesic of the walls `walls` (for an arena, its interior walls and its borders).
    /// Walls of zero length are points and block nothing.
    pub fn new(walls: &[Segment]) -> Self {
        let walls: Vec<Segment> = walls.iter().copied().filter(|w| w.length() > 0.0).collect();
        let mut points: Vec<Point> = Vec::new();
        for w in &walls {
            for p in [w.from, w.to] {
                if !points.contains(&p) {
                    points.push(p);
                }
            }
        }
        let vertices: Vec<Vertex> = points.iter().map(|&p| Vertex::new(p, &walls)).collect();
        let mut first_node = Vec::with_capacity(vertices.len());
        let mut nodes = 0;
        for v in &vertices {
            first_node.push(nodes);
            nodes += v.sectors();
        }
        let mut geodesic = Self {
            walls,
            vertices,
            first_node,
            nodes,
            between: Vec::new(),
        };
        let mut graph: UnGraph<(), f64> = UnGraph::with_capacity(nodes, 0);
        for _ in 0..nodes {
            graph.add_node(());
        }
        let node = |i: usize| NodeIndex::new(i);
        for i in 0..geodesic.vertices.len() {
            for j in i + 1..geodesic.vertices.len() {
                let (p, q) = (&geodesic.vertices[i], &geodesic.vertices[j]);
                let (left, right) = geodesic.lanes(p.point, q.point);
                let d = q.point - p.point;
                let length = d.norm();
                let (p_left, p_right) = p.sides(d);
                let (q_left, q_right) = q.sides(d * -1.0);
                // Travelling p -> q, its left is counter-clockwise of d at p and clockwise of
                // -d at q.
                let (fp, fq) = (geodesic.first_node[i], geodesic.first_node[j]);
                let left_pair = (fp + p_left, fq + q_right);
                let right_pair = (fp + p_right, fq + q_left);
                if left {
                    graph.add_edge(node(left_pair.0), node(left_pair.1), length);
                }
                if right && !(left && right_pair == left_pair) {
                    graph.add_edge(node(right_pair.0), node(right_pair.1), length);
                }
            }
        }
        let mut between = vec![f64::INFINITY; nodes * nodes];
        for from in 0..nodes {
            let scores = petgraph::algo::dijkstra(&graph, node(from), None, |e| *e.weight());
            for (to, d) in scores {
                between[from * nodes + to.index()] = d;
            }
        }
        geodesic.between = between;
        geodesic
    }

    /// The walls (without the zero-length ones).
    pub fn walls(&self) -> &[Segment] {
        &self.walls
    }

    /// The length of the shortest path from `a` to `b` that crosses no wall, or
    /// `f64::INFINITY` when the walls separate them (NaN when a point is not finite).
    ///
    /// A point lying on a wall counts as on both of its sides.
    pub fn length(&self, a: Point, b: Point) -> f64 {
        if !a.is_finite() || !b.is_finite() {
            return f64::NAN;
        }
        if a == b {
            return 0.0;
        }
        let (left, right) = self.lanes(a, b);
        let mut best = if left || right {
            a.distance(b)
        } else {
            f64::INFINITY
        };
        let from_a = self.seen_from(a);
        let from_b = self.seen_from(b);
        for &(i, da) in &from_a {
            if da >= best {
                continue;
            }
            let row = &self.between[i * self.nodes..(i + 1) * self.nodes];
            for &(j, db) in &from_b {
                best = best.min(da + row[j] + db);
            }
        }
        best
    }

    /// The graph nodes (sectors of wall endpoints) that a path from `a` can reach straight,
    /// with the distance.
    fn seen_from(&self, a: Point) -> Vec<(usize, f64)> {
        let mut seen = Vec::new();
        for (i, v) in self.vertices.iter().enumerate() {
            if v.point == a {
                // `a` is a wall endpoint itself: every sector of it, at no cost.
                seen.extend((0..v.sectors()).map(|s| (self.first_node[i] + s, 0.0)));
                continue;
            }
            let (left, right) = self.lanes(a, v.point);
            if !(left || right) {
                continue;
            }
            let d = v.point - a;
            let (v_left, v_right) = v.sides(d * -1.0);
            let length = d.norm();
            // Arriving along `d`, the path's left is clockwise of -d at v.
            let first = self.first_node[i];
            if left {
                seen.push((first + v_right, length));
            }
            if right && !(left && v_left == v_right) {
                seen.push((first + v_left, length));
            }
        }
        seen
    }

    /// Whether the straight piece `p -> q` is open on its left and on its right: neither
    /// when it properly crosses a wall; otherwise a side is closed when a wall leaves a wall
    /// endpoint in the piece's open interior on that side (a path may touch that endpoint
    /// from the other side only).
    fn lanes(&self, p: Point, q: Point) -> Lanes {
        let d = q - p;
        let piece = Segment::new(p, q);
        if self.walls.iter().any(|w| properly_crosses(&piece, w)) {
            return (false, false);
        }
        let (mut left, mut right) = (true, true);
        for v in &self.vertices {
            if !on_open_segment(v.point, &piece) {
                continue;
            }
            for &r in &v.rays {
                let side = d.cross(r);
                if side > 0.0 {
                    left = false;
                } else if side < 0.0 {
                    right = false;
                }
            }
            if !(left || right) {
                break;
            }
        }
        (left, right)
    }
}

/// Whether `a` and `b` meet at one point interior to both, not being collinear.
fn properly_crosses(a: &Segment, b: &Segment) -> bool {
    let opposite =
        |x: Ordering, y: Ordering| x != Ordering::Equal && y != Ordering::Equal && x != y;
    opposite(
        orientation(a.from, a.to, b.from),
        orientation(a.from, a.to, b.to),
    ) && opposite(
        orientation(b.from, b.to, a.from),
        orientation(b.from, b.to, a.to),
    )
}

/// The turn `a -> b -> c`: `Greater` counter-clockwise, `Less` clockwise, `Equal` collinear.
fn orientation(a: Point, b: Point, c: Point) -> Ordering {
    (b - a)
        .cross(c - a)
        .partial_cmp(&0.0)
        .unwrap_or(Ordering::Equal)
}

/// Whether `p` lies on `s` strictly between its ends.
fn on_open_segment(p: Point, s: &Segment) -> bool {
    let d = s.direction();
    let v = p - s.from;
    if d.cross(v) != 0.0 {
        return false;
    }
    let t = v.dot(d);
    t > 0.0 && t < d.dot(d)
}

/// Whether nonzero `a` and `b` point the same way.
fn same_direction(a: Point, b: Point) -> bool {
    a.cross(b) == 0.0 && a.dot(b) > 0.0
}

/// Orders nonzero directions by their angle in [0, 2 pi), exactly (no trigonometry).
fn angle_cmp(a: Point, b: Point) -> Ordering {
    let half = |p: Point| p.y < 0.0 || (p.y == 0.0 && p.x < 0.0);
    match (half(a), half(b)) {
        (false, true) => Ordering::Less,
        (true, false) => Ordering::Greater,
        _ => {
            let c = a.cross(b);
            if c > 0.0 {
                Ordering::Less
            } else if c < 0.0 {
                Ordering::Greater
            } else {
                Ordering::Equal
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{PointEnvConfig, WallConfig};
    use crate::point_env::PointEnv;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    fn env(name: &str) -> PointEnv {
        PointEnv::variant(name).unwrap()
    }

    /// A 10 x 10 arena with these interior walls `[x0, y0, x1, y1]`.
    fn custom(walls: &[[f64; 4]]) -> PointEnv {
        PointEnv::new(PointEnvConfig {
            walls: walls
                .iter()
                .map(|&[x0, y0, x1, y1]| WallConfig::new(x0, y0, x1, y1))
                .collect(),
            ..PointEnvConfig::default()
        })
        .unwrap()
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    #[test]
    fn the_empty_arena_is_euclidean() {
        let e = env("empty-far");
        close(e.geodesic_length(p(1.0, 1.0), p(9.0, 5.0)), 80f64.sqrt());
        close(e.geodesic_length(p(0.0, 0.0), p(10.0, 10.0)), 200f64.sqrt());
        assert_eq!(e.geodesic_length(p(3.0, 3.0), p(3.0, 3.0)), 0.0);
        assert_eq!(e.geodesic_steps(p(1.0, 1.0), p(4.0, 5.0)), 5.0);
        assert_eq!(e.geodesic_steps(p(1.0, 1.0), p(4.0, 5.1)), 6.0);
        assert_eq!(e.geodesic_steps(p(1.0, 1.0), p(1.0, 1.0)), 0.0);
    }

    #[test]
    fn oneline_goes_round_the_free_end_not_through_the_border() {
        let e = env("oneline-far");
        // Via (8, 5): 2 sqrt(7^2 + 1^2). Round (0, 5) would be 2 sqrt(2), but the wall
        // meets the border there.
        close(
            e.geodesic_length(p(1.0, 4.0), p(1.0, 6.0)),
            2.0 * 50f64.sqrt(),
        );
        close(
            e.geodesic_length(p(1.0, 4.0), p(1.0, 6.0)),
            14.142_135_623_730_951,
        );
        assert_eq!(e.geodesic_steps(p(1.0, 4.0), p(1.0, 6.0)), 15.0);
        // Not crossing: straight.
        close(e.geodesic_length(p(1.0, 4.0), p(9.0, 4.0)), 8.0);
        // Through the free end exactly: touching is allowed, so straight.
        assert!(e.crosses_wall(p(7.0, 4.0), p(9.0, 6.0)));
        close(e.geodesic_length(p(7.0, 4.0), p(9.0, 6.0)), 8f64.sqrt());
        // Along the wall's line past its end, from a point on the wall: straight.
        close(e.geodesic_length(p(4.0, 5.0), p(9.0, 5.0)), 5.0);
        // A point on a wall counts as on both sides.
        close(e.geodesic_length(p(4.0, 5.0), p(4.0, 6.0)), 1.0);
        close(e.geodesic_length(p(4.0, 5.0), p(4.0, 4.0)), 1.0);
    }

    #[test]
    fn hooks_paths_bend_round_the_free_ends_not_through_the_corners() {
        let e = env("hooks-far");
        // (1, 1) -> (1, 3): under the bottom hook's corner (7, 2), up its outside to its free
        // end (7, 6), back down-left to (1, 3), grazing the top hook's free end (3, 4) on the
        // way. Straight through the corner, sqrt(37) + sqrt(37), would pass through the
        // joint of the two walls.
        let expected = 37f64.sqrt() + 4.0 + 45f64.sqrt();
        close(e.geodesic_length(p(1.0, 1.0), p(1.0, 3.0)), expected);
        close(expected, 16.790_966_462_797_588);
        // (1, 1) -> (9.5, 9.5): the S, (7, 2), (7, 6), (3, 4), (3, 8).
        let expected = 37f64.sqrt() + 4.0 + 20f64.sqrt() + 4.0 + 44.5f64.sqrt();
        close(e.geodesic_length(p(1.0, 1.0), p(9.5, 9.5)), expected);
        close(expected, 25.225_730_517_360_965);
        close(e.geodesic_length(p(9.5, 9.5), p(1.0, 1.0)), expected);
        // Inside the bottom hook's pocket to just outside its corner: round (7, 6), then
        // straight down past the corner (x = 7.44 at y = 2), not along the wall to (7, 2).
        let expected = 5f64.sqrt() + 20.5f64.sqrt();
        close(e.geodesic_length(p(6.0, 4.0), p(7.5, 1.5)), expected);
    }

    #[test]
    fn separated_and_closed_regions_are_unreachable() {
        let e = custom(&[[0.0, 5.0, 10.0, 5.0]]);
        assert_eq!(e.geodesic_length(p(1.0, 4.0), p(1.0, 6.0)), f64::INFINITY);
        assert_eq!(e.geodesic_steps(p(1.0, 4.0), p(1.0, 6.0)), f64::INFINITY);
        close(e.geodesic_length(p(1.0, 4.0), p(9.0, 4.0)), 8.0);
        // A closed box: its edges run along its walls, and the lanes keep inside and outside
        // apart.
        let e = custom(&[
            [2.0, 2.0, 4.0, 2.0],
            [4.0, 2.0, 4.0, 4.0],
            [4.0, 4.0, 2.0, 4.0],
            [2.0, 4.0, 2.0, 2.0],
        ]);
        assert_eq!(e.geodesic_length(p(3.0, 3.0), p(1.0, 1.0)), f64::INFINITY);
        assert_eq!(e.geodesic_length(p(1.0, 3.0), p(3.0, 3.0)), f64::INFINITY);
        close(e.geodesic_length(p(2.5, 2.5), p(3.5, 3.5)), 2f64.sqrt());
        // Outside, round the box's corners.
        close(
            e.geodesic_length(p(1.0, 3.0), p(5.0, 3.0)),
            2.0 * 2f64.sqrt() + 2.0,
        );
        assert_eq!(e.geodesic_length(p(1.0, 1.0), p(11.0, 1.0)), f64::INFINITY);
        assert!(e.geodesic_length(p(f64::NAN, 1.0), p(1.0, 1.0)).is_nan());
    }

    #[test]
    fn junctions_block_and_lanes_run_along_walls() {
        // A T: (4, 5)-(4, 9) ends on the wall (0, 5)-(8, 5). Through the junction would be
        // 2 sqrt(2); round the stem's free end (4, 9) is 2 sqrt(10).
        let e = custom(&[[0.0, 5.0, 8.0, 5.0], [4.0, 5.0, 4.0, 9.0]]);
        close(
            e.geodesic_length(p(3.0, 6.0), p(5.0, 6.0)),
            2.0 * 10f64.sqrt(),
        );
        // Along a free wall's line: straight.
        let e = custom(&[[2.0, 5.0, 6.0, 5.0]]);
        close(e.geodesic_length(p(1.0, 5.0), p(7.0, 5.0)), 6.0);
        // A stem on one side only: the lane on the other side is open.
        let e = custom(&[[2.0, 5.0, 6.0, 5.0], [4.0, 5.0, 4.0, 7.0]]);
        close(e.geodesic_length(p(1.0, 5.0), p(7.0, 5.0)), 6.0);
        // Stems on both sides: round an end, 2 sqrt(3^2 + 2^2).
        let e = custom(&[
            [2.0, 5.0, 6.0, 5.0],
            [4.0, 5.0, 4.0, 7.0],
            [4.0, 3.0, 4.0, 5.0],
        ]);
        close(
            e.geodesic_length(p(1.0, 5.0), p(7.0, 5.0)),
            2.0 * 13f64.sqrt(),
        );
        // A plus of two walls crossing at their middles (no endpoint there): same.
        let e = custom(&[[2.0, 5.0, 6.0, 5.0], [4.0, 3.0, 4.0, 7.0]]);
        close(
            e.geodesic_length(p(1.0, 5.0), p(7.0, 5.0)),
            2.0 * 13f64.sqrt(),
        );
        // Along the top of the first wall from its free end, and down the stem's side.
        let e = custom(&[[2.0, 5.0, 6.0, 5.0], [4.0, 5.0, 4.0, 7.0]]);
        close(e.geodesic_length(p(2.0, 5.0), p(3.0, 6.0)), 2f64.sqrt());
        close(
            e.geodesic_length(p(3.0, 6.0), p(5.0, 6.0)),
            2.0 * 2f64.sqrt(),
        );
    }

    #[test]
    fn sectors_of_an_l_corner() {
        // The corner (7, 2) of hooks: walls to the left and up; the pocket is up-left.
        let v = Vertex::new(
            p(7.0, 2.0),
            &[
                Segment::new(p(0.0, 2.0), p(7.0, 2.0)),
                Segment::new(p(7.0, 2.0), p(7.0, 6.0)),
            ],
        );
        assert_eq!(v.rays, vec![p(0.0, 4.0), p(-7.0, 0.0)]);
        assert_eq!(v.sectors(), 2);
        assert_eq!(v.sides(p(-1.0, 1.0)), (0, 0));
        assert_eq!(v.sides(p(1.0, 1.0)), (1, 1));
        assert_eq!(v.sides(p(-1.0, -1.0)), (1, 1));
        // Up along the wall: the pocket on the left, the outside on the right.
        assert_eq!(v.sides(p(0.0, 1.0)), (0, 1));
        assert_eq!(v.sides(p(-1.0, 0.0)), (1, 0));
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        fn free(e: &PointEnv, x: f64, y: f64) -> bool {
            crate::sampling::is_free(p(x, y), &e.arena(), e.obstacles())
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(512))]

            /// At least euclidean, euclidean when the segment meets no wall, symmetric, and
            /// no longer than a detour through a third point.
            #[test]
            fn geodesic_bounds(v in 0usize..3, ax in 0.0f64..10.0, ay in 0.0f64..10.0,
                               bx in 0.0f64..10.0, by in 0.0f64..10.0,
                               cx in 0.0f64..10.0, cy in 0.0f64..10.0) {
                let e = env(["empty-far", "oneline-far", "hooks-far"][v]);
                prop_assume!(free(&e, ax, ay) && free(&e, bx, by) && free(&e, cx, cy));
                let (a, b, c) = (p(ax, ay), p(bx, by), p(cx, cy));
                let g = e.geodesic_length(a, b);
                prop_assert!(g.is_finite());
                prop_assert!(g >= a.distance(b) - 1e-9, "{} < {}", g, a.distance(b));
                if !e.crosses_wall(a, b) {
                    prop_assert!((g - a.distance(b)).abs() < 1e-9);
                }
                prop_assert!((g - e.geodesic_length(b, a)).abs() < 1e-9);
                let via = e.geodesic_length(a, c) + e.geodesic_length(c, b);
                prop_assert!(g <= via + 1e-9, "{} > {}", g, via);
                let steps = e.geodesic_steps(a, b);
                prop_assert!(steps >= g - 1e-9 && steps < g + 1.0);
            }
        }
    }
}
