#!/usr/bin/env bash
# Times a whole `.ci/run`, step by step, on a fresh clone of this checkout's HEAD:
#
#     scripts/ci-times.sh [CACHE]     # CACHE: the build cache (default: a fresh temp dir)
#
# CACHE must be absent or empty, so the run is cold: the clone builds into CACHE/target and
# installs PyTorch into CACHE/torch-venv, as `.ci/run` does into ~/.cache/hgb on a fresh
# machine. Run it twice on the same CACHE for the warm time. What a cold run also depends on,
# and this script reports rather than clears: whether cargo's registry already holds the
# crates (CARGO_HOME), pip's cache, and whether Chromium and Slurm are installed.
#
# Prints the `step:` lines that `.ci/run` and the test scripts write (scripts/step.sh), the
# whole run's wall time, and keeps the log as CACHE/ci-times.log. Run it on a quiet machine.
set -euo pipefail
cd "$(dirname "$0")/.."
cache="${1:-$(mktemp -d)}"
if [[ -e "$cache" && -n "$(ls -A "$cache")" ]]; then
    echo "ci-times: $cache is not empty; a cold run needs an empty cache" >&2
    exit 1
fi
mkdir -p "$cache"
cache="$(cd "$cache" && pwd)"
clone="$(mktemp -d)/hgb"
git clone --quiet --no-hardlinks . "$clone"
log="$cache/ci-times.log"

registry="${CARGO_HOME:-$HOME/.cargo}/registry/cache"
crates=$( (find "$registry" -name "*.crate" 2>/dev/null || true) | wc -l)
echo "ci-times: $(git rev-parse --short HEAD), cache $cache"
echo "ci-times: before: $crates crates in cargo's registry;" \
    "chromium $(command -v chromium >/dev/null && echo installed || echo absent);" \
    "slurm $(command -v slurmctld >/dev/null && echo installed || echo absent);" \
    "pip cache $( (du -sh "$HOME/.cache/pip" 2>/dev/null || echo "0 empty") | cut -f1)"
start=$SECONDS
status=0
CARGO_TARGET_DIR="$cache/target" HGB_TORCH_VENV="$cache/torch-venv" \
    "$clone/.ci/run" >"$log" 2>&1 || status=$?
wall=$((SECONDS - start))
grep '^step: ' "$log" || true
echo "ci-times: .ci/run exited $status after $wall s ($((wall / 60)) min $((wall % 60)) s)"
rm -rf "$(dirname "$clone")"
exit "$status"
