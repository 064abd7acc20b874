"""hgb.train on Gymnasium goal envs: a small one defined here, and Gymnasium-Robotics'
PointMaze; the run's files, seeds, resume after the env raised, and the refusals."""

import csv
import json
import pathlib
from unittest.mock import ANY

import gymnasium
import gymnasium_robotics
import numpy as np
import pytest
from gymnasium import spaces

import hgb

gymnasium.register_envs(gymnasium_robotics)


class Slide(gymnasium.Env):
    """A point on [0, 5]^2 that slides: the action (in [-2, 2]^2, halved) accelerates it and
    its velocity halves each step. Observation (x, y, vx, vy), goal (x, y); the reward is
    -1, or 0 within 0.5 of the goal, and the episode terminates there.

    ``fail`` makes it misbehave from its ``fail_after``-th reset on: ``"raise"`` raises in
    ``step``, ``"nan"`` observes NaN."""

    def __init__(self, fail=None, fail_after=0):
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (4,), np.float64),
                "achieved_goal": spaces.Box(0.0, 5.0, (2,), np.float64),
                "desired_goal": spaces.Box(0.0, 5.0, (2,), np.float64),
            }
        )
        self.action_space = spaces.Box(-2.0, 2.0, (2,), np.float32)
        self.fail, self.fail_after, self.resets = fail, fail_after, 0

    def _obs(self):
        return {
            "observation": np.concatenate([self.pos, self.vel]),
            "achieved_goal": self.pos.copy(),
            "desired_goal": self.goal.copy(),
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.resets += 1
        self.pos = self.np_random.uniform(0.0, 2.0, 2)
        self.goal = self.np_random.uniform(0.0, 2.0, 2)
        self.vel = np.zeros(2)
        return self._obs(), {}

    def step(self, action):
        failing = self.fail is not None and self.resets > self.fail_after
        if failing and self.fail == "raise":
            raise RuntimeError("the slide broke")
        self.vel = 0.5 * self.vel + 0.5 * np.asarray(action, np.float64)
        self.pos = np.clip(self.pos + self.vel, 0.0, 5.0)
        obs = self._obs()
        if failing and self.fail == "nan":
            obs["observation"][0] = np.nan
        reward = float(self.compute_reward(self.pos, self.goal, {}))
        return obs, reward, reward == 0.0, False, {"is_success": reward == 0.0}

    def compute_reward(self, achieved_goal, desired_goal, info):
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return -(d > 0.5).astype(np.float64)


gymnasium.register("hgbtest/Slide-v0", entry_point=Slide, max_episode_steps=25)

SMALL = {"collect_episodes": 20, "episodes": 6, "iterations": 20, "seed": 3}
HER = {"ddpg.her": {"strategy": "future", "k": 4}}
CRITIC = {"distance.kind": "critic", "ddpg.hidden": [32, 32]}


def episodes(run_dir):
    """episodes.csv without its wall-time column."""
    with open(pathlib.Path(run_dir) / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        del r["wall_seconds"]
    return rows


def test_a_run_on_a_gymnasium_env_writes_every_file(tmp_path):
    run = hgb.train("hgb", "hgbtest/Slide-v0", out=tmp_path / "run", **SMALL, **HER, **CRITIC)
    for name in [
        "config.toml",
        "episodes.csv",
        "summary.json",
        "actor.safetensors",
        "critic.safetensors",
        "graph.json",
        "checkpoint.safetensors",
    ]:
        assert (run.path / name).is_file(), name
    assert run.summary["env"] == "hgbtest/Slide-v0"
    assert run.summary["episodes"] == 6
    # 20 collection episodes of at most 25 steps
    assert 20 <= run.summary["collect_steps"] <= 500
    config = (run.path / "config.toml").read_text()
    assert 'id = "hgbtest/Slide-v0"' in config and "obs_dim = 4" in config
    # every node is a goal (2 numbers) and then its observation (4)
    graph = json.loads((run.path / "graph.json").read_text())
    assert graph["nodes"], graph
    for node in graph["nodes"]:
        state = node["state"]
        assert len(state) == 6, node
        assert state[:2] == state[2:4], "the goal is the observation's position"


def test_a_gymnasium_run_loads_at_its_own_sizes(tmp_path):
    run = hgb.train("hgb", "hgbtest/Slide-v0", out=tmp_path / "run", **SMALL, **HER)
    agent = hgb.load(run.path)
    env = gymnasium.make("hgbtest/Slide-v0")
    obs, _ = env.reset(seed=0)
    action = agent.act(obs["observation"], obs["desired_goal"])
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)
    node = agent.node(obs)
    assert node.shape == (6,) and np.array_equal(node[2:], obs["observation"].astype(np.float32))
    nodes, edges, weights = agent.graph
    assert nodes.shape[1] == 6 and edges.shape == (len(weights), 2)
    # the true distance between a node and a goal is the euclidean one between goals
    d = agent.distance(nodes[:3], nodes[:3, :2] + np.float32([3.0, 4.0]))
    assert np.allclose(d, 5.0)
    # a plan from a node to its own goal is that node
    assert np.array_equal(agent.plan(nodes[0], nodes[0, :2]), nodes[:1])


def test_the_same_seed_gives_the_same_episodes(tmp_path):
    a = hgb.train("hgb", "hgbtest/Slide-v0", out=tmp_path / "a", **SMALL, **HER)
    b = hgb.train("hgb", "hgbtest/Slide-v0", out=tmp_path / "b", **SMALL, **HER)
    c = hgb.train("hgb", "hgbtest/Slide-v0", out=tmp_path / "c", **{**SMALL, "seed": 4}, **HER)
    assert episodes(a.path) == episodes(b.path)
    assert episodes(a.path) != episodes(c.path)


def test_a_run_whose_env_raises_resumes_from_its_last_complete_episode(tmp_path):
    whole = hgb.train("hddpg", Slide(), out=tmp_path / "whole", max_episode_steps=25, **SMALL)
    # 20 collection resets, then training episodes 0-3 run whole, and episode 4 raises
    broken = Slide(fail="raise", fail_after=SMALL["collect_episodes"] + 4)
    with pytest.raises(RuntimeError, match="the slide broke") as raised:
        hgb.train("hddpg", broken, out=tmp_path / "run", max_episode_steps=25, **SMALL)
    # the run's own error, naming its checkpoint, is the cause
    assert "checkpoint" in str(raised.value.__cause__)
    assert len(episodes(tmp_path / "run")) == 4
    resumed = hgb.resume(tmp_path / "run", Slide(), max_episode_steps=25)
    assert resumed.summary["episodes"] == 6
    assert episodes(resumed.path) == episodes(whole.path)


def test_a_run_resumes_on_the_env_its_config_records(tmp_path):
    run = hgb.train("hddpg", "hgbtest/Slide-v0", out=tmp_path / "run", **SMALL)
    # a finished run's checkpoint continues nowhere: it has all its episodes
    again = hgb.resume(run.path)
    assert again.summary["episodes"] == run.summary["episodes"]
    assert episodes(again.path) == episodes(run.path)


class NoDict(Slide):
    def __init__(self):
        super().__init__()
        self.observation_space = spaces.Box(-np.inf, np.inf, (4,), np.float64)


class Discrete(Slide):
    def __init__(self):
        super().__init__()
        self.action_space = spaces.Discrete(4)


class ScalarReward(Slide):
    def compute_reward(self, achieved_goal, desired_goal, info):
        return -1.0


class DenseReward(Slide):
    def compute_reward(self, achieved_goal, desired_goal, info):
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return -d


@pytest.mark.parametrize(
    "env, message",
    [
        (NoDict(), "must be a Dict with `observation`, `achieved_goal` and `desired_goal`"),
        (Discrete(), "the action space must be a one-dimensional Box; got Discrete"),
        (ScalarReward(), r"returned shape \[\], not \[2\]: it must be vectorised"),
        (DenseReward(), "neither its reward at the goal"),
        (Slide(fail="nan"), "the observation's `observation` holds NaN"),
    ],
    ids=["no-dict", "discrete", "reward-shape", "dense-reward", "nan"],
)
def test_an_env_outside_the_convention_is_refused_by_name(tmp_path, env, message):
    with pytest.raises(ValueError, match=message):
        hgb.train("hgb", env, out=tmp_path / "run", max_episode_steps=25, **SMALL, **HER)


def test_an_env_without_a_step_limit_is_refused(tmp_path):
    with pytest.raises(ValueError, match="max_episode_steps"):
        hgb.train("hddpg", Slide(), out=tmp_path / "run", **SMALL)
    assert not (tmp_path / "run").exists()


def test_pointmaze_trains_plans_and_repeats_itself(tmp_path):
    kwargs = {"continuing_task": False}
    budget = {"collect_episodes": 2, "episodes": 2, "iterations": 20, "seed": 0}
    runs = [
        hgb.train(
            "hgb",
            "PointMaze_UMaze-v3",
            out=tmp_path / name,
            env_kwargs=kwargs,
            **budget,
            **HER,
            **CRITIC,
        )
        for name in ["a", "b"]
    ]
    assert runs[0].summary["collect_steps"] == 600, "two episodes of the 300-step limit"
    assert episodes(runs[0].path) == episodes(runs[1].path)
    graph = json.loads((runs[0].path / "graph.json").read_text())
    # a PointMaze node: its position, then its observation (position and velocity)
    assert {len(n["state"]) for n in graph["nodes"]} == {6}
    config = (runs[0].path / "config.toml").read_text()
    assert """kwargs = '{"continuing_task": false}'""" in config


def test_antmaze_trains_resumes_and_loads(tmp_path):
    budget = {"collect_episodes": 1, "episodes": 2, "iterations": 10, "seed": 0}
    run = hgb.train(
        "hgb",
        "AntMaze_UMaze-v5",
        out=tmp_path / "run",
        env_kwargs={"continuing_task": False},
        **budget,
        **HER,
        **CRITIC,
    )
    assert run.summary["collect_steps"] == 700, "one episode of the 700-step limit"
    # an AntMaze node: the torso's position, then the whole observation
    agent = hgb.load(run.path)
    nodes, _, _ = agent.graph
    obs_dim = gymnasium.make("AntMaze_UMaze-v5").observation_space["observation"].shape[0]
    assert nodes.shape[1] == 2 + obs_dim
    env = gymnasium.make("AntMaze_UMaze-v5", continuing_task=False)
    obs, _ = env.reset(seed=5)
    assert agent.act(obs["observation"], obs["desired_goal"]).shape == (8,)
    plan = agent.plan(agent.node(obs), obs["desired_goal"])
    assert plan is None or plan.shape[1] == 2 + obs_dim
    assert hgb.resume(run.path).summary == {**run.summary, "wall_seconds": ANY}


def test_evaluations_land_in_evals_csv_and_change_nothing(tmp_path):
    plain = hgb.train("hgb", "hgbtest/Slide-v0", out=tmp_path / "plain", **SMALL, **HER)
    run = hgb.train(
        "hgb",
        "hgbtest/Slide-v0",
        out=tmp_path / "run",
        **SMALL,
        **HER,
        **{"experiment.eval_every_steps": 50, "experiment.eval_episodes": 3},
    )
    assert episodes(run.path) == episodes(plain.path)
    with open(run.path / "evals.csv") as f:
        evals = list(csv.DictReader(f))
    assert evals and all(int(e["eval_episodes"]) == 3 for e in evals)
    steps = [int(e["env_steps"]) for e in evals]
    assert steps == sorted(steps) and len({s // 50 for s in steps}) == len(steps)


def test_normalised_inputs_are_kept_and_loaded(tmp_path):
    plain = hgb.train("hddpg", "hgbtest/Slide-v0", out=tmp_path / "plain", **SMALL, **HER)
    run = hgb.train(
        "hddpg", "hgbtest/Slide-v0", out=tmp_path / "run", **SMALL, **HER, **{"ddpg.normalize": {}}
    )
    stats = json.loads((run.path / "normalizer.json").read_text())
    assert stats["config"] == {"clip": 5.0, "eps": 0.01}
    assert len(stats["observations"]["mean"]) == 4 and len(stats["goals"]["mean"]) == 2
    assert episodes(run.path) != episodes(plain.path), "the networks see other inputs"
    assert not (plain.path / "normalizer.json").exists()
    obs, goal = np.zeros(4, np.float32), np.ones(2, np.float32)
    loaded = hgb.load(run.path)
    assert loaded.act(obs, goal).shape == (2,)
    (run.path / "normalizer.json").unlink()
    with pytest.raises(RuntimeError, match="no normalizer.json"):
        hgb.load(run.path)


def umaze_run(tmp_path, **flags):
    """A short HGB-DDPG run with HER on PointMaze_UMaze-v3 (3 collection episodes)."""
    return hgb.train("hgb", "PointMaze_UMaze-v3", out=tmp_path / "run",
                     env_kwargs={"continuing_task": False}, collect_episodes=3, iterations=10,
                     **flags, **HER)


def test_a_maze_run_is_drawn_over_its_maze(tmp_path):
    import os
    import subprocess

    run = umaze_run(tmp_path, episodes=2)
    config = (run.path / "config.toml").read_text()
    assert 'rows = [\n    "#####",\n    "#...#",\n    "###.#",' in config, config
    binary = os.environ["HGB_BIN"]
    png = tmp_path / "maze.png"
    done = subprocess.run(
        [binary, "render", str(run.path), "--out", str(png), "--size", "400"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = tmp_path / "page.html"
    done = subprocess.run(
        [binary, "view", str(run.path), "--out", str(page)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    # the page draws the maze in the env's coordinates: its arena from (-2.5, -2.5)
    assert '"x0":-2.5,"y0":-2.5,"width":5.0,"height":5.0' in page.read_text()


def subnormals_survive():
    """Whether this thread computes with subnormal floats (flush-to-zero off)."""
    tiny = np.float32(1e-39)  # below float32's smallest normal, 1.2e-38
    return bool(tiny * np.float32(1.0) != 0)


def test_a_run_trains_with_flush_to_zero_and_gives_the_caller_its_mode_back(tmp_path):
    # hgb trains with subnormals flushed, as `hgb train` does, on the caller's thread for a
    # Python env; the caller's numpy computes with subnormals again afterwards
    assert subnormals_survive()
    seen = []

    class Watching(gymnasium.Wrapper):
        def step(self, action):
            seen.append(subnormals_survive())
            return self.env.step(action)

        def compute_reward(self, achieved_goal, desired_goal, info):
            return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)

    env = Watching(gymnasium.make("hgbtest/Slide-v0"))
    hgb.train("hgb", env, out=tmp_path / "run", **SMALL, **HER)
    assert seen and not any(seen)  # every step ran with subnormals flushed
    assert subnormals_survive()


def test_a_maze_run_serves_its_live_view_over_its_maze_while_it_trains(tmp_path):
    import threading
    import urllib.request

    seen = {}

    def watch(url):
        """The page, then the event stream until an update carries a picture."""
        def read():
            with urllib.request.urlopen(url, timeout=30) as page:
                seen["page"] = page.read().decode()
            events = url.replace("/?token=", "/events?token=")
            with urllib.request.urlopen(events, timeout=60) as stream:
                for line in stream:
                    line = line.decode().strip()
                    if line.startswith("data:") and '"frame":{' in line:
                        seen["frame"] = json.loads(line[len("data:"):])["frame"]
                        return

        seen["thread"] = threading.Thread(target=read, daemon=True)
        seen["thread"].start()
        seen["url"] = url

    run = umaze_run(tmp_path, episodes=6, serve=True, on_serve=watch)
    seen["thread"].join(timeout=60)
    assert seen["url"].startswith("http://127.0.0.1:") and "token=" in seen["url"]
    # the page draws the maze in the env's coordinates, as hgb view does
    assert '"x0":-2.5,"y0":-2.5,"width":5.0,"height":5.0' in seen["page"]
    # a picture of an episode: the graph's nodes are goals then observations (2 + 4)
    frame = seen["frame"]
    assert frame["graph"]["nodes"] and len(frame["graph"]["nodes"][0]["state"]) == 6
    assert run.summary["episodes"] == 6
    # the page stops with the run
    with pytest.raises(OSError):
        urllib.request.urlopen(seen["url"], timeout=5)
