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
use crate::env::{EnvError, EnvSpec};
use crate::error::{Error, Result, check};

/// How hindsight experience replay picks the goals it relabels with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HerStrategy {
    /// An achieved goal of the same or a later step of the same episode (SB3's default).
    Future,
}

/// Hindsight experience replay (`[ddpg] her = { strategy = "future", k = 4 }`): `k`
/// relabelled goals per real one, so `k / (k + 1)` of each batch is relabelled; `k` is 4
/// when not given, SB3's `n_sampled_goal`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HerConfig {
    /// Where the relabelled goals come from.
    pub strategy: HerStrategy,
    /// Relabelled goals per real one, in `[1, 64]` (4 when not given).
    #[serde(default = "HerConfig::default_k")]
    pub k: usize,
    /// Of the relabelled goals, the share that is instead the achieved goal of any
    /// transition the buffer holds (HER's `random` strategy; SoRB relabels with goals from
    /// the whole buffer), in `[0, 1]`; 0 (the default) relabels all with `strategy`. A future
    /// goal is always reachable from its transition, so it never shows the critic two states
    /// that a wall keeps apart; a goal from anywhere does.
    #[serde(default, skip_serializing_if = "HerConfig::is_zero")]
    pub random: f32,
}

impl HerConfig {
    /// SB3's `n_sampled_goal`.
    const fn default_k() -> usize {
        4
    }

    /// SB3's HER: `k` future goals per real one, none from elsewhere.
    pub const fn future(k: usize) -> Self {
        HerConfig {
            strategy: HerStrategy::Future,
            k,
            random: 0.0,
        }
    }

    fn is_zero(share: &f32) -> bool {
        *share == 0.0
    }

    /// Refuses values out of range.
    pub fn validate(&self) -> Result<()> {
        check(
            (1..=64).contains(&self.k),
            "ddpg.her.k",
            self.k,
            "must be in [1, 64]",
        )?;
        check(
            (0.0..=1.0).contains(&self.random),
            "ddpg.her.random",
            self.random,
            "must be in [0, 1]",
        )
    }

    /// The rows of a batch of `n` that are relabelled: `floor(n k / (k + 1))`, the first
    /// ones (the batch is drawn in random order).
    pub fn relabelled(&self, n: usize) -> usize {
        n * self.k / (self.k + 1)
    }

    /// Of those, the first `floor(relabelled * random)` take a goal from anywhere in the
    /// buffer ([`HerConfig::random`]).
    pub fn random_rows(&self, n: usize) -> usize {
        (self.relabelled(n) as f64 * f64::from(self.random)).floor() as usize
    }
}

/// What relabelling needs from the env: its pure reward and success for a goal.
pub trait Relabel {
    /// The reward and `terminated` for having achieved `achieved` when `desired` was asked,
    /// for each `(achieved, desired)` pair of a batch.
    fn outcomes(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<(f32, bool)>, EnvError>;
}

impl<E: crate::env::GoalEnv + ?Sized> Relabel for E {
    fn outcomes(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<(f32, bool)>, EnvError> {
        self.compute_outcomes(pairs)
    }
}

/// One stored transition. The goal is the one the agent was heading for (a waypoint or the
/// episode's goal), and `reward` is the reward for that goal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// The observation the step started from, `obs_dim` numbers.
    pub obs: Vec<f32>,
    /// The goal it achieved, `goal_dim` numbers.
    pub achieved_goal: Vec<f32>,
    /// The goal the agent was heading for, `goal_dim` numbers.
    pub goal: Vec<f32>,
    /// The action taken, `action_dim` numbers.
    pub action: Vec<f32>,
    /// The reward for `goal`.
    pub reward: f32,
    /// The observation the step ended in.
    pub next_obs: Vec<f32>,
    /// The goal achieved at the end of the step.
    pub next_achieved_goal: Vec<f32>,
    /// The step reached its goal and ends the episode (the env's success, or a waypoint
    /// with `planner.waypoint_terminal`): the critic does not bootstrap from `next_obs`.
    pub terminated: bool,
}

/// A stored transition, borrowed from the buffer (serialised as a [`Transition`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransitionRef<'a> {
    /// The observation the step started from, `obs_dim` numbers.
    pub obs: &'a [f32],
    /// The goal it achieved, `goal_dim` numbers.
    pub achieved_goal: &'a [f32],
    /// The goal the agent was heading for, `goal_dim` numbers.
    pub goal: &'a [f32],
    /// The action taken, `action_dim` numbers.
    pub action: &'a [f32],
    /// The reward for `goal`.
    pub reward: f32,
    /// The observation the step ended in.
    pub next_obs: &'a [f32],
    /// The goal achieved at the end of the step.
    pub next_achieved_goal: &'a [f32],
    /// The step reached its goal and ends the episode (the env's success, or a waypoint
    /// with `planner.waypoint_terminal`): the critic does not bootstrap from `next_obs`.
    pub terminated: bool,
}

