#!/usr/bin/env python3
"""hgb's planner on top of Stable-Baselines3's SAC + HER on PointMaze, with no retraining
(issue 42): SB3 alone, SB3 + hgb's planner, SB3 + hgb's planner with cleanup on.

    python bench-suite/python/sb3_planner.py --agents bench-suite/results-pointmaze \\
        --out bench-suite/results-sb3-planner --maze Medium --seed 0 \\
        [--episodes 100] [--tau 10 --max-distance 40 --close-enough 10] [--knn K] \\
        [--contenders sb3,sb3+planner,sb3+planner+cleanup]
    python bench-suite/python/sb3_planner.py --out bench-suite/results-sb3-planner --table

The agent is ``pointmaze.py``'s ``sac-her`` job ``AGENTS/MAZE/sac-her/seedN`` (SB3's SAC +
HER with the settings its users use, trained to its full budget: the job's ``result.json``
must exist), its ``model.zip`` and its replay states ``states.npy``; ``--agent DIR`` takes
any such checkpoint instead (an ablation's), writing to ``--out`` itself. The memory:
``hgb.Memory`` over ``hgb.distance.from_sb3(model)`` (the agent's own critic, the lower of
the twin critics, as steps to go), rebuilt from the replay states as hgb's nodes
(``achieved_goal`` then ``observation``); ``--tau``, ``--max-distance``, ``--close-enough``
(in steps), ``--knn`` and ``--max-tries`` (by default ``--max-distance``'s steps) are its thresholds; ``--memory FILE`` takes a memory built before
over the same agent (another run's ``memory.json``) instead of building it, for an ablation of
the planner's options alone (``--close-enough``). Each contender plays the same ``--episodes``
evaluation episodes (the env reset with seeds ``10**6 + i``), SB3's deterministic actions
throughout:

- ``sb3``: the agent alone, heading for the episode's goal;
- ``sb3+planner``: ``hgb.Planner`` with cleanup off (the memory as built, every episode);
- ``sb3+planner+cleanup``: cleanup on, the memory losing the edges it fails to travel over
  the episodes, in order.

Writes ``OUT/MAZE/seedN/planner.json``: per contender the success rate, the mean episode
length (steps to success or the limit) with its standard error, and for the planner's, in
how many episodes the first step localised the start and the goal, in how many a plan was
made at all, and the waypoints reached per episode; the memory's size, with
the thresholds, the agent's env steps and the wall time. ``--table`` writes ``OUT/table.md``
(mean +- s.e. over seeds).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import statistics
import time
from typing import Optional

import numpy as np

import pointmaze

CONTENDERS = ["sb3", "sb3+planner", "sb3+planner+cleanup"]


def episode(env, act, seed: int) -> tuple[bool, int]:
    obs, _ = env.reset(seed=seed)
    steps = 0
    while True:
        obs, _, terminated, truncated, info = env.step(act(obs))
        steps += 1
        if terminated or truncated:
            return bool(info["is_success"]), steps


def evaluate(agent: pathlib.Path, job: pathlib.Path, maze: str, seed: int, episodes: int,
             thresholds: dict, contenders: list[str],
             reuse: Optional[pathlib.Path] = None) -> dict:
    import torch
    from stable_baselines3 import SAC

    import hgb

    torch.set_num_threads(1)
    job.mkdir(parents=True, exist_ok=True)
    progress = json.loads((agent / "progress.json").read_text())
    env = pointmaze.make(maze)
    model = SAC.load(agent / "model.zip", env=env)
    observations = np.load(agent / "states.npy")
    states = np.concatenate([observations[:, :2], observations], axis=1)

    def policy(obs, goal):
        return model.predict({**obs, "desired_goal": goal}, deterministic=True)[0]

    start = time.time()
    if reuse is None:
        memory = hgb.Memory(hgb.distance.from_sb3(model), env=f"PointMaze_{maze}-v3",
                            **thresholds)
        memory.rebuild(states)
    else:
        memory = hgb.Memory.load(reuse, hgb.distance.from_sb3(model), **thresholds)
    built = {"nodes": len(memory), "edges": len(memory.graph.weights),
             "seconds": time.time() - start, "from": str(reuse) if reuse else "replay states"}
    memory.save(job / "memory.json")
    results = {}
    for contender in contenders:
        start = time.time()
        if contender == "sb3":
            act = lambda obs: policy(obs, obs["desired_goal"])  # noqa: E731
            reset = lambda: None  # noqa: E731
        else:
            m = hgb.Memory.load(job / "memory.json", hgb.distance.from_sb3(model), **thresholds)
            planner = hgb.Planner(policy, m, cleanup=contender.endswith("cleanup"))
            act, reset = planner, planner.reset
        wins, lengths, logs = [], [], []
        for i in range(episodes):
            reset()
            won, steps = episode(env, act, 10**6 + i)
            wins.append(won)
            lengths.append(steps)
            if contender != "sb3":
                logs.append(planner.log)
        results[contender] = {"success": float(np.mean(wins)), "length": float(np.mean(lengths)),
                              "length_se": float(np.std(lengths, ddof=1) / len(lengths) ** 0.5),
                              "seconds": time.time() - start}
        if contender != "sb3":
            ends = [log["first_ends"] for log in logs]
            results[contender].update({
                "edges_after": len(m.graph.weights),
                # what the route did: localised at the first step, planned at all, waypoints
                "start_found_first": sum(e is not None and e[0] is not None for e in ends),
                "goal_found_first": sum(e is not None and e[1] is not None for e in ends),
                "episodes_with_a_plan": sum(log["plans"] > 0 for log in logs),
                "waypoints_reached": float(np.mean([log["waypoints_reached"] for log in logs])),
            })
        print(f"{maze} seed {seed} {contender}: {results[contender]}", flush=True)
    record = {"maze": maze, "seed": seed, "agent": str(agent),
              "agent_env_steps": progress["env_steps"], "episodes": episodes,
              "thresholds": thresholds, "memory": built, "results": results,
              "versions": {p: pointmaze.version(p) for p in pointmaze.PACKAGES}}
    (job / "planner.json.tmp").write_text(json.dumps(record, indent=1) + "\n")
    (job / "planner.json.tmp").replace(job / "planner.json")
    return record


def table(out: pathlib.Path) -> str:
    rows = ["| maze | agent env steps | seeds | contender | success | episode length |",
            "|---|---|---|---|---|---|"]
    for maze_dir in sorted(p for p in out.iterdir() if p.is_dir()):
        records = [json.loads(p.read_text()) for p in sorted(maze_dir.glob("seed*/planner.json"))]
        if not records:
            continue
        steps = sorted({r["agent_env_steps"] for r in records})
        for c in CONTENDERS:
            cells = []
            for key in ("success", "length"):
                xs = [r["results"][c][key] for r in records]
                se = statistics.stdev(xs) / len(xs) ** 0.5 if len(xs) > 1 else float("nan")
                cells.append(f"{statistics.mean(xs):.3f} ± {se:.3f}" if key == "success"
                             else f"{statistics.mean(xs):.1f} ± {se:.1f}")
            rows.append(f"| {maze_dir.name} | {', '.join(map(str, steps))} | {len(records)} | "
                        f"{c} | {cells[0]} | {cells[1]} |")
    text = "\n".join(rows) + "\n"
    (out / "table.md").write_text(text)
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--agents", type=pathlib.Path, help="pointmaze.py's --out")
    ap.add_argument("--agent", type=pathlib.Path, help="one agent's checkpoint instead")
    ap.add_argument("--maze", choices=["UMaze", "Medium", "Large"])
    ap.add_argument("--seed", type=int)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--tau", type=float, default=10.0)
    ap.add_argument("--max-distance", type=float, default=40.0)
    ap.add_argument("--close-enough", type=float, default=10.0)
    ap.add_argument("--knn", type=int)
    ap.add_argument("--max-tries", type=int,
                    help="steps towards one waypoint before it is given up (and, with cleanup, "
                         "its edge removed); default: --max-distance rounded up, the longest an "
                         "edge is in the critic's steps (hgb's own default, 5, is PointEnv's "
                         "unit moves: on the ablation agent it made cleanup remove 2,979 edges, "
                         "40 removed 373)")
    ap.add_argument("--contenders", default=",".join(CONTENDERS))
    ap.add_argument("--memory", type=pathlib.Path,
                    help="a memory.json built over the same agent with the same [sgm] "
                         "thresholds, used as it is (for an ablation of planner options)")
    ap.add_argument("--table", action="store_true")
    a = ap.parse_args()
    if a.table:
        print(table(a.out), end="")
        return
    if a.maze is None or a.seed is None or (a.agents is None) == (a.agent is None):
        ap.error("--maze, --seed and one of --agents and --agent (or --table)")
    if a.agent is None:
        agent, job = a.agents / a.maze / "sac-her" / f"seed{a.seed}", a.out / a.maze / f"seed{a.seed}"
        if not (agent / "result.json").exists():
            ap.error(f"{agent}: not trained to its budget (no result.json); pointmaze.py trains it")
    else:
        agent, job = a.agent, a.out
    thresholds = {"tau": a.tau, "max_distance": a.max_distance, "close_enough": a.close_enough}
    if a.knn is not None:
        thresholds["knn"] = a.knn
    thresholds["max_tries"] = a.max_tries if a.max_tries is not None else math.ceil(a.max_distance)
    contenders = a.contenders.split(",")
    if not set(contenders) <= set(CONTENDERS):
        ap.error(f"--contenders: some of {','.join(CONTENDERS)}")
    evaluate(agent, job, a.maze, a.seed, a.episodes, thresholds, contenders, a.memory)


if __name__ == "__main__":
    main()
