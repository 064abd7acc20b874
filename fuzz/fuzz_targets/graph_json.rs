//! Any text as `graph.json`: refused with an error or loaded, never a panic; a loaded graph
//! writes back to a file that loads to the same graph.
#![no_main]

use hgb_core::graph::Graph;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|text: &str| {
    let Ok(graph) = Graph::from_json(text) else {
        return;
    };
    let file = graph.to_file("fuzz", "true");
    let again = Graph::from_file(&file).expect("a graph's own file loads");
    assert_eq!(again.to_file("fuzz", "true"), file);
    if let (Some((a, _)), Some((b, _))) = (graph.nodes().next(), graph.nodes().last()) {
        let _ = graph.shortest_path(a, b);
    }
});
