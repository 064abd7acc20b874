#!/usr/bin/env python3
"""A learned distance's thresholds on PointMaze: graph size, success and wall time as the
thresholds grow (HGB-DDPG, the critic's distance, HER; ``sgm.tau = sgm.max_distance = t``,
``planner.close_enough = t / 2``; 80 training episodes after 10,000 collection steps).

    python bench-suite/python/thresholds.py [--maze UMaze] [--seeds 0] [--t 1,3,5,10] [--out DIR]

Prints a Markdown table, one row per (t, seed): the success rate over the training episodes
and over the last 50, the final graph's nodes and edges, and the run's wall time.
"""
import argparse
import csv
import pathlib
import tempfile

import gymnasium
import gymnasium_robotics

import hgb

gymnasium.register_envs(gymnasium_robotics)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maze", default="UMaze")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--t", default="1,3,5,10")
    parser.add_argument("--episodes", type=int, default=80)
    parser.add_argument("--out", type=pathlib.Path)
    args = parser.parse_args()
    out = args.out or pathlib.Path(tempfile.mkdtemp())
    print("| t | seed | success | last 50 | nodes | edges | wall time (s) |")
    print("|---|---|---|---|---|---|---|")
    for t in [float(x) for x in args.t.split(",")]:
        for seed in [int(s) for s in args.seeds.split(",")]:
            env = gymnasium.make(f"PointMaze_{args.maze}-v3", continuing_task=False)
            overrides = {
                "distance.kind": "critic",
                "ddpg.her": {"strategy": "future", "k": 4},
                "sgm.tau": t,
                "sgm.max_distance": t,
                "planner.close_enough": t / 2,
            }
            run = hgb.train("hgb", env, out=out / f"t{t:g}-seed{seed}", seed=seed,
                            episodes=args.episodes, force=True, **overrides)
            with open(run.path / "episodes.csv") as f:
                last = list(csv.DictReader(f))[-1]
            s = run.summary
            print(f"| {t:g} | {seed} | {s['success_rate']:.3f} | {s['success_rate_last_50']:.2f} "
                  f"| {last['graph_nodes']} | {last['graph_edges']} | {s['wall_seconds']:.0f} |")


if __name__ == "__main__":
    main()
