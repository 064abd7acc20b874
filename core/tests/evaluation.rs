//! Evaluations between training episodes (`experiment.eval_every_steps`): they run when the
//! run's env steps pass each multiple of the period, every one on the same episodes, and
//! they change nothing of the run.

use crate::common::Sled;
use hgb_core::agent::AgentKind;
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{Config, EpisodeRecord, Phase, Runner};
use hgb_core::native::NativeBackend;

fn config(eval_every_steps: usize) -> Config {
    let mut c = Config::new(AgentKind::Hgb);
    c.ddpg.hidden = vec![16];
    c.experiment.collect_episodes = 10;
    c.experiment.iterations = 20;
    c.experiment.graph_reconstruct_freq = 3;
    c.experiment.eval_every_steps = eval_every_steps;
    c.experiment.eval_episodes = 4;
    c
}

/// `episodes` training episodes after the collection phase; their records without wall time.
fn run(runner: &mut Runner<NativeBackend>, episodes: usize) -> Vec<EpisodeRecord> {
    let mut env = Sled::new();
    runner.collect(&mut env).unwrap();
    (0..episodes)
        .map(|_| {
            let (r, _) = runner.episode(&mut env, Phase::Train).unwrap();
            EpisodeRecord {
                wall_seconds: 0.0,
                ..r
            }
        })
        .collect()
}

#[test]
fn evaluations_change_nothing_of_the_run() {
    let spec = Sled::new().spec();
    let mut plain = Runner::new(NativeBackend, config(0), spec).unwrap();
    let mut evaluated = Runner::new(NativeBackend, config(40), spec).unwrap();
    assert_eq!(run(&mut plain, 8), run(&mut evaluated, 8));
    assert!(plain.evals().is_empty());
    let graph = |r: &Runner<NativeBackend>| {
        let g = r.agent().memory().unwrap().graph();
        (g.node_count(), g.edges().collect::<Vec<_>>())
    };
    assert_eq!(graph(&plain), graph(&evaluated));
    // one evaluation after each training episode that passed a multiple of 40 env steps
    let evals = evaluated.evals();
    assert!(!evals.is_empty());
    let mut steps = evaluated.collected().unwrap().steps;
    let mut last = 0;
    let mut expected = Vec::new();
    for (i, r) in evaluated.records().iter().enumerate() {
        steps += r.steps;
        if steps / 40 > last / 40 {
            expected.push((steps, i + 1));
            last = steps;
        }
    }
    let got: Vec<(usize, usize)> = evals.iter().map(|e| (e.env_steps, e.episodes)).collect();
    assert_eq!(got, expected);
    for e in evals {
        assert_eq!(e.eval_episodes, 4);
        assert!((0.0..=1.0).contains(&e.success_rate));
        assert!(e.mean_steps >= 1.0 && e.mean_steps <= 30.0);
    }
}

#[test]
fn every_evaluation_runs_the_same_episodes_and_resumes() {
    let spec = Sled::new().spec();
    let mut runner = Runner::new(NativeBackend, config(40), spec).unwrap();
    run(&mut runner, 3);
    let mut env = Sled::new();
    let a = runner.evaluate(&mut env).unwrap().clone();
    let b = runner.evaluate(&mut env).unwrap().clone();
    assert_eq!(
        (a.success_rate, a.mean_steps),
        (b.success_rate, b.mean_steps)
    );
    let bytes = runner.checkpoint().unwrap();
    let back = Runner::resume(NativeBackend, runner.config().clone(), spec, &bytes).unwrap();
    assert_eq!(back.evals(), runner.evals());
}

#[test]
fn an_env_step_budget_ends_training_after_the_episode_that_reaches_it() {
    let spec = Sled::new().spec();
    let mut c = config(0);
    c.experiment.episodes = 1000;
    c.experiment.max_env_steps = 400;
    let mut runner = Runner::new(NativeBackend, c, spec).unwrap();
    let mut env = Sled::new();
    runner.collect(&mut env).unwrap();
    let mut before = runner.env_steps();
    assert!(before < 400, "the collection alone is within the budget");
    while !runner.finished() {
        assert!(before < 400);
        runner.episode(&mut env, Phase::Train).unwrap();
        before = runner.env_steps();
    }
    assert!(runner.env_steps() >= 400);
    assert!(runner.records().len() < 1000);
}

#[test]
fn updates_per_step_scales_the_updates_with_the_episode() {
    let spec = Sled::new().spec();
    let mut c = config(0);
    c.experiment.updates_per_step = Some(1.5);
    let mut runner = Runner::new(NativeBackend, c, spec).unwrap();
    let mut env = Sled::new();
    runner.collect(&mut env).unwrap();
    for _ in 0..4 {
        let before = runner.updates();
        let (record, _) = runner.episode(&mut env, Phase::Train).unwrap();
        let want = (record.steps as f32 * 1.5).round() as usize;
        assert_eq!(runner.updates() - before, want, "{} steps", record.steps);
    }
    let mut bad = config(0);
    bad.experiment.updates_per_step = Some(0.0);
    let e = Runner::new(NativeBackend, bad, spec)
        .unwrap_err()
        .to_string();
    assert!(e.contains("experiment.updates_per_step"), "{e}");
}
