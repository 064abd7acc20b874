# Sourced by .ci/run and the test scripts: `step COMMAND...` runs COMMAND and prints its wall
# seconds on stderr as "step: S s: COMMAND", so that every CI log is timed step by step
# (scripts/ci-times.sh tabulates them). A failing command stops the script as before (set -e).
step() {
    local t0=$SECONDS
    "$@"
    printf 'step: %d s: %s\n' $((SECONDS - t0)) "$*" >&2
}
