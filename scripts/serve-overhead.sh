#!/usr/bin/env bash
# The cost of `hgb train --serve` to the run it watches: one full-protocol HGB-DDPG run
# (the defaults: 3,000 collection and 300 training episodes of 200 updates) without the live view,
# then the same run (same seed, so the same work) with it and PAGES pages open, each an
# event stream read to its end as a browser tab's EventSource reads it (curl -N). Prints the
# wall time of each (summary.json's wall_seconds) and their ratio.
#
# What it measures is the run's side: building each episode's picture, serialising it once,
# sending it to every page. What a browser spends drawing is the page's machine's; on one
# machine a real browser would also compete for its cores, which measures the machine.
#
#   scripts/serve-overhead.sh                 # oneline-mid, seed 0, 10 pages
#   ENV=hooks-mid SEED=3 PAGES=10 scripts/serve-overhead.sh
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=${ENV:-oneline-mid}
SEED=${SEED:-0}
PAGES=${PAGES:-10}
HGB=${HGB:-${CARGO_TARGET_DIR:-target}/release/hgb}
[ -x "$HGB" ] || cargo build --release --bin hgb
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT

run=(train --agent hgb --env "$ENV" --seed "$SEED" --quiet)
wall() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["wall_seconds"])' "$1/summary.json"; }

"$HGB" "${run[@]}" --out "$work/plain" >/dev/null
plain=$(wall "$work/plain")

"$HGB" "${run[@]}" --out "$work/served" --serve >"$work/served.out" &
train=$!
until grep -q '^live view: ' "$work/served.out"; do sleep 0.1; done
url=$(sed -n 's/^live view: //p' "$work/served.out")
events=${url/\/\?token=/\/events?token=}
for i in $(seq "$PAGES"); do
    curl -sN "$events" >"$work/page-$i" &
done
wait "$train"
served=$(wall "$work/served")
bytes=$(du -cb "$work"/page-* | tail -1 | cut -f1)

python3 - "$ENV" "$SEED" "$PAGES" "$plain" "$served" "$bytes" <<'EOF'
import sys
env, seed, pages, plain, served, sent = sys.argv[1], sys.argv[2], int(sys.argv[3]), *map(float, sys.argv[4:])
print(f"HGB-DDPG on {env}, seed {seed}, full protocol, native backend")
print(f"  without --serve:           {plain:8.1f} s")
print(f"  with --serve, {pages:2d} pages:    {served:8.1f} s   ({sent / pages / 1e6:.1f} MB sent to each page)")
print(f"  overhead:                  {100 * (served / plain - 1):+8.1f} %")
EOF
