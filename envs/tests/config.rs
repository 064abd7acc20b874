//! Configs: built-in variants, TOML round trips, and refusals that name what is wrong.

use hgb_core::env::GoalEnv;
use hgb_envs::{
    ConfigError, PointEnv, PointEnvConfig, Sampling, VARIANT_NAMES, WallConfig, variant_names,
};

#[test]
fn the_nine_variants_have_the_thesis_walls_and_disks() {
    assert_eq!(variant_names(), VARIANT_NAMES);
    assert_eq!(variant_names().len(), 9);
    for name in variant_names() {
        let config = PointEnvConfig::variant(name).expect("known variant");
        assert_eq!(config.name, *name);
        config.validate().expect("valid");
        assert_eq!((config.width, config.height), (10.0, 10.0));
        assert_eq!(config.step_radius, 1.0);
        assert_eq!(config.bounce, 0.1);
        assert_eq!(config.success_radius, 0.5);
        assert_eq!(config.max_episode_steps, 100);
        let Sampling::Disks {
            start_center,
            goal_center,
            radius,
        } = config.sampling
        else {
            panic!("{name}: disks expected");
        };
        assert_eq!(start_center, [0.5, 0.5]);
        let expected = match name.split_once('-').map(|(_, d)| d) {
            Some("close") => ([2.5, 2.5], 1.05),
            Some("mid") => ([5.0, 5.0], 1.5),
            Some("far") => ([9.5, 9.5], 1.5),
            other => panic!("{other:?}"),
        };
        assert_eq!((goal_center, radius), expected, "{name}");
        let walls = match name.split_once('-').map(|(w, _)| w) {
            Some("empty") => vec![],
            Some("oneline") => vec![WallConfig::new(0.0, 5.0, 8.0, 5.0)],
            Some("hooks") => vec![
                WallConfig::new(0.0, 2.0, 7.0, 2.0),
                WallConfig::new(7.0, 2.0, 7.0, 6.0),
                WallConfig::new(3.0, 8.0, 10.0, 8.0),
                WallConfig::new(3.0, 8.0, 3.0, 4.0),
            ],
            other => panic!("{other:?}"),
        };
        assert_eq!(config.walls, walls, "{name}");
        let env = PointEnv::new(config).expect("valid");
        assert_eq!(env.name(), *name);
        assert_eq!(env.walls().len(), walls.len());
        assert_eq!(env.obstacles().len(), walls.len() + 4);
    }
}

#[test]
fn the_collection_variant() {
    let config = PointEnvConfig::collection();
    assert_eq!(config.name, "collection");
    assert!(config.walls.is_empty());
    assert_eq!(config.max_episode_steps, 5);
    assert_eq!(
        config.sampling,
        Sampling::Collection {
            min_goal_distance: 1.0,
            max_goal_distance: 1.5
        }
    );
    config.validate().expect("valid");
}

#[test]
fn unknown_variants_are_refused_with_the_known_names() {
    for bad in [
        "hooks-near",
        "maze-far",
        "hooks",
        "",
        "Hooks-Far",
        "collection",
    ] {
        let err = PointEnvConfig::variant(bad).expect_err("unknown");
        assert!(matches!(err, ConfigError::UnknownVariant { .. }), "{err:?}");
        let message = err.to_string();
        assert!(message.contains(&format!("`{bad}`")), "{message}");
        for name in VARIANT_NAMES {
            assert!(message.contains(name), "{message} lacks {name}");
        }
        assert!(PointEnv::variant(bad).is_err());
    }
}

fn custom() -> PointEnvConfig {
    PointEnvConfig {
        name: "two-rooms".to_owned(),
        width: 12.0,
        height: 8.0,
        step_radius: 0.75,
        bounce: 0.05,
        success_radius: 0.3,
        max_episode_steps: 42,
        walls: vec![
            WallConfig::new(6.0, 0.0, 6.0, 6.5),
            WallConfig::new(1.25, 4.0, 3.0, 7.125),
        ],
        sampling: Sampling::Disks {
            start_center: [1.0, 1.0],
            goal_center: [11.0, 1.0],
            radius: 0.8,
        },
    }
}

#[test]
fn custom_maps_round_trip_through_toml() {
    for config in [
        custom(),
        PointEnvConfig::collection(),
        PointEnvConfig::default(),
        PointEnvConfig::variant("hooks-close").expect("variant"),
    ] {
        let text = config.to_toml_string().expect("serialisable");
        let back = PointEnvConfig::from_toml_str(&text).expect("readable");
        assert_eq!(back, config, "{text}");
    }
}

