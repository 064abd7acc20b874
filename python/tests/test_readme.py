"""The Python examples run as written (in a scratch directory): the README's (PointEnv) and
the Python guide page's (PointMaze)."""

import pathlib

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
GUIDE = ROOT / "docs" / "guide" / "python.md"


def example(path, which=0, of=1):
    """The ```python block `which` of `path`, which has `of` of them."""
    blocks = path.read_text().split("```python\n")[1:]
    assert len(blocks) == of, f"{path.relative_to(ROOT)} has {of} Python examples"
    return blocks[which].split("```")[0]


def test_the_readme_example_trains_and_plans(tmp_path, monkeypatch):
    code = example(README, 0, of=2)
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, str(README), "exec"), scope)
    assert scope["run"].summary["episodes"] == 30
    assert scope["waypoints"] is None or scope["waypoints"].shape[1] == 2
    assert scope["nodes"].shape[1] == 2 and len(scope["edges"]) == len(scope["weights"])
    assert scope["action"].shape == (2,) and np.all(np.abs(scope["action"]) <= 1.0)


def test_the_guide_pointmaze_example_trains_and_plans(tmp_path, monkeypatch):
    code = example(GUIDE)
    assert len(code.strip().splitlines()) <= 10
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, str(GUIDE), "exec"), scope)
    assert scope["run"].summary["episodes"] == 4
    # a PointMaze node: its position, then its observation (position and velocity)
    assert scope["waypoints"] is None or scope["waypoints"].shape[1] == 6
    assert scope["action"].shape == (2,) and np.all(np.abs(scope["action"]) <= 1.0)


def test_the_readme_sb3_example_builds_a_memory_and_runs_an_episode_through_the_planner(tmp_path, monkeypatch):
    code = example(README, 1, of=2)
    assert len([line for line in code.splitlines() if line.strip()]) <= 15
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, str(README), "exec"), scope)
    memory = scope["memory"]
    assert len(memory) >= 1 and memory.kind == "critic"
    assert memory.graph.states.shape[1] == 6  # achieved goal (2), then observation (4)
    # every action went through the planner's route, which localised at its first call (at
    # 1,500 env steps the critic is untrained: memory.plan finds nothing within close_enough
    # of the reset observation, and neither does the planner)
    waypoints, log = scope["waypoints"], scope["planner"].log
    assert log["first_ends"] is not None
    if waypoints is not None:
        assert log["first_plan"] == waypoints
