//! End to end, on every compiled backend: the same short HGB-DDPG run (seed 0, 500 collection
//! episodes, then 60 episodes of 50 updates) on empty-mid succeeds clearly more often than the
//! random policy, both measured here on the same env. The success rates and wall times are
//! printed side by side (`cargo test --release --test learning -- --nocapture`).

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
