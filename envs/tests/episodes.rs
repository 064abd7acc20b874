//! Reward (thesis eq. 8), termination and truncation, and the start and goal regions of
//! every variant.

use hgb_core::env::{EnvError, GoalEnv};
use hgb_envs::{
    Point, PointEnv, PointEnvConfig, STEP_REWARD, SUCCESS_REWARD, VARIANT_NAMES, sampling::is_free,
};
use rand::SeedableRng;

fn variant(name: &str) -> PointEnv {
    PointEnv::variant(name).expect("built-in variant")
}

#[test]
fn reward_is_zero_exactly_up_to_the_success_radius() {
    let env = variant("empty-far");
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[2.5, 2.0]), 0.0);
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[2.0, 1.5]), 0.0);
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[2.0, 2.0]), 0.0);
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[2.5 + 1e-6, 2.0]), -1.0);
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[2.0, 1.5 - 1e-6]), -1.0);
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[7.0, 7.0]), -1.0);
    // Not two finite numbers: never a success.
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[f32::NAN, 2.0]), -1.0);
    assert_eq!(env.compute_reward(&[2.0, 2.0], &[2.0]), -1.0);
    assert_eq!((SUCCESS_REWARD, STEP_REWARD), (0.0, -1.0));
}

#[test]
fn reward_is_minus_one_across_a_wall() {
    let oneline = variant("oneline-far");
    // 0.2 apart, on either side of the wall (0, 5)-(8, 5).
    assert_eq!(oneline.compute_reward(&[4.0, 4.9], &[4.0, 5.1]), -1.0);
    assert_eq!(oneline.compute_reward(&[4.0, 5.1], &[4.0, 4.9]), -1.0);
    assert!(oneline.crosses_wall(Point::new(4.0, 4.9), Point::new(4.0, 5.1)));
    // Beside the wall's end, and without the wall, the same pair is a success.
    assert_eq!(oneline.compute_reward(&[8.1, 4.9], &[8.1, 5.1]), 0.0);
    assert!(!oneline.crosses_wall(Point::new(8.1, 4.9), Point::new(8.1, 5.1)));
    let empty = variant("empty-far");
    assert_eq!(empty.compute_reward(&[4.0, 4.9], &[4.0, 5.1]), 0.0);
    // Through the env: bumping into the wall below a goal just above it is no success.
    let mut env = oneline;
    env.reset_to(Point::new(4.0, 4.4), Point::new(4.0, 5.1))
        .expect("free points");
    let step = env.step(&[0.0, 1.0]).expect("valid action");
    assert_eq!(step.obs.observation, vec![4.0, 4.9]);
    assert_eq!(step.reward, -1.0);
    assert!(!step.terminated);
}

#[test]
fn a_step_onto_the_success_radius_terminates() {
    let mut env = variant("empty-far");
    env.reset_to(Point::new(2.0, 2.0), Point::new(3.5, 2.0))
        .expect("free points");
    let step = env.step(&[1.0, 0.0]).expect("valid action");
    assert_eq!(step.obs.observation, vec![3.0, 2.0]);
    assert_eq!(step.obs.desired_goal, vec![3.5, 2.0]);
    assert_eq!(step.reward, 0.0);
    assert!(step.terminated);
    assert!(!step.truncated);
    assert!(!env.is_running());
    assert!(matches!(env.step(&[0.0, 0.0]), Err(EnvError::NotRunning)));

    // Just outside the radius: the episode goes on.
    env.reset_to(Point::new(2.0, 2.0), Point::new(3.5 + 1e-6, 2.0))
        .expect("free points");
    let step = env.step(&[1.0, 0.0]).expect("valid action");
    assert_eq!(step.reward, -1.0);
    assert!(!step.terminated && !step.truncated);
    assert!(env.is_running());
    // The step's reward is the pure reward of what it returned.
    assert_eq!(
        step.reward,
        env.compute_reward(&step.obs.achieved_goal, &step.obs.desired_goal)
    );
}

