#!/usr/bin/env bash
# Readies a shell for building hgb with the tch (libtorch) backend:
#
#     eval "$(scripts/setup-tch.sh)"          # libtorch for tch: 1.4 GB
#     eval "$(scripts/setup-tch.sh --full)"   # and PyTorch for Python: 4.7 GB
#
# tch 0.26 needs libtorch 2.13.0, which cannot be downloaded on its own here; it is taken from
# PyTorch 2.13.0's wheel on PyPI (on Linux only the CUDA build exists; it runs on the CPU),
# installed into a virtualenv at ${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}.
#
# - By default (slim): the wheel without its dependencies, plus the two CUDA libraries that
#   libtorch_cpu.so loads at start (nvidia-cuda-runtime, nvidia-cuda-cupti). That is all the
#   tch backend builds and runs with. Python cannot `import torch` from it: torch's Python
#   module loads the CUDA build's other libraries (cuDNN, cuBLAS, NCCL, ...).
# - --full: the wheel with every dependency, so that the venv's Python imports torch (the
#   bench suite's PyTorch reference, the Python package's PyTorch test, Stable-Baselines3).
#   A slim venv is completed in place.
#
# Idempotent: nothing is installed when the venv already has what was asked for (a full venv
# serves the slim case too). Progress goes to stderr; stdout carries only the `export` lines,
# for `eval`:
#
#   LIBTORCH          the libtorch inside the wheel, for tch's build (torch-sys)
#   HGB_TORCH_PYTHON  the venv's interpreter, which imports torch (--full only)
#
# No LD_LIBRARY_PATH: hgb's build scripts give the binaries an rpath to libtorch's lib
# directory, and libtorch's libraries find their CUDA neighbours through their own RUNPATH.
#
# Exits non-zero, with the reason on stderr, when Python or its venv module is missing, pip
# fails, or the installed torch does not work.
#
# Environment:
#   HGB_TORCH_VENV  where the virtualenv lives (default: $HOME/.cache/hgb/torch-venv)
#   HGB_PYTHON      the interpreter that creates it (default: python3)
set -euo pipefail

full=0
case "${1:-}" in
    "") ;;
    --full) full=1 ;;
    *)
        # shellcheck disable=SC2016 # the $(...) is for the user to type
        printf 'usage: eval "$(%s [--full])"\n' "$0" >&2
        case "$1" in
            -h | --help) exit 0 ;;
            *) exit 2 ;;
        esac
        ;;
esac

venv="${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}"
python="${HGB_PYTHON:-python3}"
torch_version=2.13.0
# numpy: torch warns at import when it is missing, and the bench suite's reference uses it
# (any version pip finds for the interpreter; it does not touch libtorch).
full_packages=("torch==$torch_version" numpy)
# The slim set, measured: libtorch_cpu.so needs libcudart and libcupti (the versions torch
# 2.13.0's own requirements pin) and nothing else of CUDA's to load and compute on the CPU.
slim_packages=("torch==$torch_version" nvidia-cuda-runtime==13.0.96 nvidia-cuda-cupti==13.0.85)

log() {
    printf 'setup-tch: %s\n' "$*" >&2
}

die() {
    log "error: $*"
    exit 1
}

# Imports torch with the venv's Python, checks its version and that it computes on the CPU,
# and prints the directory of the torch package (the libtorch).
torch_import_dir() {
    "$venv/bin/python" - "$torch_version" 2>/dev/null <<'PY'
import os
import sys

import torch

if torch.__version__.split("+")[0] != sys.argv[1]:
    sys.exit(f"torch {torch.__version__}, not {sys.argv[1]}")
if (torch.ones(2) @ torch.ones(2)).item() != 2.0:
    sys.exit("torch computes wrongly on the CPU")
print(os.path.dirname(torch.__file__))
PY
}

# The directory of the installed torch package, found without importing it, when its version
# is the one tch needs.
torch_files_dir() {
    "$venv/bin/python" - "$torch_version" 2>/dev/null <<'PY'
import importlib.metadata as m
import os
import sys

dist = m.distribution("torch")
if dist.version.split("+")[0] != sys.argv[1]:
    sys.exit(f"torch {dist.version}, not {sys.argv[1]}")
print(os.path.join(str(dist.locate_file("")), "torch"))
PY
}

# libtorch's directory when the venv has what was asked for: an importable torch (--full), or
# a torch whose libtorch_cpu.so and libc10.so load (slim).
torch_dir() {
    if [[ $full == 1 ]]; then
        torch_import_dir
        return
    fi
    local dir lib
    dir="$(torch_files_dir)" || return 1
    for lib in libtorch_cpu.so libc10.so; do
        [[ -f "$dir/lib/$lib" ]] || return 1
        if env -u LD_LIBRARY_PATH ldd "$dir/lib/$lib" | grep -q 'not found'; then
            return 1
        fi
    done
    printf '%s\n' "$dir"
}

if [[ ! -x "$venv/bin/python" ]]; then
    command -v "$python" >/dev/null 2>&1 || die "no Python interpreter '$python' (set HGB_PYTHON)"
    "$python" -c 'import venv, ensurepip' 2>/dev/null ||
        die "$python has no venv module (on Debian/Ubuntu: apt-get install python3-venv)"
    log "creating the virtualenv $venv"
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv "$venv" >&2 || die "could not create the virtualenv $venv"
fi

pip_install() {
    "$venv/bin/python" -m pip install --no-input --disable-pip-version-check "$@" >&2 ||
        die "pip install failed (see above)"
}

if libtorch="$(torch_dir)"; then
    log "torch $torch_version already installed in $venv"
else
    start=$SECONDS
    if [[ $full == 1 ]]; then
        log "installing ${full_packages[*]} with every dependency into $venv (4.7 GB on a first install)"
        pip_install "${full_packages[@]}"
    else
        log "installing ${slim_packages[*]} into $venv without further dependencies (1.4 GB on a first install)"
        pip_install --no-deps "${slim_packages[@]}"
    fi
    libtorch="$(torch_dir)" ||
        die "torch was installed but does not work: try $venv/bin/python -c 'import torch'"
    log "installed in $((SECONDS - start)) s"
fi

[[ -f "$libtorch/lib/libtorch_cpu.so" ]] || die "no libtorch_cpu.so under $libtorch/lib"
[[ -d "$libtorch/include/torch" ]] || die "no libtorch headers under $libtorch/include"
# What a tch binary loads (libtorch_cpu.so, libc10.so) must resolve through the libraries'
# own RUNPATH, without LD_LIBRARY_PATH.
for lib in libtorch_cpu.so libc10.so; do
    if unresolved="$(env -u LD_LIBRARY_PATH ldd "$libtorch/lib/$lib" | grep 'not found')"; then
        die "$lib cannot load: $unresolved"
    fi
done

printf 'export LIBTORCH=%q\n' "$libtorch"
if [[ $full == 1 ]]; then
    printf 'export HGB_TORCH_PYTHON=%q\n' "$venv/bin/python"
fi
