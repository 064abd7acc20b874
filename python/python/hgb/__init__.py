"""hgb from Python: graph-based planning over goal-conditioned DDPG, run by the Rust crates.

- ``hgb.PointEnv(variant_or_map, seed=None)``: the PointEnv as a Gymnasium goal env (Dict
  observations, a vectorised ``compute_reward``), registered as ``hgb/PointEnv-{variant}-v0``;
- ``hgb.train(agent, env, ...)``: a whole run, as ``hgb train`` makes it, into a run directory,
  on a PointEnv variant or map, or on any Gymnasium goal env (an env object or an id);
- ``hgb.resume(run_dir, env=None)``: continues a stopped run from its checkpoint;
- ``hgb.load(run_dir)``: a finished run's agent: actions, plans, its graph and its distance;
- ``hgb.Memory(distance, ...)`` and ``hgb.Planner(policy, memory)``: the map and the planner
  for an agent hgb did not train (``hgb.distance.from_sb3(model)`` for Stable-Baselines3's).

Nothing here trains or plans: every number comes from the same Rust code as the ``hgb``
command, so a run made here and one made there with the same seed are the same run.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple, Optional, Union

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _hgb, distance
from ._hgb import backends, variants
from .memory import Memory, MemoryGraph, Planner, goal_node_of, node_of

__all__ = [
    "PointEnv",
    "Run",
    "Agent",
    "Graph",
    "train",
    "resume",
    "load",
    "Memory",
    "MemoryGraph",
    "Planner",
    "node_of",
    "goal_node_of",
    "distance",
    "variants",
    "backends",
]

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


#: Random steps of a Gymnasium run's collection phase, when ``collect_episodes`` is not given
#: (PointEnv's 3,000 collection episodes give about 13,700).
GYM_COLLECT_STEPS = 10_000


def _is_point_env(env: Any) -> bool:
    return isinstance(env, (str, pathlib.Path)) and (
        str(env) in variants() or str(env).endswith(".toml")
    )


def _make(env_id: str, kwargs: dict) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)``, registering Gymnasium-Robotics' envs first when
    the id is not known and that package is installed."""
    if env_id not in gymnasium.registry:
        try:
            import gymnasium_robotics

            gymnasium.register_envs(gymnasium_robotics)
        except ImportError:
            pass
    if env_id not in gymnasium.registry:
        known = ", ".join(variants())
        raise ValueError(
            f"unknown env `{env_id}`: neither a PointEnv variant ({known}), a map file "
            "(.toml), nor a registered Gymnasium id"
        )
    return gymnasium.make(env_id, **kwargs)


def _gym_env(env: Any, env_kwargs: Optional[dict]) -> tuple[Any, str, str]:
    """The env object of a Gymnasium env given as an id or an object, its id (or class name)
    and the keyword arguments it was made with, as JSON."""
    if isinstance(env, str):
        kwargs = dict(env_kwargs or {})
        return _make(env, kwargs), env, json.dumps(kwargs, sort_keys=True, default=repr)
    if env_kwargs:
        raise ValueError("env_kwargs= goes with an env id; this env is already made")
    spec = getattr(env, "spec", None)
    if spec is not None:
        kwargs = json.dumps(dict(spec.kwargs), sort_keys=True, default=repr)
        return env, spec.id, kwargs
    return env, type(getattr(env, "unwrapped", env)).__name__, "{}"


def _maze(env: Any) -> Optional[tuple[list[str], float, float, float]]:
    """A Gymnasium-Robotics maze env's map (``env.unwrapped.maze``) for the pictures: its rows
    as ``#`` (wall) and ``.`` (free), its cell size and its centre; ``None`` for other envs."""
    maze = getattr(getattr(env, "unwrapped", env), "maze", None)
    if maze is None or not hasattr(maze, "maze_map"):
        return None
    rows = ["".join("#" if cell == 1 else "." for cell in row) for row in maze.maze_map]
    scale = float(maze.maze_size_scaling)
    return rows, scale, float(maze.x_map_center), float(maze.y_map_center)


def _step_limit(env: Any, max_episode_steps: Optional[int]) -> Optional[int]:
    spec = getattr(env, "spec", None)
    return max_episode_steps or (spec.max_episode_steps if spec is not None else None)


