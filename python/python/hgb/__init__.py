"""hgb from Python: graph-based planning over goal-conditioned DDPG, run by the Rust crates.

- ``hgb.PointEnv(variant_or_map, seed=None)``: the PointEnv as a Gymnasium goal env (Dict
  observations, a vectorised ``compute_reward``), registered as ``hgb/PointEnv-{variant}-v0``;
- ``hgb.train(agent, env, ...)``: a whole run, as ``hgb train`` makes it, into a run directory;
- ``hgb.load(run_dir)``: a finished run's agent: actions, plans, its graph and its distance.

Nothing here trains or plans: every number comes from the same Rust code as the ``hgb``
command, so a run made here and one made there with the same seed are the same run.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass
from typing import Any, NamedTuple, Optional, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _hgb
from ._hgb import backends, variants

__all__ = ["PointEnv", "Run", "Agent", "Graph", "train", "load", "variants", "backends"]

PathLike = Union[str, pathlib.Path]


def _f32(x: Any, what: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float32)
    if a.ndim == 0:
        raise ValueError(f"{what}: an array of numbers expected, got a scalar")
    return a


def _rows(x: Any, dim: int, what: str) -> tuple[np.ndarray, tuple[int, ...]]:
    """``x`` as ``[n, dim]`` rows, and the leading shape to give the result back in."""
    a = _f32(x, what)
    if a.shape[-1] != dim:
        raise ValueError(f"{what}: the last axis must have {dim} numbers, got shape {a.shape}")
    return a.reshape(-1, dim), a.shape[:-1]


class PointEnv(gymnasium.Env):
    """A PointEnv variant (``hgb.variants()``) or map file (``.toml``) as a Gymnasium goal env.

    Observations are dicts of ``observation``, ``achieved_goal`` and ``desired_goal``
    (``float32``, positions in the arena); actions are moves in
    ``[-action_bound, action_bound]^2``. The reward is 0 on reaching the goal and -1 otherwise;
    ``terminated`` means the goal was reached, ``truncated`` that the episode hit its step
    limit (``max_episode_steps``). ``compute_reward`` takes goals of any leading shape, as
    Stable-Baselines3's ``HerReplayBuffer`` and Gymnasium-Robotics expect.
    """

    metadata = {"render_modes": []}

    def __init__(self, variant: str = "empty-mid", seed: Optional[int] = None, render_mode=None):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: PointEnv renders nothing here")
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0])
        self._env = _hgb.Env(str(variant), int(seed))
        obs_dim, goal_dim, action_dim, bound, steps = self._env.spec
        self.variant = self._env.name
        self.max_episode_steps = steps
        self.success_radius = self._env.success_radius
        width, height = self._env.arena
        low, high = np.zeros(goal_dim, np.float32), np.array([width, height], np.float32)

        def box(dim: int) -> spaces.Box:
            if dim == goal_dim:
                return spaces.Box(low, high, dtype=np.float32)
            return spaces.Box(-np.inf, np.inf, (dim,), dtype=np.float32)

        self.observation_space = spaces.Dict(
            {
                "observation": box(obs_dim),
                "achieved_goal": box(goal_dim),
                "desired_goal": box(goal_dim),
            }
        )
        self.action_space = spaces.Box(-bound, bound, (action_dim,), dtype=np.float32)
        self._goal_dim = goal_dim

    @staticmethod
    def _obs(observation, achieved, desired) -> dict:
        return {"observation": observation, "achieved_goal": achieved, "desired_goal": desired}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.seed(int(seed))
        return self._obs(*self._env.reset()), {}

    def step(self, action):
        action = _f32(action, "action").reshape(-1)
        observation, achieved, desired, reward, terminated, truncated = self._env.step(action)
        info = {"is_success": bool(terminated)}
        return self._obs(observation, achieved, desired), float(reward), terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        a, shape = _rows(achieved_goal, self._goal_dim, "achieved_goal")
        d, _ = _rows(desired_goal, self._goal_dim, "desired_goal")
        r = self._env.compute_reward(a, d).reshape(shape)
        return float(r) if r.ndim == 0 else r

    def compute_terminated(self, achieved_goal, desired_goal, info=None):
        a, shape = _rows(achieved_goal, self._goal_dim, "achieved_goal")
        d, _ = _rows(desired_goal, self._goal_dim, "desired_goal")
        t = self._env.compute_terminated(a, d).reshape(shape)
        return bool(t) if t.ndim == 0 else t

    def compute_truncated(self, achieved_goal, desired_goal, info=None):
        t = np.zeros(np.shape(achieved_goal)[:-1], dtype=bool)
        return bool(t) if t.ndim == 0 else t


def _register() -> None:
    for v in variants():
        env_id = f"hgb/PointEnv-{v}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="hgb:PointEnv",
                kwargs={"variant": v},
                max_episode_steps=_hgb.Env(v, 0).spec[4],
            )


_register()


def _toml(value: Any) -> str:
    """A Python value as the TOML value of a ``--set key=value`` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    raise ValueError(f"{value!r}: a config value must be a bool, number, string, list or dict")