/// A sampled batch, laid out for the networks (see the module's `# Shapes`).
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Rows `n`.
    pub len: usize,
    /// `[n, obs_dim + goal_dim]`: each row's observation, then its (perhaps relabelled) goal.
    pub obs_goal: Vec<f32>,
    /// `[n, action_dim]`: the actions taken.
    pub action: Vec<f32>,
    /// `[n, 1]`: the rewards for the rows' goals.
    pub reward: Vec<f32>,
    /// `[n, obs_dim + goal_dim]`: the next observation, then the same goal.
    pub next_obs_goal: Vec<f32>,
    /// `[n, 1]`: 0 where the transition terminated, else 1 (`1 - terminated` of the critic
    /// target).
    pub not_done: Vec<f32>,
}

/// The lengths of a transition's vectors: every transition of a buffer has the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Widths {
    obs: usize,
    goal: usize,
    action: usize,
}

impl Widths {
    fn of(t: &Transition) -> Option<Widths> {
        let w = Widths {
            obs: t.obs.len(),
            goal: t.goal.len(),
            action: t.action.len(),
        };
        let same = t.next_obs.len() == w.obs
            && t.achieved_goal.len() == w.goal
            && t.next_achieved_goal.len() == w.goal;
        same.then_some(w)
    }

    /// The values of one slot: `obs | goal | achieved_goal | action | next_obs |
    /// next_achieved_goal`, the network input `obs | goal` first.
    fn row(&self) -> usize {
        2 * self.obs + 3 * self.goal + self.action
    }
}

/// The newest `capacity` transitions, with their episodes' boundaries (for HER).
///
/// The transitions' values lie in one row-major array, a row per slot, so that a batch
/// reads one short run of memory per row, not six vectors of its own per transition (the
/// `native` rows of `benches/ddpg_update.rs` include the sampling). Files keep the
/// layout of one object per transition (`items`), which is what [`ReplayBuffer`]'s serde
/// reads and writes; reading refuses items of unequal lengths and episode boundaries that do
/// not fit them.
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "ReplayFile")]
pub struct ReplayBuffer {
    capacity: usize,
    /// Index the next push overwrites once the buffer is full.
    head: usize,
    /// Fixed by the first transition stored.
    widths: Option<Widths>,
    /// [`Widths::row`] values per slot.
    values: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    /// Per slot: the transitions after it in its episode (0 for an episode's last, and while
    /// its episode runs).
    to_end: Vec<u32>,
    /// The slots of the episode being stored, oldest first.
    open: Vec<usize>,
}

/// A [`ReplayBuffer`] as files hold it.
#[derive(Deserialize)]
struct ReplayFile {
    capacity: usize,
    head: usize,
    items: Vec<Transition>,
    /// Absent in files of hgb before HER: every transition its own episode.
    #[serde(default)]
    to_end: Vec<u32>,
    #[serde(default)]
    open: Vec<usize>,
}

impl TryFrom<ReplayFile> for ReplayBuffer {
    type Error = String;

