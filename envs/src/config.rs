//! The configuration of a [`PointEnv`](crate::PointEnv): arena, walls, dynamics, reward,
//! episode length and how starts and goals are drawn.
//!
//! Every number has the SPEC's value as its default, so a TOML file only names what it
//! changes. The nine thesis variants and the collection variant are built in
//! ([`PointEnvConfig::variant`], [`PointEnvConfig::collection`]); a custom map is a TOML file:
//!
//! ```toml
//! name = "two-rooms"
//! max_episode_steps = 50
//!
//! [[walls]]
//! from = [5.0, 0.0]
//! to = [5.0, 8.0]
//!
//! [sampling]
//! mode = "disks"
//! start_center = [1.0, 1.0]
//! goal_center = [9.0, 1.0]
//! radius = 0.5
//! ```

use serde::{Deserialize, Serialize};

use crate::geometry::{Arena, Point, Segment};
use crate::sampling::is_free;

/// The names of the nine thesis variants, `{walls}-{distance}`.
pub const VARIANT_NAMES: &[&str] = &[
    "empty-close",
    "empty-mid",
    "empty-far",
    "oneline-close",
    "oneline-mid",
    "oneline-far",
    "hooks-close",
    "hooks-mid",
    "hooks-far",
];

/// The name of the collection variant (SPEC section 5).
pub const COLLECTION_NAME: &str = "collection";

/// The name a config gets when it does not give one.
pub const CUSTOM_NAME: &str = "custom";

/// The names of the nine thesis variants (see [`PointEnvConfig::variant`]).
pub fn variant_names() -> &'static [&'static str] {
    VARIANT_NAMES
}

/// What a [`PointEnvConfig`] refuses.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A variant name that is none of the built-in ones.
    #[error("unknown PointEnv variant `{name}`; known variants: {known}")]
    UnknownVariant {
        /// The name asked for.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A field whose value is outside what the env can run with.
    #[error("PointEnv config field `{field}` = {value} is out of range: {allowed}")]
    OutOfRange {
        /// The field's path, e.g. `walls[1].to` or `sampling.radius`.
        field: String,
        /// The offending value, as written.
        value: String,
        /// What the field allows.
        allowed: String,
    },
    /// The TOML could not be read into a config (syntax, types, unknown keys).
    #[error("cannot read PointEnv config TOML: {0}")]
    Parse(#[from] toml::de::Error),
    /// The config could not be written as TOML.
    #[error("cannot write PointEnv config as TOML: {0}")]
    Serialize(#[from] toml::ser::Error),
}

/// One interior wall: the closed segment between two points of the arena.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallConfig {
    /// One end, `[x, y]`.
    pub from: [f64; 2],
    /// The other end, `[x, y]`.
    pub to: [f64; 2],
}

impl WallConfig {
    /// The wall from `(x0, y0)` to `(x1, y1)`.
    pub const fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        Self {
            from: [x0, y0],
            to: [x1, y1],
        }
    }

    /// The wall as a segment.
    pub fn segment(&self) -> Segment {
        Segment::new(point(self.from), point(self.to))
    }
}

/// How [`reset`](hgb_core::env::GoalEnv::reset) draws the start and the goal.
///
/// Every point is drawn uniformly from its region and drawn again while it lies outside the
/// arena or within [`WALL_CLEARANCE`](crate::sampling::WALL_CLEARANCE) of a wall (interior or
/// border).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum Sampling {
    /// The thesis variants: start uniform in one disk, goal uniform in another disk of the
    /// same radius, independently.
    Disks {
        /// Centre of the start disk, `[x, y]`.
        #[serde(default = "default_start_center")]
        start_center: [f64; 2],
        /// Centre of the goal disk, `[x, y]`.
        #[serde(default = "default_goal_center")]
        goal_center: [f64; 2],
        /// Radius of both disks.
        #[serde(default = "default_radius")]
        radius: f64,
    },
    /// The collection variant (SPEC section 5): start uniform over the arena, goal uniform
    /// (by area) in the annulus `min_goal_distance < |goal - start| <= max_goal_distance`.
    ///
    /// The SPEC also asks that the goal be "not reachable in one step"; that is read as
    /// `|goal - start| > step_radius`, which the default annulus (1.0, 1.5] with
    /// `step_radius` 1.0 implies, so no further test is made.
    Collection {
        /// Exclusive lower bound of the start-goal distance.
        #[serde(default = "default_min_goal_distance")]
        min_goal_distance: f64,
        /// Inclusive upper bound of the start-goal distance.
        #[serde(default = "default_max_goal_distance")]
        max_goal_distance: f64,
    },
}

impl Default for Sampling {
    /// Disks around the SPEC's start centre and the `far` goal centre, radius 1.5.
    fn default() -> Self {
        Sampling::Disks {
            start_center: default_start_center(),
            goal_center: default_goal_center(),
            radius: default_radius(),
        }
    }
}

