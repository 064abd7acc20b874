//! The tch backend against the conformance checks every backend must pass: the same
//! operations, gradients and optimiser numbers as the native backend, and the same DDPG
//! losses from the same seed.

mod tch {
    hgb_conformance::conformance_tests!(hgb_tch::TchBackend::cpu());
}
