//! The env as both pictures of a run draw it (`hgb render`'s panels, `hgb view`'s page): the
//! arena, its interior walls, the start and goal disks of the variants that draw from disks,
//! and the colours of start and goal, all read here once from the env's config.

use hgb_envs::{PointEnv, Sampling};
use serde::Serialize;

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
    /// The arena is `[0, width] x [0, height]`.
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
        assert_eq!(GOAL.css_alpha(REGION_ALPHA), "rgba(210, 40, 40, 0.15)");
    }
}
