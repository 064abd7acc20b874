#!/usr/bin/env bash
# The soak (issue 45; docs/guide/reliability.md, "What a long run holds"): 5,000 training
# episodes of HGB-DDPG with presets/hgb-plus.toml on hooks-far, with the true distance and
# again with the critic's, each under a live view read by 10 clients that drop and reopen it
# at random and a hand edit from its API every 100 episodes, sampled every 100 episodes
# (scripts/soak.py), then the same run without the live view, replaying its edits, compared.
#
#   scripts/soak.sh [OUT] [KIND...]     (default bench-suite/results-soak, true critic)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-bench-suite/results-soak}"
shift || true
kinds=("$@")
[[ ${#kinds[@]} -eq 0 ]] && kinds=(true critic)
cargo build --release --quiet
for kind in "${kinds[@]}"; do
    python3 scripts/soak.py --out "$out/$kind" --kind "$kind" --episodes 5000 \
        --hgb "${CARGO_TARGET_DIR:-target}/release/hgb"
done
