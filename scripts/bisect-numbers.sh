#!/usr/bin/env bash
# Finds the commit that changed a run's numbers: `git bisect` between GOOD (whose numbers are
# the reference) and BAD, each commit's `hgb` built with the native backend only, the run
# trained for EPISODES episodes from CONFIG (a run's config.toml), and its episodes.csv (all
# but wall time) compared with GOOD's. A commit that does not build is skipped. Runs in a
# scratch worktree and target directory; the repository's own checkout is not touched.
#
#   scripts/bisect-numbers.sh GOOD BAD CONFIG [EPISODES]     (EPISODES: default 3)
#   e.g. scripts/bisect-numbers.sh 35209c5 HEAD \
#            bench-suite/results/jobs/native/indist/hooks-far/hgb/seed0/config.toml
set -euo pipefail
if [[ $# -lt 3 ]]; then
    sed -n '2,10p' "$0" >&2
    exit 2
fi
repo="$(cd "$(dirname "$0")/.." && pwd)"
good="$(git -C "$repo" rev-parse "$1")"
bad="$(git -C "$repo" rev-parse "$2")"
config="$(realpath "$3")"
episodes="${4:-3}"
work="$(mktemp -d /tmp/hgb-bisect.XXXXXX)"
export BISECT_WORK="$work" BISECT_CONFIG="$config" BISECT_EPISODES="$episodes"
export CARGO_TARGET_DIR="$work/target"
cleanup() { git -C "$repo" worktree remove --force "$work/tree" 2>/dev/null || true; }
trap cleanup EXIT
git -C "$repo" worktree add --detach -q "$work/tree" "$good"

# The numbers a commit gives: episodes.csv without its wall_seconds column.
cat >"$work/numbers.sh" <<'SH'
#!/usr/bin/env bash
set -euo pipefail
cargo build --release --quiet --no-default-features -p hgb --bin hgb 2>"$BISECT_WORK/build.log"
rm -rf "$BISECT_WORK/run"
"$CARGO_TARGET_DIR/release/hgb" train --config "$BISECT_CONFIG" --episodes "$BISECT_EPISODES" \
    --out "$BISECT_WORK/run" --force --quiet >/dev/null
python3 - "$BISECT_WORK/run/episodes.csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
for r in rows:
    print(",".join(v for k, v in r.items() if k != "wall_seconds"))
PY
SH
# A commit is good when its numbers are GOOD's; 125 (skip) when it does not build or run.
cat >"$work/check.sh" <<'SH'
#!/usr/bin/env bash
"$BISECT_WORK/numbers.sh" >"$BISECT_WORK/numbers.txt" 2>>"$BISECT_WORK/build.log" || exit 125
echo "$(git rev-parse --short HEAD) $(sed -n 2p "$BISECT_WORK/numbers.txt")" >>"$BISECT_WORK/seen.log"
cmp -s "$BISECT_WORK/numbers.txt" "$BISECT_WORK/reference.txt"
SH
chmod +x "$work/numbers.sh" "$work/check.sh"
cd "$work/tree"
"$work/numbers.sh" >"$work/reference.txt"
git bisect start "$bad" "$good" >/dev/null
git bisect run "$work/check.sh" | grep -v "^running" || true
echo "each commit's episode 1 (all columns but wall time):"
cat "$work/seen.log"
git bisect reset >/dev/null