    fn try_from(file: ReplayFile) -> std::result::Result<ReplayBuffer, String> {
        let mut buf = ReplayBuffer::new(file.capacity.max(file.items.len()));
        for (i, t) in file.items.into_iter().enumerate() {
            buf.store(t)
                .map_err(|e| format!("replay buffer: transition {i}: {e}"))?;
        }
        let len = buf.len();
        if !file.to_end.is_empty() {
            if file.to_end.len() != len {
                return Err(format!(
                    "replay buffer: episode boundaries for {} slots over {len} items",
                    file.to_end.len()
                ));
            }
            buf.to_end = file.to_end;
        }
        if let Some(&slot) = file.open.iter().find(|&&slot| slot >= len) {
            return Err(format!(
                "replay buffer: open episode at slot {slot} of {len} items"
            ));
        }
        buf.capacity = file.capacity;
        buf.head = file.head;
        buf.open = file.open;
        Ok(buf)
    }
}

impl Serialize for ReplayBuffer {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        /// The slots in slot order, written one by one.
        struct Items<'a>(&'a ReplayBuffer);
        impl Serialize for Items<'_> {
            fn serialize<S: serde::Serializer>(
                &self,
                s: S,
            ) -> std::result::Result<S::Ok, S::Error> {
                s.collect_seq((0..self.0.len()).map(|i| self.0.slot(i)))
            }
        }
        let mut st = s.serialize_struct("ReplayBuffer", 5)?;
        st.serialize_field("capacity", &self.capacity)?;
        st.serialize_field("head", &self.head)?;
        st.serialize_field("items", &Items(self))?;
        st.serialize_field("to_end", &self.to_end)?;
        st.serialize_field("open", &self.open)?;
        st.end()
    }
}

impl ReplayBuffer {
    /// An empty buffer keeping at most `capacity` transitions.
    pub fn new(capacity: usize) -> Self {
        ReplayBuffer {
            capacity,
            head: 0,
            widths: None,
            values: Vec::new(),
            reward: Vec::with_capacity(capacity),
            terminated: Vec::with_capacity(capacity),
            to_end: Vec::with_capacity(capacity),
            open: Vec::new(),
        }
    }

    /// Checks a buffer read from a file: `capacity` as configured, the ring position
    /// consistent, and every transition of the env's dimensions with finite values.
    pub fn validate(&self, capacity: usize, spec: &EnvSpec) -> Result<()> {
        let bad = |what: String| Err(Error::Checkpoint(format!("replay buffer: {what}")));
        let len = self.len();
        if self.capacity != capacity {
            return bad(format!(
                "capacity {} but the config says {capacity}",
                self.capacity
            ));
        }
        if len > capacity || (self.head != 0 && (len < capacity || self.head >= capacity)) {
            return bad(format!(
                "{len} items with the ring at {} for capacity {capacity}",
                self.head
            ));
        }
        // (reading checked that the boundaries and the open episode fit the items)
        if let Some(&e) = self.to_end.iter().find(|&&e| e as usize >= len) {
            return bad(format!(
                "an episode boundary {e} transitions on, over {len} items"
            ));
        }
        let want = Widths {
            obs: spec.obs_dim,
            goal: spec.goal_dim,
            action: spec.action_dim,
        };
        if self.widths.is_some_and(|w| w != want) {
            return bad("its transitions have the wrong dimensions".into());
        }
        let values = self.values.iter().chain(&self.reward);
        if let Some(i) = values.clone().position(|x| !x.is_finite()) {
            let slot = match self.widths {
                Some(w) if i < self.values.len() => i / w.row(),
                _ => i - self.values.len(),
            };
            return bad(format!("transition {slot} holds a non-finite value"));
        }
        Ok(())
    }

    /// Stores a transition of the episode being stored, dropping the oldest when full.
    /// Refuses one whose vectors' lengths differ from the first's.
    pub fn push(&mut self, t: Transition) -> Result<()> {
        let slot = self.store(t).map_err(Error::Replay)?;
        self.open.push(slot);
        Ok(())
    }

