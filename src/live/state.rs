//! What a training run shares with its live view (`hgb train --serve`): the training thread
//! publishes each episode's record and, while a page watches, a picture of the episode (a
//! [`Snapshot`], built from copies); it takes the edits and the pause the pages asked for at
//! the next episode boundary. Nothing here makes the training thread wait on a page: a
//! publication replaces the picture before it (a slow page skips pictures, never episodes'
//! records), and the lock is held for a push or a swap, never for drawing or sending.
//!
//! A page names nodes by the ids of a picture it was shown; the last [`KEPT_FRAMES`] pictures
//! are kept so that an edit made just before a newer one arrived still means what the user
//! saw. A queued edit names the nodes' states ([`GraphEdit`]), as `edits.jsonl` does.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use hgb_core::edits::GraphEdit;
use hgb_core::experiment::EpisodeRecord;
use hgb_core::graph_file::GraphFile;
use serde::{Deserialize, Serialize};
use tokio::sync::watch;

use crate::picture::snapshot::Snapshot;

/// How many of the latest pictures an edit's node ids may refer to.
pub const KEPT_FRAMES: usize = 16;

/// How many edits may wait for the next episode boundary: a burst beyond it is refused,
/// not buffered without end (an episode boundary applies them all, and a paused run's
/// boundary comes at once).
pub const MAX_QUEUED_EDITS: usize = 1_000;

/// How long [`Live::end`] waits for the pages' event streams to send the end and close.
pub const END_PATIENCE: Duration = Duration::from_secs(2);

/// Where the run stands.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Status {
    /// The next training episode (from 0): the one an edit queued now takes effect before.
    pub episode: usize,
    /// The run's training episodes.
    pub total: usize,
    pub paused: bool,
    /// The run ended (finished, stopped or failed): nothing more will change.
    pub ended: bool,
}

/// An edit as a page asks for it: node ids of the picture `frame`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EditRequest {
    /// The version of the picture whose node ids the edit uses.
    pub frame: u64,
    pub edit: IdEdit,
}

/// [`GraphEdit`] with node ids in place of states.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum IdEdit {
    RemoveEdge {
        from: usize,
        to: usize,
        #[serde(default)]
        both: bool,
    },
    AddEdge {
        from: usize,
        to: usize,
        #[serde(default)]
        weight: Option<f32>,
    },
    RemoveNode {
        node: usize,
    },
}

/// Why an edit request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The picture or a node or edge it names is not there.
    #[error("{0}")]
    NotFound(String),
    /// The edit is well-formed but cannot be made (a bad weight, a run without a graph).
    #[error("{0}")]
    Invalid(String),
    /// The run has ended.
    #[error("the run has ended: it takes no more edits")]
    Ended,
    /// [`MAX_QUEUED_EDITS`] edits wait already.
    #[error(
        "{MAX_QUEUED_EDITS} edits wait for the next episode boundary already: send this one after it"
    )]
    Busy,
}

#[derive(Debug, Default)]
struct State {
    status: Status,
    records: Vec<EpisodeRecord>,
    /// The latest pictures with their versions, oldest first.
    frames: VecDeque<(u64, Arc<Snapshot>)>,
    version: u64,
    /// Tells the pages' event streams of each publication; dropped when the run ends, so
    /// that each stream sends the last update and closes.
    changed: Option<watch::Sender<u64>>,
    queued: Vec<GraphEdit>,
}

/// What a page is sent: the status, the records it has not seen, and the latest picture.
#[derive(Debug, Clone)]
pub struct Update {
    pub status: Status,
    pub records: Vec<EpisodeRecord>,
    pub frame: Option<(u64, Arc<Snapshot>)>,
}

/// The state shared by the training thread and the server.
#[derive(Debug)]
pub struct Live {
    state: Mutex<State>,
    resumed: Condvar,
    viewers: AtomicUsize,
    dim: usize,
    graph: bool,
}

/// Counts a page as watching while it lives.
#[derive(Debug)]
pub struct Viewer(Arc<Live>);

impl Drop for Viewer {
    fn drop(&mut self) {
        self.0.viewers.fetch_sub(1, Ordering::SeqCst);
    }
}

