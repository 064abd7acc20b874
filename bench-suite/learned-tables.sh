#!/usr/bin/env bash
# The sweeps behind the learned-distance tables (reports/README.md, "learned/ and
# results-learned/"), native, full protocol, each into its own directory under OUT:
#
#   critic-her      HGB-DDPG, distance.kind=critic, HER, in-distribution, 10 seeds   (90 runs)
#   critic          HGB-DDPG, distance.kind=critic, in-distribution, 10 seeds        (90 runs)
#   hddpg-her       H-DDPG, HER, in-distribution, 10 seeds                           (90 runs)
#   ensemble-her    HGB-DDPG, distance.kind=ensemble, HER, in-distribution, 5 seeds  (45 runs)
#   distributional-her  the same with distance.kind=distributional, 5 seeds          (45 runs)
#   critic-her      both agents, out-of-distribution frozen and finetune, 5 seeds    (180 runs,
#                   and the H-DDPG empty-close runs they continue)
#   true-her        both agents, distance.kind=true, HER, out-of-distribution frozen, 5 seeds
#                   (90 runs and their 5 pretraining runs: the control for critic-her's OOD),
#                   and HGB-DDPG finetune on the five walled variants, 5 seeds (25 runs)
#
# The critic-her OOD line uses critic + HER, the best kind in the seed-0 tables; change KIND
# to rerun it with another. Each step skips the jobs already finished (a job with its summary.json), so
# the script resumes where it stopped, and two copies of it may share OUT (each job is locked
# by the process running it). One job per core: on 2 cores, many hours.
#
#   bench-suite/learned-tables.sh [OUT]     (default: bench-suite/results-learned)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-bench-suite/results-learned}"
kind="${KIND:-critic}"
cargo build --release --no-default-features -p hgb -p hgb-bench
bench="${CARGO_TARGET_DIR:-target}/release/hgb-bench"
her='ddpg.her={strategy="future",k=4}'
indist=(results --jobs 2 --backends native --protocols indist)

"$bench" "${indist[@]}" --agents hgb --seeds 10 --set distance.kind=critic --set "$her" \
    --out "$out/critic-her"
"$bench" "${indist[@]}" --agents hgb --seeds 10 --set distance.kind=critic --out "$out/critic"
"$bench" "${indist[@]}" --agents hddpg --seeds 10 --set "$her" --out "$out/hddpg-her"
"$bench" "${indist[@]}" --agents hgb --seeds 5 --set distance.kind=ensemble --set "$her" \
    --out "$out/ensemble-her"
"$bench" "${indist[@]}" --agents hgb --seeds 5 --set distance.kind=distributional --set "$her" \
    --out "$out/distributional-her"
# The OOD jobs start from H-DDPG's indist empty-close runs of the same config and --out,
# which `results` runs first.
"$bench" results --jobs 2 --backends native --protocols ood-frozen,ood-finetune --seeds 5 \
    --set "distance.kind=$kind" --set "$her" --out "$out/$kind-her"
"$bench" results --jobs 2 --backends native --protocols ood-frozen --seeds 5 --set "$her" \
    --out "$out/true-her"
"$bench" results --jobs 2 --backends native --protocols ood-finetune --agents hgb \
    --variants oneline-mid,oneline-far,hooks-close,hooks-mid,hooks-far --seeds 5 --set "$her" \
    --out "$out/true-her"
