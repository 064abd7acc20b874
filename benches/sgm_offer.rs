//! Offering a state to a Sparse Graphical Memory of 1,000 nodes (the TWC insertion), hgb's
//! own cost with a distance that costs next to nothing (euclidean, in Rust):
//! `cargo bench --bench sgm_offer`. The memory is a 32 x 32 grid 0.5 apart with the SPEC's
//! thresholds (tau 0.4, max_distance 1.0), as `bench-suite/python/memory_speed.py` builds
//! it; candidates are uniform in the grid's bounds (every one redundant with a grid node), or
//! half a step off the grid's corner (a new node: its edges and the table's growth counted
//! too, and its removal after, so that the memory stays at 1,024 nodes).

use criterion::Criterion;
use hgb_core::sgm::{Considered, Sgm, SgmConfig};
use rand::RngExt;

const SIDE: usize = 32;

fn euclid(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

fn grid() -> Sgm {
    let mut sgm = Sgm::new(SgmConfig::default());
    for i in 0..SIDE * SIDE {
        let s = [0.5 * (i % SIDE) as f32, 0.5 * (i / SIDE) as f32];
        assert!(matches!(
            sgm.consider(&s, &euclid),
            Ok(Considered::Added(_))
        ));
    }
    sgm
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let mut sgm = grid();
    let high = 0.5 * (SIDE - 1) as f32;
    let mut rng = hgb_core::rng_for(0, 0);
    c.bench_function("sgm_offer/redundant/1024", |b| {
        b.iter(|| {
            let s = [rng.random_range(0.0..high), rng.random_range(0.0..high)];
            assert!(matches!(
                sgm.consider(&s, &euclid),
                Ok(Considered::Redundant(_))
            ));
        })
    });
    c.bench_function("sgm_offer/added/1024", |b| {
        b.iter(|| {
            let s = [high + 0.5, high + 0.5];
            let Ok(Considered::Added(n)) = sgm.consider(&s, &euclid) else {
                panic!("{s:?} is half a step off the grid: a new node");
            };
            assert!(sgm.remove_node(n));
        })
    });
    c.final_summary();
}
