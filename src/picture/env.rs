//! The env as both pictures of a run draw it (`hgb render`'s panels, `hgb view`'s page): the
//! arena, its interior walls, the start and goal disks of the variants that draw from disks,
//! and the colours of start and goal, all read here once from the env's config: a PointEnv's,
//! a Gymnasium maze's (its `maze_map` as walls, in the env's own coordinates), or, for a
//! Gymnasium env without walls, the goal space the run's states span.
//!
//! The pictures draw a graph node by its goal, the first two numbers of its state; which
//! edges cross a wall is read from the picture's walls ([`EnvPicture::crossings`]).

use hgb_core::graph::Graph;
use hgb_envs::{Point, PointEnv, Sampling, Segment};
use serde::Serialize;

use crate::run::config::MazeMap;

/// A disk of the env, in its coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Disk {
    pub center: [f64; 2],
    pub radius: f64,
}

/// What is drawn of the env itself, beneath an episode and a graph.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EnvPicture {
    /// The variant's name.
    pub name: String,
    /// The arena is `[x0, x0 + width] x [y0, y0 + height]` (PointEnv's: `x0 = y0 = 0`).
    pub x0: f64,
    pub y0: f64,
    pub width: f64,
    pub height: f64,
    /// The interior walls, `[x0, y0, x1, y1]`.
    pub walls: Vec<[f64; 4]>,
    /// The disk starts are drawn from (for variants that draw from disks).
    pub start: Option<Disk>,
    /// The disk goals are drawn from (for variants that draw from disks).
    pub goal: Option<Disk>,
}

impl EnvPicture {
    /// The picture of `env`.
    pub fn of(env: &PointEnv) -> Self {
        let c = env.config();
        let (start, goal) = match c.sampling {
            Sampling::Disks {
                start_center,
                goal_center,
                radius,
            } => (
                Some(Disk {
                    center: start_center,
                    radius,
                }),
                Some(Disk {
                    center: goal_center,
                    radius,
                }),
            ),
            Sampling::Collection { .. } => (None, None),
        };
        EnvPicture {
            name: c.name.clone(),
            x0: 0.0,
            y0: 0.0,
            width: c.width,
            height: c.height,
            walls: env
                .walls()
                .iter()
                .map(|w| [w.from.x, w.from.y, w.to.x, w.to.y])
                .collect(),
            start,
            goal,
        }
    }
}

impl EnvPicture {
    /// The picture of a Gymnasium-Robotics maze `name`: its cells' walls as the segments
    /// between a wall cell and a free one, in the env's coordinates (cell `(i, j)` is centred
    /// at `((j + 0.5) s - x_center, y_center - (i + 0.5) s)`, as `maze_v4` places it).
    pub fn of_maze(name: &str, maze: &MazeMap) -> Self {
        let s = maze.scale;
        let wall = |i: isize, j: isize| -> Option<bool> {
            let row = maze.rows.get(usize::try_from(i).ok()?)?;
            Some(row.as_bytes().get(usize::try_from(j).ok()?)? == &b'#')
        };
        let x = |j: isize| j as f64 * s - maze.x_center;
        let y = |i: isize| maze.y_center - i as f64 * s;
        let mut walls = Vec::new();
        for (i, row) in maze.rows.iter().enumerate() {
            for j in 0..row.len() {
                let (i, j) = (i as isize, j as isize);
                if wall(i, j) != Some(true) {
                    continue;
                }
                // each side of the wall cell that faces a free cell
                if wall(i - 1, j) == Some(false) {
                    walls.push([x(j), y(i), x(j + 1), y(i)]);
                }
                if wall(i + 1, j) == Some(false) {
                    walls.push([x(j), y(i + 1), x(j + 1), y(i + 1)]);
                }
                if wall(i, j - 1) == Some(false) {
                    walls.push([x(j), y(i + 1), x(j), y(i)]);
                }
                if wall(i, j + 1) == Some(false) {
                    walls.push([x(j + 1), y(i + 1), x(j + 1), y(i)]);
                }
            }
        }
        let cols = maze.rows.iter().map(String::len).max().unwrap_or(0);
        EnvPicture {
            name: name.to_string(),
            x0: -maze.x_center,
            y0: maze.y_center - maze.rows.len() as f64 * s,
            width: cols as f64 * s,
            height: maze.rows.len() as f64 * s,
            walls,
            start: None,
            goal: None,
        }
    }

