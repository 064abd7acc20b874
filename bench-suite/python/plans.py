#!/usr/bin/env python3
"""What a hooks-far run's snapshots (every 10th episode; not committed) say of its plans,
as one JSON object on stdout: the share of episodes that made a plan and that localised
the start and the goal, the goal's localisation and the graph's pieces snapshot by
snapshot, whose first plan reached the goal's node (not the fallback's) and how far its
last node was from the goal, the share of the graph's edges through a wall, of the plans
that reached the goal's node the success (with a hop through a wall and without) and the
share with such a hop (counted by `hgb graph show --env hooks-far` on the plan as a graph),
the first plan's length, how many nodes each rebuild kept, and where each failed episode
from episode 100 on ended.
bench-suite/learned-preset-ablation.sh writes it as each run's plans.json.

    python3 bench-suite/python/plans.py RUN_DIR HGB
"""

import glob, json, math, re, statistics, subprocess, sys, tempfile, tomllib
episode = lambda f: int(f.rsplit("-", 1)[1].split(".")[0])
snaps = [json.load(open(f)) for f in sorted(glob.glob(sys.argv[1] + "/snapshots/episode-*.json"), key=episode)]
localised = lambda s: bool(s.get("ends")) and s["ends"][1] is not None
with open(sys.argv[1] + "/config.toml", "rb") as f:
    rebuild_every = tomllib.load(f)["experiment"]["graph_reconstruct_freq"]
states = lambda s: {tuple(n["state"]) for n in s["graph"]["nodes"]}
def pieces(graph):  # weakly connected components
    parent = list(range(len(graph["nodes"])))
    def root(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x
    for e in graph["edges"]:
        a, b = (e[0], e[1]) if isinstance(e, list) else (e["from"], e["to"])
        parent[root(a)] = root(b)
    return len({root(i) for i in range(len(parent))})
def end_to_goal(s):
    nodes = s["graph"]["nodes"]
    state = nodes[s["plan"][-1]]
    state = state if isinstance(state, list) else state["state"]
    return math.dist(state[:2], s["goal"])
def wall_crossings(graph):  # edges through a wall of hooks-far, counted by `hgb graph show`
    with tempfile.NamedTemporaryFile("w", suffix=".json") as f:
        json.dump(graph, f)
        f.flush()
        shown = subprocess.run([sys.argv[2], "graph", "show", f.name, "--env", "hooks-far"],
                               capture_output=True, text=True, check=True).stdout
    return int(re.search(r"edges crossing a wall of hooks-far: (\d+)", shown).group(1))
def edges(graph):
    return [(e[0], e[1]) if isinstance(e, list) else (e["from"], e["to"]) for e in graph["edges"]]
def first_plan(s):  # the episode's first plan as a graph of its own: its nodes, its hops
    by_id = {n["id"]: n for n in s["graph"]["nodes"]}
    weight = {(e["from"], e["to"]): e["weight"] for e in s["graph"]["edges"]}
    hops = list(zip(s["plan"], s["plan"][1:]))
    return dict(s["graph"], nodes=[by_id[i] for i in sorted(set(s["plan"]))],
                edges=[{"from": a, "to": b, "weight": weight.get((a, b), 0.0)} for a, b in hops])
def plan_length(s):  # from the episode's start through the plan's nodes, in the arena's units
    by_id = {n["id"]: n["state"][:2] for n in s["graph"]["nodes"]}
    points = [s["trajectory"][0][:2]] + [by_id[i] for i in s["plan"]]
    return sum(math.dist(a, b) for a, b in zip(points, points[1:]))
planned = [s for s in snaps if s["plan"]]
to_goal = [s for s in planned if s["ends"][1] is not None and s["plan"][-1] == s["ends"][1]]
walled = [s for s in to_goal if wall_crossings(first_plan(s)) > 0]
share = lambda ss: sum(s["success"] for s in ss) / len(ss) if ss else None  # that succeeded
print(json.dumps({
    "snapshots": len(snaps),
    "planned": len(planned) / len(snaps),
    "start_localised": sum(bool(s.get("ends")) and s["ends"][0] is not None for s in snaps) / len(snaps),
    "goal_localised": sum(map(localised, snaps)) / len(snaps),
    # snapshot by snapshot (episodes 0, 10, ...): G the goal localised, . not
    "goal_localised_by_snapshot": "".join("G" if localised(s) else "." for s in snaps),
    "graph_pieces_by_snapshot": [pieces(s["graph"]) for s in snaps],
    # the first plan ends at the goal's node: a path joined them (else the fallback's plan)
    "path_to_goal": sum(
        bool(s["plan"]) and s["ends"][1] is not None and s["plan"][-1] == s["ends"][1] for s in snaps
    ) / len(snaps),
    "plan_end_to_goal_median": statistics.median(map(end_to_goal, planned)) if planned else None,
    "nodes_median": statistics.median(len(s["graph"]["nodes"]) for s in snaps),
    # the share of the graph's edges that pass through a wall, snapshot by snapshot
    "wall_crossing_share_by_snapshot": [
        round(wall_crossings(s["graph"]) / len(edges(s["graph"])), 4) if s["graph"]["edges"] else 0
        for s in snaps
    ],
    # of the snapshots whose first plan reached the goal's node: success, and a plan with a
    # hop through a wall; the plan's length from the start (the geodesic from (1, 1) to the
    # goal disk's centre is 25.2)
    "success_with_path_to_goal": share(to_goal),
    "path_to_goal_through_a_wall": len(walled) / len(to_goal) if to_goal else None,
    # success after such a path with a hop through a wall, and after one without
    "success_with_path_through_a_wall": share(walled),
    "success_with_clear_path": share([s for s in to_goal if s not in walled]),
    "plan_length_median": statistics.median(map(plan_length, planned)) if planned else None,
    # at each rebuild with a snapshot 10 episodes before it: [its episode, the nodes in that
    # snapshot, how many of them (by their states) are in the rebuild episode's snapshot]
    "nodes_through_rebuilds": [
        [b["episode"], len(states(a)), len(states(a) & states(b))]
        for a, b in zip(snaps, snaps[1:])
        if b["episode"] % rebuild_every == 0 and b["episode"] - a["episode"] == 10
    ],
    # where the snapshots' failed episodes from episode 100 on ended, (x, y)
    "failure_ends": [[round(v, 2) for v in s["trajectory"][-1][:2]]
                     for s in snaps if s["episode"] >= 100 and not s["success"]],
}))
