#!/usr/bin/env bash
# Every test, on every backend: readies libtorch for the tch backend and PyTorch for Python
# (scripts/setup-tch.sh --full: a PyTorch 2.13.0 virtualenv, 4.7 GB on first use), runs the
# workspace's tests with all backends compiled in, then the Python package's tests
# (scripts/test-python.sh). Arguments filter the Rust tests (`scripts/test.sh conformance`) and
# skip the Python ones. Without tch, `cargo test --release` tests the default build.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/step.sh
source scripts/step.sh
tch_env="$(step scripts/setup-tch.sh --full)"
eval "$tch_env"
# hgb-python is Python's to test (scripts/test-python.sh); cargo would otherwise run its empty
# test binary under a name filter, and that binary has no rpath to libtorch.
step cargo test --release --workspace --exclude hgb-python --features all-backends "$@"
if [[ $# -eq 0 ]]; then
    step scripts/test-python.sh
fi
