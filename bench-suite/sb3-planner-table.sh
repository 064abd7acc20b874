#!/usr/bin/env bash
# The SB3 + planner table (reports/README.md, "results-sb3-planner/"; issue 42): for each maze
# and seed, SB3's SAC + HER trained to its budget by pointmaze.py (resumable: it goes on from
# its last checkpoint, every 20,000 env steps), then sb3_planner.py's three contenders over
# 100 episodes with the thresholds given below, then the table. A job already done is
# skipped, so the script resumes where it stopped; run it niced, in the background, with the
# Python environment of scripts/test-python.sh and stable-baselines3 (python/[sb3]):
#
#   nice -n 19 bench-suite/sb3-planner-table.sh [PLANNER FLAGS...]
#
# One job at a time: on this 2-core machine about 2.5 h per Medium agent and 5 h per Large
# one, and 1-2 h per evaluation.
set -euo pipefail
cd "$(dirname "$0")/.."
agents=bench-suite/results-pointmaze
out=bench-suite/results-sb3-planner
for seed in 0 1 2 3 4; do
    for maze in Medium Large; do
        python bench-suite/python/pointmaze.py --out "$agents" --mazes "$maze" \
            --contenders sac-her --seeds "$seed"
        # (another process may be training it: then it is left for a later pass)
        if [[ -f "$agents/$maze/sac-her/seed$seed/result.json" &&
              ! -f "$out/$maze/seed$seed/planner.json" ]]; then
            python bench-suite/python/sb3_planner.py --agents "$agents" --out "$out" \
                --maze "$maze" --seed "$seed" "$@"
        fi
    done
done
python bench-suite/python/sb3_planner.py --out "$out" --table
