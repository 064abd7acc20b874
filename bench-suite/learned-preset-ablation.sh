#!/usr/bin/env bash
# Issue 43's first diagnosis: why presets/hgb-plus.toml with the critic's distance
# (`distance.kind=critic`, HER from the preset) fails hooks-far, where the same critic with
# the SPEC's other defaults reaches 0.107 (results-learned/critic-her) and the preset with
# the true distance 0.659 (results-hooks-far/plus4). The thesis protocol on hooks-far
# (3,000 collection episodes, 300 training episodes, a rebuild every 50), one arm per
# explanation, each the preset with the critic and one change:
#
#   plus       no change                                             seeds 0-9
#   reservoir  sgm.rebuild_from=reservoir (rebuilds offer a uniform sample of every state
#              the run stored, the collection's included, not the buffer's last 10,000: the
#              first graph, made by the untrained critic, has one node, and the buffer
#              then holds only the states near the start)           seeds 0-9
#   max2       sgm.max_distance=2.0 (edges up to 2 steps: the fragmentation the soak's graph
#              showed, 133 of 289 nodes isolated)                    seeds 0-4
#   no-keep    sgm.rebuild_keeps_nodes=false (a rebuild offers the kept nodes first, but
#              with a changed critic TWC finds many of them redundant) seeds 0-4
#   close1     planner.close_enough=1.0 (the goal is localised by the critic within 1 step,
#              not 0.5: with hgb-plus the graph often holds a node a few tenths of a unit
#              from the goal that the critic puts further than 0.5 steps)  seeds 0-4
#   no-wt      planner.waypoint_terminal=false (the stored transition no longer ends at a
#              reached waypoint: that flag changes what the critic, here the map's distance,
#              learns)                                               seeds 0-4
#   no-reached planner.reached=distance (a waypoint is reached by the critic's distance
#              alone, not also the env's success test)               seeds 0-4
#   no-fallback planner.fallback=goal (no path: head for the goal, not the nearest node)
#                                                                    seeds 0-4
#   no-removed planner.keep_removed_after=0 planner.removals_in_a_row=false (cleanup's
#              removals come back at every rebuild)                  seeds 0-4
#   spec-her   all five of those at once: the SPEC's defaults with the critic and HER, the
#              control (results-learned/critic-her ran it with an older binary) seeds 0-4
#   add-keep, add-wt, add-reached, add-fallback, add-removed
#              the control with one of the five back (leave one in)  seeds 0-4
#   buffer     ddpg.buffer_capacity=100000 (the replay buffer keeps every transition of the
#              thesis protocol, the collection's too: with 10,000 the critic trains only on the
#              last 100 episodes, and forgets the places the agent stopped reaching, the
#              goal's among them; rebuilds offer the whole buffer)   seeds 0-4
#   buffer-reservoir  buffer with sgm.rebuild_from=reservoir (rebuilds offer a uniform
#              10,000 of every state, as the reservoir arm's: against it, only what the
#              critic trains on differs)                             seeds 0-4
#   spec-her-buffer  the control with the buffer arm's 100,000         seeds 0-4
#   add-fallback-removed  the control with two of the five back: the nearest-node fallback
#              and the kept removals (the preset without either keeps its graph in a few
#              pieces; with both, in ~100)                           seeds 0-4
#   buffer-no-removed  the buffer arm without the kept removals: hgb-plus less the option
#              that tears the critic's graph apart, with the buffer that keeps the goal's
#              region in the critic's training                       seeds 0-9
#   buffer-walls  buffer-no-removed collecting in hooks-far's walls (run.collection_env=
#              training): the SPEC's collection variant has no interior walls, and with
#              100,000 its 13,774 transitions stay in the buffer, teaching the critic that
#              the arena has none (a fifth of its graph's edges cross a wall)  seed 0 (it
#              did not change the share: the explanation was refuted, and the arm stopped)
#   buffer-veto  the buffer arm with the kept removals' places narrowed (sgm.veto_tau=0.05,
#              not tau's 1.0): with tau equal to max_distance, the two ends of an edge are
#              within tau of each other, so one kept removal holds for every edge between
#              two overlapping neighbourhoods of about 2 units (the critic puts every pair
#              within 1 unit at 0.00-0.10 steps, so 0.05 is about 1 unit)   seed 0 (its
#              graph no longer tore, and it did worse than buffer-no-removed: stopped)
#   buffer-random  buffer-no-removed with half of HER's relabelled goals from anywhere in the
#              buffer (ddpg.her.random=0.5): a future goal is always reachable from its
#              transition, so no relabelled pair shows the critic two states a wall keeps
#              apart, and it extrapolates straight through the walls     seeds 0-4
#   buffer-exact  the buffer arm with the kept removals held for their two nodes' very
#              states (sgm.veto_tau=-1.0): the preset keeps its nodes through rebuilds, so
#              a removal kept for good holds while its nodes last, and spreads to no other
#              edge (without kept removals, success in the 10 episodes after each rebuild
#              is about half of that in the 10 before the next)          seeds 0-4
#   buffer-ensemble  buffer-no-removed with three critics, the distance the largest of their
#              three (distance.kind=ensemble, SoRB's pessimism): where they disagree, as
#              they may through a wall none of them has seen, the hop is long   seeds 0-4
#
# no-keep to no-removed leave one of the preset's options out (HER, the sixth, is in the
# control too); the add- arms put one into the control.
#
# Prints per arm, mean ± SE over its seeds: success (all 300 episodes, the last 50, and from
# episode 100 on the 10 episodes after each rebuild and the 10 before the next), the
# final graph's nodes, edges, isolated nodes, weakly connected components and wall-crossing
# edges (`hgb graph show --env hooks-far`, kept as graph-show.txt), and, over the run's
# snapshots (every 10th episode, kept as plans.json): the share of episodes that made a plan
# and that localised the goal, whose plan reached the goal's node (not the fallback's), and
# how far from the goal the plan's last node was (median); of those that reached it, the
# share that succeeded, the share whose plan had a hop through a wall, and the success after
# a plan with one and after a plan with none; the first plan's
# length (median; plans.json also holds the share of the graph's edges through a wall,
# snapshot by snapshot, and where each failed episode from episode 100 on ended); and the
# final critic's distance
# against the geodesic (`hgb distance`, kept as distance.json: Spearman over 10,000 pairs of
# free states, and over those the walls lengthen; distance-map.png: d(s, goal) to the centre
# of hooks-far's goal disk).
# Each run keeps its directory under OUT; finished runs are skipped, so it resumes.
#
#   bench-suite/learned-preset-ablation.sh [--table] [OUT [ARM...]]
#                                  (--table: print the table of the runs finished, train none)
#                                  (default OUT bench-suite/results-learned/preset-ablation;
#                                  ARMs: only these, in this order, seeds in turn)
#   JOBS=2 ...                                       (runs at a time; default 1)
#   SEEDS="1 3" ...                                  (only these seeds, of each arm's)
#   HGB=path/to/hgb ...                              (a binary built before: not rebuilt)
set -euo pipefail
cd "$(dirname "$0")/.."
table_only=false
if [[ "${1:-}" == --table ]]; then
    table_only=true
    shift
