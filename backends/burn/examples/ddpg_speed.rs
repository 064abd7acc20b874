//! DDPG updates per second on both burn flavours (SPEC §2: batch 64, 256 x 256 networks),
//! for measuring, not testing: `cargo run --release --example ddpg_speed [SECONDS] [pool|nopool]`.
//!
//! By default the process runs the way `hgb` trains on burn: flush-to-zero on and rayon's
//! global pool built with one thread, the calling thread its worker ([`hgb_burn::init_threads`]);
//! `nopool` leaves rayon's pool to build itself (one thread per core) and the training thread
//! outside it, as a program that knows nothing of this crate's advice would. `HGB_FTZ=0` turns
//! flush-to-zero off.

use std::time::{Duration, Instant};

use hgb_burn::BurnBackend;
use hgb_core::conformance::synthetic_replay;
use hgb_core::ddpg::{Ddpg, DdpgConfig};
use hgb_core::env::EnvSpec;
use hgb_core::tensor::Backend;

const SPEC: EnvSpec = EnvSpec {
    obs_dim: 2,
    goal_dim: 2,
    action_dim: 2,
    action_bound: 1.0,
};

/// CPU seconds this process has used so far (user + system, all threads), from
/// `/proc/self/stat` (Linux; 0 elsewhere), at the kernel's usual 100 ticks a second.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // the fields after the parenthesised command name; utime and stime are the 14th and 15th
    let rest = stat.rsplit(')').next().unwrap_or("");
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (ticks(11) + ticks(12)) / 100.0
}

/// Updates per wall-clock second and per CPU second of the process.
fn measure<B: Backend>(backend: B, seconds: f64) -> (f64, f64) {
    let replay = synthetic_replay(10_000, 0);
    let mut rng = hgb_core::rng_for(0, 4);
    let mut ddpg = Ddpg::new(
        backend,
        DdpgConfig::default(),
        SPEC,
        &mut hgb_core::rng_for(0, 0),
    )
    .expect("networks");
    // warm up past the first steps, where Adam's moments are still all zero
    for _ in 0..200 {
        let batch = replay.sample(64, &mut rng).expect("batch");
        ddpg.update(&batch).expect("update");
    }
    let (start, cpu, mut n) = (Instant::now(), cpu_seconds(), 0u32);
    while start.elapsed() < Duration::from_secs_f64(seconds) {
        let batch = replay.sample(64, &mut rng).expect("batch");
        ddpg.update(&batch).expect("update");
        n += 1;
    }
    let n = f64::from(n);
    (
        n / start.elapsed().as_secs_f64(),
        n / (cpu_seconds() - cpu).max(1e-9),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds = args.first().and_then(|s| s.parse().ok()).unwrap_or(5.0);
    let pool = args.get(1).is_none_or(|a| a != "nopool");
    let ftz = std::env::var("HGB_FTZ").as_deref() != Ok("0");
    hgb_core::fpu::set_flush_denormals(ftz);
    if pool {
        hgb_burn::init_threads(1).expect("rayon's pool is not built yet");
    }
    println!("{}", hgb_burn::describe());
    for b in [BurnBackend::ndarray(), BurnBackend::flex()] {
        let name = b.name();
        let (wall, cpu) = measure(b, seconds);
        println!(
            "{name}: {wall:.0} updates/s, {cpu:.0} per CPU-second (pool trick {pool}, flush-to-zero {ftz})"
        );
    }
}
