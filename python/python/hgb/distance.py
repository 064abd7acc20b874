"""Distances for ``hgb.Memory`` from agents hgb did not train.

A memory's distance is any callable ``d(a, b)`` on two ``[n, d]`` float32 arrays of states
returning ``n`` distances. ``from_sb3`` makes one from a Stable-Baselines3 goal-conditioned
agent's critic and actor; a PyTorch network of your own works as well, wrapped the same way.
"""

from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np

from . import _hgb

REWARDS = ("zero-one", "minus-one")


def steps_from_q(q: np.ndarray, gamma: float, reward: str, max_steps: float) -> np.ndarray:
    """Steps to go from Q values of a goal-reaching reward, clipped to ``[0, max_steps]``.

    With a reward of -1 per step away from the goal and 0 at it (``"minus-one"``: Fetch's,
    PointEnv's), ``d`` steps to go is ``Q = -(1 - gamma^d) / (1 - gamma)``, so
    ``d = ln(1 + (1 - gamma) Q) / ln(gamma)``, hgb's own (``hgb_core::distance::steps_from_q``).

    With 0 per step away and 1 at the goal (``"zero-one"``: PointMaze's and AntMaze's sparse
    reward), the reward is mapped to -1 per step by subtracting 1, and the agent's ``Q`` with
    it by ``1 / (1 - gamma)``: ``Q' = Q - 1 / (1 - gamma)``, then the formula above, which is
    ``d = ln((1 - gamma) Q) / ln(gamma)``. That is the critic a goal agent trained with SB3's
    ``HerReplayBuffer`` learns even where episodes end at success (``continuing_task=False``):
    a relabelled transition keeps the stored ``done``, so for the goals HER picks the task
    goes on, paying 1 at every step at the goal, ``Q = gamma^d / (1 - gamma)``. (Measured: an
    SB3 SAC + HER agent's ``Q(s, s)`` on PointMaze is about 90 for ``gamma = 0.99``, not 1.)
    """
    if reward not in REWARDS:
        raise ValueError(f"reward {reward!r}: one of {REWARDS} expected")
    q = np.ravel(np.asarray(q, dtype=np.float64))
    if reward == "zero-one":
        q = q - 1.0 / (1.0 - gamma)
    return _hgb.steps_from_q(q.astype(np.float32), float(gamma), float(max_steps))


def _reward_convention(env: Any) -> str:
    """Asks a goal env's ``compute_reward`` what reaching a goal and missing it pay."""
    goal_space = env.observation_space["desired_goal"]
    g = np.zeros(goal_space.shape, dtype=goal_space.dtype)
    far = g + 1e3
    pays = [float(np.ravel(env.env_method("compute_reward", g, x, {})[0])[0]) for x in (g, far)]
    if pays == [1.0, 0.0]:
        return "zero-one"
    if pays == [0.0, -1.0]:
        return "minus-one"
    raise ValueError(f"the env pays {pays[0]} at the goal and {pays[1]} away from it; from_sb3 "
                     f"knows {REWARDS} (pass reward= when the env's reward is one of them)")


def from_sb3(model: Any, *, reward: Optional[str] = None, max_steps: Optional[float] = None,
             device: Optional[str] = None) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The distance of a Stable-Baselines3 SAC, TD3 or DDPG model trained on a goal env
    (``MultiInputPolicy``, as with ``HerReplayBuffer``): for states made by
    ``hgb.memory.node_of`` (``achieved_goal`` then ``observation``), ``d(a, b)`` is the steps
    to go from ``a`` to ``b``'s goal part, from ``Q(a, pi(a, g_b), g_b)`` with the actor's
    deterministic action; of SAC's and TD3's twin critics, the more pessimistic (the lower Q).

    ``reward`` is the env's reward convention (``steps_from_q``): ``"zero-one"`` (0 per
    step, 1 at the goal, the episode ending there) or ``"minus-one"`` (-1 per step, 0 at the
    goal); by default it is asked of the model's env (``compute_reward`` at a goal and away
    from it). ``max_steps`` clips the distance (default: the env's step limit, else 1000).
    One network forward per call, under ``torch.no_grad``.
    """
    import torch

    space = model.observation_space
    try:
        g = space["desired_goal"].shape[0]
        o = space["observation"].shape[0]
    except (KeyError, TypeError) as e:
        raise ValueError("from_sb3: a model of a goal env (Dict observations with observation, "
                         "achieved_goal, desired_goal) expected") from e
    env = model.get_env()
    if reward is None:
        if env is None:
            raise ValueError("from_sb3: the model has no env to ask its reward convention; "
                             f"pass reward= (one of {REWARDS})")
        reward = _reward_convention(env)
    if reward not in REWARDS:
        raise ValueError(f"reward {reward!r}: one of {REWARDS} expected")
    if max_steps is None:
        spec = env.get_attr("spec")[0] if env is not None else None
        max_steps = getattr(spec, "max_episode_steps", None) or 1000
    gamma = float(model.gamma)
    policy = model.policy
    dev = torch.device(device) if device else policy.device

    def distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a, b = np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32)
        if a.ndim != 2 or a.shape[1] != g + o or b.shape != a.shape:
            raise ValueError(f"from_sb3's distance: two [n, {g + o}] arrays (achieved_goal then "
                             f"observation) expected, got {a.shape} and {b.shape}")
        obs = {"observation": torch.as_tensor(a[:, g:], device=dev),
               "achieved_goal": torch.as_tensor(a[:, :g], device=dev),
               "desired_goal": torch.as_tensor(b[:, :g], device=dev)}
        with torch.no_grad():
            actions = policy._predict(obs, deterministic=True)
            qs = policy.critic(obs, actions)
            q = torch.min(torch.cat(qs, dim=1), dim=1).values
        return steps_from_q(q.cpu().numpy(), gamma, reward, max_steps)

    return distance