def train(
    agent: str,
    env: Any,
    backend: str = "native",
    out: Optional[PathLike] = None,
    *,
    episodes: Optional[int] = None,
    collect_episodes: Optional[int] = None,
    iterations: Optional[int] = None,
    seed: Optional[int] = None,
    config: Optional[PathLike] = None,
    env_kwargs: Optional[dict] = None,
    max_episode_steps: Optional[int] = None,
    progress: bool = False,
    force: bool = False,
    serve: Union[bool, str] = False,
    on_serve: Optional[Callable[[str], Any]] = None,
    **overrides: Any,
) -> Run:
    """Trains ``agent`` (``"hddpg"`` or ``"hgb"``) on ``env`` as ``hgb train`` does.

    ``env`` is a PointEnv variant or map file, or a Gymnasium goal env: an env object
    (``gymnasium.make("PointMaze_Medium-v3", continuing_task=False)``) or a registered id
    with ``env_kwargs``. A Gymnasium env is stepped from Rust on this thread; its step limit
    is ``env.spec.max_episode_steps`` or ``max_episode_steps``; its collection phase is
    ``collect_episodes`` random episodes of the env itself (by default as many as make
    ``GYM_COLLECT_STEPS`` steps), and it is checkpointed after every episode (``run.
    checkpoint_every``), so that a run whose env raises keeps its last complete episode.

    The keywords are ``hgb train``'s flags; any other keyword is a config field in dotted
    form, as ``--set`` takes it: ``hgb.train("hgb", "empty-mid", **{"ddpg.gamma": 0.98})``.
    The run is written to ``out`` (``runs/AGENT-ENV-seedN`` by default; an existing,
    non-empty one only with ``force``). Ctrl-C stops it after the current episode with a
    checkpoint (``hgb.resume`` or ``hgb train --resume`` continues it) and raises
    ``KeyboardInterrupt``.

    ``serve=True`` (or a loopback ``"host:port"``; ``True`` is ``"127.0.0.1:0"``, a free
    port) serves the run's live view while it trains, as ``hgb train --serve`` does, on a
    Gymnasium env too (its maze's walls, or its goal space); its URL, token included, is
    given to ``on_serve`` (by default printed) once it listens. The page stops with the run.
    """
    if serve is True:
        serve = "127.0.0.1:0"
    elif serve is False:
        serve = None
    elif not isinstance(serve, str):
        raise ValueError(f"serve={serve!r}: True, False or a \"host:port\" address")
    if serve is not None and on_serve is None:
        on_serve = lambda url: print(f"live view: {url}", flush=True)  # noqa: E731
    flags = dict(
        agent=agent,
        backend=backend,
        out=None if out is None else str(out),
        episodes=episodes,
        collect_episodes=collect_episodes,
        iterations=iterations,
        seed=seed,
        config=None if config is None else str(config),
        set=[],
        progress=progress,
        force=force,
        serve=serve,
        on_serve=on_serve,
    )
    if _is_point_env(env):
        if env_kwargs is not None or max_episode_steps is not None:
            raise ValueError(
                "env_kwargs= and max_episode_steps= are for Gymnasium envs; a PointEnv takes "
                "its settings from its variant or map"
            )
        flags["set"] = [f"{key}={_toml(value)}" for key, value in overrides.items()]
        path, summary = _hgb.train(str(env), flags)
        return Run(pathlib.Path(path), json.loads(summary))
    env, env_id, kwargs = _gym_env(env, env_kwargs)
    steps = _step_limit(env, max_episode_steps)
    if collect_episodes is None and steps:
        flags["collect_episodes"] = math.ceil(GYM_COLLECT_STEPS / steps)
    overrides.setdefault("run.checkpoint_every", 1)
    flags["set"] = [f"{key}={_toml(value)}" for key, value in overrides.items()]
    path, summary = _hgb.train_env(env, env_id, kwargs, _maze(env), max_episode_steps, flags)
    return Run(pathlib.Path(path), json.loads(summary))


def resume(
    run_dir: PathLike,
    env: Any = None,
    *,
    max_episode_steps: Optional[int] = None,
    progress: bool = False,
) -> Run:
    """Continues the stopped run on a Gymnasium env in ``run_dir`` from its checkpoint, on
    ``env``, or, without one, on the env its ``config.toml`` records, made again from its id
    and keyword arguments. (A PointEnv run continues with ``hgb train --resume``.)"""
    recorded = _hgb.run_gym_env(str(run_dir))
    if recorded is None:
        raise ValueError(f"{run_dir} is a run on PointEnv: continue it with `hgb train --resume`")
    if env is None:
        env_id, kwargs = recorded
        env = _make(env_id, json.loads(kwargs))
    path, summary = _hgb.resume_env(
        str(run_dir), env, max_episode_steps=max_episode_steps, progress=progress
    )
    return Run(pathlib.Path(path), json.loads(summary))


class Graph(NamedTuple):
    """A run's graph: nodes ``[n, node_dim]`` (``Agent.node``), edges ``[e, 2]`` (rows of
    ``nodes``, from then to) and their weights ``[e]``."""

    nodes: np.ndarray
    edges: np.ndarray
    weights: np.ndarray


class Agent:
    """A finished run's agent (``hgb.load``): its actor, the distance its graph was built
    with, and its graph (HGB-DDPG runs)."""

    def __init__(self, inner: "_hgb.Agent"):
        self._agent = inner
        self._obs_dim, self._goal_dim, self._action_dim, self._node_dim = inner.dims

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

    def node(self, observation: dict) -> np.ndarray:
        """The graph node of a goal-env observation dict: its ``achieved_goal``, then, where
        observations are not goals (PointMaze, AntMaze), its ``observation``. Nodes are what
        ``plan`` starts from, ``distance`` measures from and ``graph`` holds."""
        goal = _f32(observation["achieved_goal"], "achieved_goal").reshape(-1)
        if self._node_dim == self._goal_dim:
            return goal
        return np.concatenate([goal, _f32(observation["observation"], "observation").reshape(-1)])

    def distance(self, a, b):
        """The graph's distance from each node ``a`` (``[..., node_dim]``; see ``node``) to
        each goal ``b`` (``[..., goal_dim]``)."""
        x, shape = _rows(a, self._node_dim, "a")
        y, _ = _rows(b, self._goal_dim, "b")
        d = self._agent.distance(x, y).reshape(shape)
        return float(d) if d.ndim == 0 else d

    def plan(self, start, goal) -> Optional[np.ndarray]:
        """The waypoints from the node ``start`` (see ``node``) to the goal ``goal`` on the
        run's graph, as nodes (``[k, node_dim]``, the one nearest the start first; a
        waypoint's goal is its first ``goal_dim`` numbers), as the run's planner makes it
        (its ``planner.fallback`` included: with ``"nearest"``, towards the node nearest the
        goal when no path reaches it), or ``None`` when it makes none."""
        s, _ = _rows(start, self._node_dim, "start")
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