#[test]
fn a_hand_written_map_takes_defaults_for_what_it_omits() {
    let text = r#"
        name = "two-rooms"
        max_episode_steps = 50

        [[walls]]
        from = [5.0, 0.0]
        to = [5.0, 8.0]

        [sampling]
        mode = "disks"
        goal_center = [9.0, 1.0]
        radius = 0.5
    "#;
    let config = PointEnvConfig::from_toml_str(text).expect("valid map");
    assert_eq!(
        config,
        PointEnvConfig {
            name: "two-rooms".to_owned(),
            max_episode_steps: 50,
            walls: vec![WallConfig::new(5.0, 0.0, 5.0, 8.0)],
            sampling: Sampling::Disks {
                start_center: [0.5, 0.5],
                goal_center: [9.0, 1.0],
                radius: 0.5,
            },
            ..PointEnvConfig::default()
        }
    );
    let env = PointEnv::new(config).expect("valid");
    assert_eq!(env.name(), "two-rooms");

    // An empty file is the default config, named "custom".
    let config = PointEnvConfig::from_toml_str("").expect("defaults");
    assert_eq!(config, PointEnvConfig::default());
    assert_eq!(config.name, "custom");

    // Collection sampling from TOML.
    let config = PointEnvConfig::from_toml_str(
        "max_episode_steps = 5\n[sampling]\nmode = \"collection\"\nmax_goal_distance = 2.0\n",
    )
    .expect("valid");
    assert_eq!(
        config.sampling,
        Sampling::Collection {
            min_goal_distance: 1.0,
            max_goal_distance: 2.0
        }
    );
}

#[test]
fn unknown_keys_are_refused_by_name() {
    for (text, key) in [
        ("stepradius = 1.0\n", "stepradius"),
        (
            "[[walls]]\nfrom = [1.0, 1.0]\nto = [2.0, 2.0]\nthickness = 0.1\n",
            "thickness",
        ),
        (
            "[sampling]\nmode = \"disks\"\ncentre = [1.0, 1.0]\n",
            "centre",
        ),
        (
            "[sampling]\nmode = \"collection\"\nradius = 1.0\n",
            "radius",
        ),
    ] {
        let err = PointEnvConfig::from_toml_str(text).expect_err("unknown key");
        assert!(matches!(err, ConfigError::Parse(_)), "{err:?}");
        assert!(err.to_string().contains(key), "{key}: {err}");
    }
    // An unknown sampling mode and a wrong type are refused too.
    let err = PointEnvConfig::from_toml_str("[sampling]\nmode = \"grid\"\n").expect_err("mode");
    assert!(err.to_string().contains("grid"), "{err}");
    let err = PointEnvConfig::from_toml_str("width = \"ten\"\n").expect_err("type");
    assert!(err.to_string().contains("width"), "{err}");
}

/// Applies `edit` to a valid config and checks that validation (both directly and through
/// TOML and `PointEnv::new`) names `field` and shows `value`.
fn refused(edit: impl Fn(&mut PointEnvConfig), field: &str, value: &str) {
    for base in [custom(), PointEnvConfig::collection()] {
        let mut config = base;
        edit(&mut config);
        let err = config.validate().expect_err(field);
        let ConfigError::OutOfRange {
            field: named,
            value: shown,
            ..
        } = &err
        else {
            panic!("{field}: {err:?}");
        };
        let message = err.to_string();
        assert_eq!(named, field, "{message}");
        assert!(shown.contains(value), "{field}: {message}");
        assert!(
            message.contains(field) && message.contains(value),
            "{message}"
        );
        assert!(PointEnv::new(config.clone()).is_err());
        // The same config written as TOML and read back is refused for the same field.
        if let Ok(text) = config.to_toml_string() {
            let err = PointEnvConfig::from_toml_str(&text).expect_err(field);
            assert!(err.to_string().contains(field), "{err}");
        }
    }
}

fn set_disks(config: &mut PointEnvConfig, start: [f64; 2], goal: [f64; 2], radius: f64) {
    config.sampling = Sampling::Disks {
        start_center: start,
        goal_center: goal,
        radius,
    };
}

