#!/usr/bin/env python3
"""What the env bridge costs hgb per env step, beyond the env's own step (issue 41's goal:
at most 5 us).

The env is a goal env whose step does nothing: it returns the same observation dict, reward
and info every time (``Idle``, 1,000-step episodes). Timed, with the repeats interleaved:

- ``env``: a plain Python loop of ``env.step(action)`` over the same number of steps, with a
  ``reset`` every episode: the env's own cost, Python's loop included;
- ``hgb``: ``hgb.train`` (H-DDPG, one training episode of one update) with ``K`` collection
  episodes of the random policy, at two ``K``; the difference of the two wall times over the
  difference of their steps is hgb's cost per collection step: the crossing into Python and
  back (the action's array, the call, reading the observation dict, the info's success) and
  hgb's own bookkeeping of a random step (the action's draw, the replay buffer's push). The
  fixed costs (start-up, the training episode, the files, the checkpoints: the buffer is full
  at both ``K``) cancel.

The result is ``hgb - env`` per step. Prints one JSON line; ``--out FILE`` writes it too.

    python bench-suite/python/crossing.py [--repeats 5] [--out FILE]
"""
import argparse
import json
import platform
import statistics
import tempfile
import time

import gymnasium
import numpy as np
from gymnasium import spaces

import hgb

STEPS = 1000
FEW, MANY = 20, 120


class Idle(gymnasium.Env):
    """A goal env of PointMaze's sizes whose step does nothing."""

    def __init__(self):
        box = lambda n: spaces.Box(-np.inf, np.inf, (n,), np.float64)  # noqa: E731
        self.observation_space = spaces.Dict(
            {"observation": box(4), "achieved_goal": box(2), "desired_goal": box(2)}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._obs = {
            "observation": np.zeros(4),
            "achieved_goal": np.zeros(2),
            "desired_goal": np.full(2, 3.0),
        }
        self._info = {"success": False}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs, {}

    def step(self, action):
        return self._obs, 0.0, False, False, self._info

    def compute_reward(self, achieved_goal, desired_goal, info):
        d = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return (d <= 0.45).astype(np.float64)


def env_alone(episodes):
    env = Idle()
    action = np.zeros(2, np.float32)
    start = time.perf_counter()
    for e in range(episodes):
        env.reset(seed=e)
        for _ in range(STEPS):
            env.step(action)
    return time.perf_counter() - start


def hgb_run(collect_episodes, out):
    start = time.perf_counter()
    hgb.train(
        "hddpg",
        Idle(),
        out=out,
        max_episode_steps=STEPS,
        collect_episodes=collect_episodes,
        episodes=1,
        iterations=1,
        force=True,
    )
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out")
    args = parser.parse_args()
    steps = (MANY - FEW) * STEPS
    env_us, hgb_us = [], []
    with tempfile.TemporaryDirectory() as tmp:
        hgb_run(FEW, f"{tmp}/warm-up")
        for _ in range(args.repeats):
            env_us.append(env_alone(MANY - FEW) / steps * 1e6)
            few, many = hgb_run(FEW, f"{tmp}/few"), hgb_run(MANY, f"{tmp}/many")
            hgb_us.append((many - few) / steps * 1e6)
    result = {
        "python": platform.python_version(),
        "steps": steps,
        "env_us_per_step": env_us,
        "hgb_us_per_step": hgb_us,
        "crossing_us_per_step": [h - e for h, e in zip(hgb_us, env_us)],
        "median_crossing_us": statistics.median(h - e for h, e in zip(hgb_us, env_us)),
    }
    line = json.dumps(result)
    print(line)
    if args.out:
        with open(args.out, "w") as f:
            f.write(line + "\n")


if __name__ == "__main__":
    main()
