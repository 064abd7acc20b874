//! Ornstein-Uhlenbeck exploration noise (thesis eq. 11).

use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::error::{Result, check};

/// Parameters of the Ornstein-Uhlenbeck process `x <- x + theta (mu - x) + sigma N(0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// The mean the process returns to (the thesis's "theta").
    pub mu: f32,
    /// The speed of the return to the mean (the thesis's "kappa").
    pub theta: f32,
    /// The volatility.
    pub sigma: f32,
    /// The state at the start of each episode, or of the run when `reset_each_episode` is
    /// off (the reference code starts at 1.0 and never resets).
    pub initial: f32,
    /// Reset the state to `initial` at each episode start.
    pub reset_each_episode: bool,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            mu: 0.0,
            theta: 0.15,
            sigma: 0.2,
            initial: 0.0,
            reset_each_episode: true,
        }
    }
}

impl NoiseConfig {
    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(self.mu.is_finite(), "noise.mu", self.mu, "must be finite")?;
        check(
            (0.0..=1.0).contains(&self.theta),
            "noise.theta",
            self.theta,
            "must be in [0, 1]",
        )?;
        check(
            self.sigma >= 0.0 && self.sigma.is_finite(),
            "noise.sigma",
            self.sigma,
            "must be >= 0",
        )?;
        check(
            self.initial.is_finite(),
            "noise.initial",
            self.initial,
            "must be finite",
        )
    }
}

/// The process's state, one value per action dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OuNoise {
    config: NoiseConfig,
    state: Vec<f32>,
}

impl OuNoise {
    /// A process for `dim` action dimensions, at its initial state.
    pub fn new(config: NoiseConfig, dim: usize) -> Self {
        OuNoise {
            config,
            state: vec![config.initial; dim],
        }
    }

    /// Checks a process read from a file: one finite value per action dimension and the
    /// configured parameters.
    pub fn validate(&self, config: &NoiseConfig, dim: usize) -> Result<()> {
        if self.config != *config
            || self.state.len() != dim
            || self.state.iter().any(|x| !x.is_finite())
        {
            return Err(crate::error::Error::Checkpoint(format!(
                "noise state {:?} does not fit {dim} action dimensions and the config",
                self.state
            )));
        }
        Ok(())
    }

    /// The parameters.
    pub fn config(&self) -> NoiseConfig {
        self.config
    }

    /// Called at each episode start: resets the state when the config says so.
    pub fn episode_start(&mut self) {
        if self.config.reset_each_episode {
            self.state.fill(self.config.initial);
        }
    }

    /// Advances the process one step and returns the new state.
    pub fn sample(&mut self, rng: &mut Rng) -> &[f32] {
        let c = self.config;
        for x in &mut self.state {
            let n: f32 = StandardNormal.sample(rng);
            *x += c.theta * (c.mu - *x) + c.sigma * n;
        }
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_the_recurrence_and_resets() {
        let config = NoiseConfig::default();
        let mut noise = OuNoise::new(config, 2);
        let mut rng = crate::rng_for(3, 0);
        let mut twin = crate::rng_for(3, 0);
        let first = noise.sample(&mut rng).to_vec();
        let n0: f32 = StandardNormal.sample(&mut twin);
        let n1: f32 = StandardNormal.sample(&mut twin);
        assert_eq!(first, vec![0.2 * n0, 0.2 * n1]);
        let second = noise.sample(&mut rng).to_vec();
        let m0: f32 = StandardNormal.sample(&mut twin);
        assert_eq!(second[0], first[0] + 0.15 * (0.0 - first[0]) + 0.2 * m0);
        noise.episode_start();
        assert_eq!(noise.state, vec![0.0, 0.0]);
    }

    #[test]
    fn the_reference_variant_starts_at_one_and_never_resets() {
        let config = NoiseConfig {
            initial: 1.0,
            reset_each_episode: false,
            ..NoiseConfig::default()
        };
        let mut noise = OuNoise::new(config, 1);
        assert_eq!(noise.state, vec![1.0]);
        let x = noise.sample(&mut crate::rng_for(0, 0))[0];
        noise.episode_start();
        assert_eq!(noise.state, vec![x]);
    }

    #[test]
    fn stationary_spread_matches_theory() {
        // Var = sigma^2 / (1 - (1 - theta)^2) for the discrete process.
        let mut noise = OuNoise::new(NoiseConfig::default(), 1);
        let mut rng = crate::rng_for(4, 0);
        let xs: Vec<f32> = (0..200_000).map(|_| noise.sample(&mut rng)[0]).collect();
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32;
        let want = 0.04 / (1.0 - 0.85f32.powi(2));
        assert!(mean.abs() < 0.02, "mean {mean}");
        assert!((var - want).abs() < 0.05 * want, "var {var} want {want}");
    }
}