    /// The picture of the env a file names and nothing more (a saved memory's `graph.json`):
    /// a PointEnv variant or map file, a Gymnasium-Robotics maze by its registered map
    /// ([`crate::picture::mazes`]), or any other env's goal space.
    pub fn named(name: &str) -> crate::error::Result<Self> {
        if is_point_env(name) || crate::picture::mazes::known(name).is_some() {
            EnvPicture::walled(name)
        } else {
            Ok(EnvPicture::goal_space(name))
        }
    }

    /// The picture of an env with walls by name (`--env` of `hgb graph`): a PointEnv variant
    /// or map file, or a Gymnasium-Robotics maze ([`crate::picture::mazes`]); refuses any
    /// other name, naming what it takes.
    pub fn walled(name: &str) -> crate::error::Result<Self> {
        if let Some(maze) = crate::picture::mazes::known(name) {
            return Ok(EnvPicture::of_maze(name, &maze));
        }
        if !is_point_env(name) {
            return Err(crate::error::Error::Config(format!(
                "unknown env `{name}`: a PointEnv variant ({}), a map file (.toml), or a \
                 Gymnasium-Robotics maze id (PointMaze_Medium-v3, AntMaze_Large-v5, ...)",
                hgb_envs::VARIANT_NAMES.join(", ")
            )));
        }
        let config = crate::run::config::env_config(name)?;
        Ok(EnvPicture::of(&PointEnv::new(config)?))
    }

    /// The picture of an env without walls, `name`: no arena yet ([`EnvPicture::fit`] spans
    /// it over the states drawn).
    pub fn goal_space(name: &str) -> Self {
        EnvPicture {
            name: name.to_string(),
            ..EnvPicture::default()
        }
    }

    /// Spans an arena-less picture ([`EnvPicture::goal_space`]) over the first two numbers of
    /// `states`, with a margin of 5%; a picture with an arena is left as it is.
    pub fn fit<'a>(&mut self, states: impl IntoIterator<Item = &'a [f32]>) {
        if self.width > 0.0 {
            return;
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for s in states {
            for k in 0..2.min(s.len()) {
                let v = f64::from(s[k]);
                if v.is_finite() {
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
        }
        if lo[0] > hi[0] || lo[1] > hi[1] {
            (lo, hi) = ([0.0; 2], [1.0; 2]);
        }
        let side = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6) * 1.1;
        let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        (self.x0, self.y0) = (centre[0] - side / 2.0, centre[1] - side / 2.0);
        (self.width, self.height) = (side, side);
    }

    /// Whether the straight segment from `a` to `b` (their first two numbers: a node's
    /// goal) meets one of the picture's walls (touching counts).
    pub fn crosses(&self, a: &[f32], b: &[f32]) -> bool {
        let point = |s: &[f32]| Point::new(f64::from(s[0]), f64::from(s[1]));
        let path = Segment::new(point(a), point(b));
        self.walls.iter().any(|&[x0, y0, x1, y1]| {
            path.intersects(&Segment::new(Point::new(x0, y0), Point::new(x1, y1)))
        })
    }

    /// For each edge of `graph`, in [`Graph::edges`] order (the file's), whether it crosses a
    /// wall ([`EnvPicture::crosses`]); refuses a graph whose states have fewer than two
    /// numbers.
    pub fn crossings(&self, graph: &Graph) -> crate::error::Result<Vec<bool>> {
        if graph.node_count() > 0 && graph.state_dim() < 2 {
            return Err(crate::error::Error::Render(format!(
                "the graph's states have dimension {}; a picture needs (x, y) first",
                graph.state_dim()
            )));
        }
        Ok(graph
            .edges()
            .map(|(a, b, _)| match (graph.state(a), graph.state(b)) {
                (Some(a), Some(b)) => self.crosses(a, b),
                _ => false,
            })
            .collect())
    }
}

/// Whether `name` is a PointEnv variant or map file (`.toml`).
fn is_point_env(name: &str) -> bool {
    name.ends_with(".toml") || hgb_envs::PointEnvConfig::variant(name).is_ok()
}

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// The CSS form, `rgb(r, g, b)`.
    pub fn css(self) -> String {
        format!("rgb({}, {}, {})", self.0, self.1, self.2)
    }

    /// The CSS form with an opacity, `rgba(r, g, b, alpha)`.
    pub fn css_alpha(self, alpha: f64) -> String {
        format!("rgba({}, {}, {}, {alpha})", self.0, self.1, self.2)
    }
}

