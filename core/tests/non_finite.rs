//! An env step that produces NaN stops the episode with an error naming it, and the bad
//! transition is never stored.

use crate::common::{Scripted, small_agent};
use hgb_core::Error;
use hgb_core::agent::EpisodeOptions;
use hgb_core::experiment::Rngs;

#[test]
fn a_nan_from_the_env_stops_the_episode_and_is_not_stored() {
    // Walks right by 0.1 per step; the third step's position is NaN.
    let mut env = Scripted {
        nan_at: Some(3),
        ..Scripted::new(0.1, 5.0, 50)
    };
    let mut agent = small_agent(&env, false);
    let mut rngs = Rngs::new(1);
    let err = agent
        .run_episode(&mut env, EpisodeOptions::TRAIN, &mut rngs.episode())
        .expect_err("a NaN observation must stop the episode");
    assert!(matches!(err, Error::NonFinite { .. }), "{err:?}");
    assert!(err.to_string().contains("the env's step"), "{err}");
    assert_eq!(env.steps, 3, "the episode went on after the NaN");
    assert_eq!(
        agent.replay().len(),
        2,
        "only the two good transitions are stored"
    );
}
