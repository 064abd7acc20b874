#!/usr/bin/env python3
"""hgb beside Stable-Baselines3 on Gymnasium-Robotics' PointMaze (and FetchReach, a second
family), the same env steps each.

    python bench-suite/python/pointmaze.py --out bench-suite/results-pointmaze \\
        [--mazes UMaze,Medium,Large] [--contenders sac-her,ddpg-her,hddpg-her,hgb-critic-her] \\
        [--seeds 0-4] [--steps UMaze=100000] [--table]

Envs: ``PointMaze_{UMaze,Medium,Large}-v3`` with ``continuing_task=False`` (an episode ends
at success; 300, 600 and 800 steps at most), and ``--mazes FetchReach``: ``FetchReach-v4``
(50 steps; MuJoCo below 3.12: gymnasium-robotics 1.4.2's Fetch fails to load on later
versions). Contenders, each on one core
(``torch.set_num_threads(1)``; hgb's native backend is single-threaded):

- ``sac-her``: SB3's SAC with its defaults (learning rate 3e-4, 1,000,000-transition buffer,
  batch 256, tau 0.005, gamma 0.99, one gradient step per env step, 256x256 networks,
  automatic entropy) plus what rl-baselines3-zoo uses for goal envs: ``MultiInputPolicy``,
  ``HerReplayBuffer`` with the ``future`` strategy and ``n_sampled_goal=4``, and 1,000 random
  steps first (``learning_starts``; SB3's default of 100 cannot sample HER before the first
  episode ends, and says so);
- ``ddpg-her``: SB3's DDPG with its defaults (learning rate 1e-3, the same buffer, batch,
  tau, gamma and gradient steps) plus the same, and Gaussian action noise of 0.1 (SB3's DDPG
  has none by default; the zoo's DDPG settings all add it);
- ``hddpg-her`` and ``hgb-critic-her``: ``hgb.train`` (H-DDPG, and HGB-DDPG with the critic's
  distance), both with HER (future, 4), the SPEC's other defaults (200 updates of batch 64
  after each episode), a collection phase of 10,000 random steps, and the env-step budget
  as ``experiment.max_env_steps``.

Every run is wrapped so that SB3 logs success (``info["success"]`` copied to
``info["is_success"]``; hgb reads either). Every ``--eval-every`` env steps (10,000), 20
evaluation episodes with the deterministic policy (hgb: no noise, the planner on, with
cleanup on a copy of the graph); SB3's on an evaluation env reset with the seeds 10**6 + i,
hgb's from its run's evaluation stream, the same episodes at each evaluation of a run.

Per job (``OUT/MAZE/CONTENDER/seedN/``): ``evals.csv`` (``env_steps, success_rate``) and
``result.json`` (the budget, wall time, env steps to 0.8 success: the first evaluation at
or above it, ``null`` if none). A job whose ``result.json`` exists is not run again, and a
job being run is claimed by a ``claim`` file (host and process; taken over when that process
is gone), so several processes may share ``--out`` (start one per core). ``--table`` alone
writes ``table.md`` and ``curves-MAZE.png`` (mean +- s.e. over the seeds every contender has
finished).

SB3 jobs are resumable: every 20,000 env steps they checkpoint ``model.zip``,
``progress.json`` (the evaluations so far) and ``states.npy`` (20,000 replay-buffer
observations, what ``sb3_planner.py`` builds hgb's memory over), and keep the replay buffer
under ``~/.cache/hgb/pointmaze-buffers/``; a job started again on the same machine goes on
from its last checkpoint (SB3's ``load_replay_buffer``; the episode running at the
checkpoint is cut short, so a resumed run is not bit-identical to an unbroken one), and on a
machine without the buffer starts from step 0. Its ``wall_seconds`` counts every session's
training and evaluation.
"""

from __future__ import annotations

import argparse
import csv
import importlib.metadata
import json
import math
import os
import pathlib
import socket
import statistics
import time
from typing import Optional

import gymnasium
import numpy as np

MAZES = {"UMaze": 300, "Medium": 600, "Large": 800, "FetchReach": 50}
STEPS = {"UMaze": 100_000, "Medium": 300_000, "Large": 600_000, "FetchReach": 20_000}
CONTENDERS = ["sac-her", "ddpg-her", "hddpg-her", "hgb-critic-her"]
EVAL_EPISODES = 20
TARGET = 0.8
#: SB3 jobs checkpoint after each evaluation at least this many env steps past the last.
SAVE_EVERY = 20_000
#: Observations a checkpoint keeps from the replay buffer (``states.npy``).
STATES = 20_000
#: Where SB3 jobs keep their replay buffers between sessions (hundreds of MB each).
BUFFERS = pathlib.Path.home() / ".cache/hgb/pointmaze-buffers"
#: Recorded with every result: what made it.
PACKAGES = ["hgb", "stable-baselines3", "torch", "gymnasium", "gymnasium-robotics", "mujoco"]


