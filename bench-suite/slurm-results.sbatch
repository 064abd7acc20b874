#!/bin/bash
# The results sweep (SPEC §5: 9 variants x {hddpg, hgb} x 10 seeds x 3 protocols) as a Slurm
# job array: task i runs shard i of N (`hgb-bench results --shard i/N`, 0-based). Every job
# writes its own result file, so tasks never share a file, and a task that is resubmitted
# skips the jobs that already finished. Settings, from the environment sbatch is called in
# (sbatch exports it all by default; not through `--export=NAME=VALUE`, which splits values
# at their commas): OUT, BACKENDS, PROTOCOLS, SEEDS, HGB_BENCH (the binary) and EXTRA (more
# options of `hgb-bench results`).
#
#   cargo build --release -p hgb-bench            # once, on a node with the toolchain
#   # from the repository root: the in-distribution runs, then the out-of-distribution ones,
#   # which start from the in-distribution empty-close runs (same backend, agent, seed)
#   id=$(PROTOCOLS=indist sbatch --parsable bench-suite/slurm-results.sbatch)
#   PROTOCOLS=ood-frozen,ood-finetune sbatch --dependency=afterok:$id \
#     bench-suite/slurm-results.sbatch
#   # when every task is done:
#   target/release/hgb-bench merge sweeps/results
#
# (One array over all protocols also works: a job whose pretraining run is not finished
# yet trains a private copy, the same run, at the cost of duplicated work.)
#
# One full-protocol run takes about 2 to 5 minutes on one core (native backend; candle is
# about 2 to 3 times slower): 180 in-distribution runs per backend and 10 seeds, 360
# out-of-distribution ones (shorter when frozen).

#SBATCH --job-name=hgb-results
#SBATCH --array=0-63
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=slurm-%x-%A_%a.out

set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:-64}
OUT=${OUT:-$PWD/sweeps/results}
BACKENDS=${BACKENDS:-native,candle}
PROTOCOLS=${PROTOCOLS:-indist,ood-frozen,ood-finetune}
SEEDS=${SEEDS:-10}
HGB_BENCH=${HGB_BENCH:-target/release/hgb-bench}
# more `hgb-bench results` options, split at spaces (scripts/slurm-smoke.sh: `--quick
# --variants empty-close,oneline-mid`)
read -r -a extra <<<"${EXTRA:-}"

export RAYON_NUM_THREADS=1 CANDLE_NUM_THREADS=1
exec "$HGB_BENCH" results \
  --backends "$BACKENDS" --protocols "$PROTOCOLS" --seeds "$SEEDS" \
  --shard "${SLURM_ARRAY_TASK_ID}/${N}" --jobs 1 \
  --out "$OUT" "${extra[@]}"
