//! A ring buffer of goal-conditioned transitions, sampled uniformly with replacement.
//!
//! # Shapes
//!
//! A [`Batch`] holds `n` rows: `obs_goal` is `[n, obs_dim + goal_dim]` (the network input),
//! `action` `[n, action_dim]`, `reward` and `not_done` `[n, 1]`, `next_obs_goal` like
//! `obs_goal`; all row-major.

use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::Rng;
use crate::env::EnvSpec;
use crate::error::{Error, Result, check};

/// How hindsight experience replay picks the goals it relabels with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HerStrategy {
    /// An achieved goal of the same or a later step of the same episode (SB3's default).
    Future,
}

/// Hindsight experience replay (`[ddpg] her = { strategy = "future", k = 4 }`): `k`
/// relabelled goals per real one, so `k / (k + 1)` of each batch is relabelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HerConfig {
    pub strategy: HerStrategy,
    pub k: usize,
}

impl HerConfig {
    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            (1..=64).contains(&self.k),
            "ddpg.her.k",
            self.k,
            "must be in [1, 64]",
        )
    }

    /// The rows of a batch of `n` that are relabelled: `floor(n k / (k + 1))`, the first
    /// ones (the batch is drawn in random order).
    pub fn relabelled(&self, n: usize) -> usize {
        n * self.k / (self.k + 1)
    }
}

/// What relabelling needs from the env: its pure reward and success for a goal.
pub trait Relabel {
    /// The reward and `terminated` for having achieved `achieved` when `desired` was asked.
    fn outcome(&self, achieved: &[f32], desired: &[f32]) -> (f32, bool);
}

impl<E: crate::env::GoalEnv + ?Sized> Relabel for E {
    fn outcome(&self, achieved: &[f32], desired: &[f32]) -> (f32, bool) {
        (
            self.compute_reward(achieved, desired),
            self.compute_terminated(achieved, desired),
        )
    }
}

/// One stored transition. The goal is the one the agent was heading for (a waypoint or the
/// episode's goal), and `reward` is the reward for that goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    pub obs: Vec<f32>,
    pub achieved_goal: Vec<f32>,
    pub goal: Vec<f32>,
    pub action: Vec<f32>,
    pub reward: f32,
    pub next_obs: Vec<f32>,
    pub next_achieved_goal: Vec<f32>,
    pub terminated: bool,
}

/// A sampled batch, laid out for the networks (see the module's `# Shapes`).
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    pub len: usize,
    pub obs_goal: Vec<f32>,
    pub action: Vec<f32>,
    pub reward: Vec<f32>,
    pub next_obs_goal: Vec<f32>,
    pub not_done: Vec<f32>,
}

/// The newest `capacity` transitions, with their episodes' boundaries (for HER).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReplayBuffer {
    capacity: usize,
    /// Index the next push overwrites once the buffer is full.
    head: usize,
    items: Vec<Transition>,
    /// Per slot: the transitions after it in its episode (0 for an episode's last, and while
    /// its episode runs). Absent in files of hgb before HER: every transition its own
    /// episode.
    #[serde(default)]
    to_end: Vec<u32>,
    /// The slots of the episode being stored, oldest first.
    #[serde(default)]
    open: Vec<usize>,
}

impl ReplayBuffer {
    /// An empty buffer keeping at most `capacity` transitions.
    pub fn new(capacity: usize) -> Self {
        ReplayBuffer {
            capacity,
            head: 0,
            items: Vec::with_capacity(capacity),
            to_end: Vec::with_capacity(capacity),
            open: Vec::new(),
        }
    }

