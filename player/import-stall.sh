#!/usr/bin/env bash
# How long the exhibit's frames stall while a pack arrives: the headless
# show (release build, offscreen at 320x180 unless SIZE says otherwise)
# plays the demo pack from a library while a large pack (GIGABYTES, 1 by
# default: the demo's with one clip's sound padded out) is renamed into
# its import directory, as a sync tool or a stick would bring it. The
# player imports it (hashed into staging, checked whole), opens and
# verifies it, prepares its first character and switches after a clip;
# it prints the frame times while the pack arrived and otherwise.
#
#   bash player/import-stall.sh
#
# The headless show draws its frames back to back (nothing waits for a
# display), so every frame competes with the import for the CPU; a frame
# "over the interval" took longer than the config's 1/60 s.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="/tmp/xdg-runtime-$(id -u)"
    export XDG_RUNTIME_DIR
    mkdir -p "$XDG_RUNTIME_DIR"
    chmod 700 "$XDG_RUNTIME_DIR"
fi
gigabytes=${GIGABYTES:-1}
size=${SIZE:-320x180}
frames=${FRAMES:-6000}
cargo build --release -q -p lianpu-player
mkdir -p target/bench
work=$(mktemp -d -p target/bench import-stall.XXXXXX)
trap 'rm -rf "$work"' EXIT
cargo run --release -q -p lianpu-packs --example import_bench -- --gigabytes "$gigabytes" --keep "$work/packs"
mkdir -p "$work/stick"
cat >"$work/kiosk.toml" <<TOML
[packs]
library = "$PWD/$work/library"
import = "$PWD/$work/stick"
keys = ["$PWD/$work/packs/bench.pub"]
TOML
player=target/release/lianpu-player
$player import "$work/packs/pack-0.lpk" --config "$work/kiosk.toml" >/dev/null
LIANPU_LOG=warn,lianpu_player=info $player play --headless --frames "$frames" --size "$size" \
    --no-sound --config "$work/kiosk.toml" >"$work/play.out" 2>"$work/play.err" &
play=$!
sleep 5
# Renamed into place whole, as sync tools do (a hidden name is not read).
cp "$work/packs/pack-1.lpk" "$work/stick/.big.lpk.part"
mv "$work/stick/.big.lpk.part" "$work/stick/big.lpk"
echo "$(date +%T) $(stat -c %s "$work/stick/big.lpk") bytes in the import directory"
wait "$play"
grep -h "now playing\|import" "$work/play.err" | sed 's/^[^ ]* *//' || true
cat "$work/play.out"
grep -q "1 pack switches" "$work/play.out" || { echo "the pack did not arrive within $frames frames: run with more FRAMES" >&2; exit 1; }