impl Live {
    /// The live state of a run of `total` training episodes whose graph states have `dim`
    /// coordinates; `graph`: whether the agent has a graph to edit (HGB-DDPG).
    pub fn new(total: usize, dim: usize, graph: bool) -> Arc<Self> {
        let state = State {
            status: Status {
                total,
                ..Status::default()
            },
            changed: Some(watch::Sender::new(0)),
            ..State::default()
        };
        Arc::new(Live {
            state: Mutex::new(state),
            resumed: Condvar::new(),
            viewers: AtomicUsize::new(0),
            dim,
            graph,
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // a panic elsewhere leaves plain data behind: keep serving it
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn notify(&self, state: &mut State) {
        state.version += 1;
        if let Some(changed) = &state.changed {
            changed.send_replace(state.version);
        }
    }

    // ---- the training thread ----

    /// Starts (or resumes) at episode `episode` with the records so far.
    pub fn begin(&self, episode: usize, records: &[EpisodeRecord]) {
        let mut s = self.lock();
        s.status.episode = episode;
        s.records = records.to_vec();
        self.notify(&mut s);
    }

    /// Whether any page is watching (a picture is worth building).
    pub fn watched(&self) -> bool {
        self.viewers.load(Ordering::SeqCst) > 0
    }

    /// Publishes a finished episode: its record, the next episode, and its picture when one
    /// was built.
    pub fn episode(&self, record: &EpisodeRecord, next: usize, picture: Option<Snapshot>) {
        let mut s = self.lock();
        s.records.push(record.clone());
        s.status.episode = next;
        if let Some(p) = picture {
            self.push_frame(&mut s, p);
        }
        self.notify(&mut s);
    }

    fn push_frame(&self, s: &mut State, picture: Snapshot) {
        let version = s.version + 1;
        s.frames.push_back((version, Arc::new(picture)));
        if s.frames.len() > KEPT_FRAMES {
            s.frames.pop_front();
        }
    }

    /// Publishes the graph after edits made at a boundary (while paused): the latest picture
    /// with this graph in place of its own.
    pub fn graph(&self, graph: GraphFile) {
        let mut s = self.lock();
        let Some((_, last)) = s.frames.back() else {
            return;
        };
        let mut picture = (**last).clone();
        // the episode's plan and removed edges may name nodes the edits removed; the page
        // draws what it finds
        picture.graph = graph;
        self.push_frame(&mut s, picture);
        self.notify(&mut s);
    }

    /// The edits queued since the last call, in order.
    pub fn take_edits(&self) -> Vec<GraphEdit> {
        std::mem::take(&mut self.lock().queued)
    }

    /// Whether the run is paused; when it is, waits up to `patience` for a change first.
    pub fn hold(&self, patience: Duration) -> bool {
        let s = self.lock();
        if !s.status.paused || !s.queued.is_empty() {
            return s.status.paused;
        }
        let (s, _) = self
            .resumed
            .wait_timeout(s, patience)
            .unwrap_or_else(|e| e.into_inner());
        s.status.paused
    }

    /// Marks the run ended: edits are refused from now on, and each page's event stream sends
    /// the last update and closes. Waits up to [`END_PATIENCE`] for them to close, so that a
    /// page shows the end before the server stops (a stalled page is not waited for longer).
    pub fn end(&self) {
        {
            let mut s = self.lock();
            s.status.ended = true;
            s.status.paused = false;
            self.notify(&mut s);
            s.changed = None;
        }
        let start = std::time::Instant::now();
        while self.watched() && start.elapsed() < END_PATIENCE {
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    // ---- the server ----

    /// Registers a page; it counts as watching until the [`Viewer`] is dropped.
    pub fn viewer(self: &Arc<Self>) -> Viewer {
        self.viewers.fetch_add(1, Ordering::SeqCst);
        Viewer(self.clone())
    }

    /// A receiver that changes with every publication, and closes once the run has ended
    /// (at once, after its current value, when it has ended already).
    pub fn subscribe(&self) -> watch::Receiver<u64> {
        let s = self.lock();
        match &s.changed {
            Some(changed) => changed.subscribe(),
            None => watch::channel(s.version).1,
        }
    }

    /// The status, the records from the `seen`-th on, and the latest picture.
    pub fn update(&self, seen: usize) -> Update {
        let s = self.lock();
        Update {
            status: s.status,
            records: s.records.get(seen..).unwrap_or_default().to_vec(),
            frame: s.frames.back().cloned(),
        }
    }

    /// Pauses or resumes the run at its next episode boundary; returns the status.
    pub fn set_paused(&self, paused: bool) -> Result<Status, Refusal> {
        let mut s = self.lock();
        if s.status.ended {
            return Err(Refusal::Ended);
        }
        s.status.paused = paused;
        self.resumed.notify_all();
        self.notify(&mut s);
        Ok(s.status)
    }

    /// Queues an edit for the next episode boundary, its node ids read in its picture;
    /// returns the episode it takes effect before.
    pub fn queue(&self, request: &EditRequest) -> Result<usize, Refusal> {
        let mut s = self.lock();
        if s.status.ended {
            return Err(Refusal::Ended);
        }
        if !self.graph {
            return Err(Refusal::Invalid(
                "an H-DDPG run has no graph to edit; edits need --agent hgb".into(),
            ));
        }
        let (_, picture) = s
            .frames
            .iter()
            .find(|(v, _)| *v == request.frame)
            .ok_or_else(|| {
                Refusal::NotFound(format!(
                    "picture {} is not among the last {KEPT_FRAMES} shown: reload the page",
                    request.frame
                ))
            })?;
        let graph = &picture.graph;
        let state = |id: usize| {
            graph
                .nodes
                .iter()
                .find(|n| n.id == id)
                .map(|n| n.state.clone())
                .ok_or_else(|| {
                    Refusal::NotFound(format!("no node {id} in picture {}", request.frame))
                })
        };
        let has_edge = |a: usize, b: usize| graph.edges.iter().any(|e| e.from == a && e.to == b);
        let edit = match request.edit {
            IdEdit::RemoveEdge { from, to, both } => {
                let edit = GraphEdit::RemoveEdge {
                    from: state(from)?,
                    to: state(to)?,
                    both,
                };
                if !has_edge(from, to) {
                    return Err(Refusal::NotFound(format!(
                        "no edge {from} -> {to} in picture {}",
                        request.frame
                    )));
                }
                edit
            }
            IdEdit::AddEdge { from, to, weight } => {
                if from == to {
                    return Err(Refusal::Invalid(format!(
                        "an edge from node {from} to itself"
                    )));
                }
                GraphEdit::AddEdge {
                    from: state(from)?,
                    to: state(to)?,
                    weight,
                }
            }
            IdEdit::RemoveNode { node } => GraphEdit::RemoveNode {
                state: state(node)?,
            },
        };
        edit.validate(self.dim)
            .map_err(|e| Refusal::Invalid(e.to_string()))?;
        if s.queued.len() >= MAX_QUEUED_EDITS {
            return Err(Refusal::Busy);
        }
        s.queued.push(edit);
        self.resumed.notify_all();
        Ok(s.status.episode)
    }
}

/// A small picture and an episode's record, for the tests of the live view.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;
    use hgb_core::distance::DistanceKind;
    use hgb_core::graph_file::{EdgeRecord, NodeRecord};

    pub(crate) fn picture() -> Snapshot {
        let node = |id, x| NodeRecord {
            id,
            state: vec![x, 0.0],
        };
        Snapshot {
            episode: 0,
            env: "empty-close".into(),
            success: true,
            steps: 3,
            goal: vec![1.0, 0.0],
            trajectory: vec![vec![0.0, 0.0]],
            plan: vec![],
            removed: vec![],
            ends: None,
            waypoints_reached: 0,
            buffer_len: 0,
            buffer: vec![],
            graph: GraphFile {
                env: "empty-close".into(),
                distance: DistanceKind::True,
                nodes: vec![node(2, 0.5), node(7, 1.5)],
                edges: vec![EdgeRecord {
                    from: 2,
                    to: 7,
                    weight: 1.0,
                }],
            },
        }
    }

    pub(crate) fn record(episode: usize) -> EpisodeRecord {
        EpisodeRecord {
            episode,
            success: 1,
            ret: -3.0,
            steps: 3,
            graph_nodes: 2,
            graph_edges: 1,
            wall_seconds: 0.5,
            critic_loss: Some(0.25),
            actor_loss: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::{picture, record};
    use super::*;

    fn request(frame: u64, edit: &str) -> EditRequest {
        serde_json::from_str(&format!(r#"{{"frame": {frame}, "edit": {edit}}}"#)).unwrap()
    }

    #[test]
    fn ids_are_read_in_the_picture_the_page_saw_and_queued_as_states() {
        let live = Live::new(10, 2, true);
        live.episode(&record(0), 1, Some(picture()));
        let v = live.update(0).frame.unwrap().0;
        assert_eq!(
            live.queue(&request(v, r#"{"op": "remove_edge", "from": 2, "to": 7}"#)),
            Ok(1)
        );
        assert_eq!(
            live.queue(&request(v, r#"{"op": "remove_node", "node": 7}"#)),
            Ok(1)
        );
        assert_eq!(
            live.take_edits(),
            vec![
                GraphEdit::RemoveEdge {
                    from: vec![0.5, 0.0],
                    to: vec![1.5, 0.0],
                    both: false
                },
                GraphEdit::RemoveNode {
                    state: vec![1.5, 0.0]
                }
            ]
        );
        assert!(live.take_edits().is_empty());
    }

    #[test]
    fn unknown_pictures_nodes_and_edges_and_bad_weights_are_refused_and_nothing_is_queued() {
        let live = Live::new(10, 2, true);
        live.episode(&record(0), 1, Some(picture()));
        let v = live.update(0).frame.unwrap().0;
        let not_found = |r: Result<usize, Refusal>| matches!(r, Err(Refusal::NotFound(_)));
        assert!(not_found(
            live.queue(&request(v + 1, r#"{"op": "remove_node", "node": 2}"#))
        ));
        assert!(not_found(
            live.queue(&request(v, r#"{"op": "remove_node", "node": 3}"#))
        ));
        assert!(not_found(live.queue(&request(
            v,
            r#"{"op": "remove_edge", "from": 7, "to": 2}"#
        ))));
        assert!(matches!(
            live.queue(&request(
                v,
                r#"{"op": "add_edge", "from": 7, "to": 2, "weight": -1}"#
            )),
            Err(Refusal::Invalid(_))
        ));
        assert!(live.take_edits().is_empty());
        let hddpg = Live::new(10, 2, false);
        hddpg.episode(&record(0), 1, Some(picture()));
        assert!(matches!(
            hddpg.queue(&request(v, r#"{"op": "remove_node", "node": 2}"#)),
            Err(Refusal::Invalid(_))
        ));
        live.end();
        assert_eq!(
            live.queue(&request(v, r#"{"op": "remove_node", "node": 2}"#)),
            Err(Refusal::Ended)
        );
    }

    #[test]
    fn a_burst_beyond_the_queue_s_cap_is_refused_until_a_boundary_takes_the_queue() {
        let live = Live::new(10, 2, true);
        live.episode(&record(0), 1, Some(picture()));
        let v = live.update(0).frame.unwrap().0;
        let edit = request(v, r#"{"op": "remove_edge", "from": 2, "to": 7}"#);
        for _ in 0..MAX_QUEUED_EDITS {
            assert_eq!(live.queue(&edit), Ok(1));
        }
        assert_eq!(live.queue(&edit), Err(Refusal::Busy));
        assert_eq!(live.take_edits().len(), MAX_QUEUED_EDITS);
        assert_eq!(live.queue(&edit), Ok(1));
    }

    #[test]
    fn unknown_keys_in_a_request_are_refused() {
        let bad = r#"{"frame": 1, "edit": {"op": "remove_node", "node": 2, "both": true}}"#;
        assert!(serde_json::from_str::<EditRequest>(bad).is_err());
        assert!(serde_json::from_str::<EditRequest>(r#"{"frame": 1, "x": 0}"#).is_err());
    }

    #[test]
    fn a_page_gets_the_records_it_has_not_seen_and_only_the_latest_pictures_are_kept() {
        let live = Live::new(100, 2, true);
        live.begin(0, &[record(0)]);
        for e in 1..=KEPT_FRAMES + 3 {
            live.episode(&record(e), e + 1, Some(picture()));
        }
        let u = live.update(5);
        assert_eq!(u.records.len(), KEPT_FRAMES + 4 - 5);
        assert_eq!(u.records[0].episode, 5);
        assert_eq!(u.status.episode, KEPT_FRAMES + 4);
        assert_eq!(live.lock().frames.len(), KEPT_FRAMES);
        assert!(live.update(1000).records.is_empty());
    }

    #[test]
    fn pausing_holds_the_training_thread_and_resuming_releases_it() {
        let live = Live::new(10, 2, true);
        assert!(!live.hold(Duration::from_secs(5)));
        live.set_paused(true).unwrap();
        assert!(live.hold(Duration::from_millis(10)));
        let other = live.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            other.set_paused(false).unwrap();
        });
        // released by the resume, well before the patience runs out
        let start = std::time::Instant::now();
        while live.hold(Duration::from_secs(60)) {}
        assert!(start.elapsed() < Duration::from_secs(60));
        t.join().unwrap();
        let viewer = live.viewer();
        assert!(live.watched());
        drop(viewer);
        assert!(!live.watched());
    }
}
