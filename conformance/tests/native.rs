//! The native backend against the conformance checks every backend must pass.

mod native {
    hgb_conformance::conformance_tests!(hgb_core::native::NativeBackend);

    #[test]
    fn conformance_ddpg_losses_are_finite_and_move() {
        let losses = hgb_conformance::ddpg_run(&hgb_core::native::NativeBackend, 42, 20).losses;
        assert!(
            losses
                .iter()
                .all(|l| l.critic.is_finite() && l.actor.is_finite())
        );
        assert_ne!(losses[0].critic, losses[19].critic);
    }
}
