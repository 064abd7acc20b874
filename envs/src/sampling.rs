//! Uniform draws of points: in a disk, in an annulus, over the arena, each redrawn until it
//! is free (inside the arena and off every wall).

use hgb_core::Rng;
use rand::RngExt;

use crate::geometry::{Arena, Point, Segment};

/// A drawn point closer than this to a wall (interior or border) counts as on the wall and is
/// drawn again.
pub const WALL_CLEARANCE: f64 = 1e-9;

/// Whether `p` lies inside the arena and farther than [`WALL_CLEARANCE`] from every segment
/// of `obstacles`.
pub fn is_free(p: Point, arena: &Arena, obstacles: &[Segment]) -> bool {
    p.is_finite()
        && arena.contains(p)
        && obstacles
            .iter()
            .all(|wall| wall.distance_to_point(p) > WALL_CLEARANCE)
}

/// A point uniform (by area) in the disk of radius `radius` around `centre`:
/// `r = radius * sqrt(U)`, `angle = 2 pi U`, with the radius drawn first.
pub fn in_disk(rng: &mut Rng, centre: Point, radius: f64) -> Point {
    let r = radius * rng.random::<f64>().sqrt();
    let angle = std::f64::consts::TAU * rng.random::<f64>();
    centre + Point::new(angle.cos(), angle.sin()) * r
}

/// A point uniform (by area) in the annulus `inner < |p - centre| <= outer`:
/// `r = sqrt(inner^2 + V (outer^2 - inner^2))` with `V = 1 - U` in (0, 1], then the angle.
pub fn in_annulus(rng: &mut Rng, centre: Point, inner: f64, outer: f64) -> Point {
    let v = 1.0 - rng.random::<f64>();
    let r = (inner * inner + v * (outer * outer - inner * inner)).sqrt();
    let angle = std::f64::consts::TAU * rng.random::<f64>();
    centre + Point::new(angle.cos(), angle.sin()) * r
}

/// A point uniform over the arena (x first, then y).
pub fn in_arena(rng: &mut Rng, arena: &Arena) -> Point {
    let x = arena.width * rng.random::<f64>();
    let y = arena.height * rng.random::<f64>();
    Point::new(x, y)
}

/// Draws with `draw` until the point is free (see [`is_free`]).
///
/// Terminates with probability 1 when the region has free points of positive area, which
/// [`PointEnvConfig::validate`](crate::PointEnvConfig::validate) checks.
pub fn free_point(
    rng: &mut Rng,
    arena: &Arena,
    obstacles: &[Segment],
    mut draw: impl FnMut(&mut Rng) -> Point,
) -> Point {
    loop {
        let p = draw(rng);
        if is_free(p, arena, obstacles) {
            return p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn disk_and_annulus_draws_stay_in_their_regions() {
        let mut rng = Rng::seed_from_u64(7);
        let c = Point::new(3.0, 4.0);
        for _ in 0..10_000 {
            assert!(in_disk(&mut rng, c, 1.5).distance(c) <= 1.5 + 1e-12);
            let d = in_annulus(&mut rng, c, 1.0, 1.5).distance(c);
            assert!(d > 1.0 - 1e-12 && d <= 1.5 + 1e-12, "{d}");
        }
    }

    #[test]
    fn disk_draws_are_uniform_by_area() {
        // Half the area of a disk lies within radius R / sqrt(2).
        let mut rng = Rng::seed_from_u64(8);
        let n = 20_000;
        let inner = (0..n)
            .filter(|_| in_disk(&mut rng, Point::default(), 1.0).norm() < 0.5f64.sqrt())
            .count();
        let frac = inner as f64 / f64::from(n);
        assert!((frac - 0.5).abs() < 0.02, "{frac}");
    }

    #[test]
    fn free_means_inside_and_off_the_walls() {
        let arena = Arena::new(10.0, 10.0);
        let mut obstacles = vec![Segment::new(Point::new(0.0, 5.0), Point::new(8.0, 5.0))];
        obstacles.extend(arena.borders());
        assert!(is_free(Point::new(4.0, 4.0), &arena, &obstacles));
        assert!(!is_free(Point::new(4.0, 5.0), &arena, &obstacles));
        assert!(!is_free(Point::new(4.0, 5.0 + 1e-10), &arena, &obstacles));
        assert!(!is_free(Point::new(0.0, 3.0), &arena, &obstacles));
        assert!(!is_free(Point::new(-1.0, 3.0), &arena, &obstacles));
        assert!(!is_free(Point::new(f64::NAN, 3.0), &arena, &obstacles));
    }
}
