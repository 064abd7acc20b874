#!/usr/bin/env bash
# Issue 19: the map or the controller? Two low-level controllers, each frozen and without
# noise (`hgb eval`), on the same hooks-far graphs, the same starts and goals:
#   trained  - the agent of a SPEC-default hooks-far run (run.sh's $RUNS/spec/seedN, after
#              its 300 training episodes on hooks-far);
#   pretrain - an H-DDPG agent trained on empty-close with the same seed (the results
#              suite's config: the out-of-distribution protocol's pretraining run).
# The graphs: the hooks-far run's own, as its snapshots hold them after episodes 49, 149 and
# 299. 100 episodes each, cleanup on (as in training). Also each controller alone on
# empty-mid (no walls, on that run's final graph): how well it travels open ground.
#
#   bench-suite/hooks-far/controllers.sh [SEED...]      # seeds 0-4 by default
#
# Needs run.sh's spec runs (RUNS as there); trains the empty-close runs it lacks into
# $RUNS/pretrain/seedN (about 4 minutes each). Writes $RUNS/controllers.csv and copies it to
# bench-suite/results-hooks-far/controllers.csv.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/hooks-far}
HGB=${HGB:-target/release/hgb}
seeds=("$@")
[[ ${#seeds[@]} -gt 0 ]] || seeds=(0 1 2 3 4)
rate() { "$HGB" eval "$@" --episodes 100 --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["success_rate"])'; }
csv=$RUNS/controllers.csv
echo "seed,controller,env,graph_after_episode,success_rate" > "$csv.tmp"
for seed in "${seeds[@]}"; do
  trained=$RUNS/spec/seed$seed
  [[ -f $trained/summary.json ]] || { echo "no finished run $trained: run bench-suite/hooks-far/run.sh spec" >&2; exit 2; }
  pretrain=$RUNS/pretrain/seed$seed
  if [[ ! -f $pretrain/summary.json ]]; then
    "$HGB" train --config "bench-suite/results/jobs/native/indist/empty-close/hddpg/seed$seed/config.toml" \
      --out "$pretrain" --force --quiet
  fi
  for c in trained pretrain; do
    dir=${!c}
    for e in 49 149 299; do
      snap=$(printf '%s/snapshots/episode-%04d.json' "$trained" "$e")
      echo "$seed,$c,hooks-far,$e,$(rate "$dir" --env hooks-far --graph "$snap")" >> "$csv.tmp"
    done
    echo "$seed,$c,empty-mid,299,$(rate "$dir" --env empty-mid --graph "$trained/graph.json")" >> "$csv.tmp"
  done
done
mv "$csv.tmp" "$csv"
mkdir -p bench-suite/results-hooks-far
cp "$csv" bench-suite/results-hooks-far/controllers.csv
python3 - "$csv" <<'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
cells = {}
for r in rows:
    cells.setdefault((r["env"], r["graph_after_episode"], r["controller"]), []).append(float(r["success_rate"]))
n = len({r["seed"] for r in rows})
print(f"Success rate, mean ± SE over {n} seeds (100 episodes each):\n")
print("| env | graph after episode | trained on hooks-far | pretrained on empty-close |")
print("|---|---|---|---|")
for env, e in sorted({(k[0], k[1]) for k in cells}, key=lambda k: (k[0] != "hooks-far", int(k[1]))):
    def cell(c):
        v = cells[(env, e, c)]
        se = statistics.stdev(v) / len(v) ** 0.5 if len(v) > 1 else float("nan")
        return f"{statistics.mean(v):.3f} ± {se:.3f}"
    print(f"| {env} | {e} | {cell('trained')} | {cell('pretrain')} |")
EOF
