//! The speed suite's DDPG update timings: every backend, PyTorch in each setting and the
//! arithmetic floor, their repeats interleaved (round-robin: one repeat of each, then the
//! next round), so that the machine's drift over minutes hits them alike.

use std::time::Instant;

use anyhow::{Context, Result};
use hgb::backends::{BackendJob, run_on};
use hgb_conformance::synthetic_replay;
use hgb_core::ddpg::{Ddpg, DdpgConfig};
use hgb_core::env::GoalEnv;
use hgb_core::replay::ReplayBuffer;
use hgb_core::tensor::Backend;
use hgb_envs::PointEnv;

use crate::floor::Floor;
use crate::speed::{BATCHES, Plan};
use crate::stats::Spread;

/// Something whose DDPG updates the suite times.
pub trait Timed {
    /// Builds what an update at `batch` needs and warms it up (untimed).
    fn prepare(&mut self, batch: usize) -> Result<()>;
    /// Seconds of `n` updates at `batch`, after [`Timed::prepare`].
    fn seconds(&mut self, batch: usize, n: usize) -> Result<f64>;
    /// Seconds of `calls` actor forwards at batch 1, where it has an actor of its own.
    fn actor_seconds(&mut self, _calls: usize) -> Result<Option<f64>> {
        Ok(None)
    }
}

/// What one implementation measured.
pub struct Measured {
    /// Updates per second by batch size ([`BATCHES`]), one value per repeat.
    pub updates_per_second: Vec<Spread>,
    /// Microseconds per actor call at batch 1, one value per repeat (backends only).
    pub actor_latency_us: Option<Spread>,
}

/// A backend's updates: at each batch size a [`Ddpg`] of its own, seeded alike on every
/// backend (the same initial weights and batches), warmed up past the first steps, where
/// Adam's moments are still all zero.
struct BackendUpdates<B: Backend> {
    backend: B,
    plan: Plan,
    replay: ReplayBuffer,
    agents: Vec<(usize, Ddpg<B>, hgb_core::Rng)>,
}

impl<B: Backend> BackendUpdates<B> {
    fn updates(&mut self, batch: usize, n: usize) -> Result<()> {
        let (_, ddpg, rng) = self
            .agents
            .iter_mut()
            .find(|a| a.0 == batch)
            .with_context(|| format!("batch {batch} not prepared"))?;
        for _ in 0..n {
            let b = self.replay.sample(batch, rng, None)?.context("batch")?;
            ddpg.update(&b)?;
        }
        Ok(())
    }
}

impl<B: Backend> Timed for BackendUpdates<B> {
    fn prepare(&mut self, batch: usize) -> Result<()> {
        let spec = PointEnv::variant("hooks-far")?.spec();
        let ddpg = Ddpg::new(
            self.backend.clone(),
            DdpgConfig {
                batch_size: batch,
                ..DdpgConfig::default()
            },
            spec,
            hgb_core::distance::Critics::Scalar { count: 1 },
            &mut hgb_core::rng_for(0, 0),
        )?;
        self.agents.push((batch, ddpg, hgb_core::rng_for(0, 4)));
        self.updates(batch, self.plan.warmup_updates)
    }

    fn seconds(&mut self, batch: usize, n: usize) -> Result<f64> {
        let start = Instant::now();
        self.updates(batch, n)?;
        Ok(start.elapsed().as_secs_f64())
    }

    /// With the last batch size's agent.
    fn actor_seconds(&mut self, calls: usize) -> Result<Option<f64>> {
        let (_, ddpg, _) = self.agents.last().context("no agent prepared")?;
        let start = Instant::now();
        for i in 0..calls {
            let x = (i % 10) as f32;
            std::hint::black_box(ddpg.act(&[x, 2.0], &[8.0, 9.0 - x])?);
        }
        Ok(Some(start.elapsed().as_secs_f64()))
    }
}

/// The floor's "updates": one update's products per update ([`Floor`]).
#[derive(Default)]
pub struct FloorUpdates(Vec<Floor>);

impl Timed for FloorUpdates {
    fn prepare(&mut self, batch: usize) -> Result<()> {
        let mut floor = Floor::new(batch);
        floor.products();
        self.0.push(floor);
        Ok(())
    }

    fn seconds(&mut self, batch: usize, n: usize) -> Result<f64> {
        let floor = self
            .0
            .iter_mut()
            .find(|f| f.batch() == batch)
            .with_context(|| format!("batch {batch} not prepared"))?;
        let start = Instant::now();
        for _ in 0..n {
            floor.products();
        }
        Ok(start.elapsed().as_secs_f64())
    }
}

/// Times `others` and the backends called `backends` (in that order in the result), their
/// repeats interleaved.
///
/// A backend's type is known only inside its [`BackendJob`], so each backend's updates are
/// built inside the job of the one before, and the innermost job times them all.
pub fn measure(
    plan: Plan,
    backends: &[String],
    others: Vec<&mut dyn Timed>,
) -> Result<Vec<Measured>> {
    match backends.split_first() {
        None => interleave(plan, others),
        Some((name, rest)) => run_on(
            name,
            Nested {
                plan,
                rest,
                built: others,
            },
        )?,
    }
}

struct Nested<'n, 't> {
    plan: Plan,
    rest: &'n [String],
    built: Vec<&'t mut dyn Timed>,
}

impl BackendJob for Nested<'_, '_> {
    type Output = Result<Vec<Measured>>;

    fn run<B: Backend>(self, backend: B) -> Self::Output {
        let mut mine = BackendUpdates {
            backend,
            plan: self.plan,
            replay: synthetic_replay(10_000, 0),
            agents: Vec::new(),
        };
        let mut built: Vec<&mut dyn Timed> = self
            .built
            .into_iter()
            .map(|t| t as &mut dyn Timed)
            .collect();
        built.push(&mut mine);
        measure(self.plan, self.rest, built)
    }
}

/// At each batch size: every implementation prepared, then `plan.repeats` rounds of one
/// repeat each; then the actor's latency the same way.
fn interleave(plan: Plan, mut timed: Vec<&mut dyn Timed>) -> Result<Vec<Measured>> {
    let mut rates = vec![Vec::new(); timed.len()];
    for batch in BATCHES {
        for t in timed.iter_mut() {
            t.prepare(batch)?;
        }
        let n = plan.updates(batch);
        let mut repeats = vec![Vec::new(); timed.len()];
        for _ in 0..plan.repeats {
            for (t, r) in timed.iter_mut().zip(&mut repeats) {
                r.push(n as f64 / t.seconds(batch, n)?);
            }
        }
        for (all, r) in rates.iter_mut().zip(repeats) {
            all.push(Spread::of(&r));
        }
    }
    let mut latencies = vec![Vec::new(); timed.len()];
    for t in timed.iter_mut() {
        t.actor_seconds(plan.actor_calls / 10)?;
    }
    for _ in 0..plan.repeats {
        for (t, l) in timed.iter_mut().zip(&mut latencies) {
            if let Some(s) = t.actor_seconds(plan.actor_calls)? {
                l.push(s * 1e6 / plan.actor_calls as f64);
            }
        }
    }
    Ok(rates
        .into_iter()
        .zip(latencies)
        .map(|(updates_per_second, l)| Measured {
            updates_per_second,
            actor_latency_us: (!l.is_empty()).then(|| Spread::of(&l)),
        })
        .collect())
}