fi
out="${1:-bench-suite/results-learned/preset-ablation}"
jobs="${JOBS:-1}"
read -ra seed_list <<<"${SEEDS:-0 1 2 3 4 5 6 7 8 9}"
if [[ -z "${HGB:-}" ]] && ! $table_only; then
    cargo build --release --quiet -p hgb
fi
hgb="${HGB:-${CARGO_TARGET_DIR:-target}/release/hgb}"

declare -A change=(
    [plus]=""
    [reservoir]="sgm.rebuild_from=reservoir"
    [max2]="sgm.max_distance=2.0"
    [close1]="planner.close_enough=1.0"
    [no-keep]="sgm.rebuild_keeps_nodes=false"
    [no-wt]="planner.waypoint_terminal=false"
    [no-reached]="planner.reached=distance"
    [no-fallback]="planner.fallback=goal"
    [no-removed]="planner.keep_removed_after=0 planner.removals_in_a_row=false"
    [buffer]="ddpg.buffer_capacity=100000"
    [buffer-reservoir]="ddpg.buffer_capacity=100000 sgm.rebuild_from=reservoir"
    [buffer-no-removed]="ddpg.buffer_capacity=100000 planner.keep_removed_after=0
        planner.removals_in_a_row=false"
    [buffer-walls]="ddpg.buffer_capacity=100000 planner.keep_removed_after=0
        planner.removals_in_a_row=false run.collection_env=training"
    [buffer-veto]="ddpg.buffer_capacity=100000 sgm.veto_tau=0.05"
    [buffer-exact]="ddpg.buffer_capacity=100000 sgm.veto_tau=-1.0"
    [buffer-ensemble]="ddpg.buffer_capacity=100000 planner.keep_removed_after=0
        planner.removals_in_a_row=false distance.kind=ensemble"
    [buffer-random]="ddpg.buffer_capacity=100000 planner.keep_removed_after=0
        planner.removals_in_a_row=false ddpg.her.random=0.5"
    [spec-her]="sgm.rebuild_keeps_nodes=false planner.waypoint_terminal=false
        planner.reached=distance planner.fallback=goal planner.keep_removed_after=0
        planner.removals_in_a_row=false"
)
declare -A seeds=([plus]=10 [reservoir]=10 [max2]=5 [close1]=5 [no-keep]=5 [no-wt]=5
    [no-reached]=5 [no-fallback]=5 [no-removed]=5 [spec-her]=5 [buffer]=5 [buffer-reservoir]=5
    [buffer-no-removed]=10 [buffer-walls]=1 [buffer-veto]=1 [buffer-random]=5 [buffer-exact]=5 [buffer-ensemble]=5)
