#!/usr/bin/env bash
# The crates a user would depend on, packaged as crates.io would take them:
#
#     scripts/package-check.sh            # what CI runs: seconds
#     scripts/package-check.sh --verify   # and build each package from its .crate alone
#     ... --allow-dirty                     # package uncommitted changes too
#
# `cargo package` then `cargo publish --dry-run` over the workspace's publishable crates
# (hgb-core, hgb-envs, hgb-conformance, hgb-candle, hgb-burn, hgb-tch, hgb; the bench suite
# and the Python package are `publish = false`). Each must carry the metadata crates.io
# shows and versions on its path dependencies; cargo checks both, and the crates' order
# (a dependency before its users) comes from cargo's own local registry overlay.
#
# Without --verify, the packages are not compiled: a verifying build compiles every package
# again from its unpacked sources in the dev profile (burn, candle and libtorch's bindings
# included), longer than the rest of CI together. Run it with --verify before a release.
# --verify needs libtorch for hgb-tch: `eval "$(scripts/setup-tch.sh)"` first.
set -euo pipefail
cd "$(dirname "$0")/.."
verify=(--no-verify)
allow_dirty=()
for arg in "$@"; do
    case "$arg" in
        --verify) verify=() ;;
        --allow-dirty) allow_dirty=(--allow-dirty) ;;
        *)
            echo "usage: $0 [--verify] [--allow-dirty]" >&2
            exit 2
            ;;
    esac
done
# A package's own lock file is resolved without the workspace's [patch.crates-io]: hgb's
# (burn and tch both optional) needs the burn-tch stand-in given again, as config, as a user
# depending on both backends must (CHANGELOG.md, "Known limits").
patch=(--config "patch.crates-io.burn-tch.path=\"$PWD/patches/burn-tch\"")
unpublished=(--exclude hgb-bench --exclude hgb-python)
cargo package --locked --workspace "${unpublished[@]}" "${verify[@]}" "${patch[@]}" --quiet "${allow_dirty[@]}"
cargo publish --locked --workspace --dry-run "${verify[@]}" "${patch[@]}" --quiet "${allow_dirty[@]}"
ls -l "${CARGO_TARGET_DIR:-target}"/package/*.crate >&2
