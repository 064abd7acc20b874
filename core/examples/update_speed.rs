//! Throwaway: DDPG updates/s on the native backend.
use hgb_core::ddpg::{Ddpg, DdpgConfig};
use hgb_core::env::EnvSpec;
use hgb_core::native::NativeBackend;
use hgb_core::replay::{ReplayBuffer, Transition};
use rand::RngExt;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let ftz = std::env::args().any(|a| a == "ftz");
    hgb_core::fpu::set_flush_denormals(ftz);
    let spec = EnvSpec {
        obs_dim: 2,
        goal_dim: 2,
        action_dim: 2,
        action_bound: 1.0,
    };
    let mut rng = hgb_core::rng_for(0, 0);
    let mut ddpg = Ddpg::new(NativeBackend, DdpgConfig::default(), spec, &mut rng).unwrap();
    let mut buf = ReplayBuffer::new(10_000);
    for _ in 0..10_000 {
        let v =
            |rng: &mut hgb_core::Rng| vec![rng.random::<f32>() * 10.0, rng.random::<f32>() * 10.0];
        buf.push(Transition {
            obs: v(&mut rng),
            achieved_goal: vec![0.0; 2],
            goal: v(&mut rng),
            action: vec![rng.random::<f32>() - 0.5, 0.3],
            reward: -1.0,
            next_obs: v(&mut rng),
            next_achieved_goal: vec![0.0; 2],
            terminated: false,
        });
    }
    for round in 0..4 {
        let t = std::time::Instant::now();
        let n = 1000;
        for _ in 0..n {
            let batch = buf.sample(64, &mut rng).unwrap();
            ddpg.update(&batch).unwrap();
        }
        println!(
            "round {round}: {:.0} updates/s",
            n as f64 / t.elapsed().as_secs_f64()
        );
    }
}