#[test]
fn out_of_range_fields_are_refused_by_name() {
    refused(|c| c.name = " ".to_owned(), "name", "\" \"");
    refused(|c| c.width = 0.0, "width", "0");
    refused(|c| c.width = f64::NAN, "width", "NaN");
    refused(|c| c.height = -1.0, "height", "-1");
    refused(|c| c.height = f64::INFINITY, "height", "inf");
    refused(|c| c.step_radius = 0.0, "step_radius", "0");
    refused(|c| c.step_radius = -0.5, "step_radius", "-0.5");
    refused(|c| c.bounce = 0.0, "bounce", "0");
    refused(
        |c| {
            c.step_radius = 1.0;
            c.bounce = 1.0;
        },
        "bounce",
        "1",
    );
    refused(|c| c.bounce = 2.0, "bounce", "2");
    refused(|c| c.success_radius = 0.0, "success_radius", "0");
    refused(|c| c.max_episode_steps = 0, "max_episode_steps", "0");
    refused(
        |c| c.walls = vec![WallConfig::new(-1.0, 1.0, 2.0, 2.0)],
        "walls[0].from",
        "[-1, 1]",
    );
    refused(
        |c| {
            c.walls = vec![
                WallConfig::new(1.0, 1.0, 2.0, 2.0),
                WallConfig::new(1.0, 1.0, 2.0, 20.0),
            ]
        },
        "walls[1].to",
        "[2, 20]",
    );
    refused(
        |c| c.walls = vec![WallConfig::new(3.0, 3.0, 3.0, 3.0)],
        "walls[0]",
        "[3, 3] -> [3, 3]",
    );
}

#[test]
fn sampling_fields_are_refused_by_name() {
    let disks_only = |edit: &dyn Fn(&mut PointEnvConfig), field: &str, value: &str| {
        let mut config = custom();
        edit(&mut config);
        let err = config.validate().expect_err(field);
        let message = err.to_string();
        assert!(
            matches!(&err, ConfigError::OutOfRange { field: f, .. } if f == field),
            "{message}"
        );
        assert!(message.contains(value), "{message}");
        let text = config.to_toml_string().expect("finite values");
        let err = PointEnvConfig::from_toml_str(&text).expect_err(field);
        assert!(err.to_string().contains(field), "{err}");
    };
    disks_only(
        &|c| set_disks(c, [1.0, 1.0], [11.0, 1.0], 0.0),
        "sampling.radius",
        "0",
    );
    disks_only(
        &|c| set_disks(c, [1.0, 1.0], [11.0, 1.0], -2.0),
        "sampling.radius",
        "-2",
    );
    disks_only(
        &|c| set_disks(c, [13.0, 1.0], [11.0, 1.0], 0.5),
        "sampling.start_center",
        "[13, 1]",
    );
    disks_only(
        &|c| set_disks(c, [1.0, 1.0], [11.0, -0.5], 0.5),
        "sampling.goal_center",
        "[11, -0.5]",
    );
    // A tiny disk centred on a wall has no free point to draw.
    disks_only(
        &|c| set_disks(c, [6.0, 3.0], [11.0, 1.0], 1e-10),
        "sampling.start_center",
        "[6, 3]",
    );
    // The second wall of the custom map out of the arena.
    disks_only(
        &|c| c.walls.push(WallConfig::new(1.0, 1.0, 2.0, 20.0)),
        "walls[2].to",
        "[2, 20]",
    );

    let collection = |min: f64, max: f64, field: &str, value: &str| {
        let mut config = PointEnvConfig::collection();
        config.sampling = Sampling::Collection {
            min_goal_distance: min,
            max_goal_distance: max,
        };
        let err = config.validate().expect_err(field);
        let message = err.to_string();
        assert!(
            matches!(&err, ConfigError::OutOfRange { field: f, .. } if f == field),
            "{message}"
        );
        assert!(message.contains(value), "{message}");
        let text = config.to_toml_string().expect("finite values");
        let err = PointEnvConfig::from_toml_str(&text).expect_err(field);
        assert!(err.to_string().contains(field), "{err}");
    };
    collection(-1.0, 1.5, "sampling.min_goal_distance", "-1");
    collection(8.0, 9.0, "sampling.min_goal_distance", "8");
    collection(1.5, 1.5, "sampling.max_goal_distance", "1.5");
    collection(1.0, 0.5, "sampling.max_goal_distance", "0.5");
}
