#!/usr/bin/env bash
# The renderer's benchmark: builds the bench pack (Guan Yu alone) at 100 k,
# 1 M and 4 M samples, then runs `lianpu-player bench` on them, printing a
# table and writing target/bench/bench.json. Arguments go to the bench
# (e.g. --frames 10, --scenes 1280x720, --controller-fps 20).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="/tmp/xdg-runtime-$(id -u)"
    export XDG_RUNTIME_DIR
    mkdir -p "$XDG_RUNTIME_DIR"
    chmod 700 "$XDG_RUNTIME_DIR"
fi
cargo build --release -q -p lianpu-content -p lianpu-player
out=target/bench
mkdir -p "$out"
packs=()
for n in ${BENCH_SAMPLES:-100000 1000000 4000000}; do
    p="$out/guan-yu-$n.lpk"
    # Rebuilt when the compiler is newer: a tree from an older compiler
    # would measure the old hierarchy.
    if [ ! -f "$p" ] || [ target/release/lianpu-content -nt "$p" ]; then
        target/release/lianpu-content build content/sources/bench.toml --samples "$n" -o "$p" >/dev/null
    fi
    packs+=(--pack "$p")
done
target/release/lianpu-player bench "${packs[@]}" --json "$out/bench.json" "$@"
