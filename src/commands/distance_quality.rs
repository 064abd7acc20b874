//! How good a learned distance is, against the exact truth: its Spearman rank correlation with
//! the geodesic (the shortest wall-avoiding path, [`PointEnv::geodesic_steps`]) over random
//! pairs of free points of the arena, beside the euclidean distance's.
//!
//! The pieces of `hgb distance`: [`spearman`], [`random_pairs`], [`quality`]; the heat map of
//! a distance to one goal is [`crate::picture::distance_map`]. A distance is any batched function of
//! `(from, to)` pairs, so the learned one (the critic's) and the exact ones are measured
//! alike.

use hgb_core::rng_for;
use hgb_envs::{Point, PointEnv, sampling};
use serde::Serialize;

/// What a batched distance is called with: pairs `(from, to)` of states, the same as
/// `&[(&[f32], &[f32])]` in the signatures of [`quality`] and
/// [`heat_map`](crate::picture::distance_map::heat_map).
pub type Batch<'a, 'b> = [(&'a [f32], &'b [f32])];

/// The stream of [`rng_for`]`(seed, ·)` that [`random_pairs`] draws from.
pub const PAIR_STREAM: u64 = 0;

/// Spearman's rank correlation of `x` and `y`: the Pearson correlation of their ranks, tied
/// values sharing the average of their ranks. In [-1, 1]; NaN when there are fewer than two
/// values, when either side is constant, or when a value is NaN.
///
/// # Panics
/// When `x` and `y` differ in length.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "spearman: x and y differ in length");
    if x.len() < 2 || x.iter().chain(y).any(|v| v.is_nan()) {
        return f64::NAN;
    }
    pearson(&ranks(x), &ranks(y))
}

/// The ranks of `v` from 1, ties given the average of the ranks they span.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && v[order[end]] == v[order[start]] {
            end += 1;
        }
        // Ranks start + 1 ..= end, averaged.
        let rank = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = rank;
        }
        start = end;
    }
    ranks
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (da, db) = (a - mx, b - my);
        sxy += da * db;
        sxx += da * da;
        syy += db * db;
    }
    if sxx == 0.0 || syy == 0.0 {
        return f64::NAN;
    }
    (sxy / (sxx * syy).sqrt()).clamp(-1.0, 1.0)
}

/// `n` pairs `(from, to)` of free points (inside the arena, off every wall, as
/// [`sampling::is_free`] says), each point uniform over the arena and independent,
/// deterministic from `seed` (stream [`PAIR_STREAM`]). A point is drawn again while its `f32`
/// rounding, which is what a network sees, is not free.
pub fn random_pairs(env: &PointEnv, n: usize, seed: u64) -> Vec<([f32; 2], [f32; 2])> {
    let mut rng = rng_for(seed, PAIR_STREAM);
    let arena = env.arena();
    let obstacles = env.obstacles();
    let mut point = || loop {
        let p = sampling::free_point(&mut rng, &arena, obstacles, |r| {
            sampling::in_arena(r, &arena)
        })
        .to_f32_array();
        if sampling::is_free(f64_point(p), &arena, obstacles) {
            return p;
        }
    };
    (0..n).map(|_| (point(), point())).collect()
}

fn f64_point([x, y]: [f32; 2]) -> Point {
    Point::new(f64::from(x), f64::from(y))
}

/// How well a distance orders pairs of points, against the geodesic; see [`quality`].
///
/// The correlations are Spearman's ([`spearman`]) over the [`pairs`](Self::pairs) kept; a
/// correlation that cannot be computed (fewer than two pairs, a constant side) is NaN, which
/// JSON writes as `null`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quality {
    /// The env's name.
    pub env: String,
    /// The seed the pairs were drawn with.
    pub seed: u64,
    /// Pairs drawn.
    pub pairs_drawn: usize,
    /// Pairs kept: drawn, less the two kinds skipped below.
    pub pairs: usize,
    /// Pairs skipped because the walls separate their points (geodesic infinite).
    pub unreachable_pairs_skipped: usize,
    /// Pairs skipped because the learned distance was not finite there.
    pub non_finite_learned_skipped: usize,
    /// Learned distance against the geodesic steps ([`PointEnv::geodesic_steps`]): the
    /// headline number.
    pub spearman_learned_geodesic: f64,
    /// Learned distance against the geodesic length (no rounding to steps, fewer ties).
    pub spearman_learned_geodesic_length: f64,
    /// The euclidean distance against the geodesic steps: what a distance that ignores the
    /// walls scores, the baseline to beat.
    pub spearman_euclidean_geodesic: f64,
    /// Learned distance against the euclidean distance.
    pub spearman_learned_euclidean: f64,
    /// Kept pairs whose geodesic is longer than their euclidean distance (the straight
    /// segment crosses a wall): where knowing the walls matters.
    pub detour_pairs: usize,
    /// Learned distance against the geodesic steps over the detour pairs only.
    pub spearman_learned_geodesic_detour: f64,
    /// Means over the kept pairs.
    pub mean_learned: f64,
    pub mean_geodesic_steps: f64,
    pub mean_euclidean: f64,
}

