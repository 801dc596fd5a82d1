#!/usr/bin/env bash
# The demo: builds the built-in demo pack from content/sources, signs it with
# the demo key, verifies it, prints its summary and draws every character in
# every scheme to PNG (target/demo/) through the player's GPU pipeline (on
# Mesa's software Vulkan where there is no GPU; the CPU preview if there is
# no Vulkan at all). No hardware needed. The fullscreen kiosk with sound is
# not built yet (issue 3); this is what showing the demo exhibit can do.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null; then
    echo "cargo is missing: install Rust with rustup (https://rustup.rs), then run this again" >&2
    exit 1
fi
if ! command -v python3 >/dev/null; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3
fi
if ! dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 && command -v apt-get >/dev/null; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1 || true
fi
out=${LIANPU_DEMO_OUT:-target/demo}
mkdir -p "$out"
cargo build --release -q -p lianpu-content -p lianpu-player
bin=target/release/lianpu-content
player=target/release/lianpu-player
pack="$out/lianpu-demo.lpk"
"$bin" build content/sources -o "$pack" --key content/sources/keys/demo.key
"$bin" verify "$pack" --key content/sources/keys/demo.pub
"$bin" inspect "$pack"
"$bin" --json inspect "$pack" > "$out/lianpu-demo.json"
python3 - "$out/lianpu-demo.json" <<'PY' | while read -r character scheme pose; do
import json, sys
s = json.load(open(sys.argv[1]))
for c in s["characters"]:
    for i, scheme in enumerate(c["schemes"]):
        print(c["id"], scheme.split(" ")[0], "smile_open" if i == 0 else "neutral")
PY
    png="$out/$character-$scheme.png"
    pose_args=()
    [ "$pose" = neutral ] || pose_args=(--pose "$pose")
    if ! "$player" render --pack "$pack" --key content/sources/keys/demo.pub --character "$character" --scheme "$scheme" \
            "${pose_args[@]}" --rotate 0,15,0 --size 512x512 -o "$png" 2>/dev/null; then
        echo "no GPU for $png: drawing it with the CPU preview instead"
        "$bin" preview "$pack" --character "$character" --scheme "$scheme" "${pose_args[@]}" --size 512 -o "$png" >/dev/null
    fi
done
echo "demo pack: $pack; pictures: $out/*.png"
