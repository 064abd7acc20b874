//! End to end, on every compiled backend: the same short HGB-DDPG run (seed 0, 500 collection
//! episodes, then 60 episodes of 50 updates) on empty-mid succeeds clearly more often than the
//! random policy, both measured here on the same env. The success rates and wall times are
//! printed side by side (`cargo test --release --test integration learning:: -- --nocapture`).

use hgb::run::config::RunConfig;
use hgb::run::train::{Outcome, TrainOptions, train};
use hgb_core::env::GoalEnv;
use hgb_core::rng_for;
use hgb_envs::PointEnv;

const EPISODES: usize = 60;

/// The uniform random policy on empty-mid: actions from the env's own sampler.
fn random_policy_success_rate() -> f64 {
    let mut env = PointEnv::variant("empty-mid").unwrap();
    let (mut env_rng, mut policy_rng) = (rng_for(5, 1), rng_for(5, 3));
    let successes = (0..EPISODES)
        .filter(|_| {
            env.reset(&mut env_rng).unwrap();
            loop {
                let step = env.step(&env.random_action(&mut policy_rng)).unwrap();
                if step.terminated || step.truncated {
                    return step.terminated;
                }
            }
        })
        .count();
    successes as f64 / EPISODES as f64
}

#[test]
fn hgb_ddpg_learns_empty_mid_far_above_the_random_policy_on_every_backend() {
    let random = random_policy_success_rate();
    let mut table = vec![format!("random policy: {random:.3}")];
    let mut failures = vec![];
    for backend in hgb::backends::compiled() {
        let overrides: Vec<String> = [
            "agent=\"hgb\"".to_string(),
            "run.env=\"empty-mid\"".to_string(),
            format!("run.backend=\"{backend}\""),
            "experiment.collect_episodes=500".to_string(),
            "experiment.episodes=60".to_string(),
            "experiment.iterations=50".to_string(),
        ]
        .to_vec();
        let config = RunConfig::from_toml("", &overrides).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let opts = TrainOptions {
            out: tmp.path().join("run"),
            ..Default::default()
        };
        let Outcome::Finished(summary) = train(&config, &opts).unwrap() else {
            panic!("{backend}: the run was interrupted");
        };
        table.push(format!(
            "{backend:>12}: HGB-DDPG {:.3} (last 50: {:.3}), {:.1} s",
            summary.success_rate, summary.success_rate_last_50, summary.wall_seconds
        ));
        if summary.success_rate < random + 0.3 || summary.success_rate < 3.0 * random {
            failures.push(backend);
        }
    }
    println!("{}", table.join("\n"));
    assert!(
        failures.is_empty(),
        "not clearly above the random policy on {failures:?}:\n{}",
        table.join("\n")
    );
}
