#!/usr/bin/env bash
# Builds the panel logic for the micro:bit under qemu (tests/tests/qemu.rs runs it).
set -euo pipefail
cd "$(dirname "$0")"
rustup target list --installed 2>/dev/null | grep -q thumbv6m-none-eabi || rustup target add thumbv6m-none-eabi
cargo build --release -q
echo "qemu image: controller_fw/qemu-microbit/target/thumbv6m-none-eabi/release/lianpu-panel-qemu"
