//! Snapshot files: what a training episode looked like, every `run.snapshot_every` episodes,
//! in `RUN_DIR/snapshots/episode-NNNN.json` (compact JSON).
//!
//! A snapshot holds the episode's start, goal and trajectory, its first plan (waypoints as
//! node ids of the snapshot's graph), the edges cleanup removed during it, a sample of the
//! replay buffer's states and the graph as it was after the episode. Snapshots are outputs,
//! never state: a resumed run writes the same files again, and nothing reads them back to
//! continue a run. `hgb render` and `hgb view` draw them.

use std::path::{Path, PathBuf};

use hgb_core::agent::EpisodeOutcome;
use hgb_core::distance::DistanceKind;
use hgb_core::graph::{Graph, NodeIndex};
use hgb_core::graph_file::GraphFile;
use hgb_core::replay::ReplayBuffer;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The folder of a run directory that holds the snapshots.
pub const DIR: &str = "snapshots";

/// At most this many replay-buffer states are kept in a snapshot (an even stride over the
/// buffer, oldest first); the picture of 10,000 dots and of 2,000 is the same.
pub const MAX_BUFFER_STATES: usize = 2000;

/// One snapshot file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Snapshot {
    /// The training episode (from 0).
    pub episode: usize,
    /// The env variant's name.
    pub env: String,
    pub success: bool,
    pub steps: usize,
    /// The episode's goal.
    pub goal: Vec<f32>,
    /// The states of the episode: the start, then one per step.
    pub trajectory: Vec<Vec<f32>>,
    /// The first plan's waypoints as node ids of `graph`, start node first; empty when the
    /// agent made no plan.
    pub plan: Vec<usize>,
    /// The edges cleanup removed in this episode, `[from, to]` (their nodes are in `graph`,
    /// the edges no longer are).
    pub removed: Vec<[usize; 2]>,
    /// The start and goal nodes the episode's first planning attempt localised, as node ids
    /// of `graph` (the episode only adds nodes to the graph it began with; `null` where no
    /// node was within `close_enough`); absent when the episode did not plan, and in
    /// snapshots older than this field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ends: Option<[Option<usize>; 2]>,
    /// Waypoints the episode reached, over all its plans.
    #[serde(default)]
    pub waypoints_reached: usize,
    /// Transitions in the replay buffer after the episode.
    pub buffer_len: usize,
    /// Up to [`MAX_BUFFER_STATES`] of their states (an even stride).
    pub buffer: Vec<Vec<f32>>,
    /// The graph after the episode.
    pub graph: GraphFile,
}

/// The file name of episode `episode`'s snapshot.
pub fn file_name(episode: usize) -> String {
    format!("episode-{episode:04}.json")
}

/// Whether a run with `total` episodes snapshots episode `episode` when it snapshots every
/// `every` (0: never): the first episode, every `every`-th after it, and the last.
pub fn is_due(episode: usize, every: usize, total: usize) -> bool {
    every > 0 && (episode.is_multiple_of(every) || episode + 1 == total)
}

impl Snapshot {
    /// The snapshot of episode `episode`, from its outcome, the graph after it (with the
    /// distance its weights come from) and the replay buffer (the state each transition
    /// starts in, oldest first).
    pub fn new(
        episode: usize,
        env: &str,
        outcome: &EpisodeOutcome,
        graph: Option<(&Graph, DistanceKind)>,
        replay: &ReplayBuffer,
    ) -> Self {
        let buffer_len = replay.len();
        let stride = buffer_len.div_ceil(MAX_BUFFER_STATES).max(1);
        Snapshot {
            episode,
            env: env.to_string(),
            success: outcome.success,
            steps: outcome.steps,
            goal: outcome.goal.clone(),
            trajectory: outcome.trajectory.clone(),
            plan: outcome.first_plan.clone().unwrap_or_default(),
            removed: outcome.removed.iter().map(|&(a, b)| [a, b]).collect(),
            ends: outcome
                .first_ends
                .map(|e| [e.start.map(|n| n.index()), e.goal.map(|n| n.index())]),
            waypoints_reached: outcome.waypoints_reached,
            buffer_len,
            buffer: replay
                .iter()
                .step_by(stride)
                .map(|t| t.achieved_goal.to_vec())
                .collect(),
            graph: match graph {
                Some((g, kind)) => GraphFile::from_graph(g, env, kind),
                None => GraphFile::from_graph(&Graph::new(), env, DistanceKind::True),
            },
        }
    }