#[test]
fn episodes_truncate_after_exactly_max_episode_steps() {
    let mut env = variant("hooks-far");
    env.reset_to(Point::new(1.0, 1.0), Point::new(9.0, 9.0))
        .expect("free points");
    for i in 1..=100 {
        let step = env.step(&[0.0, 0.0]).expect("running");
        assert_eq!(step.reward, -1.0);
        assert!(!step.terminated);
        assert_eq!(step.truncated, i == 100, "step {i}");
        assert_eq!(env.steps(), i);
    }
    assert!(matches!(env.step(&[0.0, 0.0]), Err(EnvError::NotRunning)));
    // A reset starts over.
    let mut rng = hgb_core::Rng::seed_from_u64(0);
    env.reset(&mut rng).unwrap();
    assert_eq!(env.steps(), 0);
    assert!(env.step(&[0.0, 0.0]).is_ok());
}

#[test]
fn success_on_the_last_step_is_both_terminated_and_truncated() {
    let mut config = hgb_envs::PointEnvConfig::variant("empty-far").expect("variant");
    config.max_episode_steps = 2;
    let mut env = PointEnv::new(config).expect("valid");
    env.reset_to(Point::new(2.0, 2.0), Point::new(4.0, 2.0))
        .expect("free points");
    let first = env.step(&[0.75, 0.0]).expect("running");
    assert!(!first.terminated && !first.truncated);
    let last = env.step(&[0.75, 0.0]).expect("running");
    assert!(last.terminated && last.truncated);
}

#[test]
fn reset_to_refuses_points_off_the_free_space() {
    let mut env = variant("oneline-mid");
    let good = Point::new(1.0, 1.0);
    for bad in [
        Point::new(4.0, 5.0),
        Point::new(-0.1, 1.0),
        Point::new(0.0, 1.0),
        Point::new(1.0, 10.5),
        Point::new(f64::NAN, 1.0),
    ] {
        let err = env
            .reset_to(bad, good)
            .expect_err("start off the free space");
        assert_eq!(err.what, "start");
        let err = env
            .reset_to(good, bad)
            .expect_err("goal off the free space");
        assert_eq!(err.what, "goal");
        assert!(err.to_string().contains("goal"), "{err}");
    }
}

/// (start centre, goal centre, radius) of each thesis variant, as in the SPEC.
fn disks(name: &str) -> (Point, Point, f64) {
    let start = Point::new(0.5, 0.5);
    match name.split_once('-').map(|(_, d)| d) {
        Some("close") => (start, Point::new(2.5, 2.5), 1.05),
        Some("mid") => (start, Point::new(5.0, 5.0), 1.5),
        Some("far") => (start, Point::new(9.5, 9.5), 1.5),
        _ => panic!("not a thesis variant: {name}"),
    }
}

#[test]
fn the_nine_variants_draw_starts_and_goals_in_their_disks() {
    let mut rng = hgb_core::Rng::seed_from_u64(42);
    for name in VARIANT_NAMES {
        let mut env = variant(name);
        assert_eq!(env.name(), *name);
        let (start_centre, goal_centre, radius) = disks(name);
        let (mut far_start, mut far_goal) = (0.0f64, 0.0f64);
        for _ in 0..2_000 {
            let obs = env.reset(&mut rng).unwrap();
            let (start, goal) = (env.position(), env.goal());
            assert_eq!(obs.observation, start.to_f32_array().to_vec());
            assert_eq!(obs.achieved_goal, obs.observation);
            assert_eq!(obs.desired_goal, goal.to_f32_array().to_vec());
            assert!(
                start.distance(start_centre) <= radius,
                "{name}: start {start:?}"
            );
            assert!(
                goal.distance(goal_centre) <= radius,
                "{name}: goal {goal:?}"
            );
            for p in [start, goal] {
                assert!(env.arena().contains(p), "{name}: {p:?} outside");
                assert!(
                    is_free(p, &env.arena(), env.obstacles()),
                    "{name}: {p:?} on a wall"
                );
            }
            far_start = far_start.max(start.distance(start_centre));
            far_goal = far_goal.max(goal.distance(goal_centre));
        }
        // The draws fill their disks.
        assert!(far_start > 0.9 * radius, "{name}: {far_start}");
        assert!(far_goal > 0.9 * radius, "{name}: {far_goal}");
    }
}

#[test]
fn hooks_close_goals_fall_on_both_sides_of_the_lower_hook() {
    // The goal disk (2.5, 2.5) r 1.05 straddles the wall y = 2: some goals are behind it.
    let mut rng = hgb_core::Rng::seed_from_u64(5);
    let mut env = variant("hooks-close");
    let (mut below, mut above) = (0, 0);
    for _ in 0..1_000 {
        env.reset(&mut rng).unwrap();
        if env.goal().y < 2.0 {
            below += 1;
        } else {
            above += 1;
        }
    }
    assert!(below > 50 && above > 50, "{below} below, {above} above");
}

