"""Stable-Baselines3 beside hgb: SB3's DDPG with HerReplayBuffer on hgb.PointEnv, against
hgb's H-DDPG and HGB-DDPG, with the thesis protocol's budget, on the same seeds.

    python bench-suite/python/sb3_compare.py --out bench-suite/results-sb3

For each seed and variant, in order, three runs, each one core (torch.set_num_threads(1);
hgb's native backend is single-threaded):

- ``hddpg`` and ``hgb``: ``hgb.train`` with the SPEC's defaults (3000 collection episodes on
  the collection variant, then 300 training episodes of 200 updates of batch 64);
- ``sb3``: DDPG (``MultiInputPolicy``) with ``HerReplayBuffer`` (its defaults: the future
  strategy, 4 sampled goals), the same networks (256x256, ReLU; tanh times the bound), AdamW
  at 3e-4 with weight decay 0.01, tau 0.005, gamma 0.99, batch 64, a 10,000-transition buffer,
  Ornstein-Uhlenbeck noise (theta 0.15, sigma 0.2, dt 1: the SPEC's eq. 11) reset each
  episode, and 200 gradient steps after each episode. Its warm-up is as many uniformly
  random steps as hgb's collection took for the same seed (``learning_starts``), but on the
  variant itself: SB3 has no collection variant. Then 300 episodes, so 60,000 updates.

The score is the success rate over the 300 training episodes (with exploration noise, as
hgb's), and the wall time the whole run's (collection or warm-up included). Each run's result
is a JSON file under ``--out``; a run whose file exists is not run again, so the sweep can be
stopped and continued, and several processes may share one ``--out`` (start one per core:
each takes a (variant, seed) at a time). At the end, and with ``--table`` alone, ``table.md``
is written: over the seeds all three implementations have finished, mean +- standard error
of the success rate, and the mean wall time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import time
from dataclasses import asdict, dataclass

import numpy as np

VARIANTS = ["empty-mid", "oneline-far", "hooks-mid", "hooks-far"]
IMPLS = ["sb3", "hddpg", "hgb"]


@dataclass(frozen=True)
class Budget:
    """The protocol's budget: the SPEC's by default; smaller for a smoke test."""

    collect_episodes: int = 3000
    episodes: int = 300
    iterations: int = 200


def run_hgb(agent: str, variant: str, seed: int, out: pathlib.Path, budget: Budget) -> dict:
    import hgb

    run = hgb.train(agent, variant, out=out / agent, seed=seed, force=True, **asdict(budget))
    s = run.summary
    return {
        "success_rate": s["success_rate"],
        "wall_seconds": s["wall_seconds"],
        "env_steps": s["collect_steps"] + sum(_steps(run.path)),
        "updates": s["updates"],
        "collect_steps": s["collect_steps"],
    }


def _steps(run_dir: pathlib.Path) -> list[int]:
    import csv

    with open(run_dir / "episodes.csv") as f:
        return [int(r["steps"]) for r in csv.DictReader(f)]


def run_sb3(variant: str, seed: int, warmup_steps: int, budget: Budget) -> dict:
    import torch
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise

    import hgb

    torch.set_num_threads(1)

    class Episodes(BaseCallback):
        """Scores the episodes that start after the warm-up; stops after the budget's."""

        def __init__(self):
            super().__init__()
            self.started_at = 0
            self.successes: list[int] = []
            self.steps: list[int] = []

        def _on_step(self) -> bool:
            if self.locals["dones"][0]:
                if self.started_at >= warmup_steps:
                    self.successes.append(int(self.locals["infos"][0]["is_success"]))
                    self.steps.append(self.num_timesteps - self.started_at)
                self.started_at = self.num_timesteps
            return len(self.successes) < budget.episodes

    env = hgb.PointEnv(variant, seed=seed)
    noise = OrnsteinUhlenbeckActionNoise(
        mean=np.zeros(2), sigma=0.2 * np.ones(2), theta=0.15, dt=1.0
    )
    model = DDPG(
        "MultiInputPolicy",
        env,
        learning_rate=3e-4,
        buffer_size=10_000,
        learning_starts=warmup_steps,
        batch_size=64,
        tau=0.005,
        gamma=0.99,
        train_freq=(1, "episode"),
        gradient_steps=budget.iterations,
        action_noise=noise,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        policy_kwargs={
            "net_arch": [256, 256],
            "optimizer_class": torch.optim.AdamW,
            "optimizer_kwargs": {"weight_decay": 0.01},
        },
        seed=seed,
        device="cpu",
    )
    episodes = Episodes()
    start = time.perf_counter()
    # the callback stops the run; the step budget only bounds it
    steps = env.max_episode_steps
    model.learn(total_timesteps=warmup_steps + (budget.episodes + 1) * steps, callback=episodes)
    wall = time.perf_counter() - start
    if len(episodes.successes) < budget.episodes:
        raise RuntimeError(f"SB3 ran {len(episodes.successes)} episodes, not {budget.episodes}")
    return {
        "success_rate": float(np.mean(episodes.successes)),
        "wall_seconds": wall,
        "env_steps": warmup_steps + sum(episodes.steps),
        "updates": int(model._n_updates),
        "warmup_steps": warmup_steps,
        "successes": episodes.successes,
    }


