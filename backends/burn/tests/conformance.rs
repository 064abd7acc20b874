//! Both burn backends against the conformance checks every backend must pass: the same
//! operations, gradients and optimiser numbers as the native backend, and the same DDPG
//! losses from the same seed.

mod burn_ndarray {
    hgb_conformance::conformance_tests!(hgb_burn::BurnBackend::ndarray());
}

mod burn_flex {
    hgb_conformance::conformance_tests!(hgb_burn::BurnBackend::flex());
}
