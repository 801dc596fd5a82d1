#!/usr/bin/env bash
# A short fuzz run of every reader, for CI: builds the libFuzzer targets
# with the coverage instrumentation `cargo fuzz` would add (without
# installing cargo-fuzz, and without AddressSanitizer: the readers are
# safe Rust, so bounds, overflow and debug assertions are the checks), then
# runs each target for a few seconds. With a lianpu-content binary as $1,
# the corpora start from the files of a small real pack. `cargo fuzz run
# TARGET` works on these targets as usual for longer runs.
set -euo pipefail
cd "$(dirname "$0")"
seconds=${FUZZ_SECONDS:-20}
host=$(rustc -vV | sed -n 's/^host: //p')
# Only the targets' code is instrumented (--target keeps build scripts
# and proc macros plain).
RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 -Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table -Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing -Cdebug-assertions -Coverflow-checks" \
    cargo build --release -q --target "$host" --bins
bin="${CARGO_TARGET_DIR:-target}/$host/release"
if [ $# -ge 1 ]; then
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    "$1" build ../sources --samples 300 -o "$tmp/seed.lpk" >/dev/null
    (cd "$tmp" && tar xf seed.lpk)
    mkdir -p corpus/{tree,features,poses,track,colours,pack}
    cp "$tmp/characters/cao-cao/tree.lpst" corpus/tree/
    cp "$tmp/characters/cao-cao/features.lpft" corpus/features/
    cp "$tmp/characters/cao-cao/poses.lppl" corpus/poses/
    cp "$tmp"/characters/cao-cao/clips/*.lptk corpus/track/
    cp "$tmp/characters/cao-cao/schemes/classic.lpcs" corpus/colours/
    "$1" build seed/pack.toml -o corpus/pack/seed.lpk >/dev/null
fi
for t in tree features poses track colours pack; do
    mkdir -p "corpus/$t"
    echo "fuzz $t for ${seconds}s"
    "$bin/$t" "corpus/$t" -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=1048576 2>&1 | tail -n 1
done
