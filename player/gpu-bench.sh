#!/usr/bin/env bash
# Issue 10's GPU figures in one short prepared run, for a machine with a
# real GPU: builds the bench pack at 1M, 4M and 16M samples (BENCH_SAMPLES
# to change), times the full-HD scenes (the whole face, and the portrait
# the kiosk frames) on every path, BENCH_FRAMES frames a path (capped at
# BENCH_MAX_SECONDS), and prints the card, each path's p50 and p99, and the
# largest pack that holds 60 fps on each path; the figures go to
# target/bench/gpu-bench.json. It runs release binaries from LIANPU_BIN
# (default target/release), so a machine without the Rust toolchain can
# run binaries built here; it needs a Vulkan loader and the GPU's driver.
# Arguments go to the bench.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${LIANPU_BIN:-target/release}"
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="/tmp/xdg-runtime-$(id -u)"
    export XDG_RUNTIME_DIR
    mkdir -p "$XDG_RUNTIME_DIR"
    chmod 700 "$XDG_RUNTIME_DIR"
fi
out=target/bench
mkdir -p "$out"
packs=()
for n in ${BENCH_SAMPLES:-1000000 4000000 16000000}; do
    p="$out/guan-yu-$n.lpk"
    if [ ! -f "$p" ]; then
        "$bin/lianpu-content" build content/sources/bench.toml --samples "$n" -o "$p" >/dev/null
    fi
    packs+=(--pack "$p")
done
"$bin/lianpu-player" bench "${packs[@]}" --frames "${BENCH_FRAMES:-120}" \
    --max-seconds "${BENCH_MAX_SECONDS:-6}" --scenes 1920x1080 \
    --json "$out/gpu-bench.json" "$@"
