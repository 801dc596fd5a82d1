#!/usr/bin/env bash
# Checks what deploy/ installs without a kiosk: every shell script parses
# (bash -n) and passes shellcheck, and the systemd units pass
# `systemd-analyze verify` in a scratch root (the programs they start
# replaced by stubs there, since this machine has no cage), with any
# message at all counted as a failure: systemd 252 exits 0 on lines it
# ignores.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts=(deploy/*.sh deploy/debian/postinst deploy/debian/prerm tests/run.sh .ci/run content/*.sh content/fuzz/run-smoke.sh player/*.sh controller_fw/*/build.sh)
for s in "${scripts[@]}"; do
    bash -n "$s"
done
shellcheck -S warning "${scripts[@]}"
echo "scripts: ${#scripts[@]} parse and pass shellcheck"

root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
mkdir -p "$root/usr/bin" "$root/usr/lib/systemd" "$root/etc/systemd/system"
cp -a /usr/lib/systemd/system "$root/usr/lib/systemd/"
for unit in deploy/systemd/*.service; do
    grep -ho '^Exec[A-Za-z]*=[-@!+]*/[^ ]*' "$unit" | sed 's/^[^=]*=[-@!+]*//' | while read -r program; do
        mkdir -p "$root$(dirname "$program")"
        printf '#!/bin/sh\n' > "$root$program"
        chmod +x "$root$program"
    done
    cp "$unit" "$root/etc/systemd/system/"
done
units=()
for unit in deploy/systemd/*.service; do
    units+=("/etc/systemd/system/$(basename "$unit")")
done
out=$(systemd-analyze verify --man=no --root="$root" "${units[@]}" 2>&1) || true
if [ -n "$out" ]; then
    echo "$out" >&2
    echo "systemd-analyze verify: the units above need fixing" >&2
    exit 1
fi
echo "units: ${#units[@]} pass systemd-analyze verify"
