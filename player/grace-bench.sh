#!/usr/bin/env bash
# Grace on a slow GPU, measured (#23): the kiosk's own show, headless at
# GRACE_SIZE (1920x1080) and the config's 60 fps for GRACE_SECONDS (4) of
# show time, quiet and with GRACE_LOAD (2) busy loops beside it, as the
# kiosk draws (resolution first, splats of at most 3 px) and as it drew
# before (min_render_scale = 1, max_splat_px = 64), and the widest pack
# within the format's rules as the kiosk draws it (its median beside the
# demo's: what narrowing holds). Each run prints its
# face line (scale, threshold, largest splat on screen) and its last
# frame's SSIM against an unhurried picture of the same moment (1 fps:
# every frame early, full resolution, the finest cut). Pictures go to
# target/grace. Binaries from LIANPU_BIN (default target/release, built
# here when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${LIANPU_BIN:-target/release}"
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="/tmp/xdg-runtime-$(id -u)"
    export XDG_RUNTIME_DIR
    mkdir -p "$XDG_RUNTIME_DIR"
    chmod 700 "$XDG_RUNTIME_DIR"
fi
if [ -z "${LIANPU_BIN:-}" ]; then
    cargo build --release -p lianpu-content -p lianpu-player -p lianpu-tests \
        --bin lianpu-content --bin lianpu-player --bin lianpu-ssim --example widest_pack
fi
pack=target/demo/lianpu-demo.lpk
if [ ! -f "$pack" ]; then
    mkdir -p target/demo
    "$bin/lianpu-content" build content/sources -o "$pack" --key content/sources/keys/demo.key >/dev/null
fi
# The widest pack within the format's rules (every splat as large as a
# reader accepts), signed by the demo key: whether the kiosk's narrowing
# holds its rate, beside the demo's own runs.
widest=target/grace/widest.lpk
mkdir -p target/grace
"$bin/examples/widest_pack" "$pack" "$widest" content/sources/keys/demo.key >/dev/null
size="${GRACE_SIZE:-1920x1080}"
seconds="${GRACE_SECONDS:-4}"
load="${GRACE_LOAD:-2}"
out=target/grace
mkdir -p "$out"
printf 'frames_per_second = 1\n' >"$out/unhurried.toml"
printf 'min_render_scale = 1\nmax_splat_px = 64\n' >"$out/before.toml"
printf '' >"$out/kiosk.toml"

# The config's rate, and one frame more than that rate times the seconds,
# so that the last frame shows the same moment at every rate.
run() { # name config fps [pack]
    local name=$1 config=$2 fps=$3 with=${4:-$pack}
    echo "== $name"
    "$bin/lianpu-player" play --pack "$with" --key content/sources/keys/demo.pub --config "$config" --headless \
        --size "$size" --frames $((fps * seconds + 1)) --picture "$out/$name.png" \
        --sample-every 0 | grep -E '^headless|face:'
}

busy=()
start_load() {
    for _ in $(seq "$load"); do
        (while :; do :; done) &
        busy+=($!)
    done
}
stop_load() {
    [ "${#busy[@]}" -eq 0 ] || kill "${busy[@]}" 2>/dev/null || true
    busy=()
}
trap stop_load EXIT

run unhurried "$out/unhurried.toml" 1
run kiosk-quiet "$out/kiosk.toml" 60
run before-quiet "$out/before.toml" 60
run widest-quiet "$out/kiosk.toml" 60 "$widest"
start_load
run kiosk-loaded "$out/kiosk.toml" 60
run before-loaded "$out/before.toml" 60
run widest-loaded "$out/kiosk.toml" 60 "$widest"
stop_load
echo "== SSIM against the unhurried picture"
"$bin/lianpu-ssim" "$out/unhurried.png" "$out"/kiosk-quiet.png "$out"/before-quiet.png \
    "$out"/kiosk-loaded.png "$out"/before-loaded.png
