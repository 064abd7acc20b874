"""The maze maps hgb draws a saved memory's Gymnasium-Robotics env with (``hgb view``,
``hgb serve``, ``hgb render --graph`` on a file that only names its env) are the installed
package's own, for every registered PointMaze and AntMaze id."""

import gymnasium
import gymnasium_robotics
import pytest

import hgb

gymnasium.register_envs(gymnasium_robotics)
MAZES = sorted(i for i in gymnasium.registry if i.startswith(("PointMaze_", "AntMaze_")))


def test_every_registered_maze_is_known():
    assert len(MAZES) >= 20
    assert all(hgb._hgb.known_maze(i) is not None for i in MAZES), [
        i for i in MAZES if hgb._hgb.known_maze(i) is None]


@pytest.mark.parametrize("env_id", [i for i in MAZES if i.endswith(("-v3", "-v5"))])
def test_the_map_is_the_envs_own(env_id):
    env = gymnasium.make(env_id)
    rows, scale, x_center, y_center = hgb._maze(env)
    assert hgb._hgb.known_maze(env_id) == (rows, scale, x_center, y_center)
    env.close()
