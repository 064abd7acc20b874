#!/usr/bin/env python3
"""Trains the SB3 SAC + HER agents that hgb's planner is put on top of (issue 42), with the
settings of ``pointmaze.py`` (its ``sb3_model``) and its budgets, and keeps what the planner
needs: the model and a sample of the states in its replay buffer.

    python bench-suite/python/sb3_agents.py --out bench-suite/results-sb3-planner \\
        --maze Medium --seed 0 [--steps 300000] [--save-every 25000]

Every ``--save-every`` env steps it writes, atomically, ``OUT/MAZE/seedN/``:

- ``model.zip``: the SB3 model (``SAC.load``);
- ``states.npy``: up to 20,000 observations (``[n, 4]``: x, y, vx, vy) drawn uniformly from
  the replay buffer without replacement, with the generator seeded by the seed;
- ``progress.json``: the env steps done, the budget and the wall time so far.

The replay buffer itself (hundreds of MB) is kept in ``~/.cache/hgb/sb3-agents/`` so that a
run stopped between saves goes on from its last save on the same machine (SB3's
``load_replay_buffer``, ``reset_num_timesteps=False``); on a machine without it, the run
starts again from step 0. A run whose ``progress.json`` has reached its budget is not run
again.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np

import pointmaze

#: Observations kept from the replay buffer for the memory.
STATES = 20_000


def save(model, job: pathlib.Path, cache: pathlib.Path, seed: int, budget: int, wall: float):
    """Writes the job's files, each through a temporary name so that none is half-written."""
    buf = model.replay_buffer
    n = buf.buffer_size if buf.full else buf.pos
    obs = buf.observations["observation"][:n].reshape(-1, buf.observations["observation"].shape[-1])
    pick = np.random.default_rng(seed).choice(len(obs), min(STATES, len(obs)), replace=False)
    with open(job / "states.npy.tmp", "wb") as f:
        np.save(f, obs[np.sort(pick)].astype(np.float32))
    (job / "states.npy.tmp").replace(job / "states.npy")
    model.save(job / "model.tmp.zip")
    (job / "model.tmp.zip").replace(job / "model.zip")
    model.save_replay_buffer(cache / "buffer.tmp.pkl")
    (cache / "buffer.tmp.pkl").replace(cache / "buffer.pkl")
    progress = {"env_steps": model.num_timesteps, "budget": budget, "wall_seconds": wall,
                "seed": seed, "versions": {p: pointmaze.version(p) for p in pointmaze.PACKAGES}}
    (job / "progress.json.tmp").write_text(json.dumps(progress, indent=1) + "\n")
    (job / "progress.json.tmp").replace(job / "progress.json")


def train(out: pathlib.Path, maze: str, seed: int, steps: int, every: int) -> None:
    import torch
    from stable_baselines3 import SAC

    torch.set_num_threads(1)
    job = out / maze / f"seed{seed}"
    job.mkdir(parents=True, exist_ok=True)
    cache = pathlib.Path.home() / ".cache/hgb/sb3-agents" / maze / f"seed{seed}"
    cache.mkdir(parents=True, exist_ok=True)
    env = pointmaze.make(maze)
    progress = json.loads((job / "progress.json").read_text()) if (job / "progress.json").exists() else None
    if progress and progress["env_steps"] >= steps:
        print(f"{job}: done ({progress['env_steps']} env steps)")
        return
    wall = 0.0
    if progress and (cache / "buffer.pkl").exists():
        model = SAC.load(job / "model.zip", env=env)
        model.load_replay_buffer(cache / "buffer.pkl")
        wall = progress["wall_seconds"]
        print(f"{job}: going on from {model.num_timesteps} env steps")
    else:
        model = pointmaze.sb3_model("sac", env, seed)
    while model.num_timesteps < steps:
        start = time.time()
        chunk = min(every, steps - model.num_timesteps)
        model.learn(total_timesteps=chunk, reset_num_timesteps=False)
        wall += time.time() - start
        save(model, job, cache, seed, steps, wall)
        print(f"{job}: {model.num_timesteps} env steps, {wall:.0f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--maze", choices=["UMaze", "Medium", "Large"], required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--steps", type=int, help="env steps (pointmaze.py's budget for the maze)")
    ap.add_argument("--save-every", type=int, default=25_000)
    a = ap.parse_args()
    train(a.out, a.maze, a.seed, a.steps or pointmaze.STEPS[a.maze], a.save_every)


if __name__ == "__main__":
    main()
