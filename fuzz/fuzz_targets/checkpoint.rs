//! Any bytes as a checkpoint: refused with an error, or resumed into a runner that then runs
//! a training episode without a panic.
#![no_main]

use hgb_core::env::GoalEnv;
use hgb_core::experiment::{Phase, Runner};
use hgb_core::native::NativeBackend;
use hgb_envs::PointEnv;
use libfuzzer_sys::fuzz_target;

mod checkpoint_config;
use checkpoint_config::config;

fuzz_target!(|bytes: &[u8]| {
    let mut env = PointEnv::variant("hooks-mid").expect("a variant");
    if let Ok(mut runner) = Runner::resume(NativeBackend, config(), env.spec(), bytes) {
        let _ = runner.episode(&mut env, Phase::Train);
    }
});