    /// Checks a buffer read from a file: `capacity` as configured, the ring position
    /// consistent, and every transition of the env's dimensions with finite values.
    pub fn validate(&self, capacity: usize, spec: &EnvSpec) -> Result<()> {
        let bad = |what: String| Err(Error::Checkpoint(format!("replay buffer: {what}")));
        if self.capacity != capacity {
            return bad(format!(
                "capacity {} but the config says {capacity}",
                self.capacity
            ));
        }
        if self.items.len() > capacity
            || (self.head != 0 && (self.items.len() < capacity || self.head >= capacity))
        {
            return bad(format!(
                "{} items with the ring at {} for capacity {capacity}",
                self.items.len(),
                self.head
            ));
        }
        let episodes_ok = (self.to_end.is_empty() && self.open.is_empty())
            || (self.to_end.len() == self.items.len()
                && self.to_end.iter().all(|&e| (e as usize) < self.items.len())
                && self.open.iter().all(|&slot| slot < self.items.len()));
        if !episodes_ok {
            return bad(format!(
                "episode boundaries for {} slots, {} of them open, over {} items",
                self.to_end.len(),
                self.open.len(),
                self.items.len()
            ));
        }
        for (i, t) in self.items.iter().enumerate() {
            let dims = [
                (t.obs.len(), spec.obs_dim),
                (t.next_obs.len(), spec.obs_dim),
                (t.achieved_goal.len(), spec.goal_dim),
                (t.next_achieved_goal.len(), spec.goal_dim),
                (t.goal.len(), spec.goal_dim),
                (t.action.len(), spec.action_dim),
            ];
            if dims.iter().any(|(have, want)| have != want) {
                return bad(format!("transition {i} has the wrong dimensions"));
            }
            let values = t
                .obs
                .iter()
                .chain(&t.next_obs)
                .chain(&t.achieved_goal)
                .chain(&t.next_achieved_goal);
            if values
                .chain(&t.goal)
                .chain(&t.action)
                .any(|x| !x.is_finite())
                || !t.reward.is_finite()
            {
                return bad(format!("transition {i} holds a non-finite value"));
            }
        }
        Ok(())
    }

    /// Stores a transition of the episode being stored, dropping the oldest when full.
    pub fn push(&mut self, t: Transition) {
        if self.to_end.len() < self.items.len() {
            // a buffer read from a file of hgb before HER
            self.to_end.resize(self.items.len(), 0);
        }
        let slot = if self.items.len() < self.capacity {
            self.items.push(t);
            self.to_end.push(0);
            self.items.len() - 1
        } else {
            let slot = self.head;
            self.items[slot] = t;
            self.to_end[slot] = 0;
            self.head = (self.head + 1) % self.capacity;
            slot
        };
        self.open.push(slot);
    }

