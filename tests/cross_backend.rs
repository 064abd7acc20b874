//! An actor saved to safetensors by each compiled backend loads in every other and gives the
//! same actions within 1e-5 (`hgb_conformance::check_actor_transfer`).

use hgb::backends::{BackendJob, compiled, run_on};
use hgb_core::tensor::Backend;

/// Saves an actor on the backend it runs on, and loads it on each compiled backend.
struct SaveOn;

impl BackendJob for SaveOn {
    type Output = ();
    fn run<F: Backend>(self, from: F) {
        for to in compiled() {
            run_on(to, LoadOn(&from)).expect("a compiled backend");
        }
    }
}

struct LoadOn<'a, F>(&'a F);

impl<F: Backend> BackendJob for LoadOn<'_, F> {
    type Output = ();
    fn run<T: Backend>(self, to: T) {
        hgb_conformance::check_actor_transfer(self.0, &to);
    }
}

#[test]
fn conformance_actor_safetensors_load_in_every_compiled_backend() {
    for from in compiled() {
        run_on(from, SaveOn).expect("a compiled backend");
    }
}
