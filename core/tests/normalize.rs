//! `ddpg.normalize`: the inputs' running normalisation learns from the stored states, changes
//! what the networks see, and is part of a checkpoint.

use crate::common::{Sled, train_records};
use hgb_core::agent::{Agent, AgentKind};
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{Config, Runner};
use hgb_core::native::NativeBackend;
use hgb_core::normalizer::NormalizeConfig;
use hgb_core::tensor_file::TensorFile;

fn config(normalize: bool) -> Config {
    let mut c = Config::new(AgentKind::Hgb);
    c.ddpg.hidden = vec![16];
    c.ddpg.normalize = normalize.then(NormalizeConfig::default);
    c.experiment.collect_episodes = 10;
    c.experiment.iterations = 20;
    c
}

#[test]
fn the_statistics_are_the_stored_states() {
    let mut env = Sled::new();
    let mut runner = Runner::new(NativeBackend, config(true), env.spec()).unwrap();
    runner.collect(&mut env).unwrap();
    let n = runner.agent().ddpg().normalizer().unwrap();
    // every state of the buffer: each episode's start, then each step's next state
    let replay = runner.agent().replay();
    let mut states: Vec<Vec<f32>> = Vec::new();
    let mut previous: Option<Vec<f32>> = None;
    for t in replay.iter() {
        if previous.as_deref() != Some(t.obs) {
            states.push(t.obs.to_vec());
        }
        states.push(t.next_obs.to_vec());
        previous = Some(t.next_obs.to_vec());
    }
    for (i, m) in n.observations.mean().iter().enumerate() {
        let want = states.iter().map(|s| f64::from(s[i])).sum::<f64>() / states.len() as f64;
        assert!(
            (m - want).abs() < 1e-6,
            "coordinate {i}: {m} against {want}"
        );
    }
    // the goals are the achieved goals: the sled's position, the observation's first two
    assert_eq!(n.goals.mean(), &n.observations.mean()[..2]);
}

#[test]
fn normalising_changes_the_run_and_resumes_exactly() {
    let (mut a, mut b) = (Sled::new(), Sled::new());
    let mut plain = Runner::new(NativeBackend, config(false), a.spec()).unwrap();
    let mut normalised = Runner::new(NativeBackend, config(true), b.spec()).unwrap();
    plain.collect(&mut a).unwrap();
    normalised.collect(&mut b).unwrap();
    let first = train_records(&mut normalised, &mut b, 2);
    assert_ne!(train_records(&mut plain, &mut a, 2), first);
    let bytes = normalised.checkpoint().unwrap();
    let mut back =
        Runner::resume(NativeBackend, normalised.config().clone(), b.spec(), &bytes).unwrap();
    assert_eq!(
        back.agent().ddpg().normalizer(),
        normalised.agent().ddpg().normalizer()
    );
    assert_eq!(
        train_records(&mut normalised, &mut b, 2),
        train_records(&mut back, &mut Sled::new(), 2)
    );
}

#[test]
fn an_agent_that_normalises_refuses_a_state_without_a_normaliser() {
    let env = Sled::new();
    let agent = |normalize: bool| {
        let c = config(normalize);
        Agent::new(
            NativeBackend,
            env.spec(),
            c.ddpg,
            c.noise,
            None,
            c.distance,
            &mut hgb_core::rng_for(0, 0),
        )
        .unwrap()
    };
    let mut file = TensorFile::new();
    let state = agent(false).save(&mut file).unwrap();
    let mut normalising = agent(true);
    let e = normalising.restore(state, &file).unwrap_err();
    assert!(e.to_string().contains("no normaliser"), "{e}");
    assert!(normalising.ddpg().normalizer().is_some(), "left as it was");
}
