#!/usr/bin/env bash
# Issue 19's hooks-far runs (in-distribution, native, the results suite's configs): the SPEC
# default and each graph-memory option, seeds 0-9, each run with a snapshot per episode, then
# `hgb diagnose` over each option's runs. One run at a time (one core); resumable: a run
# that trained all its episodes is kept (bench-suite/python/finished.py), an unfinished one
# starts again.
#
#   bench-suite/hooks-far/run.sh [OPTION...]      # all options by default
#   TRAIN=0 bench-suite/hooks-far/run.sh          # only diagnose the finished runs
#
# Runs go to $RUNS (runs/hooks-far by default: about 60 MB a run, with its snapshots); each
# run's config.toml, summary.json, episodes.csv and diagnostics.csv, and each option's
# diagnosis table (diagnosis.md) and plot (diagnosis.svg), are copied to
# bench-suite/results-hooks-far/OPTION/.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS=${RUNS:-runs/hooks-far}
HGB=${HGB:-target/release/hgb}
OUT=bench-suite/results-hooks-far
set_of() {
  case $1 in
    spec) echo "" ;;
    keep) echo "--set planner.keep_removed_after=1" ;;
    keep2) echo "--set planner.keep_removed_after=2" ;;
    reservoir) echo "--set sgm.rebuild_from=reservoir" ;;
    both) echo "--set planner.keep_removed_after=1 --set sgm.rebuild_from=reservoir" ;;
    norebuild) echo "--set experiment.graph_reconstruct_freq=300" ;;
    nearest) echo "--set planner.fallback=nearest" ;;
    keep2-nearest) echo "--set planner.keep_removed_after=2 --set planner.fallback=nearest" ;;
    quiet) echo "--set noise.sigma=0" ;;
    terminal) echo "--set planner.waypoint_terminal=true" ;;
    her) echo "--set ddpg.her={strategy=\"future\",k=4}" ;;
    her-terminal) echo "$(set_of her) $(set_of terminal)" ;;
    her-keep) echo "$(set_of her) $(set_of keep)" ;;
    her-norebuild) echo "$(set_of her) $(set_of norebuild)" ;;
    keepnodes) echo "--set sgm.rebuild_keeps_nodes=true" ;;
    keepnodes-keep2) echo "$(set_of keepnodes) $(set_of keep2)" ;;
    plus2) echo "$(set_of her-terminal) $(set_of keepnodes) $(set_of keep2-nearest)" ;;
    plus2-25) echo "$(set_of plus2) --set experiment.graph_reconstruct_freq=25" ;;
    success) echo "--set planner.reached=success" ;;
    plus3) echo "$(set_of plus2) $(set_of success)" ;;
    inarow) echo "$(set_of keep2) --set planner.removals_in_a_row=true" ;;
    plus4) echo "$(set_of plus3) --set planner.removals_in_a_row=true" ;;
    plus) echo "$(set_of her-terminal) $(set_of reservoir) $(set_of keep2-nearest)" ;;
    *) echo "unknown option $1 (spec, keep, keep2, reservoir, both, norebuild, nearest, keep2-nearest, quiet, terminal, her, her-terminal, her-keep, her-norebuild, plus, keepnodes, keepnodes-keep2, plus2, plus2-25, success, plus3, inarow, plus4)" >&2; exit 2 ;;
  esac
}
options=("$@")
[[ ${#options[@]} -gt 0 ]] || options=(spec keep keep2 reservoir both norebuild nearest keep2-nearest quiet terminal her her-terminal her-keep her-norebuild plus keepnodes keepnodes-keep2 plus2 plus2-25 success plus3 inarow plus4)
for o in "${options[@]}"; do set_of "$o" >/dev/null; done
if [[ ${TRAIN:-1} != 0 ]]; then
  for seed in 0 1 2 3 4 5 6 7 8 9; do
    for o in "${options[@]}"; do
      run=$RUNS/$o/seed$seed
      python3 bench-suite/python/finished.py "$run" && continue
      read -ra flags <<< "$(set_of "$o")"
      "$HGB" train --config "bench-suite/results/jobs/native/indist/hooks-far/hgb/seed$seed/config.toml" \
        "${flags[@]}" --snapshot-every 1 --out "$run" --force --quiet
    done
  done
fi
for o in "${options[@]}"; do
  runs=()
  for run in "$RUNS/$o"/seed*; do
    python3 bench-suite/python/finished.py "$run" && runs+=("$run")
  done
  [[ ${#runs[@]} -gt 0 ]] || continue
  "$HGB" diagnose "${runs[@]}" --window 25 --plot "$RUNS/$o/diagnosis.svg" > "$RUNS/$o/diagnosis.md"
  for run in "${runs[@]}"; do
    mkdir -p "$OUT/$o/$(basename "$run")"
    cp "$run"/{config.toml,summary.json,episodes.csv,diagnostics.csv} "$OUT/$o/$(basename "$run")/"
  done
  cp "$RUNS/$o"/diagnosis.{md,svg} "$OUT/$o/"
done
