//! The small config the checkpoint seeds are written with (by `make_corpus`) and the
//! checkpoint target resumes with.

use hgb_core::experiment::Config;

pub fn config() -> Config {
    let mut c = Config::new(hgb_core::agent::AgentKind::Hgb);
    c.ddpg.hidden = vec![8];
    c.ddpg.batch_size = 4;
    c.ddpg.buffer_capacity = 64;
    c.experiment.collect_episodes = 4;
    c.experiment.episodes = 3;
    c.experiment.iterations = 2;
    c
}
