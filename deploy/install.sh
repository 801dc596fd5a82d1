#!/usr/bin/env bash
# Installs the kiosk on a Debian 12 machine: the player, the kiosk user,
# the udev rule, the config and the systemd unit, and the demo pack as the
# current pack. Run from a clone, as root.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$(id -u)" -eq 0 ] || { echo "run as root" >&2; exit 1; }
apt-get install -y -qq cage mesa-vulkan-drivers libvulkan1
cargo build --release -q -p lianpu-player -p lianpu-content
install -m 0755 target/release/lianpu-player /usr/local/bin/lianpu-player
id lianpu >/dev/null 2>&1 || useradd --system --create-home --groups video,render,input,audio lianpu
install -d -o lianpu -g lianpu /var/lib/lianpu
install -d /etc/lianpu
[ -f /etc/lianpu/kiosk.toml ] || install -m 0644 deploy/kiosk.toml /etc/lianpu/kiosk.toml
[ -f /etc/lianpu/pack.pub ] || install -m 0644 content/sources/keys/demo.pub /etc/lianpu/pack.pub
if [ ! -f /var/lib/lianpu/current.lpk ]; then
    target/release/lianpu-content build content/sources -o /var/lib/lianpu/current.lpk --key content/sources/keys/demo.key
fi
install -m 0644 deploy/udev/99-lianpu-panel.rules /etc/udev/rules.d/
udevadm control --reload-rules || true
install -m 0644 deploy/systemd/lianpu-kiosk.service /etc/systemd/system/
systemctl daemon-reload
systemctl enable --now lianpu-kiosk.service
echo "installed; the exhibit runs on tty1 (systemctl status lianpu-kiosk)"
