//! The SPEC's dynamics, wall by wall: perpendicular and oblique hits, starts too close to
//! bounce, near misses at free wall ends, long random walks, norm clipping.

use hgb_core::env::{EnvError, GoalEnv};
use hgb_envs::{Point, PointEnv, Segment, VARIANT_NAMES, sampling::is_free};
use rand::SeedableRng;

const EXACT: f64 = 1e-12;

fn env(name: &str) -> PointEnv {
    match name {
        "collection" => PointEnv::collection(),
        _ => PointEnv::variant(name).expect("built-in variant"),
    }
}

fn all_names() -> Vec<&'static str> {
    let mut names = VARIANT_NAMES.to_vec();
    names.push("collection");
    names
}

fn unit(p: Point) -> Point {
    p * (1.0 / p.norm())
}

fn rotate(p: Point, degrees: f64) -> Point {
    let (s, c) = degrees.to_radians().sin_cos();
    Point::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

fn assert_close(actual: Point, expected: Point, what: &str) {
    assert!(
        (actual.x - expected.x).abs() <= EXACT && (actual.y - expected.y).abs() <= EXACT,
        "{what}: got ({}, {}), expected ({}, {})",
        actual.x,
        actual.y,
        expected.x,
        expected.y
    );
}

/// Whether the move from `start` to `contact` (on obstacle `index`) starts at a free point
/// and meets no other obstacle on the way.
fn clean_approach(env: &PointEnv, index: usize, start: Point, contact: Point) -> bool {
    let path = Segment::new(start, contact);
    is_free(start, &env.arena(), env.obstacles())
        && env
            .obstacles()
            .iter()
            .enumerate()
            .all(|(j, wall)| j == index || !path.intersects(wall))
}

/// A goal that the tested step cannot reach, so the episode keeps running.
fn far_goal(env: &PointEnv, start: Point) -> Point {
    [
        Point::new(9.5, 0.5),
        Point::new(0.5, 9.5),
        Point::new(9.5, 9.5),
        Point::new(0.5, 0.5),
        Point::new(5.5, 5.5),
    ]
    .into_iter()
    .find(|g| g.distance(start) > 2.0 && is_free(*g, &env.arena(), env.obstacles()))
    .expect("some far free goal")
}

/// Runs one step from `start` with `action` through the env's API and returns the new
/// position (full precision), checking the observation matches it.
fn step_from(env: &mut PointEnv, start: Point, action: Point) -> Point {
    let goal = far_goal(env, start);
    env.reset_to(start, goal).expect("free start and goal");
    let step = env
        .step(&[action.x as f32, action.y as f32])
        .expect("valid action");
    let position = env.position();
    assert_eq!(step.obs.observation, position.to_f32_array().to_vec());
    assert_eq!(step.obs.achieved_goal, step.obs.observation);
    position
}

const WALL_PARAMS: [f64; 7] = [0.5, 0.25, 0.75, 0.4, 0.6, 0.1, 0.9];

#[test]
fn perpendicular_hits_stop_exactly_bounce_short_of_every_wall() {
    let mut cases = 0;
    for name in all_names() {
        let mut env = env(name);
        let interior = env.walls().len();
        for (index, wall) in env.obstacles().to_vec().into_iter().enumerate() {
            let u = unit(wall.direction());
            let normal = Point::new(-u.y, u.x);
            let mut sides_hit = 0;
            for side in [1.0, -1.0] {
                let Some((start, contact)) = WALL_PARAMS.iter().find_map(|&t| {
                    let contact = wall.at(t);
                    let start = contact + normal * (0.5 * side);
                    clean_approach(&env, index, start, contact).then_some((start, contact))
                }) else {
                    continue;
                };
                // The action (length 1 = step_radius) would carry the agent 0.5 past the wall.
                let action = normal * -side;
                let expected = contact + normal * (0.1 * side);
                let what = format!("{name} wall {index} {wall:?} side {side}");
                assert_close(env.transition(start, action), expected, &what);
                assert_close(step_from(&mut env, start, action), expected, &what);
                sides_hit += 1;
                cases += 1;
            }
            // Interior walls are hit from both sides, borders from the inside.
            let want = if index < interior { 2 } else { 1 };
            assert_eq!(sides_hit, want, "{name} wall {index} {wall:?}");
        }
    }
    // 10 variants x 4 borders + 9 x 2 sides of interior walls (oneline 1, hooks 4).
    assert_eq!(cases, 10 * 4 + 2 * 3 * (1 + 4));
}

#[test]
fn oblique_hits_bounce_back_along_the_movement_direction() {
    let mut cases = 0;
    for name in all_names() {
        let mut env = env(name);
        for (index, wall) in env.obstacles().to_vec().into_iter().enumerate() {
            let u = unit(wall.direction());
            let normal = Point::new(-u.y, u.x);
            let mut found = 0;
            for side in [1.0, -1.0] {
                for degrees in [30.0, -30.0, 60.0] {
                    // The action as the env receives it (f32), and its exact direction.
                    let action = rotate(normal * -side, degrees).to_f32_array();
                    let action = Point::new(f64::from(action[0]), f64::from(action[1]));
                    let dir = unit(action);
                    let Some((start, contact)) = WALL_PARAMS.iter().find_map(|&t| {
                        let contact = wall.at(t);
                        let start = contact - dir * 0.5;
                        clean_approach(&env, index, start, contact).then_some((start, contact))
                    }) else {
                        continue;
                    };
                    let new = env.transition(start, action);
                    let what = format!("{name} wall {index} side {side} angle {degrees}");
                    // Back along the way it came: 0.1 short of the contact on the path.
                    assert_close(new, contact - dir * 0.1, &what);
                    let moved = new - start;
                    assert!(moved.cross(dir).abs() < EXACT, "{what}: off the path");
                    assert!(moved.dot(dir) > 0.0, "{what}: moved backwards");
                    assert!((moved.norm() - 0.4).abs() < EXACT, "{what}: {moved:?}");
                    assert_close(step_from(&mut env, start, action), new, &what);
                    found += 1;
                    cases += 1;
                }
            }
            assert!(
                found >= 3,
                "{name} wall {index}: only {found} oblique cases"
            );
        }
    }
    assert!(cases >= 3 * (10 * 4 + 3 * 5), "{cases}");
}

#[test]
fn a_start_closer_than_bounce_stays_put() {
    let mut cases = 0;
    for name in all_names() {
        let mut env = env(name);
        for (index, wall) in env.obstacles().to_vec().into_iter().enumerate() {
            let u = unit(wall.direction());
            let normal = Point::new(-u.y, u.x);
            for side in [1.0, -1.0] {
                let Some(start) = WALL_PARAMS.iter().find_map(|&t| {
                    let contact = wall.at(t);
                    let start = contact + normal * (0.05 * side);
                    clean_approach(&env, index, start, contact).then_some(start)
                }) else {
                    continue;
                };
                let action = normal * -side;
                let what = format!("{name} wall {index} side {side}");
                assert_eq!(env.transition(start, action), start, "{what}");
                // Also an oblique push and a long (clipped) one.
                assert_eq!(env.transition(start, rotate(action, 40.0)), start, "{what}");
                assert_eq!(env.transition(start, action * 7.0), start, "{what}");
                assert_eq!(step_from(&mut env, start, action), start, "{what}");
                cases += 1;
            }
        }
    }
    assert_eq!(cases, 10 * 4 + 2 * 3 * (1 + 4));
}

#[test]
fn a_step_just_beside_a_free_wall_end_is_not_stopped() {
    // Free ends: oneline (8, 5); hooks (7, 6) and (3, 4). Every other end touches a border or
    // another wall.
    let mut cases = 0;
    for name in all_names() {
        let mut env = env(name);
        for (index, wall) in env.obstacles().to_vec().into_iter().enumerate() {
            let u = unit(wall.direction());
            let normal = Point::new(-u.y, u.x);
            for (end, outward) in [(wall.from, u * -1.0), (wall.to, u)] {
                let isolated = env
                    .obstacles()
                    .iter()
                    .enumerate()
                    .all(|(j, other)| j == index || other.distance_to_point(end) > 0.5);
                if !isolated {
                    continue;
                }
                for side in [1.0, -1.0] {
                    let start = end + outward * 1e-6 + normal * (0.5 * side);
                    let action = normal * -side;
                    let target = start + action;
                    let what = format!("{name} wall {index} end {end:?} side {side}");
                    assert!(
                        !Segment::new(start, target).intersects(&wall),
                        "{what}: the path should miss the wall"
                    );
                    assert_close(env.transition(start, action), target, &what);
                    assert_close(step_from(&mut env, start, action), target, &what);
                    // The same step 1e-6 on the other side of the end is stopped.
                    let inside = end - outward * 1e-6 + normal * (0.5 * side);
                    let stopped = env.transition(inside, action);
                    assert!(
                        (stopped - inside).norm() < 0.5,
                        "{what}: a step onto the wall's end should be stopped"
                    );
                    cases += 1;
                }
            }
        }
    }
    // oneline x 3 distances x 1 end x 2 sides + hooks x 3 x 2 ends x 2 sides.
    assert_eq!(cases, 3 * 2 + 3 * 2 * 2);
}

#[test]
fn random_walks_never_cross_a_wall_nor_leave_the_arena() {
    let mut rng = hgb_core::Rng::seed_from_u64(2024);
    let names = [
        "empty-far",
        "oneline-mid",
        "oneline-far",
        "hooks-close",
        "hooks-far",
        "collection",
    ];
    let mut steps = 0;
    let mut bounced = 0;
    for (k, name) in names.iter().enumerate() {
        let mut env = env(name);
        env.reset(&mut rng).unwrap();
        // 10,000 steps in all; every third walk uses actions up to 3x too long (clipped).
        let per_env = if k == 0 { 10_000 - 5 * 1_667 } else { 1_667 };
        for i in 0..per_env {
            let mut action = env.random_action(&mut rng);
            if i % 3 == 0 {
                action.iter_mut().for_each(|a| *a *= 3.0);
            }
            let old = env.position();
            let step = env.step(&action).expect("valid action");
            let new = env.position();
            let path = Segment::new(old, new);
            for wall in env.obstacles() {
                assert!(
                    !path.intersects(wall),
                    "{name} step {i}: {old:?} -> {new:?} crosses {wall:?}"
                );
                assert!(wall.distance_to_point(new) > 0.0, "{name}: on a wall");
            }
            assert!(
                env.arena().contains(new),
                "{name}: left the arena at {new:?}"
            );
            assert!(old.distance(new) <= 1.0 + EXACT, "{name}: moved too far");
            let free = Point::from_f32_slice(&action).expect("two numbers");
            let free = if free.norm() > 1.0 { unit(free) } else { free };
            if (old + free).distance(new) > 1e-9 {
                bounced += 1;
            }
            steps += 1;
            if step.terminated || step.truncated {
                env.reset(&mut rng).unwrap();
            }
        }
    }
    assert_eq!(steps, 10_000);
    assert!(
        bounced > 300,
        "only {bounced} wall hits: the test hardly tests walls"
    );
}

#[test]
fn long_actions_are_scaled_onto_the_step_circle() {
    let mut env = env("empty-far");
    let start = Point::new(2.0, 2.0);
    let new = step_from(&mut env, start, Point::new(3.0, 4.0));
    assert_close(new, Point::new(2.6, 2.8), "clipped (3, 4)");
    // A short action is applied as given (as its f32 value).
    let new = step_from(&mut env, start, Point::new(0.3, -0.4));
    let expected = start + Point::new(f64::from(0.3f32), f64::from(-0.4f32));
    assert_close(new, expected, "unclipped (0.3, -0.4)");
    // Exactly on the circle: unchanged.
    let new = step_from(&mut env, start, Point::new(0.0, 1.0));
    assert_close(new, Point::new(2.0, 3.0), "(0, 1)");
    // Direct check of the pure transition.
    assert_close(
        env.transition(start, Point::new(-30.0, 40.0)),
        Point::new(1.4, 2.8),
        "clipped (-30, 40)",
    );
}

#[test]
fn moving_along_a_wall_line_into_its_end_stops_before_it() {
    let env = env("oneline-far");
    // Collinear with the wall (0, 5)-(8, 5), heading left into its end.
    let new = env.transition(Point::new(8.5, 5.0), Point::new(-1.0, 0.0));
    assert_close(new, Point::new(8.1, 5.0), "collinear hit");
    // Parallel, just above: no contact.
    let new = env.transition(Point::new(8.5, 5.001), Point::new(-1.0, 0.0));
    assert_close(new, Point::new(7.5, 5.001), "parallel miss");
}

#[test]
fn bounce_is_measured_along_the_path_at_a_corner() {
    // Hooks corner (7, 2): the walls (0, 2)-(7, 2) and (7, 2)-(7, 6) meet there. Aim from
    // the lower right at the corner: contact at the corner itself, 0.1 back along the path.
    let env = env("hooks-far");
    let dir = unit(Point::new(-1.0, 1.0));
    let start = Point::new(7.0, 2.0) - dir * 0.5;
    let new = env.transition(start, dir);
    assert_close(new, Point::new(7.0, 2.0) - dir * 0.1, "corner hit");
}

#[test]
fn invalid_actions_and_steps_outside_an_episode_are_refused() {
    let mut env = env("empty-far");
    assert!(matches!(env.step(&[0.1, 0.1]), Err(EnvError::NotRunning)));
    let mut rng = hgb_core::Rng::seed_from_u64(1);
    env.reset(&mut rng).unwrap();
    let at = env.position();
    for bad in [
        vec![f32::NAN, 0.0],
        vec![0.0, f32::INFINITY],
        vec![f32::NEG_INFINITY, 0.0],
        vec![0.5],
        vec![],
        vec![0.1, 0.1, 0.1],
    ] {
        match env.step(&bad) {
            Err(EnvError::InvalidAction { action, .. }) => {
                assert_eq!(action.len(), bad.len());
            }
            other => panic!("{bad:?} gave {other:?}"),
        }
    }
    // Refused actions neither move the agent nor count as steps.
    assert_eq!(env.position(), at);
    assert_eq!(env.steps(), 0);
    assert!(env.is_running());
}

#[test]
fn spec_and_random_actions() {
    let env = env("hooks-mid");
    let spec = env.spec();
    assert_eq!(
        (
            spec.obs_dim,
            spec.goal_dim,
            spec.action_dim,
            spec.action_bound
        ),
        (2, 2, 2, 1.0)
    );
    let mut rng = hgb_core::Rng::seed_from_u64(3);
    let n = 20_000;
    let mut inner = 0;
    let mut mean = Point::default();
    for _ in 0..n {
        let a = env.random_action(&mut rng);
        let p = Point::from_f32_slice(&a).expect("two numbers");
        assert!(p.norm() <= 1.0 + 1e-6, "{p:?}");
        if p.norm() < 0.5f64.sqrt() {
            inner += 1;
        }
        mean = mean + p * (1.0 / f64::from(n));
    }
    // Uniform in the disk: half the draws within radius 1/sqrt(2), mean at the centre.
    let frac = f64::from(inner) / f64::from(n);
    assert!((frac - 0.5).abs() < 0.02, "{frac}");
    assert!(mean.norm() < 0.02, "{mean:?}");
    // Seeded: the same seed gives the same actions.
    let mut a = hgb_core::Rng::seed_from_u64(9);
    let mut b = hgb_core::Rng::seed_from_u64(9);
    assert_eq!(env.random_action(&mut a), env.random_action(&mut b));
}

#[test]
fn touching_a_wall_counts_as_hitting_it() {
    let oneline = env("oneline-far");
    // A step that ends exactly on the wall (0, 5)-(8, 5).
    let new = oneline.transition(Point::new(4.0, 4.5), Point::new(0.0, 0.5));
    assert_close(new, Point::new(4.0, 4.9), "ends on the wall");
    // A step that ends exactly on the wall's free end.
    let new = oneline.transition(Point::new(8.0, 4.5), Point::new(0.0, 0.5));
    assert_close(new, Point::new(8.0, 4.9), "ends on the wall's end");

    // A step through the hooks corner (7, 2), exactly through the shared end of two walls.
    let hooks = env("hooks-far");
    let start = Point::new(7.25, 1.75);
    let action = Point::new(-0.5, 0.5);
    let back = unit(start - Point::new(7.0, 2.0));
    let new = hooks.transition(start, action);
    assert_close(new, Point::new(7.0, 2.0) + back * 0.1, "through the corner");
    // And one that ends exactly there.
    let new = hooks.transition(Point::new(7.5, 1.5), action);
    assert_close(new, Point::new(7.0, 2.0) + back * 0.1, "onto the corner");
}
