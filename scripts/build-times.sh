#!/usr/bin/env bash
# The two cold builds the guide times (docs/guide/backends.md, "Build times"), each into an empty target directory of its own:
#
#     scripts/build-times.sh [DIR]     # DIR: where the builds go (default: a fresh temp dir)
#
#   default       cargo build --release                  (native and candle)
#   all-backends  scripts/test.sh --no-run               (every backend, the tests' build)
#
# The crates are downloaded first (`cargo fetch`), so that the times are compiling alone.
# Prints each build's wall, user and system seconds (bash's `time`), then its slowest units
# from cargo's `--timings` report (DIR/NAME/cargo-timings/cargo-timing.html): seconds from a
# unit's start to its end, two at a time on 2 cores, so a unit's figure includes its share of
# waiting for the other.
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
    echo "$name: $*"
    local TIMEFORMAT="  %0R s wall, %0U s user, %0S s system"
    time CARGO_TARGET_DIR="$dir/$name" "$@" --timings >"$dir/$name.log" 2>&1 || {
        tail -20 "$dir/$name.log" >&2
        exit 1
    }
    python3 - "$dir/$name/cargo-timings/cargo-timing.html" <<'EOF'
import json, re, sys
html = open(sys.argv[1]).read()
units = json.loads(re.search(r"const UNIT_DATA = (\[.*?\]);\n", html, re.S).group(1))
units.sort(key=lambda u: -u["duration"])
for u in units[:12]:
    print(f"  {u['duration']:6.1f} s  {u['name']} {u['target'].strip()}")
EOF
}

timed default cargo build --release
timed all-backends scripts/test.sh --no-run
