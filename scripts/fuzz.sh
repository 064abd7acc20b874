#!/usr/bin/env bash
# Runs each cargo-fuzz target (config, graph_json, checkpoint, edit_request) for SECONDS seconds (default 30).
#   scripts/fuzz.sh [SECONDS] [TARGET...]
# Needs cargo-fuzz (`cargo install cargo-fuzz`). Its nightly flags are enabled on the stable
# toolchain with RUSTC_BOOTSTRAP=1. The committed seed corpus (fuzz/corpus/TARGET, written by
# `cargo run --example make_fuzz_corpus`) is read, never written: new inputs go to
# fuzz/work/TARGET. A crash stops the script non-zero and leaves its input in
# fuzz/artifacts/TARGET.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds="${1:-30}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(config graph_json checkpoint edit_request)
fi
export RUSTC_BOOTSTRAP=1
for target in "${targets[@]}"; do
    mkdir -p "work/$target"
    echo "== $target: $seconds s" >&2
    cargo fuzz run "$target" "work/$target" "corpus/$target" -- \
        -max_total_time="$seconds" -timeout=20 -rss_limit_mb=4096 -print_final_stats=1
done
