//! A uniform sample of every state a run has visited: what the graph can be rebuilt from
//! instead of the replay buffer, which forgets its oldest transitions (`sgm.rebuild_from =
//! "reservoir"`, beyond the thesis).
//!
//! Bottom-k sampling: state number `i` (in visiting order) gets the priority `hash(i)`, and
//! the reservoir keeps the `capacity` states of least priority seen so far: a uniform sample
//! without replacement, as Vitter's algorithm R gives, but drawn from no generator. Which
//! numbers are kept is the same in every run (the states at those numbers are the run's
//! own), so the random streams of a run are untouched, and a checkpoint needs only the kept
//! states with their numbers.

use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The reservoir: at most `capacity` states, each with its number in visiting order.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(from = "Stored", into = "Stored")]
pub struct Reservoir {
    capacity: usize,
    seen: u64,
    /// `(number, state)`, in no order.
    kept: Vec<(u64, Vec<f32>)>,
    /// `(priority, slot in kept)`, greatest priority on top.
    heap: BinaryHeap<(u64, usize)>,
}

/// What a checkpoint stores of a [`Reservoir`]: the heap is rebuilt from the numbers.
#[derive(Serialize, Deserialize)]
struct Stored {
    capacity: usize,
    seen: u64,
    kept: Vec<(u64, Vec<f32>)>,
}

impl From<Stored> for Reservoir {
    fn from(s: Stored) -> Self {
        let heap = s
            .kept
            .iter()
            .enumerate()
            .map(|(slot, (i, _))| (priority(*i), slot))
            .collect();
        Reservoir {
            capacity: s.capacity,
            seen: s.seen,
            kept: s.kept,
            heap,
        }
    }
}

impl From<Reservoir> for Stored {
    fn from(r: Reservoir) -> Self {
        Stored {
            capacity: r.capacity,
            seen: r.seen,
            kept: r.kept,
        }
    }
}

impl PartialEq for Reservoir {
    /// The same capacity, count and kept states in the same slots (the heap follows).
    fn eq(&self, other: &Self) -> bool {
        (self.capacity, self.seen, &self.kept) == (other.capacity, other.seen, &other.kept)
    }
}

/// SplitMix64's finaliser of the `i`-th Weyl step: a well-mixed 64-bit priority.
fn priority(i: u64) -> u64 {
    let mut z = i.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Reservoir {
    /// An empty reservoir of `capacity` states.
    pub fn new(capacity: usize) -> Self {
        Reservoir {
            capacity,
            seen: 0,
            kept: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Offers the next visited state.
    pub fn push(&mut self, state: &[f32]) {
        let i = self.seen;
        self.seen += 1;
        let p = priority(i);
        if self.kept.len() < self.capacity {
            self.heap.push((p, self.kept.len()));
            self.kept.push((i, state.to_vec()));
        } else if let Some(&(top, slot)) = self.heap.peek()
            && p < top
        {
            self.heap.pop();
            self.kept[slot] = (i, state.to_vec());
            self.heap.push((p, slot));
        }
    }

    /// States it keeps at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// States offered so far.
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// States kept.
    pub fn len(&self) -> usize {
        self.kept.len()
    }

    /// Whether none is kept.
    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    /// The kept states in the order they were visited.
    pub fn states(&self) -> Vec<&[f32]> {
        let mut kept: Vec<&(u64, Vec<f32>)> = self.kept.iter().collect();
        kept.sort_by_key(|(i, _)| *i);
        kept.into_iter().map(|(_, s)| s.as_slice()).collect()
    }

    /// Refuses a reservoir (from a checkpoint) that is not one of `capacity` states of
    /// dimension `dim`, or whose numbers do not fit what it has seen.
    pub fn validate(&self, capacity: usize, dim: usize) -> Result<()> {
        let bad = |why: String| Err(Error::Checkpoint(format!("the state reservoir {why}")));
        if self.capacity != capacity {
            return bad(format!(
                "holds up to {} states, the config says {capacity}",
                self.capacity
            ));
        }
        if self.kept.len() > capacity || self.kept.len() as u64 > self.seen {
            return bad(format!(
                "keeps {} states of {} seen, at most {capacity}",
                self.kept.len(),
                self.seen
            ));
        }
        let mut numbers: Vec<u64> = self.kept.iter().map(|(i, _)| *i).collect();
        numbers.sort_unstable();
        if numbers.windows(2).any(|w| w[0] == w[1]) || numbers.last() >= Some(&self.seen) {
            return bad("numbers its states twice or past what it has seen".into());
        }
        if let Some((_, s)) = self
            .kept
            .iter()
            .find(|(_, s)| s.len() != dim || s.iter().any(|x| !x.is_finite()))
        {
            return bad(format!(
                "holds a state {s:?}, not a finite state of dimension {dim}"
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(capacity: usize, n: usize) -> Reservoir {
        let mut r = Reservoir::new(capacity);
        for i in 0..n {
            r.push(&[i as f32]);
        }
        r
    }

    #[test]
    fn keeps_the_states_of_least_priority_in_visiting_order() {
        let r = filled(5, 40);
        assert_eq!((r.len(), r.seen()), (5, 40));
        // the oracle: the 5 numbers of least priority, sorted
        let mut by_priority: Vec<u64> = (0..40).collect();
        by_priority.sort_by_key(|&i| priority(i));
        let mut want: Vec<u64> = by_priority[..5].to_vec();
        want.sort_unstable();
        let got: Vec<u64> = r.states().iter().map(|s| s[0] as u64).collect();
        assert_eq!(got, want);
        // below capacity it keeps everything
        let r = filled(50, 40);
        let all: Vec<u64> = r.states().iter().map(|s| s[0] as u64).collect();
        assert_eq!(all, (0..40).collect::<Vec<_>>());
    }

    #[test]
    fn the_sample_is_uniform_over_the_visited_states() {
        // 2,000 states, 500 kept: each quarter of the run keeps about 125 (binomial-like,
        // sd ~ 9.7); the oldest states are not forgotten as a FIFO buffer forgets them
        let r = filled(500, 2000);
        let mut quarters = [0usize; 4];
        for s in r.states() {
            quarters[s[0] as usize / 500] += 1;
        }
        for q in quarters {
            assert!((95..=155).contains(&q), "{quarters:?}");
        }
    }

    #[test]
    fn a_stored_reservoir_continues_exactly_and_bad_ones_are_refused() {
        let mut a = filled(8, 30);
        let json = serde_json::to_string(&a).unwrap();
        let mut b: Reservoir = serde_json::from_str(&json).unwrap();
        assert_eq!(b, a);
        b.validate(8, 1).unwrap();
        for i in 30..200 {
            a.push(&[i as f32]);
            b.push(&[i as f32]);
        }
        assert_eq!(a.states(), b.states());
        let err = b.validate(9, 1).unwrap_err().to_string();
        assert!(err.contains("config says 9"), "{err}");
        assert!(
            b.validate(8, 2)
                .unwrap_err()
                .to_string()
                .contains("dimension 2")
        );
        let mut twice: Stored = b.clone().into();
        twice.kept[1].0 = twice.kept[0].0;
        assert!(Reservoir::from(twice).validate(8, 1).is_err());
        let mut future: Stored = b.into();
        future.kept[0].0 = future.seen;
        assert!(Reservoir::from(future).validate(8, 1).is_err());
    }
}
