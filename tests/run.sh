#!/usr/bin/env bash
# Every test of the project, on a fresh Debian 12 machine: installs what the
# tests need when it is missing, then runs formatting and lint checks, the
# deployment checks, the whole cargo test suite, the Debian package built
# and checked, and a short fuzz run of every reader (seeded with a pack
# from the compiler the tests built).
# `--quick` skips the fuzz run.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0
# Each section says how far into the run it starts: where CI's time goes.
section() { echo "== $* (at ${SECONDS} s)"; }
[ "${1:-}" = "--quick" ] && quick=1

# minisign: signature interop tests; Mesa's lavapipe: the GPU tests' software
# Vulkan; Xvfb and xwd: the window tests' X display and its screenshots; qemu: the panel logic on an
# emulated micro:bit; llvm: the firmware's size; pyserial: the client
# printed in PROTOCOL.md, run against the simulated panel; ALSA's headers:
# rodio; Noto Sans CJK: the caption font the demo pack carries a subset of;
# e2fsprogs: the import tests' loop-mounted sticks and disks; shellcheck
# and systemd (systemd-analyze): deploy/check.sh; dpkg-dev and binutils:
# cargo-deb (its dependencies, stripping); cage and Xwayland: the player
# fullscreen under the kiosk compositor (wlroots headless); sway and grim:
# a display hidden, shown again and changed in mode, and its screenshot;
# strace: the library tests' kill at every syscall that changes the disk;
# fusefat, exfat-fuse, dosfstools, exfatprogs: vfat and exFAT sticks
# through FUSE (this kernel has no driver for either); espeak-ng: the
# speech clips' voices (the compiler loads libespeak-ng.so.1).
apt_packages=(minisign tar mesa-vulkan-drivers libvulkan1 xvfb xauth x11-apps qemu-system-arm llvm python3 python3-serial libasound2-dev pkg-config fonts-noto-cjk e2fsprogs shellcheck systemd dpkg-dev binutils cage xwayland sway grim strace fusefat exfat-fuse dosfstools exfatprogs espeak-ng)
missing=()
for p in "${apt_packages[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "installing ${missing[*]}"
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi
if ! command -v cargo >/dev/null; then
    echo "cargo is missing: install Rust with rustup (https://rustup.rs), then run this again" >&2
    exit 1
fi
rustup component list --installed 2>/dev/null | grep -q rustfmt || rustup component add rustfmt clippy

# Mesa's Vulkan loader wants a runtime directory; CI shells have none.
if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
    XDG_RUNTIME_DIR="/tmp/xdg-runtime-$(id -u)"
    export XDG_RUNTIME_DIR
    mkdir -p "$XDG_RUNTIME_DIR"
    chmod 700 "$XDG_RUNTIME_DIR"
fi

section "the panel protocol on the firmware's target (thumbv6m-none-eabi, no_std)"
rustup target list --installed 2>/dev/null | grep -q thumbv6m-none-eabi || rustup target add thumbv6m-none-eabi
cargo build -q -p lianpu-panel-protocol --target thumbv6m-none-eabi
# The firmware workspaces keep their builds in their own target folders
# (the qemu test reads its image there), whatever CARGO_TARGET_DIR says.
section "the panel firmware (RP2040): ELF, UF2 and size"
(unset CARGO_TARGET_DIR; bash controller_fw/firmware/build.sh)
section "the panel's USB device read back on the host (its own workspace)"
(unset CARGO_TARGET_DIR; cd controller_fw/usb && cargo test -q)
# Node and npm: rp2040js (the firmware on an emulated RP2040), gltfpack and
# gltf-transform (rigs as others' tools rewrite them), each pinned by its
# package-lock.json.
section "rp2040js for the firmware on an emulated RP2040 (npm ci: the version and checksum in package-lock.json)"
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then
    echo "installing nodejs npm"
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm
fi
(cd controller_fw/rp2040-emu && npm ci --no-audit --no-fund --loglevel=error)
section "gltfpack and gltf-transform for the rig tests (npm ci, pinned the same way)"
(cd content/compiler/tests/tools && npm ci --no-audit --no-fund --loglevel=error)
section "the panel logic for the emulated micro:bit (qemu test)"
(unset CARGO_TARGET_DIR; bash controller_fw/qemu-microbit/build.sh)

section "cargo fmt --check"
cargo fmt --all --check
section "cargo clippy"
cargo clippy --workspace --all-targets -q -- -D warnings
for fw in controller_fw/firmware controller_fw/qemu-microbit controller_fw/usb; do
    (cd "$fw" && cargo fmt --check && cargo clippy --release -q -- -D warnings)
done
(cd controller_fw/firmware && cargo clippy --release -q --features stall-test -- -D warnings)

section "deploy/check.sh (scripts, systemd units)"
bash deploy/check.sh

section "cargo test"
cargo test --workspace

section "the Debian package: built (cargo-deb, dev profile, a throwaway key), unpacked into a scratch root and checked against deploy/README.md"
target=${CARGO_TARGET_DIR:-$PWD/target}
keys=$(mktemp -d)
"$target/debug/lianpu-content" keygen --public "$keys/museum.pub" --secret "$keys/museum.key" >/dev/null
rm -f "$target"/debian/lianpu_*.deb
bash deploy/build-deb.sh --key "$keys/museum.pub" --profile dev
rm -rf "$keys"
bash deploy/check-deb.sh "$(ls "$target"/debian/lianpu_*.deb)"

if [ $quick -eq 0 ]; then
    section "fuzz smoke (${FUZZ_SECONDS:-15}s per reader)"
    # The compiler the tests built makes the seed pack: no release build.
    FUZZ_SECONDS=${FUZZ_SECONDS:-15} bash content/fuzz/run-smoke.sh "$target/debug/lianpu-content"
fi
section "every test passed"
