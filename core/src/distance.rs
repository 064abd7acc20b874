//! The distance the graph and the planner measure with (SPEC §3, §6): the env's true
//! distance, or one learned by the critic, always evaluated in batches of pairs.
//!
//! A learned distance is in steps. The critic's `Q(s, mu(s, g), g)` with a reward of -1 per
//! step is `-(1 - gamma^d) / (1 - gamma)` for `d` steps to go, so
//! `d = ln(1 + (1 - gamma) Q) / ln(gamma)` ([`steps_from_q`]), clipped to
//! `[0, max_episode_steps]`; the distributional critic's distance is its expected bin.

use std::cell::RefCell;
use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::error::{Result, check};

/// `d(from, to)` for many pairs at once; `d` may be asymmetric.
///
/// # Example
///
/// Any `Fn(from, to) -> f32` is a distance. This one, along a river, costs 1 per unit
/// downstream (rightwards) and 2 per unit upstream: asymmetric, as a learned distance may be.
///
/// ```
/// use hgb_core::distance::{Distance, all_pairs};
///
/// let river = |from: &[f32], to: &[f32]| {
///     let dx = to[0] - from[0];
///     if dx >= 0.0 { dx } else { -2.0 * dx }
/// };
/// let (a, b): (&[f32], &[f32]) = (&[1.0], &[4.0]);
/// assert_eq!(river.batch(&[(a, b), (b, a)])?, [3.0, 6.0]);
/// assert_eq!(river.one(b, b)?, 0.0);
/// // every pair in one batch: row i holds d(points[i], .)
/// assert_eq!(all_pairs(&[a, b], &river)?, [[0.0, 3.0], [6.0, 0.0]]);
/// // a function is one too: the euclidean distance (SPEC §1's true distance)
/// assert_eq!(hgb_core::graph::euclidean.one(&[0.0, 0.0], &[3.0, 4.0])?, 5.0);
/// # Ok::<(), hgb_core::Error>(())
/// ```
pub trait Distance {
    /// `d(from, to)` of each pair, in order: one network forward for a learned distance.
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>>;

    /// `d(from, to)` of one pair.
    fn one(&self, from: &[f32], to: &[f32]) -> Result<f32> {
        Ok(self.batch(&[(from, to)])?[0])
    }
}

/// `d` between every two of `points`, in one batch: row `i` holds `d(points[i], .)`.
pub fn all_pairs(points: &[&[f32]], d: &dyn Distance) -> Result<Vec<Vec<f32>>> {
    let pairs: Vec<(&[f32], &[f32])> = points
        .iter()
        .flat_map(|&a| points.iter().map(move |&b| (a, b)))
        .collect();
    let flat = d.batch(&pairs)?;
    Ok(flat
        .chunks(points.len().max(1))
        .map(<[f32]>::to_vec)
        .collect())
}

/// The distances of pairs already computed while the distance does not change (a learned
/// one within an episode: the networks train between episodes), by the exact bits of the
/// two states. [`KnownPairs::recording`] computes every pair and keeps the values of its
/// last batch only, each batch replacing the one before; [`KnownPairs::reading`] serves the
/// pairs that last recorded batch or an earlier reading computed, and computes (and keeps)
/// only the rest, in one batch. Off (`KnownPairs::new(false)`), both compute every pair.
///
/// What it saves: a candidate's batch ([`crate::sgm::Sgm::consider`]) holds `d(s, n)` for
/// every node `n`, which the next step's localisation asks for again with `s` as the start
/// ([`crate::planner::Plan::localise`]), and localisation's `d(n, goal)` is the same at every
/// step of an episode. Only the last candidate's batch is kept, as only it can be asked for
/// again: keeping every step's would grow the map by 2 N + 1 pairs a step, and cost more to
/// fill than it saves. A value served is one computed in another batch: the native
/// backend's products of at most 8 rows sum in another order than wider ones, so a pair
/// computed alone may differ from the same pair in a wide batch in its last bit.
#[derive(Debug, Default)]
pub struct KnownPairs {
    on: bool,
    /// The last recorded batch.
    recorded: RefCell<HashMap<Vec<u32>, f32>>,
    /// What readings computed.
    read: RefCell<HashMap<Vec<u32>, f32>>,
}