    /// Writes `t` into the next slot (the ring's), returning the slot.
    fn store(&mut self, t: Transition) -> std::result::Result<usize, String> {
        let w = Widths::of(&t).ok_or("its vectors' lengths disagree")?;
        let widths = *self.widths.get_or_insert_with(|| {
            self.values.reserve_exact(self.capacity * w.row());
            w
        });
        if w != widths {
            return Err(format!(
                "obs {}, goal {}, action {} values into a buffer of {}, {}, {}",
                w.obs, w.goal, w.action, widths.obs, widths.goal, widths.action
            ));
        }
        let parts = [
            &t.obs,
            &t.goal,
            &t.achieved_goal,
            &t.action,
            &t.next_obs,
            &t.next_achieved_goal,
        ];
        let row = parts.into_iter().flatten();
        let slot = if self.len() < self.capacity {
            self.values.extend(row);
            self.reward.push(t.reward);
            self.terminated.push(t.terminated);
            self.to_end.push(0);
            self.len() - 1
        } else {
            let slot = self.head;
            let at = slot * widths.row();
            self.values[at..at + widths.row()]
                .iter_mut()
                .zip(row)
                .for_each(|(v, x)| *v = *x);
            self.reward[slot] = t.reward;
            self.terminated[slot] = t.terminated;
            self.to_end[slot] = 0;
            self.head = (self.head + 1) % self.capacity;
            slot
        };
        Ok(slot)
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
        self.reward.len()
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.reward.is_empty()
    }

    /// The values of slot `i` (held): `obs | goal | achieved_goal | action | next_obs |
    /// next_achieved_goal`, and the widths to split them.
    fn row(&self, i: usize) -> (&[f32], Widths) {
        let w = self.widths.expect("a held slot");
        (&self.values[i * w.row()..(i + 1) * w.row()], w)
    }

