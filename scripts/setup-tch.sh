#!/usr/bin/env bash
# Readies a shell for building hgb with the tch (libtorch) backend:
#
#     eval "$(scripts/setup-tch.sh)"
#
# tch 0.26 needs libtorch 2.13.0, which cannot be downloaded on its own here; it is taken from
# PyTorch 2.13.0's wheel on PyPI (on Linux only the CUDA build exists; it runs on the CPU),
# installed with its dependencies into a virtualenv at
# ${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}, so that the venv's Python can `import torch`
# as well (the bench suite's PyTorch reference needs that). A first install downloads about
# 4.7 GB and takes a minute or two.
#
# Idempotent: when the venv's Python imports torch 2.13.0 nothing is installed (a few seconds,
# the time of `import torch`). Progress goes to stderr; stdout carries only the `export` lines,
# for `eval`:
#
#   LIBTORCH          the libtorch inside the wheel, for tch's build (torch-sys)
#   HGB_TORCH_PYTHON  the venv's interpreter, which imports torch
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

if [[ $# -gt 0 ]]; then
    # shellcheck disable=SC2016 # the $(...) is for the user to type
    printf 'usage: eval "$(%s)"\n' "$0" >&2
    case "$1" in
        -h | --help) exit 0 ;;
        *) exit 2 ;;
    esac
fi

venv="${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}"
python="${HGB_PYTHON:-python3}"
torch_version=2.13.0
# numpy: torch warns at import when it is missing, and the bench suite's reference uses it
# (any version pip finds for the interpreter; it does not touch libtorch).
packages=("torch==$torch_version" numpy)

log() {
    printf 'setup-tch: %s\n' "$*" >&2
}

die() {
    log "error: $*"
    exit 1
}

# Imports torch with the venv's Python, checks its version and that it computes on the CPU,
# and prints the directory of the torch package (the libtorch).
torch_dir() {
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

if [[ ! -x "$venv/bin/python" ]]; then
    command -v "$python" >/dev/null 2>&1 || die "no Python interpreter '$python' (set HGB_PYTHON)"
    "$python" -c 'import venv, ensurepip' 2>/dev/null ||
        die "$python has no venv module (on Debian/Ubuntu: apt-get install python3-venv)"
    log "creating the virtualenv $venv"
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv "$venv" >&2 || die "could not create the virtualenv $venv"
fi

if libtorch="$(torch_dir)"; then
    log "torch $torch_version already installed in $venv"
else
    log "installing ${packages[*]} into $venv (about 4.7 GB on a first install)"
    start=$SECONDS
    "$venv/bin/python" -m pip install --no-input --disable-pip-version-check \
        "${packages[@]}" >&2 || die "pip install failed (see above)"
    libtorch="$(torch_dir)" ||
        die "torch was installed but does not import or compute: try $venv/bin/python -c 'import torch'"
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
printf 'export HGB_TORCH_PYTHON=%q\n' "$venv/bin/python"
