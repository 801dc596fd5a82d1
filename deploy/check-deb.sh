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
# The guide's list of what the package installs, between its markers;
# conffiles wait as .dpkg-new until the package is configured.
mapfile -t expected < <(sed -n '/<!-- package-files -->/,/<!-- \/package-files -->/s/^- `\(.*\)`$/\1/p' deploy/README.md)
[ ${#expected[@]} -gt 0 ] || { echo "deploy/README.md lists no package files" >&2; exit 1; }
conffiles=$(dpkg-deb --info "$deb" conffiles 2>/dev/null || true)
for i in "${!expected[@]}"; do
    if grep -qx "${expected[$i]}" <<<"$conffiles"; then
        expected[i]="${expected[$i]}.dpkg-new"
    fi
done
missing=0
for f in "${expected[@]}"; do
    [ -e "$root$f" ] || { echo "missing: $f" >&2; missing=1; }
done
[ $missing -eq 0 ] || exit 1
listed=$(dpkg --root="$root" -L lianpu | wc -l)
"$root/usr/bin/lianpu-player" check-config "$root/etc/lianpu/kiosk.toml.dpkg-new" \
    --pack "$root/usr/share/lianpu/demo.lpk" --key content/sources/keys/demo.pub
echo "$deb: ${#expected[@]} files where the guide says, $listed paths in all; the player runs"
