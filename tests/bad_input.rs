//! Bad input is refused with a message naming what is wrong, and nothing already written
//! is lost or half-written.

use hgb::run::config::RunConfig;

/// Every config field with a value out of its range, and the name the refusal must carry.
const OUT_OF_RANGE: &[(&str, &str)] = &[
    ("experiment.episodes", "0"),
    ("experiment.graph_reconstruct_freq", "0"),
    ("ddpg.hidden", "[]"),
    ("ddpg.hidden", "[256, 0]"),
    ("ddpg.actor_optimizer.lr", "0.0"),
    ("ddpg.actor_optimizer.lr", "nan"),
    ("ddpg.actor_optimizer.beta1", "1.0"),
    ("ddpg.actor_optimizer.beta2", "-0.1"),
    ("ddpg.actor_optimizer.eps", "0.0"),
    ("ddpg.actor_optimizer.weight_decay", "-1.0"),
    ("ddpg.critic_optimizer.lr", "-3e-4"),
    ("ddpg.critic_optimizer.beta1", "1.5"),
    ("ddpg.critic_optimizer.beta2", "1.0"),
    ("ddpg.critic_optimizer.eps", "-1e-8"),
    ("ddpg.critic_optimizer.weight_decay", "inf"),
    ("ddpg.gamma", "1.5"),
    ("ddpg.tau", "0.0"),
    ("ddpg.batch_size", "0"),
    ("ddpg.buffer_capacity", "10"),
    ("noise.mu", "nan"),
    ("noise.theta", "2.0"),
    ("noise.sigma", "-0.2"),
    ("noise.initial", "inf"),
    ("sgm.tau", "-0.4"),
    ("sgm.max_distance", "0.0"),
    ("sgm.knn", "0"),
    ("planner.close_enough", "0.0"),
    ("planner.max_tries", "0"),
    ("planner.waypoint_reward", "nan"),
    // with keep_removed_after at its default, 0: no removal is counted
    ("planner.removals_in_a_row", "true"),
    ("run.checkpoint_every", "0"),
    ("run.backend", "\"jax\""),
    ("run.env", "\"hooks-near\""),
];

#[test]
fn every_config_field_out_of_range_is_refused_by_name() {
    for (field, value) in OUT_OF_RANGE {
        let config = RunConfig::from_toml("", &[format!("{field}={value}")])
            .unwrap_or_else(|e| panic!("{field}={value} did not parse: {e}"));
        let err = config
            .validate()
            .err()
            .unwrap_or_else(|| panic!("{field} = {value} was accepted"))
            .to_string();
        let name = field.rsplit('.').next().unwrap();
        let named = err.contains(field)
            || (field.starts_with("run.") && err.contains(value.trim_matches('"')));
        assert!(
            named,
            "{field} = {value}: the message does not name it: {err}"
        );
        assert!(
            err.contains(name) || err.contains(value.trim_matches('"')),
            "{err}"
        );
    }
}

#[test]
fn unknown_keys_and_wrong_types_are_refused_by_name() {
    for (text, want) in [
        ("[ddpg]\nlearning_rate = 0.1\n", "learning_rate"),
        ("agnet = \"hgb\"\n", "agnet"),
        ("[run]\nbackand = \"native\"\n", "backand"),
        ("[experiment]\ncollection = \"bogus\"\n", "bogus"),
        ("agent = \"sac\"\n", "sac"),
        ("[ddpg]\ngamma = \"high\"\n", "gamma"),
        ("[ddpg\n", "TOML"),
    ] {
        // the key is named by the TOML error, the source of the config error
        let err = format!(
            "{:#}",
            anyhow::Error::new(RunConfig::from_toml(text, &[]).unwrap_err())
        );
        assert!(err.contains(want), "{text:?}: {err}");
    }
}

#[test]
fn a_network_that_diverges_stops_training_and_keeps_the_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_hgb"))
        .args([
            "train",
            "--env",
            "empty-mid",
            "--collect-episodes",
            "50",
            "--episodes",
            "5",
            "--iterations",
            "20",
            "--set",
            "ddpg.critic_optimizer.lr=1e30",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("episode 0") && err.contains("not finite"),
        "{err}"
    );
    assert!(
        err.contains("checkpoint.safetensors") && err.contains("--resume"),
        "{err}"
    );
    // the checkpoint after collection is intact and nothing of the failed episode was kept
    assert!(out.join("checkpoint.safetensors").exists());
    assert!(!out.join("actor.safetensors").exists());
    assert!(!out.join("summary.json").exists());
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1, "{csv}");
}
