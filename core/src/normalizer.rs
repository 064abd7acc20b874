//! Running normalisation of the networks' inputs (`ddpg.normalize`, off by default), for envs
//! whose observations are not at PointEnv's scale (velocities, joint angles).
//!
//! The mean and standard deviation of every observation coordinate, and of every goal
//! coordinate, are kept over the states the agent stores (observations from the
//! observations, goals from the achieved goals: desired and relabelled goals are goals of the
//! same space), in `f64` (Welford's update). Each input row `[observation | goal]` of the
//! actor, the critics and the learned distance is mapped to `(x - mean) / max(std, eps)`,
//! clipped to `[-clip, clip]` (HER's baselines: eps 0.01, clip 5). All of it is computed on
//! the host before the rows reach the backend, so it is the same on every backend; it is
//! saved in checkpoints (and beside a run's weights as `normalizer.json`), and frozen
//! episodes (no transitions stored) leave it as it is.

use serde::{Deserialize, Serialize};

use crate::error::{Result, check};

/// How inputs are normalised: `[ddpg] normalize = { clip = 5.0, eps = 0.01 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NormalizeConfig {
    /// Normalised values are clipped to `[-clip, clip]`.
    pub clip: f32,
    /// The smallest standard deviation divided by (a coordinate that never moves stays 0).
    pub eps: f32,
}

impl Default for NormalizeConfig {
    fn default() -> Self {
        NormalizeConfig {
            clip: 5.0,
            eps: 0.01,
        }
    }
}

impl NormalizeConfig {
    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            self.clip > 0.0 && self.clip.is_finite(),
            "ddpg.normalize.clip",
            self.clip,
            "must be > 0",
        )?;
        check(
            self.eps > 0.0 && self.eps.is_finite(),
            "ddpg.normalize.eps",
            self.eps,
            "must be > 0",
        )
    }
}

/// The running mean and variance of vectors of one size (Welford's update, in `f64`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningStats {
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl RunningStats {
    /// No vector seen yet, of `dim` numbers.
    pub fn new(dim: usize) -> Self {
        RunningStats {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    /// Takes `x` into the statistics.
    pub fn push(&mut self, x: &[f32]) {
        self.count += 1.0;
        for ((m, m2), &x) in self.mean.iter_mut().zip(&mut self.m2).zip(x) {
            let x = f64::from(x);
            let d = x - *m;
            *m += d / self.count;
            *m2 += d * (x - *m);
        }
    }

    /// The mean of each coordinate (0 before any vector).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The population standard deviation of each coordinate (0 before any vector).
    pub fn std(&self) -> Vec<f64> {
        let n = self.count.max(1.0);
        self.m2.iter().map(|m2| (m2 / n).sqrt()).collect()
    }

    fn dim(&self) -> usize {
        self.mean.len()
    }
}

/// The normaliser of a learner's inputs: observation and goal statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// The clip and the smallest standard deviation.
    pub config: NormalizeConfig,
    /// Statistics of the stored observations, `obs_dim` coordinates.
    pub observations: RunningStats,
    /// Statistics of the stored achieved goals, `goal_dim` coordinates; desired and
    /// relabelled goals are normalised with them.
    pub goals: RunningStats,
}

impl Normalizer {
    /// A normaliser that has seen nothing, for observations of `obs_dim` and goals of
    /// `goal_dim` numbers.
    pub fn new(config: NormalizeConfig, obs_dim: usize, goal_dim: usize) -> Self {
        Normalizer {
            config,
            observations: RunningStats::new(obs_dim),
            goals: RunningStats::new(goal_dim),
        }
    }

    /// Takes a stored state into the statistics: its observation and achieved goal.
    pub fn observe(&mut self, observation: &[f32], achieved_goal: &[f32]) {
        self.observations.push(observation);
        self.goals.push(achieved_goal);
    }

    /// Refuses statistics of other sizes than `obs_dim` and `goal_dim` (a checkpoint or file
    /// of another env).
    pub fn validate(&self, obs_dim: usize, goal_dim: usize) -> Result<()> {
        check(
            self.observations.dim() == obs_dim && self.goals.dim() == goal_dim,
            "normalizer",
            format!("({}, {})", self.observations.dim(), self.goals.dim()),
            &format!("must have the env's sizes ({obs_dim}, {goal_dim})"),
        )
    }

    /// Normalises each `[observation | goal]` row of `rows` in place.
    pub fn apply(&self, rows: &mut [f32]) {
        let shift: Vec<f64> = self
            .observations
            .mean()
            .iter()
            .chain(self.goals.mean())
            .copied()
            .collect();
        let eps = f64::from(self.config.eps);
        let scale: Vec<f64> = self
            .observations
            .std()
            .into_iter()
            .chain(self.goals.std())
            .map(|s| 1.0 / s.max(eps))
            .collect();
        let clip = self.config.clip;
        for row in rows.chunks_mut(shift.len()) {
            for ((x, m), s) in row.iter_mut().zip(&shift).zip(&scale) {
                *x = (((f64::from(*x) - m) * s) as f32).clamp(-clip, clip);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_running_stats_are_the_data_s_mean_and_deviation() {
        let mut s = RunningStats::new(2);
        for x in [[1.0f32, 10.0], [2.0, 10.0], [6.0, 10.0]] {
            s.push(&x);
        }
        assert_eq!(s.mean(), &[3.0, 10.0]);
        // population variance of 1, 2, 6: (4 + 1 + 9) / 3
        let std = s.std();
        assert!((std[0] - (14.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(std[1], 0.0);
    }

    #[test]
    fn rows_are_centred_scaled_floored_and_clipped() {
        let mut n = Normalizer::new(NormalizeConfig::default(), 1, 1);
        // observations 0 and 4 (mean 2, std 2); goals all 7 (std 0: divided by eps)
        n.observe(&[0.0], &[7.0]);
        n.observe(&[4.0], &[7.0]);
        let mut rows = vec![4.0, 7.0, 2.0, 7.001, -100.0, 8.0];
        n.apply(&mut rows);
        assert_eq!(rows[0], 1.0);
        assert_eq!(rows[1], 0.0);
        assert_eq!(rows[2], 0.0);
        assert!((rows[3] - 0.1).abs() < 1e-3, "{rows:?}");
        assert_eq!(rows[4], -5.0, "clipped");
        assert_eq!(rows[5], 5.0, "1 / eps = 100: clipped");
    }

    #[test]
    fn a_normaliser_of_other_sizes_is_refused() {
        let n = Normalizer::new(NormalizeConfig::default(), 4, 2);
        assert!(n.validate(4, 2).is_ok());
        let e = n.validate(2, 2).unwrap_err().to_string();
        assert!(e.contains("normalizer") && e.contains("(2, 2)"), "{e}");
        let bad = NormalizeConfig {
            clip: 0.0,
            ..NormalizeConfig::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("clip"));
    }
}
