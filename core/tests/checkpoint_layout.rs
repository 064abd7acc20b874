//! Where a checkpoint keeps its run state: in a byte blob, so that a run whose JSON passes
//! the 100 MB a safetensors header may hold still checkpoints; a checkpoint of the older
//! layout (the state in the header's metadata) still resumes, to the same run.

use std::collections::HashMap;

use crate::common::Scripted;
use hgb_core::agent::AgentKind;
use hgb_core::env::GoalEnv;
use hgb_core::experiment::{Config, Phase, Runner};
use hgb_core::native::NativeBackend;
use hgb_core::tensor_file::TensorFile;

const STATE: &str = "hgb.run_state";

fn env() -> Scripted {
    Scripted::new(0.3, 5.0, 20)
}

fn config() -> Config {
    let mut c = Config::new(AgentKind::Hgb);
    c.ddpg.hidden = vec![8];
    c.ddpg.batch_size = 16;
    c.experiment.collect_episodes = 3;
    c.experiment.iterations = 5;
    c.experiment.graph_reconstruct_freq = 2;
    c
}

/// The records of the next `n` episodes, without their wall times.
fn next_episodes(runner: &mut Runner<NativeBackend>, n: usize) -> Vec<String> {
    let mut env = env();
    (0..n)
        .map(|_| {
            let (mut r, _) = runner.episode(&mut env, Phase::Train).unwrap();
            r.wall_seconds = 0.0;
            format!("{r:?}")
        })
        .collect()
}

#[test]
fn the_run_state_is_a_blob_and_the_older_layout_still_resumes() {
    let mut env = env();
    let spec = env.spec();
    let mut runner = Runner::new(NativeBackend, config(), spec).unwrap();
    runner.collect(&mut env).unwrap();
    next_episodes(&mut runner, 3);
    let bytes = runner.checkpoint().unwrap();

    let file = TensorFile::from_bytes(&bytes).unwrap();
    let state = file.bytes(STATE).expect("the run state is a blob");
    assert!(
        file.metadata(STATE).is_none(),
        "the state is also in the header"
    );
    // the older layout: every tensor but the blob, the state in the metadata (no checksum:
    // accepted, as a file from elsewhere is)
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let tensors: Vec<_> = st
        .tensors()
        .into_iter()
        .filter(|(n, _)| n != STATE)
        .collect();
    let metadata = HashMap::from([(
        STATE.to_string(),
        String::from_utf8(state.to_vec()).unwrap(),
    )]);
    let older = safetensors::serialize(tensors, Some(metadata)).unwrap();

    let mut a = Runner::resume(NativeBackend, config(), spec, &bytes).unwrap();
    let mut b = Runner::resume(NativeBackend, config(), spec, &older).unwrap();
    let expected = next_episodes(&mut runner, 3);
    assert_eq!(next_episodes(&mut a, 3), expected);
    assert_eq!(next_episodes(&mut b, 3), expected);
}