/// Everything that defines a PointEnv (SPEC section 1). [`Default`] is an empty 10 x 10 arena
/// with the `far` start and goal disks, named `custom`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PointEnvConfig {
    /// The variant's name, reported by `GoalEnv::name`.
    pub name: String,
    /// Width of the arena `[0, width]` along x.
    pub width: f64,
    /// Height of the arena `[0, height]` along y.
    pub height: f64,
    /// Longest move of one step; longer actions are scaled onto this circle.
    pub step_radius: f64,
    /// How far back towards the old position the agent lands after hitting a wall.
    pub bounce: f64,
    /// A goal within this distance, with no wall in between, is reached (reward 0).
    pub success_radius: f64,
    /// Steps after which an episode is truncated.
    pub max_episode_steps: usize,
    /// Interior walls (the four borders are always walls too).
    pub walls: Vec<WallConfig>,
    /// How starts and goals are drawn.
    pub sampling: Sampling,
}

impl Default for PointEnvConfig {
    fn default() -> Self {
        Self {
            name: CUSTOM_NAME.to_owned(),
            width: 10.0,
            height: 10.0,
            step_radius: 1.0,
            bounce: 0.1,
            success_radius: 0.5,
            max_episode_steps: 100,
            walls: Vec::new(),
            sampling: Sampling::default(),
        }
    }
}

impl PointEnvConfig {
    /// One of the nine thesis variants `{empty,oneline,hooks}-{close,mid,far}` (see
    /// [`variant_names`]): the walls of the thesis's figure 13 and the SPEC's start and goal
    /// disks.
    pub fn variant(name: &str) -> Result<Self, ConfigError> {
        let unknown = || ConfigError::UnknownVariant {
            name: name.to_owned(),
            known: VARIANT_NAMES.join(", "),
        };
        let (walls_name, distance) = name.split_once('-').ok_or_else(unknown)?;
        let walls = match walls_name {
            "empty" => Vec::new(),
            "oneline" => vec![WallConfig::new(0.0, 5.0, 8.0, 5.0)],
            "hooks" => vec![
                WallConfig::new(0.0, 2.0, 7.0, 2.0),
                WallConfig::new(7.0, 2.0, 7.0, 6.0),
                WallConfig::new(3.0, 8.0, 10.0, 8.0),
                WallConfig::new(3.0, 8.0, 3.0, 4.0),
            ],
            _ => return Err(unknown()),
        };
        let (goal_center, radius) = match distance {
            "close" => ([2.5, 2.5], 1.05),
            "mid" => ([5.0, 5.0], 1.5),
            "far" => ([9.5, 9.5], 1.5),
            _ => return Err(unknown()),
        };
        Ok(Self {
            name: name.to_owned(),
            walls,
            sampling: Sampling::Disks {
                start_center: default_start_center(),
                goal_center,
                radius,
            },
            ..Self::default()
        })
    }

    /// The collection variant (SPEC section 5): no interior walls, 5 steps per episode, start
    /// uniform over the arena, goal at a distance in (1.0, 1.5] from it.
    pub fn collection() -> Self {
        Self {
            name: COLLECTION_NAME.to_owned(),
            walls: Vec::new(),
            max_episode_steps: 5,
            sampling: Sampling::Collection {
                min_goal_distance: default_min_goal_distance(),
                max_goal_distance: default_max_goal_distance(),
            },
            ..Self::default()
        }
    }

    /// The collection variant inside this env: its arena, walls and dynamics, with the
    /// collection's 5-step episodes and start-goal annulus (see [`PointEnvConfig::collection`]),
    /// named `collection-NAME`. A random policy collecting here meets the walls the training
    /// env has; in the SPEC's collection variant it crosses where they stand.
    pub fn collection_in(&self) -> Self {
        let collection = Self::collection();
        Self {
            name: format!("{COLLECTION_NAME}-{}", self.name),
            max_episode_steps: collection.max_episode_steps,
            sampling: collection.sampling,
            ..self.clone()
        }
    }

