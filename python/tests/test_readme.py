"""The README's Python example runs as written (in a scratch directory)."""

import pathlib

import numpy as np

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def examples():
    blocks = README.read_text().split("```python\n")[1:]
    assert len(blocks) == 2, "the README has two Python examples: PointEnv and PointMaze"
    return [b.split("```")[0] for b in blocks]


def test_the_readme_example_trains_and_plans(tmp_path, monkeypatch):
    code = examples()[0]
    assert len(code.strip().splitlines()) <= 12
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, str(README), "exec"), scope)
    assert scope["run"].summary["episodes"] == 30
    assert scope["waypoints"] is None or scope["waypoints"].shape[1] == 2
    assert scope["nodes"].shape[1] == 2 and len(scope["edges"]) == len(scope["weights"])
    assert scope["action"].shape == (2,) and np.all(np.abs(scope["action"]) <= 1.0)


def test_the_readme_pointmaze_example_trains_and_plans(tmp_path, monkeypatch):
    code = examples()[1]
    assert len(code.strip().splitlines()) <= 10
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(code, str(README), "exec"), scope)
    assert scope["run"].summary["episodes"] == 4
    # a PointMaze node: its position, then its observation (position and velocity)
    assert scope["waypoints"] is None or scope["waypoints"].shape[1] == 6
    assert scope["action"].shape == (2,) and np.all(np.abs(scope["action"]) <= 1.0)