def make(maze: str) -> gymnasium.Env:
    import gymnasium_robotics

    gymnasium.register_envs(gymnasium_robotics)
    if maze == "FetchReach":
        return IsSuccess(gymnasium.make("FetchReach-v4"))
    return IsSuccess(gymnasium.make(f"PointMaze_{maze}-v3", continuing_task=False))


class IsSuccess(gymnasium.Wrapper):
    """Copies PointMaze's ``info["success"]`` to ``info["is_success"]``, which SB3 logs
    (Fetch's own ``is_success`` is kept)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["is_success"] = bool(info.get("is_success", info.get("success", False)))
        return obs, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)


def sb3_model(algo: str, env: gymnasium.Env, seed: int):
    """SB3's ``sac`` or ``ddpg`` with HER, as the module's docstring says."""
    from stable_baselines3 import DDPG, SAC, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    her = dict(replay_buffer_class=HerReplayBuffer, learning_starts=1000,
               replay_buffer_kwargs=dict(goal_selection_strategy="future", n_sampled_goal=4))
    if algo == "sac":
        return SAC("MultiInputPolicy", env, seed=seed, verbose=0, **her)
    n = env.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(n), 0.1 * np.ones(n))
    return DDPG("MultiInputPolicy", env, seed=seed, verbose=0, action_noise=noise, **her)


def run_sb3(algo: str, maze: str, seed: int, steps: int, every: int,
            job: pathlib.Path) -> tuple[list[tuple[int, float]], float]:
    """Trains in chunks of ``every`` env steps, evaluating after each, and every
    ``SAVE_EVERY`` env steps checkpoints the job (``checkpoint``); a job with a checkpoint
    goes on from it. Returns the evaluations and the wall time over every session."""
    import torch
    from stable_baselines3 import DDPG, SAC

    torch.set_num_threads(1)
    env, eval_env = make(maze), make(maze)
    cache = BUFFERS / job.resolve().relative_to("/")
    progress = job / "progress.json"
    if progress.exists() and (cache / "buffer.pkl").exists():
        state = json.loads(progress.read_text())
        model = {"sac": SAC, "ddpg": DDPG}[algo].load(job / "model.zip", env=env)
        model.load_replay_buffer(cache / "buffer.pkl")
        evals, wall = [tuple(e) for e in state["evals"]], state["wall_seconds"]
        print(f"{job}: going on from {model.num_timesteps} env steps", flush=True)
    else:
        model, evals, wall = sb3_model(algo, env, seed), [], 0.0
    saved = model.num_timesteps
    while model.num_timesteps < steps:
        start = time.time()
        model.learn(total_timesteps=min(every, steps - model.num_timesteps),
                    reset_num_timesteps=False)
        evals.append((model.num_timesteps, sb3_success(model, eval_env)))
        wall += time.time() - start
        if model.num_timesteps - saved >= SAVE_EVERY or model.num_timesteps >= steps:
            checkpoint(model, job, cache, seed, evals, wall)
            saved = model.num_timesteps
    return evals, wall


def checkpoint(model, job: pathlib.Path, cache: pathlib.Path, seed: int, evals, wall: float):
    """Writes, each through a temporary name so that none is half-written: ``model.zip``
    (``SAC.load``/``DDPG.load``), ``states.npy`` (up to ``STATES`` observations drawn
    uniformly from the replay buffer, the generator seeded by the seed: what
    ``sb3_planner.py`` builds its memory over), ``progress.json`` (env steps, evaluations and
    wall time so far), and the replay buffer in ``BUFFERS`` (too large for the results)."""
    cache.mkdir(parents=True, exist_ok=True)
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
    state = {"env_steps": model.num_timesteps, "evals": evals, "wall_seconds": wall}
    (job / "progress.json.tmp").write_text(json.dumps(state) + "\n")
    (job / "progress.json.tmp").replace(job / "progress.json")
    print(f"{job}: {model.num_timesteps} env steps, {wall:.0f} s", flush=True)


def sb3_success(model, env) -> float:
    wins = 0
    for i in range(EVAL_EPISODES):
        obs, _ = env.reset(seed=10**6 + i)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                wins += bool(info["is_success"])
                break
    return wins / EVAL_EPISODES


def run_hgb(contender: str, maze: str, seed: int, steps: int, every: int, out: pathlib.Path):
    import hgb

    agent = "hddpg" if contender == "hddpg-her" else "hgb"
    overrides = {
        "ddpg.her": {"strategy": "future", "k": 4},
        "experiment.max_env_steps": steps,
        "experiment.eval_every_steps": every,
        "experiment.eval_episodes": EVAL_EPISODES,
    }
    if contender == "hgb-critic-her":
        overrides["distance.kind"] = "critic"
    run = hgb.train(agent, make(maze), out=out / "run", seed=seed, episodes=10**6,
                    collect_episodes=math.ceil(10_000 / MAZES[maze]), force=True,
                    **overrides)
    if not (run.path / "evals.csv").exists():  # a budget spent before any evaluation
        return []
    with open(run.path / "evals.csv") as f:
        return [(int(r["env_steps"]), float(r["success_rate"])) for r in csv.DictReader(f)]


def run_job(maze: str, contender: str, seed: int, steps: int, every: int, job: pathlib.Path):
    start = time.time()
    if contender in ("sac-her", "ddpg-her"):
        evals, wall = run_sb3(contender.split("-")[0], maze, seed, steps, every, job)
    else:
        evals = run_hgb(contender, maze, seed, steps, every, job)
        wall = time.time() - start
    with open(job / "evals.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env_steps", "success_rate"])
        w.writerows(evals)
    reached = next((s for s, r in evals if r >= TARGET), None)
    versions = {name: version(name) for name in PACKAGES}
    result = {"maze": maze, "contender": contender, "seed": seed, "env_steps": steps,
              "eval_every": every, "eval_episodes": EVAL_EPISODES, "wall_seconds": wall,
              "final_success": evals[-1][1] if evals else None,
              "steps_to_0.8": reached, "versions": versions}
    tmp = job / "result.json.tmp"
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(job / "result.json")


def version(package: str) -> Optional[str]:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def claim(job: pathlib.Path) -> bool:
    """Claims an unfinished job for this process: a ``claim`` file naming the host and the
    process. A claim whose process is gone (on this host) is stale and taken over, so that a
    run killed with its session goes on in the next one."""
    job.mkdir(parents=True, exist_ok=True)
    if (job / "result.json").exists():
        return False
    me = f"{socket.gethostname()} {os.getpid()}"
    for _ in range(2):
        try:
            fd = os.open(job / "claim", os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            host, _, pid = (job / "claim").read_text().partition(" ")
            if host != socket.gethostname() or alive(int(pid or 0)):
                return False
            (job / "claim").unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(me)
        return True
    return False


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return pid > 0


def table(out: pathlib.Path, mazes, contenders) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = ["| maze | contender | seeds | final success | env steps to 0.8 | wall time (s) |",
             "|---|---|---|---|---|---|"]
    for maze in mazes:
        results = {c: {json.loads(p.read_text())["seed"]: p.parent
                       for p in (out / maze / c).glob("seed*/result.json")}
                   for c in contenders}
        seeds = sorted(set.intersection(*(set(r) for r in results.values()))) if results else []
        fig, ax = plt.subplots(figsize=(6, 4))
        for c in contenders:
            jobs = [results[c][s] for s in seeds]
            if not jobs:
                continue
            res = [json.loads((j / "result.json").read_text()) for j in jobs]
            curves = [list(csv.DictReader(open(j / "evals.csv"))) for j in jobs]
            finals = [r["final_success"] or 0.0 for r in res]
            hit = [r["steps_to_0.8"] for r in res if r["steps_to_0.8"] is not None]
            to08 = (f"{statistics.mean(hit):,.0f} ({len(hit)} of {len(res)})" if hit
                    else f"not reached (0 of {len(res)})")
            lines.append(f"| {maze} | {c} | {len(res)} | {mean_se(finals)} | {to08} | "
                         f"{statistics.mean(r['wall_seconds'] for r in res):,.0f} |")
            n = min(len(cv) for cv in curves)
            if n:
                xs = [int(curves[0][i]["env_steps"]) for i in range(n)]
                ys = np.array([[float(cv[i]["success_rate"]) for i in range(n)] for cv in curves])
                m = ys.mean(axis=0)
                se = ys.std(axis=0, ddof=1) / math.sqrt(len(curves)) if len(curves) > 1 else 0
                ax.plot(xs, m, label=c)
                ax.fill_between(xs, m - se, m + se, alpha=0.2)
        title = "FetchReach-v4" if maze == "FetchReach" else f"PointMaze_{maze}-v3"
        ax.set(title=title, xlabel="env steps", ylabel="success (eval)",
               ylim=(0, 1.05))
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / f"curves-{maze}.png", dpi=100)
        plt.close(fig)
    (out / "table.md").write_text("\n".join(lines) + "\n")


def mean_se(xs):
    if len(xs) < 2:
        return f"{xs[0]:.3f}" if xs else "-"
    return f"{statistics.mean(xs):.3f} ± {statistics.stdev(xs) / math.sqrt(len(xs)):.3f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--mazes", default=",".join(MAZES))
    parser.add_argument("--contenders", default=",".join(CONTENDERS))
    parser.add_argument("--seeds", default="0-4")
    parser.add_argument("--steps", action="append", default=[], metavar="MAZE=N")
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--table", action="store_true")
    args = parser.parse_args()
    mazes, contenders = args.mazes.split(","), args.contenders.split(",")
    budget = dict(STEPS, **{k: int(v) for k, v in (s.split("=") for s in args.steps)})
    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    if not args.table:
        for maze in mazes:
            for seed in seeds:
                for c in contenders:
                    job = args.out / maze / c / f"seed{seed}"
                    if claim(job):
                        try:
                            run_job(maze, c, seed, budget[maze], args.eval_every, job)
                        finally:
                            (job / "claim").unlink()
    table(args.out, mazes, contenders)


if __name__ == "__main__":
    main()
