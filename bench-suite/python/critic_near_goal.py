#!/usr/bin/env python3
"""What a run's learned distance says near a goal, and at a few lengths elsewhere: the
median over random states of ``d(goal, goal)``, ``d(s, goal)`` for ``s`` within ``radius``
of the goal, and ``d(s, s + r u)`` for unit directions ``u`` and lengths ``r`` (states drawn
in the env's square, walls ignored: two states this close rarely straddle one). A critic that
has forgotten the goal's region puts the goal far from itself. Needs the run's weights
(local, not committed) and the Python package (``pip install`` the wheel, docs/guide/python.md).

    python bench-suite/python/critic_near_goal.py --goal 9.5,9.5 RUN_DIR...
"""

import argparse
import json

import numpy as np

import hgb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--goal", required=True, help="x,y")
    ap.add_argument("--radius", type=float, default=0.5)
    ap.add_argument("--states", type=int, default=2000)
    args = ap.parse_args()
    goal = np.array([float(v) for v in args.goal.split(",")], dtype=np.float32)
    rng = np.random.default_rng(0)
    n = args.states
    u = rng.normal(size=(n, 2)).astype(np.float32)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    s = rng.uniform(0.5, 9.5, size=(n, 2)).astype(np.float32)
    g = np.repeat(goal[None], n, axis=0)
    near = g + rng.uniform(0, args.radius, size=(n, 1)).astype(np.float32) * u
    for run in args.runs:
        d = hgb.load(run).distance
        row = {
            "run": run,
            "goal_to_goal": float(np.median(d(g, g))),
            "near_goal_to_goal": float(np.median(d(near, g))),
        }
        for r in (0.5, 1.0, 2.0):
            row[f"at_{r}"] = float(np.median(d(s, s + r * u)))
        print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}))


if __name__ == "__main__":
    main()
