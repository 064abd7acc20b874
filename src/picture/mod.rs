//! What a run looks like, drawn.
//!
//! - [`snapshot`]: what an episode looked like every few episodes (graph, trajectory, plan);
//! - [`render`]: `hgb render`: the four panels of the thesis's figure 23 as SVG or PNG;
//! - [`distance_map`]: a heat map of a distance to one goal over the arena, PNG and SVG;
//! - [`env`](mod@env): the env as `render` and `view` both draw it (walls, start and goal disks,
//!   their colours);
//! - [`mazes`]: the maps of Gymnasium-Robotics' mazes by env id, for files that only name
//!   their env (a saved memory's `graph.json`).

pub mod distance_map;
pub mod env;
pub mod mazes;
pub mod render;
pub mod snapshot;