/// The key of a pair: `from`'s length, then the bits of `from` and of `to`.
fn pair_key(key: &mut Vec<u32>, from: &[f32], to: &[f32]) {
    key.clear();
    key.push(from.len() as u32);
    key.extend(from.iter().chain(to).map(|x| x.to_bits()));
}

/// Puts each pair's distance into `map`.
fn keep(map: &mut HashMap<Vec<u32>, f32>, pairs: &[(&[f32], &[f32])], ds: &[f32]) {
    let mut key = Vec::new();
    for (&(from, to), &d) in pairs.iter().zip(ds) {
        pair_key(&mut key, from, to);
        map.insert(key.clone(), d);
    }
}

impl KnownPairs {
    /// Kept pairs when `on`; with `false`, a pass-through.
    pub fn new(on: bool) -> Self {
        KnownPairs {
            on,
            ..KnownPairs::default()
        }
    }

    /// `d`, keeping the values of its last batch.
    pub fn recording<'a>(&'a self, d: &'a dyn Distance) -> Recording<'a> {
        Recording { known: self, d }
    }

    /// `d` for the pairs not known yet; the known ones as they were computed.
    pub fn reading<'a>(&'a self, d: &'a dyn Distance) -> Reading<'a> {
        Reading {
            known: self,
            d,
            to: None,
        }
    }

    /// As [`KnownPairs::reading`], keeping only the pairs it computes that end in `to`: for
    /// a caller whose only pairs asked again are those to one state (a planner that offers
    /// the graph no state, localising a new start at every step and the same goal), so that
    /// the start's pairs do not pile up.
    pub fn reading_to<'a>(&'a self, d: &'a dyn Distance, to: &'a [f32]) -> Reading<'a> {
        Reading {
            known: self,
            d,
            to: Some(to),
        }
    }
}

/// [`KnownPairs::recording`].
pub struct Recording<'a> {
    known: &'a KnownPairs,
    d: &'a dyn Distance,
}

impl Distance for Recording<'_> {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        let ds = self.d.batch(pairs)?;
        if self.known.on {
            let mut recorded = self.known.recorded.borrow_mut();
            recorded.clear();
            keep(&mut recorded, pairs, &ds);
        }
        Ok(ds)
    }
}

/// [`KnownPairs::reading`], [`KnownPairs::reading_to`].
pub struct Reading<'a> {
    known: &'a KnownPairs,
    d: &'a dyn Distance,
    /// Keep only the computed pairs ending in this state (all when `None`).
    to: Option<&'a [f32]>,
}

impl Distance for Reading<'_> {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        if !self.known.on {
            return self.d.batch(pairs);
        }
        let mut out = vec![f32::NAN; pairs.len()];
        let mut missing = Vec::new();
        {
            let (recorded, read) = (self.known.recorded.borrow(), self.known.read.borrow());
            let mut key = Vec::new();
            for (i, &(from, to)) in pairs.iter().enumerate() {
                pair_key(&mut key, from, to);
                match recorded.get(&key).or_else(|| read.get(&key)) {
                    Some(&d) => out[i] = d,
                    None => missing.push(i),
                }
            }
        }
        if !missing.is_empty() {
            let asked: Vec<(&[f32], &[f32])> = missing.iter().map(|&i| pairs[i]).collect();
            let ds = self.d.batch(&asked)?;
            let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            let kept: Vec<usize> = match self.to {
                Some(to) => {
                    let to = bits(to);
                    (0..asked.len())
                        .filter(|&k| bits(asked[k].1) == to)
                        .collect()
                }
                None => (0..asked.len()).collect(),
            };
            let (pairs, values): (Vec<_>, Vec<_>) = kept.iter().map(|&k| (asked[k], ds[k])).unzip();
            keep(&mut self.known.read.borrow_mut(), &pairs, &values);
            for (&i, d) in missing.iter().zip(ds) {
                out[i] = d;
            }
        }
        Ok(out)
    }
}

/// Any `Fn(from, to) -> f32` is a distance (the env's true distance, a test's stub).
impl<F: Fn(&[f32], &[f32]) -> f32> Distance for F {
    fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
        Ok(pairs.iter().map(|(a, b)| self(a, b)).collect())
    }
}

/// Which distance the graph uses: `[distance] kind = ...`, recorded in `graph.json`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum DistanceKind {
    /// The env's true distance (PointEnv: euclidean, walls ignored), the thesis's.
    #[default]
    True,
    /// Steps to go from the critic's Q.
    Critic,
    /// The largest of `ensemble` critics' steps to go (pessimistic, as SoRB).
    Ensemble,
    /// The expected bin of a critic over distance bins `1..=max_episode_steps` (SoRB).
    Distributional,
}

