//! `hgb distance RUN`: how good a run's learned distance is against the exact truth.
//!
//! Over random pairs of free states of the run's env, the Spearman rank correlation of the
//! learned distance (the run's kind; the `critic` kind of its critic for a run that planned
//! with the true distance) with the geodesic steps around the walls, beside the euclidean
//! distance's; the SGM path bound (SPEC §3) measured over random free states, which a learned
//! distance, not being a metric, need not keep; and, for a goal named with `--goal`, a heat
//! map of `d(s, goal)` over the arena. `--env` measures on another env than the run's.
//! Writes `distance.json` (and `distance-map.png` / `.svg`) into `--out`, the run directory
//! by default.

use std::fmt;
use std::path::PathBuf;

use hgb_core::distance::{Distance, DistanceKind};
use hgb_core::sgm_bound::{PathBound, measure};
use serde::Serialize;

use crate::commands::distance_quality::{Quality, quality, random_pairs};
use crate::error::{Error, Result};
use crate::picture::distance_map::heat_map;

/// What to measure.
#[derive(Debug, Clone, clap::Args)]
pub struct DistanceOptions {
    /// The run directory (its config.toml and weights).
    pub run_dir: PathBuf,
    /// Random state pairs to compare on.
    #[arg(long, default_value_t = 10_000)]
    pub pairs: usize,
    /// Seed of the pairs.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Draw the heat map of d(s, goal) over the arena for this goal, as `X,Y`.
    #[arg(long, value_name = "X,Y", value_parser = parse_point)]
    pub goal: Option<[f32; 2]>,
    /// Cells per side of the heat map.
    #[arg(long, default_value_t = 80)]
    pub cells: usize,
    /// Where the files go (the run directory by default).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The backend (the run's by default).
    #[arg(long)]
    pub backend: Option<String>,
    /// Random free states to measure the SGM path bound over (0: skip it).
    #[arg(long, default_value_t = 300)]
    pub bound_states: usize,
    /// Measure on this env variant or map file (.toml) instead of the run's own: how the
    /// distance does out of distribution (a critic trained on empty-close, among walls).
    #[arg(long, value_name = "ENV")]
    pub env: Option<String>,
}

/// `X,Y` as a point.
fn parse_point(text: &str) -> std::result::Result<[f32; 2], String> {
    let bad = || format!("`{text}` is not a point X,Y (two finite numbers)");
    let (x, y) = text.split_once(',').ok_or_else(bad)?;
    let x: f32 = x.trim().parse().map_err(|_| bad())?;
    let y: f32 = y.trim().parse().map_err(|_| bad())?;
    (x.is_finite() && y.is_finite())
        .then_some([x, y])
        .ok_or_else(bad)
}

/// What `hgb distance` measured.
#[derive(Debug, Clone, Serialize)]
pub struct DistanceReport {
    pub run_dir: PathBuf,
    /// The distance measured.
    pub distance: DistanceKind,
    #[serde(flatten)]
    pub quality: Quality,
    /// The SGM path bound over `--bound-states` random free states (drawn as the pairs'
    /// first points), offered in order to an SGM with the run's thresholds (the `critic`
    /// kind's defaults for a run that planned with the true distance); `None` for 0.
    pub path_bound: Option<PathBoundReport>,
    /// The heat map's files, when `--goal` was given.
    pub heat_map: Option<[PathBuf; 2]>,
}

/// The path bound and the SGM thresholds it was measured with.
#[derive(Debug, Clone, Serialize)]
pub struct PathBoundReport {
    pub tau: f32,
    pub max_distance: f32,
    pub clip_twc: bool,
    #[serde(flatten)]
    pub bound: PathBound,
}

impl fmt::Display for DistanceReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let q = &self.quality;
        writeln!(
            f,
            "{} distance of {} on {} ({} pairs, seed {}; {} unreachable and {} non-finite skipped)",
            self.distance,
            self.run_dir.display(),
            q.env,
            q.pairs,
            q.seed,
            q.unreachable_pairs_skipped,
            q.non_finite_learned_skipped
        )?;
        writeln!(
            f,
            "Spearman vs geodesic steps: learned {:.3}, euclidean {:.3} (learned vs euclidean {:.3})",
            q.spearman_learned_geodesic,
            q.spearman_euclidean_geodesic,
            q.spearman_learned_euclidean
        )?;
        writeln!(
            f,
            "pairs the walls lengthen: {} (learned vs geodesic over them {:.3})",
            q.detour_pairs, q.spearman_learned_geodesic_detour
        )?;
        if let Some(p) = &self.path_bound {
            let b = &p.bound;
            writeln!(
                f,
                "SGM path bound over {} random states (tau {}, max_distance {}): {} nodes, \
                 {} connected pairs, {} without a TWC path, {} beyond cost + 2 k tau \
                 (worst excess {})",
                b.states,
                p.tau,
                p.max_distance,
                b.nodes,
                b.pairs,
                b.missing,
                b.exceeded,
                b.worst_excess
                    .map_or_else(|| "-".to_string(), |w| format!("{w:.3}"))
            )?;
        }
        if let Some([png, svg]) = &self.heat_map {
            writeln!(f, "heat map: {} and {}", png.display(), svg.display())?;
        }
        Ok(())
    }
}

/// Measures as `opts` says and writes `distance.json` (and the heat map).
pub fn distance(opts: &DistanceOptions) -> Result<DistanceReport> {
    if opts.pairs < 2 {
        return Err(Error::Config("--pairs must be >= 2".into()));
    }
    let out = opts.out.clone().unwrap_or_else(|| opts.run_dir.clone());
    std::fs::create_dir_all(&out).map_err(Error::io(&out))?;
    let config = crate::run::dir::read_config(&opts.run_dir)?;
    let kind = match config.algorithm.distance.kind {
        DistanceKind::True => DistanceKind::Critic,
        learned => learned,
    };
    let mut sgm = config.algorithm.sgm;
    if config.algorithm.distance.kind == DistanceKind::True {
        let t = kind.default_thresholds();
        (sgm.tau, sgm.max_distance, sgm.clip_twc) = (t.tau, t.max_distance, t.clip_twc);
    }
    let report = crate::run::agent::with_learned_distance(
        &opts.run_dir,
        opts.backend.as_deref(),
        opts.env.as_deref(),
        |d: &dyn Distance, env| {
            let q = quality(env, |pairs| d.batch(pairs), opts.pairs, opts.seed)?;
            let heat = match opts.goal {
                Some(goal) => {
                    let files = [out.join("distance-map.png"), out.join("distance-map.svg")];
                    let title = format!("{kind} distance to ({}, {}), {}", goal[0], goal[1], q.env);
                    heat_map(
                        env,
                        goal,
                        |pairs| d.batch(pairs),
                        opts.cells,
                        &files[0],
                        &files[1],
                        &title,
                    )?;
                    Some(files)
                }
                None => None,
            };
            let path_bound = match opts.bound_states {
                0 => None,
                n => {
                    let states: Vec<Vec<f32>> = random_pairs(env, n, opts.seed)
                        .into_iter()
                        .map(|(s, _)| s.to_vec())
                        .collect();
                    Some(PathBoundReport {
                        tau: sgm.tau,
                        max_distance: sgm.max_distance,
                        clip_twc: sgm.clip_twc,
                        bound: measure(&states, sgm, d)?,
                    })
                }
            };
            Ok(DistanceReport {
                run_dir: opts.run_dir.clone(),
                distance: kind,
                quality: q,
                path_bound,
                heat_map: heat,
            })
        },
    )?;
    crate::run::dir::write_json(&out.join("distance.json"), &report)?;
    Ok(report)
}