#[test]
fn the_collection_variant_draws_goals_just_out_of_one_step() {
    let mut rng = hgb_core::Rng::seed_from_u64(17);
    let mut env = PointEnv::collection();
    assert_eq!(env.name(), "collection");
    assert!(env.walls().is_empty());
    let (mut min_d, mut max_d) = (f64::INFINITY, 0.0f64);
    let (mut min_x, mut max_x) = (f64::INFINITY, 0.0f64);
    for _ in 0..5_000 {
        env.reset(&mut rng).unwrap();
        let (start, goal) = (env.position(), env.goal());
        let d = start.distance(goal);
        assert!(d > 1.0 && d <= 1.5 + 1e-12, "distance {d}");
        for p in [start, goal] {
            assert!(is_free(p, &env.arena(), env.obstacles()), "{p:?}");
        }
        min_d = min_d.min(d);
        max_d = max_d.max(d);
        min_x = min_x.min(start.x);
        max_x = max_x.max(start.x);
    }
    assert!(min_d < 1.01 && max_d > 1.49, "{min_d} {max_d}");
    // Starts cover the arena.
    assert!(min_x < 0.05 && max_x > 9.95, "{min_x} {max_x}");

    // Episodes truncate after 5 steps.
    for _ in 0..20 {
        env.reset(&mut rng).unwrap();
        for i in 1..=5 {
            let step = env.step(&[0.0, 0.0]).expect("running");
            assert!(!step.terminated);
            assert_eq!(step.truncated, i == 5);
        }
        assert!(matches!(env.step(&[0.0, 0.0]), Err(EnvError::NotRunning)));
    }
}

#[test]
fn the_collection_variant_inside_hooks_far_keeps_its_walls_and_the_collection_episodes() {
    let hooks = PointEnvConfig::variant("hooks-far").unwrap();
    let config = hooks.collection_in();
    assert_eq!(config.name, "collection-hooks-far");
    assert_eq!(config.walls, hooks.walls);
    assert_eq!(config.sampling, PointEnvConfig::collection().sampling);
    assert_eq!(config.max_episode_steps, 5);
    let mut inside = PointEnv::new(config).unwrap();
    let mut empty = PointEnv::collection();
    // Straight up from just under the lower hook's wall (y = 2, x in [0, 7]): the empty
    // arena lets the point through to y = 2.8; the hooks bounce it back below the wall.
    let (start, goal) = (Point::new(3.5, 1.8), Point::new(3.5, 3.0));
    for (env, crosses) in [(&mut empty, true), (&mut inside, false)] {
        env.reset_to(start, goal).unwrap();
        env.step(&[0.0, 1.0]).unwrap();
        assert_eq!(
            env.position().y > 2.0,
            crosses,
            "{}: {:?}",
            env.name(),
            env.position()
        );
    }
    // Its resets draw the collection's annulus, never a point on a wall.
    let mut rng = hgb_core::Rng::seed_from_u64(5);
    for _ in 0..2_000 {
        inside.reset(&mut rng).unwrap();
        let d = inside.position().distance(inside.goal());
        assert!(d > 1.0 && d <= 1.5 + 1e-12, "distance {d}");
        assert!(is_free(inside.goal(), &inside.arena(), inside.obstacles()));
    }
}

#[test]
fn resets_are_reproducible_from_the_seed() {
    let mut a = variant("hooks-mid");
    let mut b = variant("hooks-mid");
    let mut ra = hgb_core::rng_for(3, 1);
    let mut rb = hgb_core::rng_for(3, 1);
    for _ in 0..100 {
        assert_eq!(a.reset(&mut ra).unwrap(), b.reset(&mut rb).unwrap());
    }
}

#[test]
fn true_distance_is_euclidean_through_walls() {
    let env = variant("oneline-far");
    assert_eq!(env.true_distance(&[1.0, 1.0], &[4.0, 5.0]), 5.0);
    assert_eq!(env.true_distance(&[4.0, 4.0], &[4.0, 6.0]), 2.0);
    assert!(env.true_distance(&[1.0], &[1.0, 2.0]).is_nan());
}