@dataclass(frozen=True)
class Run:
    """A finished run: its directory and its ``summary.json``."""

    path: pathlib.Path
    summary: dict

    def load(self) -> "Agent":
        return load(self.path)


def train(
    agent: str,
    env: str,
    backend: str = "native",
    out: Optional[PathLike] = None,
    *,
    episodes: Optional[int] = None,
    collect_episodes: Optional[int] = None,
    iterations: Optional[int] = None,
    seed: Optional[int] = None,
    config: Optional[PathLike] = None,
    progress: bool = False,
    force: bool = False,
    **overrides: Any,
) -> Run:
    """Trains ``agent`` (``"hddpg"`` or ``"hgb"``) on ``env`` as ``hgb train`` does.

    The keywords are ``hgb train``'s flags; any other keyword is a config field in dotted
    form, as ``--set`` takes it: ``hgb.train("hgb", "empty-mid", **{"ddpg.gamma": 0.98})``.
    The run is written to ``out`` (``runs/AGENT-ENV-seedN`` by default; an existing,
    non-empty one only with ``force``). Ctrl-C stops it after the current episode with a
    checkpoint (``hgb train --resume`` continues it) and raises ``KeyboardInterrupt``.
    """
    sets = [f"{key}={_toml(value)}" for key, value in overrides.items()]
    path, summary = _hgb.train(
        agent=agent,
        env=str(env),
        backend=backend,
        out=None if out is None else str(out),
        episodes=episodes,
        collect_episodes=collect_episodes,
        iterations=iterations,
        seed=seed,
        config=None if config is None else str(config),
        set=sets,
        progress=progress,
        force=force,
    )
    return Run(pathlib.Path(path), json.loads(summary))


class Graph(NamedTuple):
    """A run's graph: node states ``[n, goal_dim]``, edges ``[e, 2]`` (rows of ``nodes``,
    from then to) and their weights ``[e]``."""

    nodes: np.ndarray
    edges: np.ndarray
    weights: np.ndarray


class Agent:
    """A finished run's agent (``hgb.load``): its actor, the distance its graph was built
    with, and its graph (HGB-DDPG runs)."""

    def __init__(self, inner: "_hgb.Agent"):
        self._agent = inner
        self._obs_dim, self._goal_dim, self._action_dim = inner.dims

    @property
    def run_dir(self) -> pathlib.Path:
        return pathlib.Path(self._agent.run_dir)

    @property
    def kind(self) -> str:
        """``"hddpg"`` or ``"hgb"``."""
        return self._agent.kind

    @property
    def env(self) -> str:
        return self._agent.env

    @property
    def distance_kind(self) -> str:
        """The distance the graph was built and is planned with (``"true"``, ``"critic"``, ...)."""
        return self._agent.distance_kind

    def act(self, observations, goals) -> np.ndarray:
        """The actor's actions, without noise: ``[..., obs_dim]`` and ``[..., goal_dim]`` in,
        ``[..., action_dim]`` out."""
        obs, shape = _rows(observations, self._obs_dim, "observations")
        g, _ = _rows(goals, self._goal_dim, "goals")
        return self._agent.act(obs, g).reshape(*shape, self._action_dim)

    def distance(self, a, b):
        """The graph's distance from each ``a`` to each ``b`` (``[..., goal_dim]``)."""
        x, shape = _rows(a, self._goal_dim, "a")
        y, _ = _rows(b, self._goal_dim, "b")
        d = self._agent.distance(x, y).reshape(shape)
        return float(d) if d.ndim == 0 else d

    def plan(self, start, goal) -> Optional[np.ndarray]:
        """The waypoints from ``start`` to ``goal`` on the run's graph (``[k, goal_dim]``, the
        node nearest the start first), or ``None`` when the graph has no way there."""
        s, _ = _rows(start, self._goal_dim, "start")
        g, _ = _rows(goal, self._goal_dim, "goal")
        return self._agent.plan(s, g)

    @property
    def graph(self) -> Graph:
        return Graph(*self._agent.graph_arrays())

    def __repr__(self) -> str:
        return f"hgb.Agent({self.kind} on {self.env}, from {self.run_dir})"


def load(run_dir: PathLike) -> Agent:
    """The agent of the finished run in ``run_dir``, rebuilt on the native backend."""
    return Agent(_hgb.load(str(run_dir)))
