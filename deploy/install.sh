#!/usr/bin/env bash
# Installs the kiosk on a Debian 12 machine, from a clone, as root:
#
#   deploy/install.sh --key museum.pub   trust the museum's public key: packs
#                                        signed with its secret half install
#   deploy/install.sh --demo             trust the demo key instead, whose
#                                        secret half is public (trying the
#                                        kiosk out; never in a museum)
#
# It installs the player, the kiosk user, the udev rules (panel, USB
# sticks), the config, the systemd units, journald and coredump limits,
# and the demo pack as the built-in pack; then starts the exhibit.
set -euo pipefail
cd "$(dirname "$0")/.."

key=""
demo=0
while [ $# -gt 0 ]; do
    case "$1" in
        --key) key="${2:?--key needs a public key file}"; shift 2 ;;
        --demo) demo=1; shift ;;
        *) echo "usage: $0 --key MUSEUM.pub | --demo" >&2; exit 2 ;;
    esac
done
if [ -z "$key" ] && [ $demo -eq 0 ]; then
    echo "give the museum's public key (--key museum.pub; deploy/README.md says how to make one), or --demo to trust the public demo key" >&2
    exit 2
fi
[ "$(id -u)" -eq 0 ] || { echo "run as root" >&2; exit 1; }
if [ -n "$key" ] && ! grep -q '^untrusted comment:' "$key"; then
    echo "$key is not a minisign public key file" >&2
    exit 1
fi

apt-get install -y -qq cage mesa-vulkan-drivers libvulkan1 libasound2
cargo build --release -q -p lianpu-player -p lianpu-content
install -m 0755 target/release/lianpu-player /usr/bin/lianpu-player
id lianpu >/dev/null 2>&1 || useradd --system --create-home --groups video,render,input,audio,dialout lianpu
install -d -o lianpu -g lianpu /var/lib/lianpu /var/lib/lianpu/library
install -d /etc/lianpu /etc/lianpu/keys /usr/share/lianpu /media/lianpu
[ -f /etc/lianpu/kiosk.toml ] || install -m 0644 deploy/kiosk.toml /etc/lianpu/kiosk.toml
if [ -n "$key" ]; then
    install -m 0644 "$key" /etc/lianpu/keys/museum.pub
fi
# The built-in pack: played when nothing installed verifies.
target/release/lianpu-content build content/sources -o /usr/share/lianpu/demo.lpk --key content/sources/keys/demo.key
install -m 0644 deploy/udev/99-lianpu-panel.rules deploy/udev/99-lianpu-stick.rules /etc/udev/rules.d/
udevadm control --reload-rules || true
install -m 0644 deploy/systemd/lianpu-kiosk.service deploy/systemd/lianpu-stick@.service /etc/systemd/system/
install -d /etc/systemd/journald.conf.d /etc/systemd/coredump.conf.d
install -m 0644 deploy/journald/lianpu.conf /etc/systemd/journald.conf.d/lianpu.conf
install -m 0644 deploy/coredump/lianpu.conf /etc/systemd/coredump.conf.d/lianpu.conf
install -d /etc/systemd/system/lianpu-kiosk.service.d
if [ $demo -eq 1 ]; then
    # Said on the staff screen and in the log for as long as it is there.
    cat > /etc/systemd/system/lianpu-kiosk.service.d/demo.conf <<'UNIT'
[Service]
ExecStart=
ExecStart=/usr/bin/cage -s -- /usr/bin/lianpu-player play --config /etc/lianpu/kiosk.toml --panel /dev/lianpu-panel --demo
UNIT
else
    rm -f /etc/systemd/system/lianpu-kiosk.service.d/demo.conf
fi
systemctl daemon-reload
systemctl restart systemd-journald || true
systemctl enable --now lianpu-kiosk.service
echo "installed; the exhibit runs on tty1 (systemctl status lianpu-kiosk; lianpu-player packs)"
