#!/usr/bin/env bash
# The two cold builds the README times, each into an empty target directory of its own:
#
#     scripts/build-times.sh [DIR]     # DIR: where the builds go (default: a fresh temp dir)
#
#   default       cargo build --release                  (native and candle)
#   all-backends  scripts/test.sh --no-run               (every backend, the tests' build)
#
# The crates are downloaded first (`cargo fetch`), so that the times are compiling alone.
# Prints each build's wall and CPU seconds, then its slowest units from cargo's `--timings`
# report (DIR/NAME/cargo-timings/cargo-timing.html): seconds from a unit's start to its end,
# two at a time on 2 cores, so a unit's figure includes its share of waiting for the other.
# Run it on a quiet machine: nothing else may use the cores meanwhile.
set -euo pipefail
cd "$(dirname "$0")/.."
dir="${1:-$(mktemp -d)}"
mkdir -p "$dir"
eval "$(scripts/setup-tch.sh --full)"
cargo fetch --quiet

timed() {
    local name="$1"
    shift
    if [[ -e "$dir/$name" ]]; then
        echo "build-times: $dir/$name exists; a cold build needs an empty one" >&2
        exit 1
    fi
    local start end
    start=$(date +%s.%N)
    local before
    before=$(awk '{print $14 + $15 + $16 + $17}' /proc/$$/stat)
    CARGO_TARGET_DIR="$dir/$name" "$@" --timings >"$dir/$name.log" 2>&1 || {
        tail -20 "$dir/$name.log" >&2
        exit 1
    }
    end=$(date +%s.%N)
    local after
    after=$(awk '{print $14 + $15 + $16 + $17}' /proc/$$/stat)
    local hz
    hz=$(getconf CLK_TCK)
    python3 - "$name" "$start" "$end" "$before" "$after" "$hz" \
        "$dir/$name/cargo-timings/cargo-timing.html" <<'EOF'
import json, re, sys
name, start, end, before, after, hz, html = sys.argv[1:]
wall = float(end) - float(start)
cpu = (int(after) - int(before)) / int(hz)
print(f"{name}: {wall // 60:.0f} min {wall % 60:.0f} s wall, {cpu:.0f} CPU-s")
units = json.loads(re.search(r"const UNIT_DATA = (\[.*?\]);\n", open(html).read(), re.S).group(1))
units.sort(key=lambda u: -u["duration"])
for u in units[:12]:
    print(f"  {u['duration']:6.1f} s  {u['name']} {u['target'].strip()}")
EOF
}

timed default cargo build --release
timed all-backends scripts/test.sh --no-run
