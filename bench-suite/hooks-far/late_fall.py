#!/usr/bin/env python3
"""Issue 19: why a run's last episodes fail. For each run directory given (run.sh's runs,
with a snapshot per episode): in how many of its last 50 episodes the graph after the
episode still joins that episode's start node to its goal node, the first episode from
which it never does again, and the success rate of the run's own agent, frozen and without
noise (`hgb eval`, 100 episodes), on its graphs after episodes 199, 249 and 299.

    python3 bench-suite/hooks-far/late_fall.py [--hgb target/release/hgb] RUN_DIR...
"""
import argparse
import collections
import json
import pathlib
import subprocess


def joined(snapshot):
    """Whether the snapshot's graph has a path from its episode's start node to its goal."""
    start, goal = snapshot["ends"]
    if start is None or goal is None:
        return False
    out = collections.defaultdict(list)
    for e in snapshot["graph"]["edges"]:
        out[e["from"]].append(e["to"])
    seen, todo = {start}, [start]
    while todo:
        for v in out[todo.pop()]:
            if v not in seen:
                seen.add(v)
                todo.append(v)
    return goal in seen


def frozen_rate(hgb, run, graph):
    got = subprocess.run(
        [hgb, "eval", str(run), "--env", "hooks-far", "--graph", str(graph),
         "--episodes", "100", "--json"],
        check=True, capture_output=True, text=True)
    return json.loads(got.stdout)["success_rate"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hgb", default="target/release/hgb")
    p.add_argument("runs", nargs="+", type=pathlib.Path)
    a = p.parse_args()
    print("| run | joined, episodes 250-299 | cut for good from | success, episodes 250-299 "
          "| frozen on graph 199 | 249 | 299 |")
    print("|---|---|---|---|---|---|---|")
    for run in a.runs:
        snaps = sorted((run / "snapshots").glob("episode-*.json"))
        flags = [joined(json.loads(s.read_text())) for s in snaps]
        cut = next((i for i in range(len(flags)) if not any(flags[i:])), None)
        success = [int(l.split(",")[1]) for l in (run / "episodes.csv").read_text().split()[1:]]
        rates = [frozen_rate(a.hgb, run, run / "snapshots" / f"episode-{e:04d}.json")
                 for e in (199, 249, 299)]
        print(f"| {run} | {sum(flags[250:])} of 50 | {cut if cut is not None else '-'} "
              f"| {sum(success[250:]) / 50:.2f} | " + " | ".join(f"{r:.2f}" for r in rates) + " |")


if __name__ == "__main__":
    main()