    /// Ends the episode being stored: its transitions learn where it ends.
    pub fn end_episode(&mut self) {
        let len = self.open.len();
        for (k, slot) in self.open.drain(..).enumerate() {
            self.to_end[slot] = (len - 1 - k) as u32;
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The transitions, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &Transition> {
        let (newer, older) = self.items.split_at(self.head);
        older.iter().chain(newer)
    }

    /// `n` transitions drawn uniformly with replacement; `None` while fewer than `n` are held.
    /// With `her`, the first [`HerConfig::relabelled`] rows get, in place of their goal, the
    /// achieved goal after a step drawn uniformly from the same one to the last of their
    /// episode, with the reward and `terminated` of that goal.
    pub fn sample(
        &self,
        n: usize,
        rng: &mut Rng,
        her: Option<(&HerConfig, &dyn Relabel)>,
    ) -> Option<Batch> {
        if self.items.len() < n || n == 0 {
            return None;
        }
        let first = &self.items[0];
        let input = first.obs.len() + first.goal.len();
        let mut batch = Batch {
            len: n,
            obs_goal: Vec::with_capacity(n * input),
            action: Vec::with_capacity(n * first.action.len()),
            reward: Vec::with_capacity(n),
            next_obs_goal: Vec::with_capacity(n * input),
            not_done: Vec::with_capacity(n),
        };
        let relabelled = her.map_or(0, |(config, _)| config.relabelled(n));
        for row in 0..n {
            let i = rng.random_range(0..self.items.len());
            let t = &self.items[i];
            let (goal, reward, terminated) = match her {
                Some((_, env)) if row < relabelled => {
                    let ahead = self.to_end.get(i).copied().unwrap_or(0) as usize;
                    let future = (i + rng.random_range(0..=ahead)) % self.items.len();
                    let goal = &self.items[future].next_achieved_goal;
                    let (reward, terminated) = env.outcome(&t.next_achieved_goal, goal);
                    (goal, reward, terminated)
                }
                _ => (&t.goal, t.reward, t.terminated),
            };
            batch.obs_goal.extend_from_slice(&t.obs);
            batch.obs_goal.extend_from_slice(goal);
            batch.action.extend_from_slice(&t.action);
            batch.reward.push(reward);
            batch.next_obs_goal.extend_from_slice(&t.next_obs);
            batch.next_obs_goal.extend_from_slice(goal);
            batch.not_done.push(if terminated { 0.0 } else { 1.0 });
        }
        Some(batch)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transition(i: usize) -> Transition {
        let x = i as f32;
        Transition {
            obs: vec![x, 0.0],
            achieved_goal: vec![x, 0.0],
            goal: vec![1.0, 2.0],
            action: vec![0.5, -0.5],
            reward: -1.0,
            next_obs: vec![x + 1.0, 0.0],
            next_achieved_goal: vec![x + 1.0, 0.0],
            terminated: i.is_multiple_of(2),
        }
    }

    #[test]
    fn keeps_the_newest_capacity_transitions_in_order() {
        let mut buf = ReplayBuffer::new(3);
        for i in 0..5 {
            buf.push(transition(i));
        }
        assert_eq!(buf.len(), 3);
        let xs: Vec<f32> = buf.iter().map(|t| t.obs[0]).collect();
        assert_eq!(xs, vec![2.0, 3.0, 4.0]);
    }

    #[test]
    fn batches_are_laid_out_for_the_networks() {
        let mut buf = ReplayBuffer::new(10);
        let mut rng = crate::rng_for(0, 0);
        assert!(buf.sample(1, &mut rng, None).is_none());
        buf.push(transition(4));
        let b = buf.sample(2, &mut rng, None);
        assert!(b.is_none(), "sampled more than held");
        buf.push(transition(4));
        let b = buf.sample(2, &mut rng, None).unwrap();
        assert_eq!(b.obs_goal, vec![4.0, 0.0, 1.0, 2.0, 4.0, 0.0, 1.0, 2.0]);
        assert_eq!(
            b.next_obs_goal,
            vec![5.0, 0.0, 1.0, 2.0, 5.0, 0.0, 1.0, 2.0]
        );
        assert_eq!(b.action, vec![0.5, -0.5, 0.5, -0.5]);
        assert_eq!(b.reward, vec![-1.0, -1.0]);
        assert_eq!(b.not_done, vec![0.0, 0.0]);
    }

    #[test]
    fn sampling_is_uniform_with_replacement() {
        let mut buf = ReplayBuffer::new(4);
        for i in 0..4 {
            buf.push(transition(i));
        }
        let mut rng = crate::rng_for(1, 0);
        let mut counts = [0usize; 4];
        for _ in 0..2000 {
            let b = buf.sample(4, &mut rng, None).unwrap();
            for row in b.obs_goal.chunks(4) {
                counts[row[0] as usize] += 1;
            }
        }
        // 8000 draws, 2000 expected each; 5 standard deviations is about 200.
        for c in counts {
            assert!((1800..2200).contains(&c), "{counts:?}");
        }
    }

    /// A transition of a hand-built episode: from `x` to `x + 1` on the line, heading for
    /// goal 100 (never reached).
    fn step(x: f32) -> Transition {
        Transition {
            obs: vec![x],
            achieved_goal: vec![x],
            goal: vec![100.0],
            action: vec![1.0],
            reward: -1.0,
            next_obs: vec![x + 1.0],
            next_achieved_goal: vec![x + 1.0],
            terminated: false,
        }
    }

    /// Success within 0.5 of the goal, as PointEnv's reward.
    struct Line;

    impl Relabel for Line {
        fn outcome(&self, achieved: &[f32], desired: &[f32]) -> (f32, bool) {
            let reached = (achieved[0] - desired[0]).abs() <= 0.5;
            (if reached { 0.0 } else { -1.0 }, reached)
        }
    }

    #[test]
    fn her_relabels_with_a_later_achieved_goal_of_the_same_episode() {
        // Episodes 0 -> 3 and 10 -> 12 in a ring of 5, so that the second wraps round the
        // end and overwrites the first one's start: slots hold x = 11, 2, 10 (wrapped)...
        let mut buf = ReplayBuffer::new(5);
        for x in [0.0, 1.0, 2.0] {
            buf.push(step(x));
        }
        buf.end_episode();
        for x in [10.0, 11.0, 12.0] {
            buf.push(step(x));
        }
        buf.end_episode();
        let xs: Vec<f32> = buf.iter().map(|t| t.obs[0]).collect();
        assert_eq!(xs, vec![1.0, 2.0, 10.0, 11.0, 12.0]);
        // the achieved goals after each transition's own step and the later ones of its episode
        let futures = |x: f32| -> Vec<f32> {
            match x {
                1.0 => vec![2.0, 3.0],
                2.0 => vec![3.0],
                10.0 => vec![11.0, 12.0, 13.0],
                11.0 => vec![12.0, 13.0],
                12.0 => vec![13.0],
                _ => unreachable!(),
            }
        };
        let her = HerConfig {
            strategy: HerStrategy::Future,
            k: 4,
        };
        assert_eq!(her.relabelled(64), 51);
        assert_eq!(her.relabelled(5), 4);
        let mut rng = crate::rng_for(3, 0);
        let mut seen: Vec<(f32, f32)> = Vec::new();
        for _ in 0..400 {
            let b = buf.sample(5, &mut rng, Some((&her, &Line))).unwrap();
            for row in 0..5 {
                let (x, g) = (b.obs_goal[2 * row], b.obs_goal[2 * row + 1]);
                assert_eq!(
                    b.next_obs_goal[2 * row + 1],
                    g,
                    "the same goal after the step"
                );
                if row < 4 {
                    assert!(futures(x).contains(&g), "x {x} relabelled with {g}");
                    // reached exactly when the new goal is this step's own end
                    let own = g == x + 1.0;
                    assert_eq!(b.reward[row], if own { 0.0 } else { -1.0 });
                    assert_eq!(b.not_done[row], if own { 0.0 } else { 1.0 });
                    seen.push((x, g));
                } else {
                    assert_eq!((g, b.reward[row], b.not_done[row]), (100.0, -1.0, 1.0));
                }
            }
        }
        // every future goal of every transition turns up
        for x in [1.0, 2.0, 10.0, 11.0, 12.0] {
            for g in futures(x) {
                assert!(seen.contains(&(x, g)), "never relabelled {x} with {g}");
            }
        }
        // without HER the same buffer gives the stored goals
        let b = buf.sample(5, &mut rng, None).unwrap();
        assert!(b.obs_goal.chunks(2).all(|r| r[1] == 100.0));
    }

    #[test]
    fn an_episode_in_progress_relabels_with_its_own_step_only() {
        let mut buf = ReplayBuffer::new(10);
        for x in [0.0, 1.0] {
            buf.push(step(x));
        }
        let her = HerConfig {
            strategy: HerStrategy::Future,
            k: 1,
        };
        let mut rng = crate::rng_for(4, 0);
        for _ in 0..50 {
            let b = buf.sample(2, &mut rng, Some((&her, &Line))).unwrap();
            assert_eq!(b.obs_goal[1], b.obs_goal[0] + 1.0);
        }
    }
}
