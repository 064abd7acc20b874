//! Plane geometry in `f64`: points, segments, their exact intersection, and the rectangular
//! arena.
//!
//! "Exact" means the intersection is computed from the segments themselves (no grid, no
//! sampling along the path): touching counts as intersecting, and the contact point is the
//! one nearest to the start of the moving segment.

use std::ops::{Add, Mul, Sub};

/// A point (or a vector) of the plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// Horizontal coordinate.
    pub x: f64,
    /// Vertical coordinate.
    pub y: f64,
}

impl Point {
    /// The point `(x, y)`.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// The point whose coordinates are the two numbers of `v`, or `None` when `v` does not
    /// hold exactly two numbers.
    pub fn from_f32_slice(v: &[f32]) -> Option<Self> {
        match v {
            [x, y] => Some(Self::new(f64::from(*x), f64::from(*y))),
            _ => None,
        }
    }

    /// The point rounded to `f32`, as `[x, y]`.
    pub fn to_f32_array(self) -> [f32; 2] {
        [self.x as f32, self.y as f32]
    }

    /// The dot product with `other`.
    pub fn dot(self, other: Self) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// The z component of the cross product with `other` (positive when `other` turns left).
    pub fn cross(self, other: Self) -> f64 {
        self.x * other.y - self.y * other.x
    }

    /// The euclidean length of the vector.
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }

    /// The euclidean distance to `other`.
    pub fn distance(self, other: Self) -> f64 {
        (self - other).norm()
    }

    /// Both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Add for Point {
    type Output = Point;
    fn add(self, rhs: Point) -> Point {
        Point::new(self.x + rhs.x, self.y + rhs.y)
    }
}

impl Sub for Point {
    type Output = Point;
    fn sub(self, rhs: Point) -> Point {
        Point::new(self.x - rhs.x, self.y - rhs.y)
    }
}

impl Mul<f64> for Point {
    type Output = Point;
    fn mul(self, rhs: f64) -> Point {
        Point::new(self.x * rhs, self.y * rhs)
    }
}

/// The closed segment from `from` to `to` (a wall, or the path of one step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// The start of the segment.
    pub from: Point,
    /// The end of the segment.
    pub to: Point,
}

impl Segment {
    /// The segment from `from` to `to`.
    pub const fn new(from: Point, to: Point) -> Self {
        Self { from, to }
    }

    /// The vector `to - from`.
    pub fn direction(&self) -> Point {
        self.to - self.from
    }

    /// The length of the segment.
    pub fn length(&self) -> f64 {
        self.direction().norm()
    }

    /// The point `from + t * (to - from)`.
    pub fn at(&self, t: f64) -> Point {
        self.from + self.direction() * t
    }

    /// Where this segment first meets `other`, walking from `self.from` to `self.to`, or
    /// `None` when they do not meet.
    ///
    /// Touching counts: an endpoint of either segment lying on the other is an intersection.
    /// When the segments are collinear and overlap, the overlap point nearest to `self.from`
    /// is returned. A segment of zero length is a point, which meets `other` when it lies on
    /// it.
    pub fn intersection(&self, other: &Segment) -> Option<Point> {
        let p = self.from;
        let r = self.direction();
        let q = other.from;
        let s = other.direction();
        let qp = q - p;
        let denom = r.cross(s);
        if denom != 0.0 {
            // Proper (non-parallel) case: decide with the orientations of the endpoints, which
            // are exact for the coordinates that walls are given in, then locate the point.
            if !straddles(p, self.to, q, other.to) || !straddles(q, other.to, p, self.to) {
                return None;
            }
            let t = (qp.cross(s) / denom).clamp(0.0, 1.0);
            return Some(self.at(t));
        }
        // Parallel: they meet only when collinear.
        if qp.cross(r) != 0.0 || qp.cross(s) != 0.0 {
            return None;
        }
        let rr = r.dot(r);
        if rr == 0.0 {
            // `self` is a point on the line of `other`.
            return other.contains_collinear(p).then_some(p);
        }
        let ss = s.dot(s);
        if ss == 0.0 {
            // `other` is a point on the line of `self`.
            return self.contains_collinear(q).then_some(q);
        }
        // Project `other` onto `self`'s parameter: the overlap is [lo, hi] within [0, 1].
        let t0 = qp.dot(r) / rr;
        let t1 = (other.to - p).dot(r) / rr;
        let lo = t0.min(t1).max(0.0);
        let hi = t0.max(t1).min(1.0);
        if lo > hi {
            return None;
        }
        // Prefer an exact endpoint over a recomputed one.
        if lo == 0.0 {
            Some(p)
        } else if lo == t0 {
            Some(q)
        } else if lo == t1 {
            Some(other.to)
        } else {
            Some(self.at(lo))
        }
    }

    /// Whether this segment meets `other` at all (see [`Segment::intersection`]).
    pub fn intersects(&self, other: &Segment) -> bool {
        self.intersection(other).is_some()
    }