    /// Writes the snapshot into `run_dir/snapshots/`, atomically.
    pub fn write(&self, run_dir: &Path) -> Result<PathBuf> {
        let dir = run_dir.join(DIR);
        std::fs::create_dir_all(&dir).map_err(Error::io(&dir))?;
        let path = dir.join(file_name(self.episode));
        let bytes =
            serde_json::to_vec(self).map_err(Error::json_write(path.display().to_string()))?;
        crate::run::dir::write_atomic(&path, &bytes)?;
        Ok(path)
    }

    /// Reads and checks a snapshot file: its graph must be a valid graph
    /// ([`GraphFile::to_graph`]) and its plan, its plan's ends and removed edges must name
    /// nodes of it.
    pub fn read(path: &Path) -> Result<(Snapshot, Graph)> {
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        let bad = |reason: &str, source: Option<Box<dyn std::error::Error + Send + Sync>>| {
            Error::Snapshot {
                path: path.to_path_buf(),
                reason: reason.to_string(),
                source,
            }
        };
        let snap: Snapshot = serde_json::from_str(&text)
            .map_err(|e| bad("not a valid snapshot file", Some(Box::new(e))))?;
        let graph = snap
            .graph
            .to_graph()
            .map_err(|e| bad("its graph", Some(Box::new(e))))?;
        let known = |id: usize| graph.state(NodeIndex::new(id)).is_some();
        if let Some(id) = snap.plan.iter().find(|&&id| !known(id)) {
            return Err(bad(
                &format!("the plan names node {id}, which is not in its graph"),
                None,
            ));
        }
        if let Some(id) = snap.ends.iter().flatten().flatten().find(|&&id| !known(id)) {
            return Err(bad(
                &format!("the first plan's ends name node {id}, which is not in its graph"),
                None,
            ));
        }
        if let Some([a, b]) = snap.removed.iter().find(|[a, b]| !known(*a) || !known(*b)) {
            return Err(bad(
                &format!("removed edge {a} -> {b} names a node that is not in its graph"),
                None,
            ));
        }
        Ok((snap, graph))
    }
}

/// The snapshots of a run directory, as `(episode, path)` sorted by episode; empty when it
/// has none.
pub fn list(run_dir: &Path) -> Result<Vec<(usize, PathBuf)>> {
    let dir = run_dir.join(DIR);
    let entries = match std::fs::read_dir(&dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(Error::io(&dir)(e)),
    };
    let mut found = Vec::new();
    for entry in entries {
        let path = entry.map_err(Error::io(&dir))?.path();
        let episode = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("episode-")?.strip_suffix(".json"))
            .and_then(|n| n.parse::<usize>().ok());
        if let Some(episode) = episode {
            found.push((episode, path));
        }
    }
    found.sort();
    Ok(found)
}

