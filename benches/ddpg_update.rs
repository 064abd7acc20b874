//! One DDPG update (SPEC §2: batch 64, 256 x 256 networks, critic and actor steps, soft
//! updates) and one actor forward at batch 1, on every compiled backend:
//! `cargo bench --bench ddpg_update`. Runs as the `hgb` binary does
//! ([`hgb::backends::init_process`]), with mimalloc and flush-to-zero (set `HGB_FTZ=0` to measure without it).

use criterion::{Criterion, Throughput};
use hgb::backends::{BackendJob, compiled, run_on};
use hgb_conformance::synthetic_replay;
use hgb_core::ddpg::{Ddpg, DdpgConfig};
use hgb_core::env::EnvSpec;
use hgb_core::tensor::Backend;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

const SPEC: EnvSpec = EnvSpec {
    obs_dim: 2,
    goal_dim: 2,
    action_dim: 2,
    action_bound: 1.0,
    max_episode_steps: 100,
};

struct Bench<'a> {
    c: &'a mut Criterion,
    name: &'static str,
}

impl BackendJob for Bench<'_> {
    type Output = ();

    fn run<B: Backend>(self, backend: B) {
        let replay = synthetic_replay(10_000, 0);
        let mut rng = hgb_core::rng_for(0, 4);
        let mut ddpg = Ddpg::new(
            backend,
            DdpgConfig::default(),
            SPEC,
            hgb_core::distance::Critics::Scalar { count: 1 },
            &mut hgb_core::rng_for(0, 0),
        )
        .expect("networks");
        // warm up past the first steps, where Adam's moments are still all zero
        for _ in 0..200 {
            let batch = replay
                .sample(64, &mut rng, None)
                .ok()
                .flatten()
                .expect("batch");
            ddpg.update(&batch).expect("update");
        }
        let mut group = self.c.benchmark_group("ddpg_update_batch64");
        group.throughput(Throughput::Elements(1));
        group.bench_function(self.name, |bench| {
            bench.iter(|| {
                let batch = replay
                    .sample(64, &mut rng, None)
                    .ok()
                    .flatten()
                    .expect("batch");
                ddpg.update(&batch).expect("update")
            })
        });
        group.finish();
        let mut group = self.c.benchmark_group("actor_batch1");
        group.bench_function(self.name, |bench| {
            bench.iter(|| ddpg.act(&[1.0, 2.0], &[8.0, 9.0]).expect("act"))
        });
        group.finish();
    }
}

fn main() {
    // SAFETY: no other thread exists yet.
    unsafe { hgb::backends::init_process(std::env::var("HGB_FTZ").map_or(true, |v| v != "0")) }
        .expect("the first thing in main");
    let mut c = Criterion::default().configure_from_args();
    for name in compiled() {
        run_on(name, Bench { c: &mut c, name }).expect("a compiled backend");
    }
    c.final_summary();
}
