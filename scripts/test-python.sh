#!/usr/bin/env bash
# The Python package's tests (python/tests, pytest), against the wheel a user installs:
#
# 1. builds the wheel from this checkout (`pip wheel ./python`: maturin, release, abi3,
#    manylinux-tagged) into $CARGO_TARGET_DIR/wheels;
# 2. installs it, with its test extras, into a new, clean virtualenv, on a PATH without cargo
#    or rustc (so nothing can build from source there);
# 3. gives that virtualenv PyTorch (for the check of the exported weights) from the venv of
#    `scripts/setup-tch.sh --full`, on its path after its own packages, rather than a second
#    4.7 GB install, then the `sb3` extra (Stable-Baselines3, which needs PyTorch);
# 4. builds the hgb binary that tests compare runs with (HGB_BIN) and runs pytest there.
#
# Arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/step.sh
source scripts/step.sh
tch_env="$(step scripts/setup-tch.sh --full)"
eval "$tch_env"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}"
pip_quiet=(--no-input --disable-pip-version-check --quiet)

wheels="$CARGO_TARGET_DIR/wheels"
rm -rf "$wheels"
# pip runs maturin with --compatibility off (a linux_x86_64 tag) unless told otherwise.
MATURIN_PEP517_ARGS="--compatibility manylinux_2_35" \
    step "$HGB_TORCH_PYTHON" -m pip wheel "${pip_quiet[@]}" --no-deps --wheel-dir "$wheels" ./python
wheel=("$wheels"/hgb-*.whl)
echo "test-python: $(basename "${wheel[0]}"), $(du -k "${wheel[0]}" | cut -f1) KiB" >&2

work="$(mktemp -d /tmp/hgb-wheel-test.XXXXXX)"
trap 'rm -rf "$work"' EXIT
no_cargo_path="$(tr ':' '\n' <<<"$PATH" | grep -v '/\.cargo/bin$' | paste -sd:)"
if PATH="$no_cargo_path" command -v cargo >/dev/null; then
    echo "test-python: cargo is still on PATH without ~/.cargo/bin; cannot test the wheel without it" >&2
    exit 1
fi
step "${HGB_PYTHON:-python3}" -m venv "$work/venv"
venv_python="$work/venv/bin/python"
step env PATH="$no_cargo_path" "$venv_python" -m pip install "${pip_quiet[@]}" "${wheel[0]}[test]"
site() { "$1" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'; }
site "$HGB_TORCH_PYTHON" >"$(site "$venv_python")/hgb-torch-venv.pth"
# SB3 (for hgb.distance.from_sb3's tests) needs PyTorch, now on the venv's path
step env PATH="$no_cargo_path" "$venv_python" -m pip install "${pip_quiet[@]}" "${wheel[0]}[sb3]"

step cargo build --release --bin hgb
export HGB_BIN="$CARGO_TARGET_DIR/release/hgb"
# From the work directory, so that `import hgb` cannot find the checkout's python/ sources.
tests="$PWD/python/tests"
cd "$work"
step env PATH="$no_cargo_path" "$venv_python" -m pytest -q -p no:cacheprovider "$tests" "$@"