    /// The euclidean distance from `point` to the nearest point of the segment.
    pub fn distance_to_point(&self, point: Point) -> f64 {
        let d = self.direction();
        let dd = d.dot(d);
        if dd == 0.0 {
            return point.distance(self.from);
        }
        let t = ((point - self.from).dot(d) / dd).clamp(0.0, 1.0);
        point.distance(self.at(t))
    }

    /// For a point known to lie on the segment's line: whether it lies within the segment.
    fn contains_collinear(&self, point: Point) -> bool {
        let (lo_x, hi_x) = min_max(self.from.x, self.to.x);
        let (lo_y, hi_y) = min_max(self.from.y, self.to.y);
        (lo_x..=hi_x).contains(&point.x) && (lo_y..=hi_y).contains(&point.y)
    }
}

/// Whether `c` and `d` are not strictly on the same side of the line through `a` and `b`.
fn straddles(a: Point, b: Point, c: Point, d: Point) -> bool {
    let ab = b - a;
    let oc = ab.cross(c - a);
    let od = ab.cross(d - a);
    !((oc > 0.0 && od > 0.0) || (oc < 0.0 && od < 0.0))
}

fn min_max(a: f64, b: f64) -> (f64, f64) {
    if a <= b { (a, b) } else { (b, a) }
}

/// The rectangular arena `[0, width] x [0, height]`, bounded by four walls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arena {
    /// Extent along x.
    pub width: f64,
    /// Extent along y.
    pub height: f64,
}

impl Arena {
    /// The arena `[0, width] x [0, height]`.
    pub const fn new(width: f64, height: f64) -> Self {
        Self { width, height }
    }

    /// Whether `point` lies in the closed rectangle.
    pub fn contains(&self, point: Point) -> bool {
        (0.0..=self.width).contains(&point.x) && (0.0..=self.height).contains(&point.y)
    }

    /// The point of the closed rectangle nearest to `point`.
    pub fn clamp(&self, point: Point) -> Point {
        Point::new(
            point.x.clamp(0.0, self.width),
            point.y.clamp(0.0, self.height),
        )
    }

    /// The four border walls, counter-clockwise from the bottom: bottom, right, top, left.
    pub fn borders(&self) -> [Segment; 4] {
        let (w, h) = (self.width, self.height);
        let corners = [
            Point::new(0.0, 0.0),
            Point::new(w, 0.0),
            Point::new(w, h),
            Point::new(0.0, h),
        ];
        [
            Segment::new(corners[0], corners[1]),
            Segment::new(corners[1], corners[2]),
            Segment::new(corners[2], corners[3]),
            Segment::new(corners[3], corners[0]),
        ]
    }

