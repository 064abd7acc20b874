#!/usr/bin/env bash
# Readies a shell for building hgb with `--features tch` (the hgb-tch backend):
#
#     eval "$(scripts/setup-tch.sh)"              # tch, and `import torch` from the venv
#     eval "$(scripts/setup-tch.sh --tch-only)"   # tch only: 1.3 GB instead of 3.7 GB
#
# tch 0.26 needs libtorch 2.13.0. libtorch is taken from PyTorch 2.13.0's wheel on PyPI,
# installed into a virtualenv at ${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}. The only
# Linux wheel there is the CUDA build; it runs on the CPU, but its libraries are linked
# against CUDA libraries that must be present when they load:
#
# - a Rust binary built with tch loads only libtorch_cpu.so and libc10.so (the linker drops
#   the unused libtorch.so and libtorch_cuda.so), which need just the CUDA runtime and CUPTI;
# - Python's `import torch` loads libtorch_python.so, which loads libtorch_cuda.so and with it
#   cuBLAS, cuDNN, cuFFT, cuFile, cuRAND, cuSPARSE(Lt), NCCL, NVRTC and NVSHMEM. The bench
#   suite's PyTorch reference needs that, so it is the default.
#
# Everything is installed with `--no-deps` from the pinned list below, which leaves out what
# torch's `Requires-Dist` would add and the CPU never touches (triton, cuSOLVER, cuda-bindings,
# ...: about 1 GB of the 4.7 GB of a plain `pip install torch==2.13.0`).
#
# Idempotent: when every pinned package is already installed at its pinned version, nothing is
# downloaded and the script takes well under a second. Progress goes to stderr; stdout carries
# only the `export` lines, for `eval`. A failed pip install or a torch that does not work
# exits non-zero.
#
# Environment:
#   HGB_TORCH_VENV  where the virtualenv lives (default: $HOME/.cache/hgb/torch-venv)
#   HGB_PYTHON      the interpreter that creates it (default: python3)
set -euo pipefail

usage() {
    printf 'usage: %s [--tch-only]\n' "$0" >&2
}

with_python=1
for arg in "$@"; do
    case "$arg" in
        --tch-only) with_python=0 ;;
        -h | --help)
            usage
            exit 0
            ;;
        *)
            usage
            exit 2
            ;;
    esac
done

venv="${HGB_TORCH_VENV:-$HOME/.cache/hgb/torch-venv}"
python="${HGB_PYTHON:-python3}"

# What tch needs: torch 2.13.0 and the two CUDA libraries libtorch_cpu.so loads.
packages=(
    torch==2.13.0
    nvidia-cuda-runtime==13.0.96
    nvidia-cuda-cupti==13.0.85
)
if [[ $with_python -eq 1 ]]; then
    # What `import torch` needs on top: torch's pure-Python `Requires-Dist` (filelock,
    # typing-extensions, setuptools, sympy, networkx, jinja2, fsspec) with their own
    # requirements (mpmath, markupsafe), the CUDA libraries libtorch_cuda.so is linked
    # against (versions as pip resolves them for torch 2.13.0), and numpy, which torch
    # warns about at import when it is missing. nvjitlink is cuSPARSE's.
    packages+=(
        filelock==4.5.1
        typing-extensions==4.16.0
        setuptools==84.2.1
        sympy==1.14.0
        mpmath==1.3.0
        networkx==3.6.1
        jinja2==3.1.6
        markupsafe==3.0.4
        fsspec==2026.9.0
        numpy==2.4.6
        nvidia-cublas==13.1.1.3
        nvidia-cuda-nvrtc==13.0.88
        nvidia-cudnn-cu13==9.20.0.48
        nvidia-cufft==12.0.0.61
        nvidia-cufile==1.15.1.6
        nvidia-curand==10.4.0.35
        nvidia-cusparse==12.6.3.3
        nvidia-cusparselt-cu13==0.8.1
        nvidia-nccl-cu13==2.29.7
        nvidia-nvjitlink==13.5.79
        nvidia-nvshmem-cu13==3.4.5
    )
fi

log() {
    printf 'setup-tch: %s\n' "$*" >&2
}

die() {
    log "error: $*"
    exit 1
}

# Prints the virtualenv's site-packages directory, then each pinned package that is missing
# or at another version, one a line.
check_installed() {
    "$venv/bin/python" - "${packages[@]}" <<'PY'
import sys
import sysconfig
from importlib import metadata

print(sysconfig.get_paths()["purelib"])
for spec in sys.argv[1:]:
    name, want = spec.split("==")
    try:
        have = metadata.version(name)
    except metadata.PackageNotFoundError:
        have = None
    if have != want:
        print(spec)
PY
}

if [[ ! -x "$venv/bin/python" ]]; then
    command -v "$python" >/dev/null 2>&1 || die "no Python interpreter '$python' (set HGB_PYTHON)"
    log "creating the virtualenv $venv"
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv --clear "$venv" >&2 || die "could not create the virtualenv $venv"
fi

check_output="$(check_installed)" || die "the virtualenv's Python at $venv/bin/python does not run"
mapfile -t lines <<<"$check_output"
site_packages="${lines[0]}"
missing=("${lines[@]:1}")

if [[ ${#missing[@]} -gt 0 ]]; then
    log "installing into $venv: ${missing[*]}"
    # --no-deps: torch's Requires-Dist would pull the whole CUDA stack; what the CPU needs is
    # pinned above. --no-cache-dir: the wheels are not kept a second time in pip's cache.
    if ! "$venv/bin/python" -m pip install --no-deps --no-cache-dir --no-input \
        --disable-pip-version-check "${missing[@]}" >&2; then
        die "pip install failed (see above)"
    fi
    if [[ $with_python -eq 1 ]]; then
        log "checking that torch imports and computes on the CPU"
        if ! "$venv/bin/python" -c '
import torch
x = torch.ones(2) @ torch.ones(2)
assert x.item() == 2.0, x
print("setup-tch: torch", torch.__version__, "works on the CPU,", torch.get_num_threads(), "threads")
' >&2; then
            die "torch was installed but does not work (see above)"
        fi
    fi
    check_output="$(check_installed)" || die "the virtualenv's Python stopped working"
    mapfile -t lines <<<"$check_output"
    if [[ ${#lines[@]} -gt 1 ]]; then
        die "still missing after pip install: ${lines[*]:1}"
    fi
else
    log "torch 2.13.0 already set up in $venv"
fi

libtorch="$site_packages/torch"
[[ -f "$libtorch/lib/libtorch.so" ]] || die "no libtorch.so under $libtorch/lib"
[[ -d "$libtorch/include/torch" ]] || die "no libtorch headers under $libtorch/include"
# What a tch binary loads must resolve through the libraries' own RUNPATH.
for lib in libtorch_cpu.so libc10.so; do
    if unresolved="$(ldd "$libtorch/lib/$lib" | grep 'not found')"; then
        die "$lib cannot load: $unresolved"
    fi
done

# tch's build (torch-sys) reads LIBTORCH. The wheel has no build-version file for torch-sys
# to check, so no LIBTORCH_BYPASS_VERSION_CHECK; its libraries find their CUDA neighbours
# through their own RUNPATH, and hgb's build scripts give the binaries an rpath to the
# libtorch directory, so no LD_LIBRARY_PATH either.
printf 'export LIBTORCH=%q\n' "$libtorch"
