#!/usr/bin/env bash
# Issue 45's shrinking graph: presets/hgb-plus.toml keeps the graph's nodes through every
# rebuild (sgm.rebuild_keeps_nodes), so its graph never shrinks; sgm.kept_node_rebuilds = L
# lets a node go after L rebuilds in a row without its state among the rebuild's (it left
# the 10,000-transition buffer). The thesis protocol on hooks-far, seeds 0-4, kept for good
# and with L = 0 and L = 5; prints each arm's success (all 300 episodes and the last 50) and
# final graph size, mean over the seeds.
#
#   bench-suite/kept-nodes-ablation.sh [OUT]     (default /tmp/kept-nodes-ablation)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/tmp/kept-nodes-ablation}"
cargo build --release --quiet
hgb="${CARGO_TARGET_DIR:-target}/release/hgb"
for arm in forever 0 5; do
    for seed in 0 1 2 3 4; do
        dir="$out/$arm/seed$seed"
        python3 bench-suite/python/finished.py "$dir" && continue # one stopped short starts again
        set=()
        [[ $arm != forever ]] && set=(--set "sgm.kept_node_rebuilds=$arm")
        "$hgb" train --agent hgb --env hooks-far --config presets/hgb-plus.toml --seed "$seed" \
            --out "$dir" --quiet --force "${set[@]}"
    done
done
python3 - "$out" <<'PY'
import csv, json, pathlib, statistics, sys
out = pathlib.Path(sys.argv[1])
print("arm      success  last 50  nodes  edges   (mean of seeds 0-4, ± SE)")
for arm in ["forever", "0", "5"]:
    rows = []
    for seed in range(5):
        d = out / arm / f"seed{seed}"
        s = json.loads((d / "summary.json").read_text())
        last = list(csv.DictReader(open(d / "episodes.csv")))[-1]
        rows.append((s["success_rate"], s["success_rate_last_50"], int(last["graph_nodes"]), int(last["graph_edges"])))
    cols = list(zip(*rows))
    se = lambda xs: statistics.stdev(xs) / len(xs) ** 0.5
    print(f"{arm:8} " + "  ".join(f"{statistics.mean(c):.3f}±{se(c):.3f}" if i < 2 else f"{statistics.mean(c):.0f}" for i, c in enumerate(cols)))
PY