    /// Half the length of the diagonal: every point of the arena has a point of the arena at
    /// least this far away.
    pub fn half_diagonal(&self) -> f64 {
        0.5 * self.width.hypot(self.height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(ax: f64, ay: f64, bx: f64, by: f64) -> Segment {
        Segment::new(Point::new(ax, ay), Point::new(bx, by))
    }

    #[test]
    fn crossing_segments_meet_at_their_crossing() {
        let a = seg(0.0, 0.0, 2.0, 2.0);
        let b = seg(0.0, 2.0, 2.0, 0.0);
        assert_eq!(a.intersection(&b), Some(Point::new(1.0, 1.0)));
        let c = seg(3.5, 1.5, 3.5, 2.5);
        let wall = seg(0.0, 2.0, 7.0, 2.0);
        assert_eq!(c.intersection(&wall), Some(Point::new(3.5, 2.0)));
    }

    #[test]
    fn touching_endpoints_count() {
        let wall = seg(0.0, 5.0, 8.0, 5.0);
        // The moving segment ends on the wall.
        assert_eq!(
            seg(4.0, 4.0, 4.0, 5.0).intersection(&wall),
            Some(Point::new(4.0, 5.0))
        );
        // The moving segment crosses the wall's end point.
        assert_eq!(
            seg(8.0, 4.5, 8.0, 5.5).intersection(&wall),
            Some(Point::new(8.0, 5.0))
        );
        // Endpoint to endpoint.
        assert_eq!(
            seg(8.0, 5.0, 9.0, 6.0).intersection(&wall),
            Some(Point::new(8.0, 5.0))
        );
        // Just beside the end: no contact.
        assert_eq!(
            seg(8.000_001, 4.5, 8.000_001, 5.5).intersection(&wall),
            None
        );
    }

    #[test]
    fn disjoint_and_parallel_segments_do_not_meet() {
        assert_eq!(
            seg(0.0, 0.0, 1.0, 0.0).intersection(&seg(0.0, 1.0, 1.0, 1.0)),
            None
        );
        assert_eq!(
            seg(0.0, 0.0, 1.0, 1.0).intersection(&seg(2.0, 0.0, 3.0, -1.0)),
            None
        );
        // Collinear but apart.
        assert_eq!(
            seg(0.0, 0.0, 1.0, 0.0).intersection(&seg(1.5, 0.0, 3.0, 0.0)),
            None
        );
    }

    #[test]
    fn collinear_overlap_returns_the_point_nearest_the_start() {
        let wall = seg(0.0, 5.0, 8.0, 5.0);
        // Moving left along the wall's line into its end.
        assert_eq!(
            seg(8.5, 5.0, 7.5, 5.0).intersection(&wall),
            Some(Point::new(8.0, 5.0))
        );
        // Moving right from inside: the start itself.
        assert_eq!(
            seg(7.5, 5.0, 8.5, 5.0).intersection(&wall),
            Some(Point::new(7.5, 5.0))
        );
        // Reversed wall orientation gives the same answer.
        let llaw = seg(8.0, 5.0, 0.0, 5.0);
        assert_eq!(
            seg(8.5, 5.0, 7.5, 5.0).intersection(&llaw),
            Some(Point::new(8.0, 5.0))
        );
        // Overlap strictly inside the moving segment.
        assert_eq!(
            seg(-1.0, 0.0, 3.0, 0.0).intersection(&seg(2.0, 0.0, 1.0, 0.0)),
            Some(Point::new(1.0, 0.0))
        );
    }

    #[test]
    fn zero_length_segments_are_points() {
        let wall = seg(0.0, 5.0, 8.0, 5.0);
        let on = seg(3.0, 5.0, 3.0, 5.0);
        let off = seg(3.0, 5.1, 3.0, 5.1);
        assert_eq!(on.intersection(&wall), Some(Point::new(3.0, 5.0)));
        assert_eq!(off.intersection(&wall), None);
        assert_eq!(wall.intersection(&on), Some(Point::new(3.0, 5.0)));
    }

    #[test]
    fn distance_to_segment() {
        let wall = seg(0.0, 5.0, 8.0, 5.0);
        assert_eq!(wall.distance_to_point(Point::new(4.0, 4.0)), 1.0);
        assert_eq!(wall.distance_to_point(Point::new(11.0, 9.0)), 5.0);
        assert_eq!(wall.distance_to_point(Point::new(-3.0, 1.0)), 5.0);
        assert_eq!(wall.distance_to_point(Point::new(2.0, 5.0)), 0.0);
        let point = seg(1.0, 1.0, 1.0, 1.0);
        assert_eq!(point.distance_to_point(Point::new(4.0, 5.0)), 5.0);
    }

    #[test]
    fn arena_borders_clamp_and_contains() {
        let arena = Arena::new(10.0, 10.0);
        let b = arena.borders();
        assert_eq!(b[0], seg(0.0, 0.0, 10.0, 0.0));
        assert_eq!(b[1], seg(10.0, 0.0, 10.0, 10.0));
        assert_eq!(b[2], seg(10.0, 10.0, 0.0, 10.0));
        assert_eq!(b[3], seg(0.0, 10.0, 0.0, 0.0));
        assert!(arena.contains(Point::new(0.0, 10.0)));
        assert!(!arena.contains(Point::new(-1e-12, 5.0)));
        assert_eq!(arena.clamp(Point::new(-1.0, 12.0)), Point::new(0.0, 10.0));
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        fn coord() -> impl Strategy<Value = f64> {
            -10.0f64..10.0
        }

        proptest! {
            /// A reported contact lies on both segments, and is symmetric in existence.
            #[test]
            fn contact_lies_on_both(ax in coord(), ay in coord(), bx in coord(), by in coord(),
                                    cx in coord(), cy in coord(), dx in coord(), dy in coord()) {
                let s = seg(ax, ay, bx, by);
                let t = seg(cx, cy, dx, dy);
                let st = s.intersection(&t);
                let ts = t.intersection(&s);
                prop_assert_eq!(st.is_some(), ts.is_some());
                if let Some(p) = st {
                    prop_assert!(s.distance_to_point(p) < 1e-9);
                    prop_assert!(t.distance_to_point(p) < 1e-9);
                }
            }

            /// A segment crossing a horizontal wall meets it where linear interpolation says.
            #[test]
            fn crossing_a_horizontal_wall(x0 in 0.0f64..8.0, y0 in 3.0f64..4.99,
                                          x1 in 0.0f64..8.0, y1 in 5.01f64..7.0) {
                let wall = seg(0.0, 5.0, 8.0, 5.0);
                let path = seg(x0, y0, x1, y1);
                let c = path.intersection(&wall);
                prop_assert!(c.is_some());
                let c = c.unwrap_or_default();
                let t = (5.0 - y0) / (y1 - y0);
                prop_assert!((c.x - (x0 + t * (x1 - x0))).abs() < 1e-9);
                prop_assert!((c.y - 5.0).abs() < 1e-9);
            }
        }
    }
}
