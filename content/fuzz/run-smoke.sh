#!/usr/bin/env bash
# A short fuzz run of every reader, for CI: builds with cargo-fuzz (on a
# stable toolchain, through RUSTC_BOOTSTRAP) and runs each target for a few
# seconds. With a lianpu-content binary as $1, the corpora start from the
# files of a small real pack.
set -euo pipefail
cd "$(dirname "$0")"
seconds=${FUZZ_SECONDS:-20}
export RUSTC_BOOTSTRAP=1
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
    cargo fuzz run --fuzz-dir . "$t" "corpus/$t" -- -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=1048576 2>&1 | tail -n 1
done
