//! The native backend against the conformance checks every backend must pass.

use hgb_core::conformance;
use hgb_core::native::NativeBackend;

#[test]
fn conformance_ops_native() {
    conformance::check_ops(&NativeBackend);
}

#[test]
fn conformance_gradients_native() {
    conformance::check_gradients(&NativeBackend);
}

#[test]
fn conformance_optimiser_native() {
    conformance::check_optimiser(&NativeBackend);
}