arms=(plus reservoir max2 close1 no-keep no-wt no-reached no-fallback no-removed spec-her buffer
    buffer-reservoir buffer-no-removed spec-her-buffer buffer-walls buffer-veto buffer-random buffer-exact buffer-ensemble)
change[spec-her-buffer]="${change[spec-her]} ddpg.buffer_capacity=100000"
change[add-fallback-removed]="sgm.rebuild_keeps_nodes=false planner.waypoint_terminal=false
    planner.reached=distance"
seeds[spec-her-buffer]=5
seeds[add-fallback-removed]=5
arms+=(add-fallback-removed)
for option in keep wt reached fallback removed; do # the control with that option's default back
    others=""
    for assignment in ${change[spec-her]}; do
        [[ " ${change[no-$option]} " == *" $assignment "* ]] || others+=" $assignment"
    done
    change[add-$option]="$others"
    seeds[add-$option]=5
    arms+=("add-$option")
done
if (($# > 1)); then arms=("${@:2}"); fi

run() { # ARM SEED: trains the run unless finished or running (two copies may share OUT)
    local dir="$out/$1/seed$2" set=(--set distance.kind=critic)
    mkdir -p "$out/$1"
    exec 9>"$dir.lock"
    flock -n 9 || return 0
    if ! finished "$dir"; then
        rm -f "$dir"/{graph-show.txt,plans.json,distance.json,distance-map.png,distance-map.svg}
        if [[ -f "$dir/checkpoint.safetensors" ]]; then
            "$hgb" train --resume "$dir" --quiet # a run cut short goes on from its checkpoint
        else
            for assignment in ${change[$1]}; do set+=(--set "$assignment"); done
            "$hgb" train --agent hgb --env hooks-far --config presets/hgb-plus.toml --seed "$2" \
                --out "$dir" --quiet --force "${set[@]}"
        fi
    fi
    describe "$dir"
}

finished() { python3 bench-suite/python/finished.py "$1"; } # DIR: trained every episode

describe() { # DIR: a finished run's graph and plans, in files that are committed
    local dir="$1"
    if [[ ! -f "$dir/graph-show.txt" ]]; then
        "$hgb" graph show "$dir/graph.json" --env hooks-far | grep -v '^  ' >"$dir/graph-show.tmp"
        mv "$dir/graph-show.tmp" "$dir/graph-show.txt"
    fi
    if [[ ! -f "$dir/plans.json" ]]; then
        plans "$dir" >"$dir/plans.tmp" && mv "$dir/plans.tmp" "$dir/plans.json"
    fi
    if [[ ! -f "$dir/distance.json" ]]; then # the final critic against the geodesic
        "$hgb" distance "$dir" --goal 9.5,9.5 >/dev/null # and its map to the goal disk's centre
    fi
}

plans() { # DIR: what the run's snapshots say of its plans (bench-suite/python/plans.py)
    python3 bench-suite/python/plans.py "$1" "$hgb"
}
# Seeds in order across the arms, so that a sweep cut short has every arm's first seeds. A
# run that fails is reported by the table's seed count (its directory has no summary.json).
$table_only || while read -r arm seed; do
    while (($(jobs -rp | wc -l) >= jobs)); do wait -n || true; done
    run "$arm" "$seed" &
done < <(for seed in "${seed_list[@]}"; do
    for arm in "${arms[@]}"; do
        if ((seed < seeds[$arm])); then echo "$arm $seed"; fi
    done
done)
wait || true
for dir in "$out"/*/seed*/; do
    if finished "${dir%/}"; then describe "${dir%/}"; fi
done

python3 - "$out" "${arms[@]}" <<'PY'
import csv, json, pathlib, re, statistics, sys, tomllib
out, arms = pathlib.Path(sys.argv[1]), sys.argv[2:]
def rebuild_stats(d):  # success from episode 100 on: the 10 episodes after a rebuild, the 10 before the next
    every = tomllib.loads((d / "config.toml").read_text())["experiment"]["graph_reconstruct_freq"]
    with open(d / "episodes.csv") as f:
        rows = [(int(r["episode"]), int(r["success"])) for r in csv.DictReader(f) if int(r["episode"]) >= 100]
    after = [s for e, s in rows if e % every < 10]
    before = [s for e, s in rows if e % every >= every - 10]
    return statistics.mean(after), statistics.mean(before)
def graph_stats(d):
    text = (d / "graph-show.txt").read_text()
    nodes, edges = map(int, re.search(r"(\d+) nodes, (\d+) edges", text).groups())
    isolated, comps = map(int, re.search(r"(\d+) isolated nodes, (\d+) weakly", text).groups())
    crossing = int(re.search(r"crossing a wall of \S+: (\d+)", text).group(1))
    return nodes, edges, isolated, comps, crossing
def distance_stats(d):
    p = json.loads((d / "distance.json").read_text())
    return p["spearman_learned_geodesic"], p["spearman_learned_geodesic_detour"]
def plan_stats(d):
    p = json.loads((d / "plans.json").read_text())
    nan = lambda k: float("nan") if p.get(k) is None else p[k]
    return (p["planned"], p["goal_localised"], p["path_to_goal"], nan("plan_end_to_goal_median"),
            nan("success_with_path_to_goal"), nan("path_to_goal_through_a_wall"),
            nan("success_with_path_through_a_wall"), nan("success_with_clear_path"),
            nan("plan_length_median"))
def fmt(xs, digits):  # over the seeds that have the value (a plan stat can be undefined)
    xs = [x for x in xs if x == x]
    if not xs:
        return "—"
    m = statistics.mean(xs)
    if len(xs) < 2:
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ± {statistics.stdev(xs) / len(xs) ** 0.5:.{digits}f}"
cols = ["success", "last 50", "after a rebuild", "before the next", "nodes", "edges", "isolated", "components", "crossing a wall",
        "planned", "goal localised", "a path to the goal's node", "plan's end to goal (units)",
        "success after such a path", "such paths through a wall", "success after one through a wall",
        "after one clear of walls", "first plan's length (units)",
        "critic vs geodesic (Spearman)", "over detours"]
digits = [3, 3, 3, 3, 0, 0, 0, 0, 0, 2, 2, 2, 1, 2, 2, 2, 2, 1, 2, 2]
print("| arm | seeds | " + " | ".join(cols) + " |")
print("|---|---" + "|---" * len(cols) + "|")
for arm in arms:
    rows = []
    for d in sorted((out / arm).glob("seed*")):
        if d.is_dir() and (d / "distance.json").exists():  # describe() wrote it: finished
            s = json.loads((d / "summary.json").read_text())
            rows.append((s["success_rate"], s["success_rate_last_50"], *rebuild_stats(d),
                         *graph_stats(d), *plan_stats(d), *distance_stats(d)))
    if rows:
        cells = [fmt(c, k) for c, k in zip(zip(*rows), digits)]
        print(f"| {arm} | {len(rows)} | " + " | ".join(cells) + " |")
PY
