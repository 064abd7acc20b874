"""hgb's map and planner for any agent: ``Memory`` (a Sparse Graphical Memory, Dijkstra over
it, cleanup and rebuilds) over a distance you give, and ``Planner``, which wraps any
goal-conditioned policy into one that follows the memory's waypoints.

The graph, the two-way-consistency insertion, the plans and the cleanups are hgb's Rust code,
the same as ``hgb train`` runs (``hgb_core::memory``); only the distance is yours.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
from typing import Any, Callable, NamedTuple, Optional, Union

import numpy as np

from . import _hgb

PathLike = Union[str, pathlib.Path]

#: A distance: ``d(a, b)`` for ``[n, d]`` float32 arrays of states, ``[n]`` distances back.
Distance = Callable[[np.ndarray, np.ndarray], Any]


class MemoryGraph(NamedTuple):
    """A memory's graph as arrays: node ``ids`` ``[n]``, their ``states`` ``[n, d]``, the
    ``edges`` ``[e, 2]`` as ``(from id, to id)`` and their ``weights`` ``[e]``."""

    ids: np.ndarray
    states: np.ndarray
    edges: np.ndarray
    weights: np.ndarray


def _states(x: Any, what: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float32)
    if a.ndim == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2:
        raise ValueError(f"{what}: a state [d] or states [n, d] expected, got shape {a.shape}")
    return a


def _state(x: Any, what: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float32)
    if a.ndim != 1:
        raise ValueError(f"{what}: one state [d] expected, got shape {a.shape}")
    return a


class Memory:
    """A Sparse Graphical Memory over ``distance`` and a Dijkstra planner on it.

    ``distance(a, b)`` takes two ``[n, d]`` float32 arrays of states and returns the ``n``
    distances ``d(a[i], b[i])`` (any array-like; ``>= 0``, ``inf`` for "unreachable"). It is
    called once per batch: offering a state to a memory of ``N`` nodes is one call of
    ``2 N + 1`` pairs. It may be asymmetric, as a learned distance is.

    ``kind`` says what the distance is: ``"critic"`` (the default: steps to go, as a critic's
    distance; ``hgb.distance.from_sb3`` gives one), or ``"true"`` (a distance in the env's
    units, as PointEnv's euclidean one). It sets the thresholds' defaults, hgb's for that
    kind (``"critic"``: ``tau`` 1, ``max_distance`` 1, ``close_enough`` 0.5, ``clip_twc``;
    ``"true"``: the SPEC's 0.4, 1.0 and 0.5), and is recorded in the saved ``graph.json``
    with ``env`` (a PointEnv variant or a Gymnasium maze id draws over its walls in
    ``hgb view``, ``hgb serve`` and ``hgb render --graph``).

    ``options`` are any fields of hgb's ``[sgm]`` and ``[planner]`` config sections:
    ``tau``, ``max_distance``, ``clip_twc``, ``knn``, ``rebuild_keeps_nodes``,
    ``close_enough``, ``max_tries``, ``keep_removed_after``, ``removals_in_a_row``,
    ``fallback`` (``"goal"`` or ``"nearest"``); see ``docs/guide/configuration.md``.

    A distance that returns the wrong shape, NaN or a negative number, or raises, is a
    ``ValueError`` naming what was wrong (its own exception as the cause), and the memory is
    left as it was.
    """

    def __init__(self, distance: Distance, *, env: str = "custom", kind: str = "critic",
                 **options: Any):
        self._inner = _hgb.Memory(distance, str(env), str(kind), options)

    @classmethod
    def _of(cls, inner: "_hgb.Memory") -> "Memory":
        memory = cls.__new__(cls)
        memory._inner = inner
        return memory

    @classmethod
    def load(cls, path: PathLike, distance: Distance, **options: Any) -> "Memory":
        """The memory saved in ``path`` (a ``graph.json``, also a run's), measuring with
        ``distance``; its ``env`` and ``kind`` are the file's, ``options`` as for a new one.
        The vetoes of cleanups kept for good are not in the file."""
        text = pathlib.Path(path).read_text()
        return cls._of(_hgb.Memory.from_json(distance, text, options))

    def add(self, states: Any) -> np.ndarray:
        """Offers each state (``[d]`` or ``[n, d]``) in turn, the TWC insertion; returns per
        state the id of the node standing for it (the new node, or the node it was redundant
        with), ``-1`` where a veto kept it out."""
        return np.asarray(self._inner.add(_states(states, "states")), dtype=np.int64)

    def rebuild(self, states: Any) -> None:
        """Makes the graph again from ``states`` ``[n, d]``, in order; cleanups kept for good
        (``keep_removed_after``) hold."""
        self._inner.rebuild(_states(states, "states"))

    def plan(self, start: Any, goal: Any) -> Optional[list[int]]:
        """The waypoints from the state ``start`` to the state ``goal`` as node ids (the node
        nearest the start first), or ``None`` when no node is within ``close_enough`` of
        either or no path joins them (head for the goal itself)."""
        return self._inner.plan(_state(start, "start"), _state(goal, "goal"))

    def failed(self, from_id: int, to_id: int) -> list[tuple[int, int]]:
        """Reports that an agent could not travel the edge ``from_id -> to_id`` (cleanup): the
        edge is removed both ways (and with ``keep_removed_after``, counted and kept out of
        later rebuilds); returns the edges removed."""
        return self._inner.failed(int(from_id), int(to_id))

    def state(self, node_id: int) -> np.ndarray:
        """The state of node ``node_id``."""
        return self._inner.state(int(node_id))

    @property
    def graph(self) -> MemoryGraph:
        """The graph as arrays."""
        return MemoryGraph(*self._inner.arrays())

    @property
    def env(self) -> str:
        return self._inner.env

    @property
    def kind(self) -> str:
        return self._inner.kind

    @property
    def options(self) -> dict:
        """Every ``[sgm]`` and ``[planner]`` option in force."""
        return self._inner.options

    def __len__(self) -> int:
        return len(self._inner)

    def to_json(self) -> str:
        """The graph as ``graph.json`` text, as ``hgb graph show`` and ``hgb view`` read it."""
        return self._inner.to_json()

    def save(self, path: PathLike) -> pathlib.Path:
        """Writes the graph to ``path`` as ``graph.json``, through a temporary file in the
        same folder, so that an existing file is replaced whole or not at all."""
        path = pathlib.Path(path)
        text = self.to_json()
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
        return path

    def __repr__(self) -> str:
        edges = len(self.graph.weights)
        return f"hgb.Memory({len(self)} nodes, {edges} edges, env={self.env!r}, kind={self.kind!r})"


def node_of(observation: Any) -> np.ndarray:
    """hgb's state of a Gymnasium goal env's observation: for a dict, its ``achieved_goal``
    then its ``observation`` (as ``hgb train`` makes graph nodes on such envs); an array is
    its own state."""
    if isinstance(observation, dict):
        return np.concatenate([np.ravel(observation["achieved_goal"]),
                               np.ravel(observation["observation"])]).astype(np.float32)
    return np.ravel(np.asarray(observation, dtype=np.float32))


def goal_node_of(observation: Any) -> np.ndarray:
    """The state a memory localises a dict observation's ``desired_goal`` as: the goal, then
    the observation's own part (a distance that reads only the goal part of ``to``, as a
    critic's does, ignores the rest)."""
    if isinstance(observation, dict):
        return np.concatenate([np.ravel(observation["desired_goal"]),
                               np.ravel(observation["observation"])]).astype(np.float32)
    raise ValueError("goal_node_of: a dict observation (observation, achieved_goal, "
                     "desired_goal) expected; pass goal_node= to Planner for another env")


class Planner:
    """Any goal-conditioned policy, following a memory's waypoints.

    ``policy(observation, goal)`` returns an action for the env's ``observation`` (as the env
    gives it) heading for ``goal``. ``planner(observation)`` returns the policy's action
    heading for the current waypoint's goal (its state's first ``goal_dim`` numbers), or the
    observation's ``desired_goal`` when there is no plan or every waypoint is reached:

    - at the episode's first call it localises the state and the goal and plans;
    - it moves on when a waypoint is reached (within ``close_enough`` by the memory's
      distance);
    - past ``max_tries`` steps towards one waypoint it reports the edge as failed to the
      memory (``cleanup``; the memory loses the edge) and plans again;
    - with no plan it heads for the goal itself (or, with ``fallback="nearest"``, along the
      graph first).

    Call ``reset()`` at each episode's start. ``node`` maps an observation to a memory state
    and ``goal_node`` its goal to one (defaults: ``node_of``, ``goal_node_of``); the goal's
    state is made again only when the observation's ``desired_goal`` changes. ``log`` says
    what the episode's route did.

    The distance is taken as fixed within an episode (a trained agent's; hgb's own runner
    trains between episodes): the nodes' distances to the goal are computed once an episode,
    and every step without a plan localises only its start (one batch of ``N`` pairs, not
    ``2 N``). Start a new episode with ``reset()`` after the distance changes.
    """

    def __init__(self, policy: Callable[[Any, np.ndarray], Any], memory: Memory, *,
                 cleanup: bool = True, node: Callable[[Any], np.ndarray] = node_of,
                 goal_node: Callable[[Any], np.ndarray] = goal_node_of):
        self.policy, self.memory, self.cleanup = policy, memory, cleanup
        self.node, self.goal_node = node, goal_node
        self.reset()

    def reset(self) -> None:
        """Starts a new episode: no plan, nothing counted."""
        self._route = _hgb.Route()
        self._started = False
        self._goal: Optional[tuple[bytes, np.ndarray]] = None

    def __call__(self, observation: Any) -> Any:
        here = _state(self.node(observation), "node(observation)")
        memory = self.memory._inner
        if self._started:
            self._route.stepped(memory, here, self.cleanup)
        self._started = True
        key = (np.asarray(observation["desired_goal"], dtype=np.float32).tobytes()
               if isinstance(observation, dict) else None)
        if self._goal is None or key is None or self._goal[0] != key:
            self._goal = (key, _state(self.goal_node(observation), "goal_node(observation)"))
        goal_node = self._goal[1]
        waypoint = self._route.waypoint(memory, here, goal_node, self.cleanup)
        goal = np.asarray(observation["desired_goal"] if isinstance(observation, dict)
                          else goal_node, dtype=np.float32)
        if waypoint is not None:
            goal = memory.state(waypoint)[: goal.shape[-1]]
        return self.policy(observation, goal)

    @property
    def log(self) -> dict:
        """The episode's ``plans``, ``waypoints_reached``, ``removed`` edges, ``first_plan``
        and ``first_ends``: the ``(start, goal)`` node ids the first localisation found
        (``None`` for an end with no node within ``close_enough``)."""
        return self._route.log()