/// Removes the snapshots of an earlier run in `run_dir` (a fresh run with `--force`).
pub fn clear(run_dir: &Path) -> Result<()> {
    let dir = run_dir.join(DIR);
    match std::fs::remove_dir_all(&dir) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(&dir)(e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hgb_core::planner::Ends;
    use hgb_core::replay::Transition;

    #[test]
    fn due_episodes_are_the_first_every_kth_and_the_last() {
        let due: Vec<usize> = (0..25).filter(|&e| is_due(e, 10, 25)).collect();
        assert_eq!(due, vec![0, 10, 20, 24]);
        assert!((0..25).all(|e| !is_due(e, 0, 25)));
        let all: Vec<usize> = (0..3).filter(|&e| is_due(e, 1, 3)).collect();
        assert_eq!(all, vec![0, 1, 2]);
    }

    #[test]
    fn the_buffer_sample_is_an_even_stride_capped_at_the_maximum() {
        let mut replay = ReplayBuffer::new(10_000);
        for i in 0..5001 {
            replay
                .push(Transition {
                    obs: vec![i as f32, 0.0],
                    achieved_goal: vec![i as f32, 0.0],
                    goal: vec![0.0, 0.0],
                    action: vec![0.0, 0.0],
                    reward: -1.0,
                    next_obs: vec![i as f32 + 1.0, 0.0],
                    next_achieved_goal: vec![i as f32 + 1.0, 0.0],
                    terminated: false,
                })
                .unwrap();
        }
        let outcome = EpisodeOutcome {
            success: false,
            ret: -3.0,
            steps: 3,
            plans: 0,
            removed_edges: 0,
            trajectory: vec![vec![0.0, 0.0]; 4],
            goal: vec![1.0, 1.0],
            first_plan: None,
            first_ends: None,
            waypoints_reached: 0,
            removed: Vec::new(),
        };
        let snap = Snapshot::new(7, "empty-mid", &outcome, None, &replay);
        assert_eq!(snap.buffer_len, 5001);
        // stride ceil(5001 / 2000) = 3: states 0, 3, ..., 4998
        assert_eq!(snap.buffer.len(), 1667);
        assert!(snap.buffer.len() <= MAX_BUFFER_STATES);
        assert_eq!(snap.buffer[1], vec![3.0, 0.0]);
        assert_eq!(snap.buffer.last(), Some(&vec![4998.0, 0.0]));
        assert!(snap.plan.is_empty());
    }

    #[test]
    fn a_snapshot_naming_nodes_its_graph_lacks_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let mut graph = Graph::new();
        let a = graph.add_node(vec![1.0, 1.0]);
        let b = graph.add_node(vec![1.5, 1.0]);
        graph.set_edge(a, b, 0.5).unwrap();
        let outcome = EpisodeOutcome {
            success: true,
            ret: 0.0,
            steps: 1,
            plans: 1,
            removed_edges: 0,
            trajectory: vec![vec![1.0, 1.0], vec![1.5, 1.0]],
            goal: vec![1.5, 1.0],
            first_plan: Some(vec![0, 1]),
            first_ends: Some(Ends {
                start: Some(a),
                goal: Some(b),
            }),
            waypoints_reached: 2,
            removed: Vec::new(),
        };
        let replay = ReplayBuffer::new(100);
        let snap = Snapshot::new(
            3,
            "empty-close",
            &outcome,
            Some((&graph, DistanceKind::True)),
            &replay,
        );
        let path = snap.write(tmp.path()).unwrap();
        assert_eq!(path, tmp.path().join("snapshots/episode-0003.json"));
        let (back, g) = Snapshot::read(&path).unwrap();
        assert_eq!(back, snap);
        assert_eq!(g.edge_count(), 1);
        assert_eq!(list(tmp.path()).unwrap(), vec![(3, path.clone())]);

        let mut bad = snap.clone();
        bad.plan = vec![0, 5];
        std::fs::write(&path, serde_json::to_vec(&bad).unwrap()).unwrap();
        let err = Snapshot::read(&path).unwrap_err().to_string();
        assert!(
            err.contains("node 5") && err.contains("episode-0003"),
            "{err}"
        );
        let mut bad = snap.clone();
        bad.ends = Some([Some(0), Some(9)]);
        std::fs::write(&path, serde_json::to_vec(&bad).unwrap()).unwrap();
        let err = Snapshot::read(&path).unwrap_err().to_string();
        assert!(err.contains("node 9"), "{err}");
        // a snapshot written before `ends` and `waypoints_reached` reads with neither
        let mut old = serde_json::to_value(&snap).unwrap();
        let fields = old.as_object_mut().unwrap();
        fields.remove("ends").unwrap();
        fields.remove("waypoints_reached").unwrap();
        std::fs::write(&path, serde_json::to_vec(&old).unwrap()).unwrap();
        let (back, _) = Snapshot::read(&path).unwrap();
        assert_eq!((back.ends, back.waypoints_reached), (None, 0));
        clear(tmp.path()).unwrap();
        assert!(list(tmp.path()).unwrap().is_empty());
    }
}