    /// The transition in slot `i` (held).
    fn slot(&self, i: usize) -> TransitionRef<'_> {
        let (row, w) = self.row(i);
        let (obs, rest) = row.split_at(w.obs);
        let (goal, rest) = rest.split_at(w.goal);
        let (achieved_goal, rest) = rest.split_at(w.goal);
        let (action, rest) = rest.split_at(w.action);
        let (next_obs, next_achieved_goal) = rest.split_at(w.obs);
        TransitionRef {
            obs,
            achieved_goal,
            goal,
            action,
            reward: self.reward[i],
            next_obs,
            next_achieved_goal,
            terminated: self.terminated[i],
        }
    }

    /// The transitions, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = TransitionRef<'_>> {
        (self.head..self.len())
            .chain(0..self.head)
            .map(|i| self.slot(i))
    }

    /// `n` transitions drawn uniformly with replacement; `None` while fewer than `n` are held.
    /// With `her`, the first [`HerConfig::relabelled`] rows get, in place of their goal, the
    /// achieved goal after a step drawn uniformly from the same one to the last of their
    /// episode (the first [`HerConfig::random_rows`] of them: after any transition held),
    /// with the reward and `terminated` of that goal (the env's answer for the whole batch
    /// at once: its failure is the error).
    pub fn sample(
        &self,
        n: usize,
        rng: &mut Rng,
        her: Option<(&HerConfig, &dyn Relabel)>,
    ) -> Result<Option<Batch>, EnvError> {
        let held = self.len();
        if held < n || n == 0 {
            return Ok(None);
        }
        let Some(w) = self.widths else {
            return Ok(None);
        };
        let input = w.obs + w.goal;
        let mut batch = Batch {
            len: n,
            obs_goal: Vec::with_capacity(n * input),
            action: Vec::with_capacity(n * w.action),
            reward: Vec::with_capacity(n),
            next_obs_goal: Vec::with_capacity(n * input),
            not_done: Vec::with_capacity(n),
        };
        let (relabelled, random) = her.map_or((0, 0), |(config, _)| {
            (config.relabelled(n), config.random_rows(n))
        });
        // the rows first, each with the future state it is relabelled to (if any): the
        // env rewards the relabelled ones in one batch
        let mut rows = Vec::with_capacity(n);
        for row in 0..n {
            let i = rng.random_range(0..held);
            let future = match her {
                Some(_) if row < random => Some(rng.random_range(0..held)),
                Some(_) if row < relabelled => {
                    let ahead = self.to_end[i] as usize;
                    Some((i + rng.random_range(0..=ahead)) % held)
                }
                _ => None,
            };
            rows.push((
                self.slot(i),
                future.map(|f| self.slot(f).next_achieved_goal),
            ));
        }
        let outcomes = match her {
            Some((_, env)) => {
                let pairs: Vec<(&[f32], &[f32])> = rows
                    .iter()
                    .filter_map(|(t, goal)| Some((t.next_achieved_goal, (*goal)?)))
                    .collect();
                env.outcomes(&pairs)?
            }
            None => Vec::new(),
        };
        let mut outcomes = outcomes.into_iter();
        for (t, relabel) in rows {
            let (goal, reward, terminated) = match relabel {
                Some(goal) => {
                    let (reward, terminated) = outcomes.next().ok_or_else(|| {
                        EnvError::Failed("fewer relabelled rewards than goals asked".into())
                    })?;
                    (goal, reward, terminated)
                }
                None => (t.goal, t.reward, t.terminated),
            };
            batch.obs_goal.extend_from_slice(t.obs);
            batch.obs_goal.extend_from_slice(goal);
            batch.action.extend_from_slice(t.action);
            batch.reward.push(reward);
            batch.next_obs_goal.extend_from_slice(t.next_obs);
            batch.next_obs_goal.extend_from_slice(goal);
            batch.not_done.push(if terminated { 0.0 } else { 1.0 });
        }
        Ok(Some(batch))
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
            buf.push(transition(i)).unwrap();
        }
        assert_eq!(buf.len(), 3);
        let xs: Vec<f32> = buf.iter().map(|t| t.obs[0]).collect();
        assert_eq!(xs, vec![2.0, 3.0, 4.0]);
    }

    #[test]
    fn batches_are_laid_out_for_the_networks() {
        let mut buf = ReplayBuffer::new(10);
        let mut rng = crate::rng_for(0, 0);
        assert!(buf.sample(1, &mut rng, None).unwrap().is_none());
        buf.push(transition(4)).unwrap();
        let b = buf.sample(2, &mut rng, None).unwrap();
        assert!(b.is_none(), "sampled more than held");
        buf.push(transition(4)).unwrap();
        let b = buf.sample(2, &mut rng, None).unwrap().unwrap();
        assert_eq!(b.obs_goal, vec![4.0, 0.0, 1.0, 2.0, 4.0, 0.0, 1.0, 2.0]);
        assert_eq!(
            b.next_obs_goal,
            vec![5.0, 0.0, 1.0, 2.0, 5.0, 0.0, 1.0, 2.0]
        );
        assert_eq!(b.action, vec![0.5, -0.5, 0.5, -0.5]);
        assert_eq!(b.reward, vec![-1.0, -1.0]);
        assert_eq!(b.not_done, vec![0.0, 0.0]);
    }

    /// A ring of 3 that wrapped, with an episode ended and one still open.
    fn wrapped() -> ReplayBuffer {
        let mut buf = ReplayBuffer::new(3);
        for i in 0..4 {
            buf.push(transition(i)).unwrap();
        }
        buf.end_episode();
        buf.push(transition(4)).unwrap();
        buf
    }

    #[test]
    fn files_hold_one_object_per_transition_and_read_back_the_same_buffer() {
        let buf = wrapped();
        let json = serde_json::to_value(&buf).unwrap();
        // slot order: slot 0 was overwritten by 3, slot 1 by 4, slot 2 holds 2
        let items = json["items"].as_array().unwrap();
        let obs: Vec<f64> = items
            .iter()
            .map(|t| t["obs"][0].as_f64().unwrap())
            .collect();
        assert_eq!(obs, vec![3.0, 4.0, 2.0]);
        assert_eq!(items[1], serde_json::to_value(transition(4)).unwrap());
        assert_eq!(json["head"], 2);
        assert_eq!(json["to_end"], serde_json::json!([0, 0, 1]));
        assert_eq!(json["open"], serde_json::json!([1]));

        let back: ReplayBuffer = serde_json::from_value(json).unwrap();
        assert!(back.iter().eq(buf.iter()));
        assert_eq!(
            (back.head, &back.to_end, &back.open),
            (2, &buf.to_end, &buf.open)
        );
        let (mut r1, mut r2) = (crate::rng_for(5, 0), crate::rng_for(5, 0));
        let her = HerConfig::future(4);
        for _ in 0..20 {
            assert_eq!(
                buf.sample(8, &mut r1, Some((&her, &Line))).unwrap(),
                back.sample(8, &mut r2, Some((&her, &Line))).unwrap()
            );
        }
    }

    #[test]
    fn a_file_of_hgb_before_her_reads_as_one_episode_per_transition() {
        let mut json = serde_json::to_value(wrapped()).unwrap();
        let file = json.as_object_mut().unwrap();
        file.remove("to_end");
        file.remove("open");
        let back: ReplayBuffer = serde_json::from_value(json).unwrap();
        assert_eq!((back.to_end, back.open), (vec![0, 0, 0], vec![]));
    }

    #[test]
    fn transitions_of_other_lengths_are_refused_and_nothing_is_stored() {
        let mut buf = wrapped();
        let mut odd = transition(9);
        odd.action.push(0.0);
        let err = buf.push(odd.clone()).unwrap_err().to_string();
        assert!(
            err.contains("action 3") && err.contains("buffer of 2, 2, 2"),
            "{err}"
        );
        odd.action.pop();
        odd.next_achieved_goal.pop();
        assert!(buf.push(odd).is_err());
        assert!(buf.iter().eq(wrapped().iter()));
        assert_eq!(buf.open, vec![1]);

        let mut json = serde_json::to_value(wrapped()).unwrap();
        json["items"][2]["goal"] = serde_json::json!([1.0]);
        let err = serde_json::from_value::<ReplayBuffer>(json)
            .unwrap_err()
            .to_string();
        assert!(err.contains("transition 2"), "{err}");
        let mut json = serde_json::to_value(wrapped()).unwrap();
        json["to_end"] = serde_json::json!([0, 0]);
        assert!(serde_json::from_value::<ReplayBuffer>(json).is_err());
        let mut json = serde_json::to_value(wrapped()).unwrap();
        json["open"] = serde_json::json!([3]);
        let err = serde_json::from_value::<ReplayBuffer>(json)
            .unwrap_err()
            .to_string();
        assert!(err.contains("open episode at slot 3"), "{err}");
    }

    #[test]
    fn a_buffer_from_a_file_is_checked_against_the_run() {
        let spec = EnvSpec {
            obs_dim: 2,
            goal_dim: 2,
            action_dim: 2,
            action_bound: 1.0,
            max_episode_steps: 100,
        };
        assert!(wrapped().validate(3, &spec).is_ok());
        let err = |buf: &ReplayBuffer, capacity: usize, spec: &EnvSpec| {
            buf.validate(capacity, spec).unwrap_err().to_string()
        };
        assert!(err(&wrapped(), 4, &spec).contains("capacity 3 but the config says 4"));
        let wider = EnvSpec {
            action_dim: 3,
            ..spec
        };
        assert!(err(&wrapped(), 3, &wider).contains("wrong dimensions"));
        let mut json = serde_json::to_value(wrapped()).unwrap();
        json["items"][1]["reward"] = serde_json::json!(1e39);
        let buf: ReplayBuffer = serde_json::from_value(json).unwrap();
        assert!(err(&buf, 3, &spec).contains("transition 1 holds a non-finite value"));
        let mut json = serde_json::to_value(wrapped()).unwrap();
        json["to_end"] = serde_json::json!([0, 5, 0]);
        let buf: ReplayBuffer = serde_json::from_value(json).unwrap();
        assert!(err(&buf, 3, &spec).contains("an episode boundary 5 transitions on"));
        let mut buf = wrapped();
        buf.values[2 * 14 + 5] = f32::NAN;
        assert!(err(&buf, 3, &spec).contains("transition 2 holds a non-finite value"));
    }

    #[test]
    fn sampling_is_uniform_with_replacement() {
        let mut buf = ReplayBuffer::new(4);
        for i in 0..4 {
            buf.push(transition(i)).unwrap();
        }
        let mut rng = crate::rng_for(1, 0);
        let mut counts = [0usize; 4];
        for _ in 0..2000 {
            let b = buf.sample(4, &mut rng, None).unwrap().unwrap();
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
        fn outcomes(&self, pairs: &[(&[f32], &[f32])]) -> Result<Vec<(f32, bool)>, EnvError> {
            Ok(pairs
                .iter()
                .map(|(achieved, desired)| {
                    let reached = (achieved[0] - desired[0]).abs() <= 0.5;
                    (if reached { 0.0 } else { -1.0 }, reached)
                })
                .collect())
        }
    }

    #[test]
    fn her_relabels_with_a_later_achieved_goal_of_the_same_episode() {
        // Episodes 0 -> 3 and 10 -> 12 in a ring of 5, so that the second wraps round the
        // end and overwrites the first one's start: slots hold x = 11, 2, 10 (wrapped)...
        let mut buf = ReplayBuffer::new(5);
        for x in [0.0, 1.0, 2.0] {
            buf.push(step(x)).unwrap();
        }
        buf.end_episode();
        for x in [10.0, 11.0, 12.0] {
            buf.push(step(x)).unwrap();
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
        let her = HerConfig::future(4);
        assert_eq!(her.relabelled(64), 51);
        assert_eq!(her.relabelled(5), 4);
        let mut rng = crate::rng_for(3, 0);
        let mut seen: Vec<(f32, f32)> = Vec::new();
        for _ in 0..400 {
            let b = buf
                .sample(5, &mut rng, Some((&her, &Line)))
                .unwrap()
                .unwrap();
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
        let b = buf.sample(5, &mut rng, None).unwrap().unwrap();
        assert!(b.obs_goal.chunks(2).all(|r| r[1] == 100.0));
    }

    #[test]
    fn a_random_share_relabels_with_goals_from_anywhere_in_the_buffer() {
        // Two episodes of ten steps, from 0 and from 20: a future goal never crosses between.
        let mut buf = ReplayBuffer::new(20);
        for start in [0.0, 20.0] {
            for i in 0..10 {
                buf.push(step(start + i as f32)).unwrap();
            }
            buf.end_episode();
        }
        let her = HerConfig {
            random: 0.5,
            ..HerConfig::future(4)
        };
        assert_eq!((her.relabelled(16), her.random_rows(16)), (12, 6));
        assert_eq!(HerConfig::future(4).random_rows(64), 0);
        let other_episode = |x: f32, g: f32| (x < 15.0) != (g < 15.0);
        let mut rng = crate::rng_for(5, 0);
        let (mut crossed, mut crossed_in_future_rows) = (0, 0);
        for _ in 0..200 {
            let b = buf
                .sample(16, &mut rng, Some((&her, &Line)))
                .unwrap()
                .unwrap();
            for row in 0..12 {
                let (x, g) = (b.obs_goal[2 * row], b.obs_goal[2 * row + 1]);
                let achieved = (1.0..=10.0).contains(&g) || (21.0..=30.0).contains(&g);
                assert!(achieved && g.fract() == 0.0, "x {x} relabelled with {g}");
                assert_eq!(b.reward[row], if g == x + 1.0 { 0.0 } else { -1.0 });
                if other_episode(x, g) {
                    crossed += 1;
                    crossed_in_future_rows += usize::from(row >= 6);
                }
            }
        }
        // about half of the 1,200 random rows' goals are from the other episode; none of
        // the future rows'
        assert_eq!(crossed_in_future_rows, 0);
        assert!(
            (480..720).contains(&crossed),
            "{crossed} of 1,200 random rows"
        );
        let out_of_range = HerConfig {
            random: 1.5,
            ..HerConfig::future(4)
        };
        let message = out_of_range.validate().unwrap_err().to_string();
        assert!(message.contains("ddpg.her.random"), "{message}");
    }

    #[test]
    fn an_episode_in_progress_relabels_with_its_own_step_only() {
        let mut buf = ReplayBuffer::new(10);
        for x in [0.0, 1.0] {
            buf.push(step(x)).unwrap();
        }
        let her = HerConfig::future(1);
        let mut rng = crate::rng_for(4, 0);
        for _ in 0..50 {
            let b = buf
                .sample(2, &mut rng, Some((&her, &Line)))
                .unwrap()
                .unwrap();
            assert_eq!(b.obs_goal[1], b.obs_goal[0] + 1.0);
        }
    }
}