/// Measures the distance `learned` on `n` random pairs of free points ([`random_pairs`] with
/// `seed`) against the exact geodesic of `env` and against the euclidean distance.
///
/// `learned` is called once, with all `n` pairs `(from, to)`, and must return one distance
/// per pair, in order (a critic's steps-to-go, for instance). Pairs whose points the walls
/// separate are skipped and counted, as are pairs where `learned` is not finite. Its error,
/// if it fails, is returned as is.
///
/// # Panics
/// When `learned` returns a number of distances other than `n`.
pub fn quality<E>(
    env: &PointEnv,
    mut learned: impl FnMut(&[(&[f32], &[f32])]) -> Result<Vec<f32>, E>,
    n: usize,
    seed: u64,
) -> Result<Quality, E> {
    let pairs = random_pairs(env, n, seed);
    let batch: Vec<(&[f32], &[f32])> = pairs
        .iter()
        .map(|(a, b)| (a.as_slice(), b.as_slice()))
        .collect();
    let values = learned(&batch)?;
    assert_eq!(
        values.len(),
        n,
        "the learned distance returned {} values for {n} pairs",
        values.len()
    );
    let (mut learned_kept, mut steps, mut lengths, mut euclidean) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut detour = Vec::new();
    let (mut unreachable, mut non_finite) = (0, 0);
    for ((a, b), &value) in pairs.iter().zip(&values) {
        let (a, b) = (f64_point(*a), f64_point(*b));
        let length = env.geodesic_length(a, b);
        if !length.is_finite() {
            unreachable += 1;
            continue;
        }
        if !value.is_finite() {
            non_finite += 1;
            continue;
        }
        let straight = a.distance(b);
        learned_kept.push(f64::from(value));
        steps.push(env.geodesic_steps(a, b));
        lengths.push(length);
        euclidean.push(straight);
        detour.push(length > straight + 1e-9);
    }
    let only_detours = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(&detour)
            .filter(|(_, d)| **d)
            .map(|(x, _)| *x)
            .collect()
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Ok(Quality {
        env: env.config().name.clone(),
        seed,
        pairs_drawn: n,
        pairs: learned_kept.len(),
        unreachable_pairs_skipped: unreachable,
        non_finite_learned_skipped: non_finite,
        spearman_learned_geodesic: spearman(&learned_kept, &steps),
        spearman_learned_geodesic_length: spearman(&learned_kept, &lengths),
        spearman_euclidean_geodesic: spearman(&euclidean, &steps),
        spearman_learned_euclidean: spearman(&learned_kept, &euclidean),
        detour_pairs: detour.iter().filter(|d| **d).count(),
        spearman_learned_geodesic_detour: spearman(
            &only_detours(&learned_kept),
            &only_detours(&steps),
        ),
        mean_learned: mean(&learned_kept),
        mean_geodesic_steps: mean(&steps),
        mean_euclidean: mean(&euclidean),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hgb_envs::PointEnvConfig;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn spearman_by_hand() {
        // Monotone, even when not linear: 1; reversed: -1.
        close(
            spearman(&[1.0, 2.0, 3.0, 4.0], &[1.0, 8.0, 27.0, 64.0]),
            1.0,
        );
        close(spearman(&[1.0, 2.0, 3.0, 4.0], &[4.0, 3.0, 2.0, 1.0]), -1.0);
        // One swap among five: 1 - 6 * 4 / (5 * 24) = 0.8.
        close(
            spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 1.0, 4.0, 3.0, 5.0]),
            0.8,
        );
        // Ties: ranks x = [1, 2.5, 2.5, 4], y = [1, 3, 2, 4]; cov 4.5, var 4.5 and 5, so
        // 4.5 / sqrt(22.5) = sqrt(0.9).
        close(
            spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 3.0, 2.0, 4.0]),
            0.9f64.sqrt(),
        );
        assert_eq!(
            ranks(&[3.0, 1.0, 3.0, 3.0, 2.0]),
            vec![4.0, 1.0, 4.0, 4.0, 2.0]
        );
        // Undefined: too short, constant, NaN.
        assert!(spearman(&[1.0], &[2.0]).is_nan());
        assert!(spearman(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]).is_nan());
        assert!(spearman(&[1.0, f64::NAN, 3.0], &[1.0, 2.0, 3.0]).is_nan());
        // Infinite values rank like any other.
        close(spearman(&[1.0, 2.0, f64::INFINITY], &[1.0, 2.0, 3.0]), 1.0);
    }

    #[test]
    fn random_pairs_are_free_uniform_and_seeded() {
        let env = PointEnv::variant("hooks-far").unwrap();
        let pairs = random_pairs(&env, 2000, 7);
        assert_eq!(pairs.len(), 2000);
        assert_eq!(pairs, random_pairs(&env, 2000, 7));
        assert_ne!(pairs, random_pairs(&env, 2000, 8));
        let (arena, obstacles) = (env.arena(), env.obstacles());
        for (a, b) in &pairs {
            assert!(sampling::is_free(f64_point(*a), &arena, obstacles));
            assert!(sampling::is_free(f64_point(*b), &arena, obstacles));
        }
        // Uniform: about a quarter of the points in each quadrant.
        let lower_left = pairs
            .iter()
            .flat_map(|(a, b)| [a, b])
            .filter(|p| p[0] < 5.0 && p[1] < 5.0)
            .count();
        let frac = lower_left as f64 / 4000.0;
        assert!((frac - 0.25).abs() < 0.03, "{frac}");
    }

    /// A batched distance computed per pair by `f`.
    fn per_pair(f: impl Fn(Point, Point) -> f64) -> impl FnMut(&Batch) -> Result<Vec<f32>, String> {
        move |batch| {
            Ok(batch
                .iter()
                .map(|(a, b)| {
                    let (a, b) = (
                        Point::from_f32_slice(a).unwrap(),
                        Point::from_f32_slice(b).unwrap(),
                    );
                    f(a, b) as f32
                })
                .collect())
        }
    }

    #[test]
    fn the_geodesic_scores_one_and_the_euclidean_its_baseline() {
        let env = PointEnv::variant("hooks-far").unwrap();
        let geodesic = {
            let env = env.clone();
            per_pair(move |a, b| env.geodesic_steps(a, b))
        };
        let q = quality(&env, geodesic, 500, 1).unwrap();
        assert_eq!(
            (q.pairs_drawn, q.pairs, q.unreachable_pairs_skipped),
            (500, 500, 0)
        );
        assert_eq!((q.env.as_str(), q.seed), ("hooks-far", 1));
        close(q.spearman_learned_geodesic, 1.0);
        close(q.spearman_learned_geodesic_detour, 1.0);
        close(q.spearman_learned_euclidean, q.spearman_euclidean_geodesic);
        assert!(q.detour_pairs > 100, "{}", q.detour_pairs);
        // The euclidean distance ignores the hooks: clearly below 1 on hooks.
        let q = quality(&env, per_pair(|a, b| a.distance(b)), 500, 1).unwrap();
        close(q.spearman_learned_euclidean, 1.0);
        assert!(q.spearman_learned_geodesic < 0.9, "{q:?}");
        assert!(q.spearman_learned_geodesic_detour < q.spearman_learned_geodesic);
        assert!(q.mean_geodesic_steps >= q.mean_euclidean);
        let json = serde_json::to_value(&q).unwrap();
        assert_eq!(json["pairs"], 500);
        // On the empty arena there are no detours; that correlation is null in JSON.
        let empty = PointEnv::variant("empty-far").unwrap();
        let q = quality(&empty, per_pair(|a, b| a.distance(b)), 200, 1).unwrap();
        assert_eq!(q.detour_pairs, 0);
        assert!(q.spearman_learned_geodesic > 0.99);
        assert!(serde_json::to_value(&q).unwrap()["spearman_learned_geodesic_detour"].is_null());
        // The learned distance's error is passed through.
        let failing = |_: &[(&[f32], &[f32])]| Err::<Vec<f32>, _>("no model");
        assert_eq!(quality(&env, failing, 10, 0), Err("no model"));
    }

    #[test]
    fn unreachable_and_non_finite_pairs_are_skipped_and_counted() {
        // A wall from border to border: about half the pairs are separated.
        let env = PointEnv::new(PointEnvConfig {
            walls: vec![hgb_envs::WallConfig::new(0.0, 5.0, 10.0, 5.0)],
            ..PointEnvConfig::default()
        })
        .unwrap();
        let mut calls = 0;
        let q = quality(
            &env,
            |batch: &[(&[f32], &[f32])]| {
                calls += 1;
                Ok::<_, ()>(
                    batch
                        .iter()
                        .map(|(a, _)| if a[0] < 1.0 { f32::NAN } else { a[1] })
                        .collect(),
                )
            },
            400,
            3,
        )
        .unwrap();
        assert_eq!(calls, 1);
        assert!(
            (150..250).contains(&q.unreachable_pairs_skipped),
            "{}",
            q.unreachable_pairs_skipped
        );
        assert!(q.non_finite_learned_skipped > 0);
        assert_eq!(
            q.pairs + q.unreachable_pairs_skipped + q.non_finite_learned_skipped,
            400
        );
        assert_eq!(q.detour_pairs, 0);
    }
}
