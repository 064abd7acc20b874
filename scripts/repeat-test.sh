#!/usr/bin/env bash
# Runs one module of the integration tests (tests/MODULE.rs) N times in a row (release,
# default features) and counts the runs that failed: how a flaky test is shown to be fixed
# (issue 45: the live view's browser test, 50 runs). The binary is built once and run as
# built, so that a build beside the runs does not change what they test. A failing run's log is kept and named;
# the exit status is 0 only when every run passed.
#
#   scripts/repeat-test.sh N MODULE [TEST ARGS...]   e.g. scripts/repeat-test.sh 50 live_browser
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ $# -lt 2 ]]; then
    sed -n '2,8p' "$0" >&2
    exit 2
fi
n="$1"
test="$2"
shift 2
[[ -f "tests/$test.rs" ]] || { echo "no integration test module tests/$test.rs" >&2; exit 1; }
built="$(cargo test --release -p hgb --test integration --no-run 2>&1)"
binary="$(sed -n "s/^ *Executable tests\/main.rs (\(.*\))$/\1/p" <<<"$built")"
[[ -x "$binary" ]] || { echo "$built" >&2; echo "no integration test binary" >&2; exit 1; }
logs="$(mktemp -d)"
failed=0
for i in $(seq 1 "$n"); do
    if "$binary" "$test::" "$@" >"$logs/$i.log" 2>&1; then
        rm "$logs/$i.log"
    else
        failed=$((failed + 1))
        echo "run $i failed: $logs/$i.log"
    fi
done
echo "$test ($binary): $((n - failed)) of $n runs passed"
[[ $failed -eq 0 ]]
