#!/usr/bin/env bash
# Issue 45's caps on cleanup's record (planner.max_kept_removals, planner.max_strikes): the
# thesis protocol on hooks-far with presets/hgb-plus.toml, seeds 0-4, with the default caps
# and with caps no run reaches; prints whether each seed's episodes.csv (all but wall time)
# is the same both ways, and the vetoes each run holds at its end.
#
#   bench-suite/caps-ablation.sh [OUT]     (default /tmp/caps-ablation)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/tmp/caps-ablation}"
cargo build --release --quiet
hgb="${CARGO_TARGET_DIR:-target}/release/hgb"
strip() { cut -d, -f1-6,8- "$1"; }  # episodes.csv without wall_seconds (column 7)
for seed in 0 1 2 3 4; do
    for caps in default none; do
        dir="$out/$caps/seed$seed"
        python3 bench-suite/python/finished.py "$dir" && continue # one stopped short starts again
        set=()
        [[ $caps == none ]] && set=(--set planner.max_kept_removals=1000000000 --set planner.max_strikes=1000000000)
        "$hgb" train --agent hgb --env hooks-far --config presets/hgb-plus.toml --seed "$seed" \
            --out "$dir" --quiet --force "${set[@]}"
    done
    if cmp -s <(strip "$out/default/seed$seed/episodes.csv") <(strip "$out/none/seed$seed/episodes.csv"); then
        echo "seed $seed: the same episodes"
    else
        echo "seed $seed: the episodes differ"
    fi
done
python3 bench-suite/python/vetoes_of.py "$out"/*/seed*