impl DistanceKind {
    /// Every kind.
    pub const ALL: [DistanceKind; 4] = [
        DistanceKind::True,
        DistanceKind::Critic,
        DistanceKind::Ensemble,
        DistanceKind::Distributional,
    ];

    /// The name in config files and `graph.json`.
    pub const fn name(self) -> &'static str {
        match self {
            DistanceKind::True => "true",
            DistanceKind::Critic => "critic",
            DistanceKind::Ensemble => "ensemble",
            DistanceKind::Distributional => "distributional",
        }
    }

    /// Whether the distance comes from the networks.
    pub const fn is_learned(self) -> bool {
        !matches!(self, DistanceKind::True)
    }

    /// The default thresholds in this kind's unit: the SPEC's for `true` (env units), and
    /// for the learned kinds (steps) the values the ablation in the results report chose.
    pub const fn default_thresholds(self) -> Thresholds {
        match self {
            DistanceKind::True => Thresholds {
                tau: 0.4,
                max_distance: 1.0,
                close_enough: 0.5,
                clip_twc: false,
            },
            // One step reaching the goal is d = 0 for the scalar critics ...
            DistanceKind::Critic | DistanceKind::Ensemble => Thresholds {
                tau: 1.0,
                max_distance: 1.0,
                close_enough: 0.5,
                clip_twc: true,
            },
            // ... and bin 1 for the distributional one: the same thresholds one bin on.
            DistanceKind::Distributional => Thresholds {
                tau: 1.0,
                max_distance: 2.0,
                close_enough: 1.5,
                clip_twc: true,
            },
        }
    }
}

impl std::fmt::Display for DistanceKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The settings that depend on the distance's unit: `sgm.tau`, `sgm.max_distance`,
/// `planner.close_enough`, and `sgm.clip_twc`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// [`SgmConfig::tau`](crate::sgm::SgmConfig::tau), the TWC threshold.
    pub tau: f32,
    /// [`SgmConfig::max_distance`](crate::sgm::SgmConfig::max_distance), MAXDIST.
    pub max_distance: f32,
    /// [`PlannerConfig::close_enough`](crate::planner::PlannerConfig::close_enough).
    pub close_enough: f32,
    /// [`SgmConfig::clip_twc`](crate::sgm::SgmConfig::clip_twc).
    pub clip_twc: bool,
}

/// The `[distance]` section of a config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistanceConfig {
    /// Which distance the graph uses.
    pub kind: DistanceKind,
    /// Critics of the `ensemble` kind (SoRB: 3).
    pub ensemble: usize,
}

impl Default for DistanceConfig {
    fn default() -> Self {
        DistanceConfig {
            kind: DistanceKind::True,
            ensemble: 3,
        }
    }
}

impl DistanceConfig {
    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            (2..=16).contains(&self.ensemble),
            "distance.ensemble",
            self.ensemble,
            "must be in [2, 16]",
        )
    }

    /// The critics the learner trains for this distance.
    pub fn critics(&self) -> Critics {
        match self.kind {
            DistanceKind::True | DistanceKind::Critic => Critics::Scalar { count: 1 },
            DistanceKind::Ensemble => Critics::Scalar {
                count: self.ensemble,
            },
            DistanceKind::Distributional => Critics::Distributional,
        }
    }
}

/// What the learner's critics are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Critics {
    /// `count` critics of one output each (SPEC §2's critic when `count` is 1), each with
    /// its own initialisation, target network and optimiser; the actor follows their mean.
    Scalar {
        /// Critics in the ensemble (1, or `distance.ensemble` in `[2, 16]`).
        count: usize,
    },
    /// One critic over the distance bins `1..=max_episode_steps` (SoRB).
    Distributional,
}

/// Steps to go for a critic value `q` (reward -1 per step, discount `gamma`):
/// `ln(1 + (1 - gamma) q) / ln(gamma)` (`-q` when `gamma` is 1), clipped to `[0, max]`; a
/// `q` at or below `-1 / (1 - gamma)` (never reached) is `max`.
pub fn steps_from_q(q: f32, gamma: f32, max: f32) -> f32 {
    let d = if gamma >= 1.0 {
        -q
    } else {
        let inner = 1.0 + (1.0 - gamma) * q;
        if inner <= 0.0 {
            max
        } else {
            inner.ln() / gamma.ln()
        }
    };
    d.clamp(0.0, max)
}

