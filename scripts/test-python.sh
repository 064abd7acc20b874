#!/usr/bin/env bash
# The Python package's tests (python/tests, pytest). Builds the package from this checkout and
# installs it, with its test extras, into the PyTorch virtualenv of `scripts/setup-tch.sh
# --full` (PyTorch checks the exported weights there), builds the hgb binary that a test
# compares runs with (HGB_BIN), then runs pytest; arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/step.sh
source scripts/step.sh
tch_env="$(step scripts/setup-tch.sh --full)"
eval "$tch_env"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
step "$HGB_TORCH_PYTHON" -m pip install --no-input --disable-pip-version-check --quiet "./python[test]"
step cargo build --release --bin hgb
export HGB_BIN="$CARGO_TARGET_DIR/release/hgb"
step "$HGB_TORCH_PYTHON" -m pytest -q python/tests "$@"
