#!/usr/bin/env bash
# Checks a built package: unpacked with dpkg into a scratch root (no
# maintainer scripts run), it must hold every file the technician's guide
# says it installs, and its player must run there.
#
#   bash deploy/check-deb.sh target/debian/lianpu_VERSION_amd64.deb
set -euo pipefail
cd "$(dirname "$0")/.."
deb=${1:?give the .deb}
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates"
touch "$root/var/lib/dpkg/status"
dpkg --root="$root" --force-depends --unpack "$deb" >/dev/null
# Conffiles wait as .dpkg-new until the package is configured.
expected=(
    /usr/bin/lianpu-player
    /lib/systemd/system/lianpu-kiosk.service
    /lib/systemd/system/lianpu-stick@.service
    /lib/udev/rules.d/99-lianpu-panel.rules
    /lib/udev/rules.d/99-lianpu-stick.rules
    /etc/lianpu/kiosk.toml.dpkg-new
    /etc/lianpu/keys/museum.pub.dpkg-new
    /usr/lib/systemd/journald.conf.d/lianpu.conf
    /usr/lib/systemd/coredump.conf.d/lianpu.conf
    /usr/share/lianpu/demo.lpk
    /usr/share/doc/lianpu/README.md
)
missing=0
for f in "${expected[@]}"; do
    [ -e "$root$f" ] || { echo "missing: $f" >&2; missing=1; }
done
[ $missing -eq 0 ] || exit 1
"$root/usr/bin/lianpu-player" check-config "$root/etc/lianpu/kiosk.toml.dpkg-new" \
    --pack "$root/usr/share/lianpu/demo.lpk" --key content/sources/keys/demo.pub
echo "$deb: ${#expected[@]} files where the guide says, $(dpkg --root="$root" -L lianpu | wc -l) paths in all; the player runs"