/// The critic value of `d` steps to go: `-(1 - gamma^d) / (1 - gamma)` (`-d` when `gamma`
/// is 1); the inverse of [`steps_from_q`] on `[0, max]`.
pub fn q_from_steps(d: f32, gamma: f32) -> f32 {
    if gamma >= 1.0 {
        -d
    } else {
        -(1.0 - gamma.powf(d)) / (1.0 - gamma)
    }
}

/// The distributional critic's target for one transition over `bins` bins (bin `j` is
/// `j + 1` steps): one-hot on bin 1 when the transition reached its goal (`terminated`),
/// else the next state's distribution `next` shifted by one bin, the last bin keeping its
/// mass ("`bins` or more").
pub fn distributional_target(next: &[f32], terminated: bool) -> Vec<f32> {
    let bins = next.len();
    let mut target = vec![0.0; bins];
    if terminated || bins == 1 {
        target[0] = 1.0;
        return target;
    }
    target[1..].copy_from_slice(&next[..bins - 1]);
    target[bins - 1] += next[bins - 1];
    target
}

/// The expected bin of a distribution over bins `1..=p.len()`.
pub fn expected_bin(p: &[f32]) -> f32 {
    p.iter().enumerate().map(|(j, &p)| (j + 1) as f32 * p).sum()
}