/// The start: its disk (faint), the episode's start point, its legend entry.
pub const START: Rgb = Rgb(30, 150, 60);
/// The goal: its disk (faint), the episode's goal cross, its legend entry.
pub const GOAL: Rgb = Rgb(210, 40, 40);
/// The opacity of the start and goal disks over the white arena.
pub const REGION_ALPHA: f64 = 0.15;

#[cfg(test)]
mod tests {
    use super::*;

    /// PointMaze_UMaze-v3's map, scale 1, centred.
    fn umaze() -> MazeMap {
        MazeMap {
            rows: ["#####", "#...#", "###.#", "#...#", "#####"]
                .map(String::from)
                .to_vec(),
            scale: 1.0,
            x_center: 2.5,
            y_center: 2.5,
        }
    }

    #[test]
    fn a_maze_is_drawn_in_its_own_coordinates() {
        let p = EnvPicture::of_maze("PointMaze_UMaze-v3", &umaze());
        assert_eq!((p.x0, p.y0, p.width, p.height), (-2.5, -2.5, 5.0, 5.0));
        // 7 free cells, 16 sides of them against a wall (hand-counted)
        assert_eq!(p.walls.len(), 16);
        // the wall cell (2, 1) below the free cell (1, 1): y = 2.5 - 2 = 0.5, x in [-1.5, -0.5]
        assert!(p.walls.contains(&[-1.5, 0.5, -0.5, 0.5]));
        // from cell (1, 1)'s centre (-1, 1) straight down to (3, 1)'s (-1, -1): through it
        assert!(p.crosses(&[-1.0, 1.0], &[-1.0, -1.0]));
        // along the top corridor to (1, 3)'s centre (1, 1), then down the right one
        assert!(!p.crosses(&[-1.0, 1.0], &[1.0, 1.0]));
        assert!(!p.crosses(&[1.0, 1.0, 7.0, 7.0], &[1.0, -1.0]));
    }

    #[test]
    fn a_picture_without_walls_spans_the_states() {
        let mut p = EnvPicture::goal_space("fetch");
        p.fit([&[0.0f32, 0.0][..], &[2.0, 1.0], &[1.0, 4.0, 9.0]]);
        assert!((p.width - 4.4).abs() < 1e-9 && p.width == p.height);
        assert!((p.x0 - (1.0 - 2.2)).abs() < 1e-9 && (p.y0 - (2.0 - 2.2)).abs() < 1e-9);
        let before = p.clone();
        p.fit([&[100.0f32, 100.0][..]]);
        assert_eq!(p, before, "an arena, once there, stays");
    }

    #[test]
    fn disk_variants_have_both_disks_and_the_collection_none() {
        let p = EnvPicture::of(&PointEnv::variant("oneline-far").unwrap());
        assert_eq!(p.walls, vec![[0.0, 5.0, 8.0, 5.0]]);
        let (start, goal) = (p.start.unwrap(), p.goal.unwrap());
        assert_eq!(start.radius, goal.radius);
        assert_ne!(start.center, goal.center);
        let c = EnvPicture::of(&PointEnv::collection());
        assert_eq!((c.start, c.goal), (None, None));
        assert_eq!(START.css(), "rgb(30, 150, 60)");
        // a PointEnv's walls cross what its own test says they do
        let env = PointEnv::variant("hooks-far").unwrap();
        let picture = EnvPicture::of(&env);
        for (a, b) in [([1.0f32, 1.0], [1.0f32, 3.0]), ([1.0, 1.0], [8.0, 1.0])] {
            let (pa, pb) = (Point::new(1.0, 1.0), Point::from_f32_slice(&b).unwrap());
            assert_eq!(picture.crosses(&a, &b), env.crosses_wall(pa, pb));
        }
        assert_eq!(GOAL.css_alpha(REGION_ALPHA), "rgba(210, 40, 40, 0.15)");
    }
}
