//! Any bytes as the body of the live view's edit request (`POST /api/edit`): refused (not
//! JSON of an edit request, or refused by the run's live state) or queued, never a panic. A
//! queued edit applies to the graph of the picture it names; the graph then writes and loads
//! back the same, and a rebuild from the same states keeps the edit (a removed edge stays
//! out, a removed node's state is not a node again).
#![no_main]

use hgb::live::state::{EditRequest, Live};
use hgb::picture::snapshot::Snapshot;
use hgb_core::distance::DistanceKind;
use hgb_core::edits::GraphEdit;
use hgb_core::experiment::EpisodeRecord;
use hgb_core::graph::euclidean;
use hgb_core::graph_file::GraphFile;
use hgb_core::sgm::{Sgm, SgmConfig};
use libfuzzer_sys::fuzz_target;

/// A 4 x 2 grid 0.5 apart: eight nodes, each joined both ways to its neighbours.
fn states() -> Vec<Vec<f32>> {
    (0..8)
        .map(|i| vec![0.5 * (i % 4) as f32, 0.5 * (i / 4) as f32])
        .collect()
}

fn grown(sgm: &mut Sgm) {
    let states = states();
    sgm.rebuild(states.iter().map(Vec::as_slice), &euclidean)
        .expect("a euclidean rebuild");
}

fn picture(graph: GraphFile) -> Snapshot {
    Snapshot {
        episode: 0,
        env: graph.env.clone(),
        success: false,
        steps: 1,
        goal: vec![1.5, 0.5],
        trajectory: vec![vec![0.0, 0.0]],
        plan: vec![],
        removed: vec![],
        ends: None,
        waypoints_reached: 0,
        buffer_len: 0,
        buffer: vec![],
        graph,
    }
}

fn record() -> EpisodeRecord {
    EpisodeRecord {
        episode: 0,
        success: 0,
        ret: -1.0,
        steps: 1,
        graph_nodes: 8,
        graph_edges: 20,
        wall_seconds: 0.0,
        critic_loss: None,
        actor_loss: None,
    }
}

fuzz_target!(|body: &[u8]| {
    let Ok(request) = serde_json::from_slice::<EditRequest>(body) else {
        return;
    };
    let mut sgm = Sgm::new(SgmConfig::default());
    grown(&mut sgm);
    let live = Live::new(10, 2, true);
    let graph = GraphFile::from_graph(sgm.graph(), "empty-close", DistanceKind::True);
    live.episode(&record(), 1, Some(picture(graph))); // the page's picture 1
    if live.queue(&request).is_err() {
        return;
    }
    let edits = live.take_edits();
    assert_eq!(edits.len(), 1, "one request, one edit");
    let edit = &edits[0];
    sgm.edit(edit, &euclidean).expect("a queued edit applies");
    let file = GraphFile::from_graph(sgm.graph(), "empty-close", DistanceKind::True);
    let again = file.to_graph().expect("a graph's own file loads");
    assert_eq!(
        GraphFile::from_graph(&again, "empty-close", DistanceKind::True),
        file
    );
    grown(&mut sgm);
    let node = |s: &[f32]| sgm.graph().nodes().find(|(_, n)| *n == s).map(|(id, _)| id);
    match edit {
        GraphEdit::RemoveEdge { from, to, both } => {
            if let (Some(a), Some(b)) = (node(from), node(to)) {
                assert_eq!(sgm.graph().edge_weight(a, b), None, "{edit:?}");
                if *both {
                    assert_eq!(sgm.graph().edge_weight(b, a), None, "{edit:?}");
                }
            }
        }
        GraphEdit::RemoveNode { state } => assert_eq!(node(state), None, "{edit:?}"),
        GraphEdit::AddEdge { .. } => {}
    }
});
