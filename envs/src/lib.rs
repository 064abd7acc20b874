//! hgb-envs: PointEnv and its variants (SPEC section 1).
//!
//! Contents:
//! - [`geometry`]: [`Point`], [`Segment`] (exact intersection, distance to a point) and the
//!   rectangular [`Arena`].
//! - [`config`]: [`PointEnvConfig`] with its nine thesis variants
//!   (`{empty,oneline,hooks}-{close,mid,far}`, see [`variant_names`]), the collection
//!   variant, TOML loading and validation ([`ConfigError`]).
//! - [`geodesic`]: [`Geodesic`], exact shortest wall-avoiding path lengths (the visibility
//!   graph over the wall endpoints), behind [`PointEnv::geodesic_length`].
//! - [`sampling`]: uniform draws in disks, annuli and the arena, redrawn off the walls.
//! - [`point_env`]: [`PointEnv`], the [`GoalEnv`](hgb_core::env::GoalEnv) itself.
//!
//! ```
//! use hgb_core::env::GoalEnv;
//! use hgb_envs::PointEnv;
//!
//! let mut env = PointEnv::variant("hooks-far")?;
//! let mut rng = hgb_core::rng_for(0, 0);
//! let obs = env.reset(&mut rng)?;
//! let step = env.step(&env.random_action(&mut rng))?;
//! assert_eq!(obs.desired_goal, step.obs.desired_goal);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod config;
pub mod geodesic;
pub mod geometry;
pub mod point_env;
pub mod sampling;

pub use config::{
    COLLECTION_NAME, CUSTOM_NAME, ConfigError, PointEnvConfig, Sampling, VARIANT_NAMES, WallConfig,
    variant_names,
};
pub use geodesic::Geodesic;
pub use geometry::{Arena, Point, Segment};
pub use point_env::{PlacementError, PointEnv, STEP_REWARD, SUCCESS_REWARD};
pub use sampling::WALL_CLEARANCE;
