//! End to end: with a reduced budget, HGB-DDPG on empty-mid succeeds clearly more often than
//! the random policy, both measured here on the same env.

use hgb::config::RunConfig;
use hgb::train::{Outcome, TrainOptions, train};
use hgb_core::agent::{Agent, EpisodeOptions, EpisodeRngs, Policy};
use hgb_core::ddpg::DdpgConfig;
use hgb_core::env::GoalEnv;
use hgb_core::native::NativeBackend;
use hgb_core::noise::NoiseConfig;
use hgb_core::rng_for;
use hgb_envs::PointEnv;

const EPISODES: usize = 60;

fn random_policy_success_rate() -> f64 {
    let mut env = PointEnv::variant("empty-mid").unwrap();
    let config = DdpgConfig {
        hidden: vec![4],
        ..DdpgConfig::default()
    };
    let mut agent = Agent::new(
        NativeBackend,
        env.spec(),
        config,
        NoiseConfig::default(),
        None,
        &mut rng_for(0, 0),
    )
    .unwrap();
    let (mut a, mut b, mut c) = (rng_for(5, 1), rng_for(5, 2), rng_for(5, 3));
    let opts = EpisodeOptions {
        policy: Policy::Random,
        store: false,
        plan: false,
        grow_graph: false,
        cleanup: false,
    };
    let successes: usize = (0..EPISODES)
        .map(|_| {
            let mut rngs = EpisodeRngs {
                env: &mut a,
                noise: &mut b,
                policy: &mut c,
            };
            agent
                .run_episode(&mut env, opts, &mut rngs)
                .unwrap()
                .success as usize
        })
        .sum();
    successes as f64 / EPISODES as f64
}

#[test]
fn hgb_ddpg_learns_empty_mid_far_above_the_random_policy() {
    let overrides: Vec<String> = [
        "agent=\"hgb\"",
        "run.env=\"empty-mid\"",
        "experiment.collect_episodes=500",
        "experiment.episodes=60",
        "experiment.iterations=50",
    ]
    .map(String::from)
    .to_vec();
    let config = RunConfig::from_toml("", &overrides).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let opts = TrainOptions {
        out: tmp.path().join("run"),
        ..Default::default()
    };
    let Outcome::Finished(summary) = train(&config, &opts).unwrap() else {
        panic!("the run was interrupted");
    };
    let random = random_policy_success_rate();
    println!(
        "HGB-DDPG {:.3} (last 50: {:.3}) vs random policy {random:.3}",
        summary.success_rate, summary.success_rate_last_50
    );
    assert!(
        summary.success_rate >= random + 0.3 && summary.success_rate >= 3.0 * random,
        "HGB-DDPG {:.3} is not clearly above the random policy's {random:.3}",
        summary.success_rate
    );
}
