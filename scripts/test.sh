#!/usr/bin/env bash
# Every test, on every backend: readies libtorch for the tch backend (scripts/setup-tch.sh:
# a PyTorch 2.13.0 virtualenv, 4.7 GB on first use), then runs the workspace's tests with all
# backends compiled in. Without tch, `cargo test --release` tests the default build.
set -euo pipefail
cd "$(dirname "$0")/.."
eval "$(scripts/setup-tch.sh)"
exec cargo test --release --workspace --features all-backends "$@"
