#!/usr/bin/env python3
"""What an SB3 SAC + HER agent's critic says as a distance (``hgb.distance.from_sb3``), the
numbers behind the thresholds ``sb3_planner.py`` uses (issue 42).

    python bench-suite/python/sb3_distance_check.py --agent DIR --maze Medium [--pairs 20000]

``DIR`` is a checkpoint of ``pointmaze.py``'s (``model.zip``, ``states.npy``). Prints, and
writes to ``DIR/distance-check.json``:

- the raw ``Q(s, s)`` (the lower twin, at the actor's deterministic action, the state's own
  position as the goal) over 2,000 replay states, 10th / 50th / 90th percentiles: near
  ``1 / (1 - gamma)`` for the continuing task's critic, near 1 for the terminal reading;
- ``d(s, s)`` over the same replay states and over the starts of the evaluation episodes
  (the env reset with seeds ``10**6 + i``, ``i < 100``, at rest): how far the critic thinks
  a state is from its own position, what localising a start within ``close_enough`` needs;
- ``d(a, b)`` against the euclidean distance between the positions of ``--pairs`` random
  pairs of replay states, by band of the latter (median and 10th-90th percentiles).
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

import pointmaze

BANDS = [(0.0, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 100.0)]


def percentiles(x) -> list[float]:
    return [round(float(v), 1) for v in np.percentile(x, [10, 50, 90])]


def check(agent: pathlib.Path, maze: str, pairs: int) -> dict:
    import torch
    from stable_baselines3 import SAC

    import hgb

    torch.set_num_threads(1)
    env = pointmaze.make(maze)
    model = SAC.load(agent / "model.zip", env=env)
    d = hgb.distance.from_sb3(model)
    obs = np.load(agent / "states.npy")
    states = np.concatenate([obs[:, :2], obs], axis=1)
    rng = np.random.default_rng(0)
    some = states[rng.choice(len(states), min(2000, len(states)), replace=False)]
    policy = model.policy
    with torch.no_grad():
        o = {"observation": torch.as_tensor(some[:, 2:]),
             "achieved_goal": torch.as_tensor(some[:, :2]),
             "desired_goal": torch.as_tensor(some[:, :2])}
        q = torch.min(torch.cat(policy.critic(o, policy._predict(o, deterministic=True)), 1), 1)
    starts = np.array([hgb.node_of(env.reset(seed=10**6 + i)[0]) for i in range(100)])
    a = states[rng.integers(len(states), size=pairs)]
    b = states[rng.integers(len(states), size=pairs)]
    steps, apart = d(a, b), np.linalg.norm(a[:, :2] - b[:, :2], axis=1)
    out = {
        "agent": str(agent), "gamma": model.gamma,
        "q_self_replay": percentiles(q.values.numpy()),
        "d_self_replay": percentiles(d(some, some)),
        "d_self_starts": percentiles(d(starts, starts)),
        "d_by_euclid": [{"band": band, "pairs": int(m.sum()), "steps": percentiles(steps[m])}
                        for band in BANDS if (m := (apart >= band[0]) & (apart < band[1])).any()],
    }
    (agent / "distance-check.json").write_text(json.dumps(out, indent=1) + "\n")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agent", type=pathlib.Path, required=True)
    ap.add_argument("--maze", choices=["UMaze", "Medium", "Large"], required=True)
    ap.add_argument("--pairs", type=int, default=20_000)
    a = ap.parse_args()
    print(json.dumps(check(a.agent, a.maze, a.pairs), indent=1))


if __name__ == "__main__":
    main()
