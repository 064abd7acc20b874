//! The maps of Gymnasium-Robotics' registered mazes, by env id, for the pictures of a file
//! that names its env and nothing more (a saved `hgb.Memory`'s `graph.json`): PointMaze and
//! AntMaze, `UMaze`, `Open`, `Medium` and `Large`, their `_Diverse_G` and `_Diverse_GR`
//! variants (the same walls; only where starts and goals are drawn differs) and their
//! `Dense` rewards. The maps are `gymnasium_robotics/envs/maze/maps.py`'s (1.4), `#` a wall
//! cell; the cell size is 1 for PointMaze and 4 for AntMaze, and the env's coordinates are
//! centred on the map (`maze_v4`). `python/tests/test_memory_pictures.py` holds them to the
//! installed package's.
//!
//! A run records its own env's map when it trains (`run.gym.maze`); this table is only for
//! files without one.

use crate::run::config::MazeMap;

const U_MAZE: &[&str] = &["#####", "#...#", "###.#", "#...#", "#####"];

const OPEN: &[&str] = &["#######", "#.....#", "#.....#", "#.....#", "#######"];

const MEDIUM: &[&str] = &[
    "########", "#..##..#", "#..#...#", "##...###", "#..#...#", "#.#..#.#", "#...#..#", "########",
];

const LARGE: &[&str] = &[
    "############",
    "#....#.....#",
    "#.##.#.#.#.#",
    "#......#...#",
    "#.####.###.#",
    "#..#.#.....#",
    "##.#.#.#.###",
    "#..#...#...#",
    "############",
];

/// The map of the Gymnasium-Robotics maze env `id` (`PointMaze_Medium-v3`,
/// `AntMaze_Large_Diverse_GR-v4`, ...); `None` for any other id.
pub fn known(id: &str) -> Option<MazeMap> {
    let (robot, rest) = id.split_once("Maze_")?;
    let scale = match robot {
        "Point" => 1.0,
        "Ant" => 4.0,
        _ => return None,
    };
    let (name, version) = rest.rsplit_once("-v")?;
    version.parse::<u32>().ok()?;
    let name = name.strip_suffix("Dense").unwrap_or(name);
    let name = ["_Diverse_GR", "_Diverse_G"]
        .iter()
        .find_map(|v| name.strip_suffix(v))
        .unwrap_or(name);
    let rows = match name {
        "UMaze" => U_MAZE,
        "Open" => OPEN,
        "Medium" => MEDIUM,
        "Large" => LARGE,
        _ => return None,
    };
    let cols = rows[0].len() as f64;
    Some(MazeMap {
        rows: rows.iter().map(|r| r.to_string()).collect(),
        scale,
        x_center: cols / 2.0 * scale,
        y_center: rows.len() as f64 / 2.0 * scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_name_their_maze_and_scale() {
        let m = known("PointMaze_Medium-v3").unwrap();
        assert_eq!((m.rows.len(), m.rows[0].len(), m.scale), (8, 8, 1.0));
        assert_eq!((m.x_center, m.y_center), (4.0, 4.0));
        let a = known("AntMaze_Large_Diverse_GRDense-v4").unwrap();
        assert_eq!(a.rows, known("PointMaze_Large-v3").unwrap().rows);
        assert_eq!((a.scale, a.x_center, a.y_center), (4.0, 24.0, 18.0));
        assert_eq!(
            known("PointMaze_UMaze_Diverse_G-v3").unwrap().rows[2],
            "###.#"
        );
        for other in [
            "PointMaze_Giant-v3",
            "FetchReach-v4",
            "hooks-far",
            "PointMaze_UMaze",
        ] {
            assert_eq!(known(other), None, "{other}");
        }
    }
}
