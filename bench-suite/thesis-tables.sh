#!/usr/bin/env bash
# The sweep behind bench-suite/reports/results: SPEC §5's four tables, full protocol.
#
#   1. in-distribution, native, 10 seeds            (180 runs)
#   2. out-of-distribution frozen and finetune,
#      native, 5 seeds                              (180 runs, from 5 of the H-DDPG
#                                                   empty-close runs of 1, for both agents)
#   3. in-distribution, every framework backend,
#      2 seeds                                      (36 runs per backend)
#
# then one report over all of it. Each step skips the jobs already finished, so the script
# resumes where it stopped; a job killed mid-run resumes from its checkpoint. One job per
# core. On 2 cores this takes many hours (a native run is about 2 minutes, a framework run
# 2 to 10): run it in the background, or as a Slurm array (slurm-results.sbatch).
#
#   bench-suite/thesis-tables.sh [OUT]     (default: bench-suite/results)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-bench-suite/results}"
eval "$(scripts/setup-tch.sh)"
cargo build --release -p hgb-bench --features all-backends
bench="${CARGO_TARGET_DIR:-target}/release/hgb-bench"

"$bench" results --backends native --protocols indist --seeds 10 --out "$out"
"$bench" results --backends native --protocols ood-frozen,ood-finetune --seeds 5 --out "$out"
"$bench" results --backends candle,burn-ndarray,burn-flex,tch --protocols indist --seeds 2 \
    --out "$out"
"$bench" merge "$out" --out bench-suite/reports/results