/// Softmax of one row of logits.
pub fn softmax(logits: &[f32]) -> Vec<f32> {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let exp: Vec<f32> = logits.iter().map(|&x| (x - max).exp()).collect();
    let sum: f32 = exp.iter().sum();
    exp.into_iter().map(|e| e / sum).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `d = 10 from + to` over 1-D states, counting the batches and pairs it computes.
    #[derive(Default)]
    struct Counted {
        batches: std::cell::Cell<usize>,
        pairs: std::cell::Cell<usize>,
    }

    impl Distance for Counted {
        fn batch(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<f32>> {
            self.batches.set(self.batches.get() + 1);
            self.pairs.set(self.pairs.get() + pairs.len());
            Ok(pairs.iter().map(|(a, b)| 10.0 * a[0] + b[0]).collect())
        }
    }

    #[test]
    fn known_pairs_serve_what_was_computed_and_compute_only_the_rest() {
        let d = Counted::default();
        let known = KnownPairs::new(true);
        let (a, b, c) = ([1.0f32], [2.0f32], [3.0f32]);
        // recording computes every pair, each time, and keeps its last batch only
        let rec = known.recording(&d);
        assert_eq!(rec.one(&c, &b).unwrap(), 32.0);
        assert_eq!(rec.batch(&[(&a, &b), (&b, &a)]).unwrap(), vec![12.0, 21.0]);
        assert_eq!((d.batches.get(), d.pairs.get()), (2, 3));
        assert_eq!(known.reading(&d).one(&c, &b).unwrap(), 32.0);
        assert_eq!(
            (d.batches.get(), d.pairs.get()),
            (3, 4),
            "(c, b) was replaced"
        );
        // reading serves (a, b) and (b, a), computes (a, c) and (c, c) in one batch ...
        let read = known.reading(&d);
        let pairs: [(&[f32], &[f32]); 4] = [(&a, &b), (&a, &c), (&b, &a), (&c, &c)];
        assert_eq!(read.batch(&pairs).unwrap(), vec![12.0, 13.0, 21.0, 33.0]);
        assert_eq!((d.batches.get(), d.pairs.get()), (4, 6));
        // ... and keeps them: nothing is computed the second time; order is the caller's
        let again: [(&[f32], &[f32]); 2] = [(&c, &c), (&a, &c)];
        assert_eq!(read.batch(&again).unwrap(), vec![33.0, 13.0]);
        assert_eq!((d.batches.get(), d.pairs.get()), (4, 6));
        // a pair is ordered: (c, a) is not (a, c)
        assert_eq!(read.one(&c, &a).unwrap(), 31.0);
        assert_eq!((d.batches.get(), d.pairs.get()), (5, 7));
        // states of other lengths are other pairs: ([1, 2], []) is not ([1], [2])
        let (ab, none) = ([1.0f32, 2.0], [0.0f32; 0]);
        let ds = known.reading(&|x: &[f32], y: &[f32]| (x.len() * 100 + y.len()) as f32);
        assert_eq!(ds.one(&ab, &none).unwrap(), 200.0);
        // reading_to keeps only what it computes to its state: (b, c) is kept, (c, b) is not
        let to_c = KnownPairs::new(true);
        let d = Counted::default();
        let read = to_c.reading_to(&d, &c);
        let pairs: [(&[f32], &[f32]); 2] = [(&b, &c), (&c, &b)];
        assert_eq!(read.batch(&pairs).unwrap(), vec![23.0, 32.0]);
        assert_eq!(read.batch(&pairs).unwrap(), vec![23.0, 32.0]);
        assert_eq!(
            (d.batches.get(), d.pairs.get()),
            (2, 3),
            "only (c, b) again"
        );
        // off, both compute every pair
        let off = KnownPairs::new(false);
        let d = Counted::default();
        off.recording(&d).one(&a, &b).unwrap();
        off.reading(&d).one(&a, &b).unwrap();
        off.reading(&d).one(&a, &b).unwrap();
        assert_eq!((d.batches.get(), d.pairs.get()), (3, 3));
    }

    #[test]
    fn steps_round_trip_through_q() {
        for gamma in [0.9f32, 0.99, 1.0] {
            for d in [0.0f32, 0.5, 1.0, 7.0, 42.0, 99.0] {
                let q = q_from_steps(d, gamma);
                let back = steps_from_q(q, gamma, 100.0);
                assert!(
                    (back - d).abs() < 2e-3 * d.max(1.0),
                    "gamma {gamma}: {d} -> {q} -> {back}"
                );
            }
        }
        // hand-checked: gamma 0.99, 10 steps: Q = -(1 - 0.99^10) / 0.01 = -9.5617925
        assert!((q_from_steps(10.0, 0.99) + 9.561_792).abs() < 1e-3);
        assert!((steps_from_q(-9.561_792, 0.99, 100.0) - 10.0).abs() < 1e-3);
    }

    #[test]
    fn steps_are_clipped_to_the_horizon() {
        assert_eq!(steps_from_q(0.5, 0.99, 100.0), 0.0);
        assert_eq!(steps_from_q(-100.0, 0.99, 100.0), 100.0);
        assert_eq!(steps_from_q(-1e6, 0.99, 100.0), 100.0);
        assert_eq!(steps_from_q(-99.0, 0.99, 100.0), 100.0); // ln(0.01)/ln(0.99) = 458
        assert_eq!(steps_from_q(-150.0, 1.0, 100.0), 100.0);
    }

    #[test]
    fn the_distributional_target_is_one_hot_or_shifted() {
        let next = [0.1, 0.2, 0.3, 0.4];
        assert_eq!(distributional_target(&next, true), vec![1.0, 0.0, 0.0, 0.0]);
        let t = distributional_target(&next, false);
        assert_eq!(t, vec![0.0, 0.1, 0.2, 0.3 + 0.4]);
        assert!((t.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(distributional_target(&[1.0], false), vec![1.0]);
        // the expected bin: 1 * 0.1 + 2 * 0.2 + 3 * 0.3 + 4 * 0.4 = 3.0
        assert!((expected_bin(&next) - 3.0).abs() < 1e-6);
        let p = softmax(&[0.0, (2.0f32).ln()]);
        assert!((p[0] - 1.0 / 3.0).abs() < 1e-6 && (p[1] - 2.0 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn closures_are_batched_distances() {
        let d = |a: &[f32], b: &[f32]| b[0] - a[0];
        let (x, y, z) = ([1.0f32], [3.0f32], [0.5f32]);
        assert_eq!(d.batch(&[(&x, &y), (&y, &z)]).unwrap(), vec![2.0, -2.5]);
        assert_eq!(d.one(&z, &x).unwrap(), 0.5);
    }

    #[test]
    fn kinds_parse_by_name_and_the_ensemble_is_checked() {
        for kind in DistanceKind::ALL {
            let text = format!("\"{}\"", kind.name());
            assert_eq!(serde_json::from_str::<DistanceKind>(&text).unwrap(), kind);
        }
        assert!(serde_json::from_str::<DistanceKind>("\"oracle\"").is_err());
        let bad = DistanceConfig {
            ensemble: 1,
            ..DistanceConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("distance.ensemble")
        );
    }
}