def mean_se(xs: list[float]) -> str:
    if not xs:
        return "—"
    m = float(np.mean(xs))
    if len(xs) < 2:
        return f"{m:.3f}"
    return f"{m:.3f} ± {float(np.std(xs, ddof=1) / math.sqrt(len(xs))):.3f}"


def table(out: pathlib.Path, variants: list[str], seeds: list[int]) -> str:
    """Per variant, over the seeds all three implementations have finished (so that every
    column is over the same seeds): success rate (mean ± SE) and mean wall time."""
    rows = [
        "| variant | " + " | ".join(f"{i}: success | {i}: wall s" for i in IMPLS) + " | seeds |",
        "|---|" + "---|---|" * len(IMPLS) + "---|",
    ]
    for v in variants:
        done = [
            s for s in seeds
            if all((out / v / f"seed{s}" / f"{i}.json").exists() for i in IMPLS)
        ]
        cells = []
        for impl in IMPLS:
            results = [
                json.loads((out / v / f"seed{s}" / f"{impl}.json").read_text()) for s in done
            ]
            cells.append(mean_se([r["success_rate"] for r in results]))
            walls = [r["wall_seconds"] for r in results]
            cells.append(f"{np.mean(walls):.0f}" if walls else "—")
        rows.append(f"| {v} | " + " | ".join(cells) + f" | {len(done)} of {len(seeds)} |")
    return "\n".join(rows) + "\n"


def claim(job: pathlib.Path) -> bool:
    """Takes a (variant, seed) job for this process, so that several processes (one per core)
    can share one sweep: False while another live process holds it. A holder that died (a
    stopped sweep) leaves its pid behind; that job is taken over."""
    lock = job / "worker.pid"
    while True:
        try:
            with open(lock, "x") as f:
                f.write(str(os.getpid()))
            return True
        except FileExistsError:
            try:
                pid = lock.read_text()
                if pid:  # empty: its holder is between creating and writing it
                    os.kill(int(pid), 0)
                return False
            except (ProcessLookupError, ValueError):
                lock.unlink(missing_ok=True)
            except FileNotFoundError:
                pass


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=pathlib.Path, required=True)
    p.add_argument("--variants", nargs="+", default=VARIANTS)
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    p.add_argument("--table", action="store_true", help="only write table.md from the results")
    for field, default in asdict(Budget()).items():
        p.add_argument(f"--{field.replace('_', '-')}", type=int, default=default,
                       help=f"the protocol's {field} (default {default}; less for a smoke test)")
    args = p.parse_args()
    budget = Budget(args.collect_episodes, args.episodes, args.iterations)
    if not args.table:
        # seed by seed, so that a stopped sweep has every variant at the same depth
        for s in args.seeds:
            for v in args.variants:
                job = args.out / v / f"seed{s}"
                job.mkdir(parents=True, exist_ok=True)
                if not claim(job):
                    continue
                for impl in ["hddpg", "hgb", "sb3"]:
                    result = job / f"{impl}.json"
                    if result.exists():
                        continue
                    if impl == "sb3":
                        warmup = json.loads((job / "hddpg.json").read_text())["collect_steps"]
                        r = run_sb3(v, s, warmup, budget)
                    else:
                        r = run_hgb(impl, v, s, job / "runs", budget)
                    tmp = result.with_suffix(".tmp")
                    tmp.write_text(json.dumps(r, indent=1))
                    tmp.rename(result)
                    print(f"{v} seed {s} {impl}: success {r['success_rate']:.3f}, "
                          f"{r['wall_seconds']:.0f} s, {r['updates']} updates", flush=True)
                (job / "worker.pid").unlink()
    text = table(args.out, args.variants, args.seeds)
    (args.out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
