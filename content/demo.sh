#!/usr/bin/env bash
# The demo exhibit: builds the built-in demo pack from content/sources, signs
# it with the demo key, verifies it, draws the curator's contact sheet and
# every character in every scheme to PNG (target/demo/) through the player's
# GPU pipeline (Mesa's software Vulkan where there is no GPU; the CPU
# preview if there is no Vulkan at all), then plays the exhibit in a window
# when there is a display (keys: 1-4 character, s scheme, c clip, h splat
# shape, t staff screen, arrows, Escape quits). No hardware needed.
# LIANPU_DEMO_FULLSCREEN=1 plays it fullscreen as the kiosk does;
# LIANPU_DEMO_FRAMES=N stops after N frames.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v cargo >/dev/null; then
    echo "cargo is missing: install Rust with rustup (https://rustup.rs), then run this again" >&2
    exit 1
fi
# What the build needs (ALSA's headers for the player's sound, the CJK font
# the pack's captions are cut from, espeak-ng for the narrated clips) and,
# on a machine without a GPU driver, Mesa's software Vulkan.
need=()
for p in python3 pkg-config libasound2-dev fonts-noto-cjk espeak-ng mesa-vulkan-drivers libvulkan1; do
    dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
if [ ${#need[@]} -gt 0 ] && command -v apt-get >/dev/null; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo=sudo
    echo "installing ${need[*]}"
    $sudo apt-get update -qq && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}"
fi
# Mesa's Vulkan loader wants a runtime directory; a root shell or a
# container has none, and every picture below goes through it.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="/tmp/xdg-runtime-$(id -u)"
    export XDG_RUNTIME_DIR
    mkdir -p "$XDG_RUNTIME_DIR"
    chmod 700 "$XDG_RUNTIME_DIR"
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
"$player" contact-sheet --pack "$pack" --key content/sources/keys/demo.pub --cell 200 -o "$out/contact-sheet.png" 2>/dev/null \
    || echo "no GPU: no contact sheet"
echo "demo pack: $pack; pictures: $out/*.png; contact sheet: $out/contact-sheet.png"
frames=()
[ -n "${LIANPU_DEMO_FRAMES:-}" ] && frames=(--frames "$LIANPU_DEMO_FRAMES")
window=(--windowed 1280x720)
[ -n "${LIANPU_DEMO_FULLSCREEN:-}" ] && window=()
if [ -n "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ]; then
    echo "playing the exhibit (Escape quits)"
    "$player" play --pack "$pack" --key content/sources/keys/demo.pub "${window[@]}" "${frames[@]}"
else
    echo "no display here (DISPLAY and WAYLAND_DISPLAY are unset): the exhibit did not start;"
    echo "on a desktop this script opens it in a window; headless: xvfb-run -a bash content/demo.sh"
fi
