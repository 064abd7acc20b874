#!/usr/bin/env python3
"""hgb's env steps per second against SB3's on PointMaze, at the same gradient updates per env
step, in one process, the repeats interleaved (issue 41's goal: hgb at least 4x SB3).

    python bench-suite/python/speed_pointmaze.py [--maze UMaze] [--steps 20000] [--repeats 3]

Both are DDPG with HER (future, 4 goals) on ``PointMaze_{maze}-v3`` (``continuing_task=False``),
the same networks (256x256, ReLU), batch 256 and one update per env step, on one thread:

- SB3: ``DDPG("MultiInputPolicy", net_arch=[256, 256], batch_size=256, train_freq=1,
  gradient_steps=1, learning_starts=1000)``, Gaussian noise 0.1, ``learn(steps)``;
- hgb: ``hgb.train("hddpg", ...)`` with ``ddpg.batch_size = 256``,
  ``experiment.updates_per_step = 1`` (after each episode, as many updates as it had steps)
  and ``experiment.max_env_steps = steps``.

Both count their updates; each side's updates per env step are printed beside its rate.

Each side's time is the whole ``learn`` or ``train`` call, collection or warm-up included
(1,000 random steps each). Prints one JSON line per repeat, then the medians.
"""
import argparse
import json
import statistics
import tempfile
import time

import gymnasium
import gymnasium_robotics
import numpy as np

import hgb

gymnasium.register_envs(gymnasium_robotics)
LIMITS = {"UMaze": 300, "Medium": 600, "Large": 800}


def make(maze):
    return gymnasium.make(f"PointMaze_{maze}-v3", continuing_task=False)


def sb3(maze, steps, seed):
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    torch.set_num_threads(1)
    env = make(maze)
    noise = NormalActionNoise(np.zeros(2), 0.1 * np.ones(2))
    model = DDPG("MultiInputPolicy", env, seed=seed, verbose=0, action_noise=noise,
                 batch_size=256, train_freq=1, gradient_steps=1, learning_starts=1000,
                 policy_kwargs=dict(net_arch=[256, 256]),
                 replay_buffer_class=HerReplayBuffer,
                 replay_buffer_kwargs=dict(goal_selection_strategy="future", n_sampled_goal=4))
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    seconds = time.perf_counter() - start
    return {"env_steps": steps, "updates": steps - 1000, "seconds": seconds}


def hgb_run(maze, steps, seed, out):
    start = time.perf_counter()
    run = hgb.train("hddpg", make(maze), out=out, seed=seed, episodes=10**6,
                    collect_episodes=max(1, 1000 // LIMITS[maze]), force=True,
                    **{"ddpg.her": {"strategy": "future", "k": 4}, "ddpg.batch_size": 256,
                       "experiment.updates_per_step": 1.0, "experiment.max_env_steps": steps})
    seconds = time.perf_counter() - start
    s = run.summary
    import csv

    with open(run.path / "episodes.csv") as f:
        env_steps = s["collect_steps"] + sum(int(r["steps"]) for r in csv.DictReader(f))
    return {"env_steps": env_steps, "updates": s["updates"], "seconds": seconds}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maze", default="UMaze")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            h = hgb_run(args.maze, args.steps, r, f"{tmp}/hgb")
            s = sb3(args.maze, args.steps, r)
            rate = {k: v["env_steps"] / v["seconds"] for k, v in (("hgb", h), ("sb3", s))}
            per_step = {k: v["updates"] / v["env_steps"] for k, v in (("hgb", h), ("sb3", s))}
            ratios.append(rate["hgb"] / rate["sb3"])
            print(json.dumps({"repeat": r, "hgb": h, "sb3": s, "env_steps_per_second": rate,
                              "updates_per_env_step": per_step, "ratio": ratios[-1]}))
    print(json.dumps({"maze": args.maze, "steps": args.steps,
                      "median_ratio": statistics.median(ratios)}))


if __name__ == "__main__":
    main()