    /// Reads a config from TOML (missing fields take their defaults, unknown keys are
    /// refused) and validates it.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Writes the config as TOML that [`PointEnvConfig::from_toml_str`] reads back.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        Ok(toml::to_string(self)?)
    }

    /// The arena `[0, width] x [0, height]`.
    pub fn arena(&self) -> Arena {
        Arena::new(self.width, self.height)
    }

    /// The interior walls as segments.
    pub fn wall_segments(&self) -> Vec<Segment> {
        self.walls.iter().map(WallConfig::segment).collect()
    }

    /// Every wall the agent can hit: the interior walls, then the four borders.
    pub fn obstacles(&self) -> Vec<Segment> {
        let mut all = self.wall_segments();
        all.extend(self.arena().borders());
        all
    }

    /// Checks that the env can run with this config; the error names the first offending
    /// field, its value and the allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.name.trim().is_empty() {
            return Err(out_of_range(
                "name",
                format!("{:?}", self.name),
                "a name that is not blank",
            ));
        }
        positive("width", self.width)?;
        positive("height", self.height)?;
        positive("step_radius", self.step_radius)?;
        if !(self.bounce.is_finite() && self.bounce > 0.0 && self.bounce < self.step_radius) {
            return Err(out_of_range(
                "bounce",
                self.bounce,
                format!("0 < bounce < step_radius ({})", self.step_radius),
            ));
        }
        positive("success_radius", self.success_radius)?;
        if self.max_episode_steps < 1 {
            return Err(out_of_range(
                "max_episode_steps",
                self.max_episode_steps,
                "max_episode_steps >= 1",
            ));
        }
        let arena = self.arena();
        for (i, wall) in self.walls.iter().enumerate() {
            for (end, xy) in [("from", wall.from), ("to", wall.to)] {
                if !arena.contains(point(xy)) {
                    return Err(out_of_range(
                        format!("walls[{i}].{end}"),
                        show(xy),
                        inside(&arena),
                    ));
                }
            }
            if wall.segment().length() <= 0.0 {
                return Err(out_of_range(
                    format!("walls[{i}]"),
                    format!("{} -> {}", show(wall.from), show(wall.to)),
                    "a wall of nonzero length (from != to)",
                ));
            }
        }
        match &self.sampling {
            Sampling::Disks {
                start_center,
                goal_center,
                radius,
            } => {
                positive("sampling.radius", *radius)?;
                let obstacles = self.obstacles();
                for (field, centre) in [
                    ("sampling.start_center", start_center),
                    ("sampling.goal_center", goal_center),
                ] {
                    if !arena.contains(point(*centre)) {
                        return Err(out_of_range(field, show(*centre), inside(&arena)));
                    }
                    if !disk_has_free_point(point(*centre), *radius, &arena, &obstacles) {
                        return Err(out_of_range(
                            field,
                            format!("{} with radius {radius}", show(*centre)),
                            "a disk with room inside the arena off the walls",
                        ));
                    }
                }
            }
            Sampling::Collection {
                min_goal_distance,
                max_goal_distance,
            } => {
                let (min, max) = (*min_goal_distance, *max_goal_distance);
                let half_diagonal = arena.half_diagonal();
                if !(min.is_finite() && min >= 0.0 && min < half_diagonal) {
                    return Err(out_of_range(
                        "sampling.min_goal_distance",
                        min,
                        format!(
                            "0 <= min_goal_distance < half the arena's diagonal ({half_diagonal})"
                        ),
                    ));
                }
                if !(max.is_finite() && max > min) {
                    return Err(out_of_range(
                        "sampling.max_goal_distance",
                        max,
                        format!("max_goal_distance > min_goal_distance ({min})"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Whether uniform sampling in the disk can succeed: some probe point strictly inside the
/// disk is free (then a neighbourhood of it is too, so a draw lands there with positive
/// probability).
fn disk_has_free_point(centre: Point, radius: f64, arena: &Arena, obstacles: &[Segment]) -> bool {
    const RINGS: u32 = 16;
    const ANGLES: u32 = 32;
    if is_free(centre, arena, obstacles) {
        return true;
    }
    (1..=RINGS).any(|ring| {
        let r = radius * f64::from(ring) / f64::from(RINGS + 1);
        (0..ANGLES).any(|k| {
            let angle = std::f64::consts::TAU * f64::from(k) / f64::from(ANGLES);
            let p = centre + Point::new(angle.cos(), angle.sin()) * r;
            is_free(p, arena, obstacles)
        })
    })
}

fn point(xy: [f64; 2]) -> Point {
    Point::new(xy[0], xy[1])
}

fn show(xy: [f64; 2]) -> String {
    format!("[{}, {}]", xy[0], xy[1])
}

fn inside(arena: &Arena) -> String {
    format!(
        "a point inside the arena [0, {}] x [0, {}]",
        arena.width, arena.height
    )
}

fn out_of_range(
    field: impl Into<String>,
    value: impl ToString,
    allowed: impl Into<String>,
) -> ConfigError {
    ConfigError::OutOfRange {
        field: field.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

fn positive(field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(out_of_range(field, value, format!("finite {field} > 0")))
    }
}

fn default_start_center() -> [f64; 2] {
    [0.5, 0.5]
}

fn default_goal_center() -> [f64; 2] {
    [9.5, 9.5]
}

fn default_radius() -> f64 {
    1.5
}

fn default_min_goal_distance() -> f64 {
    1.0
}

fn default_max_goal_distance() -> f64 {
    1.5
}
