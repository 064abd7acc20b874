//! Any text as `graph.json`: refused with an error or loaded, never a panic; a loaded graph
//! writes back to a file that loads to the same graph.
#![no_main]

use hgb_core::distance::DistanceKind;
use hgb_core::graph_file::GraphFile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let Ok((_, graph)) = GraphFile::read(text) else {
        return;
    };
    let file = GraphFile::from_graph(&graph, "fuzz", DistanceKind::True);
    let again = file.to_graph().expect("a graph's own file loads");
    assert_eq!(GraphFile::from_graph(&again, "fuzz", DistanceKind::True), file);
    if let (Some((a, _)), Some((b, _))) = (graph.nodes().next(), graph.nodes().last()) {
        let _ = graph.shortest_path(a, b);
    }
});
