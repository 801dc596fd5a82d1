#!/usr/bin/env bash
# Builds the panel firmware: target/.../lianpu-panel-firmware (ELF, for a
# debug probe) and lianpu-panel-firmware.uf2 (for the Pico's boot drive),
# and prints its size.
set -euo pipefail
cd "$(dirname "$0")"
rustup target list --installed 2>/dev/null | grep -q thumbv6m-none-eabi || rustup target add thumbv6m-none-eabi
elf=target/thumbv6m-none-eabi/release/lianpu-panel-firmware
# The test build first (the emulator's watchdog test: its loop stalls while
# GPIO 9 is low), kept under its own name; then the panel's own, last, so
# that the ELF at $elf is the one to flash.
cargo build --release -q --features stall-test
python3 elf2uf2.py "$elf" target/lianpu-panel-firmware-stall-test.uf2
cargo build --release -q
python3 elf2uf2.py "$elf" target/lianpu-panel-firmware.uf2
# What the boot ROM needs, checked without a Pico.
python3 check-image.py "$elf" target/lianpu-panel-firmware.uf2
if command -v llvm-size >/dev/null; then llvm-size "$elf"; elif command -v size >/dev/null; then size "$elf"; fi
echo "ELF: controller_fw/firmware/$elf"
echo "UF2: controller_fw/firmware/target/lianpu-panel-firmware.uf2"
