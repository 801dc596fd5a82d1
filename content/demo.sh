#!/usr/bin/env bash
# The demo: builds the built-in demo pack from content/sources, signs it with
# the demo key, verifies it, prints its summary and draws every character in
# every scheme to PNG (target/demo/). No hardware needed. Until the player
# exists (issue 3) this is what "showing the demo exhibit" can do.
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
out=${LIANPU_DEMO_OUT:-target/demo}
mkdir -p "$out"
cargo build --release -q -p lianpu-content
bin=target/release/lianpu-content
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
    args=(preview "$pack" --character "$character" --scheme "$scheme" --size 512 -o "$out/$character-$scheme.png")
    [ "$pose" = neutral ] || args+=(--pose "$pose")
    "$bin" "${args[@]}" >/dev/null
done
echo "demo pack: $pack; pictures: $out/*.png"
