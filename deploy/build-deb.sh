#!/usr/bin/env bash
# Builds the Debian package (cargo-deb) with the museum's public key and
# the demo pack as the built-in pack:
#
#   bash deploy/build-deb.sh --key museum.pub [--profile dev]
#
# writes target/debian/lianpu_VERSION_amd64.deb. `--profile dev` packages
# the debug build (for checking the package's contents quickly).
set -euo pipefail
cd "$(dirname "$0")/.."
key=""
profile=release
while [ $# -gt 0 ]; do
    case "$1" in
        --key) key="${2:?--key needs a public key file}"; shift 2 ;;
        --profile) profile="${2:?}"; shift 2 ;;
        *) echo "usage: $0 --key MUSEUM.pub [--profile release|dev]" >&2; exit 2 ;;
    esac
done
[ -n "$key" ] || { echo "give the museum's public key: --key museum.pub" >&2; exit 2; }
grep -q '^untrusted comment:' "$key" || { echo "$key is not a minisign public key file" >&2; exit 1; }
# Pinned: a later cargo-deb may refuse the dev profile CI packages.
command -v cargo-deb >/dev/null || cargo install cargo-deb --version 3.8.0 --locked -q
dir=target/debian-assets
mkdir -p "$dir"
cp "$key" "$dir/museum.pub"
cargo build -q --profile "$profile" -p lianpu-player -p lianpu-content
out=${CARGO_TARGET_DIR:-target}/$([ "$profile" = dev ] && echo debug || echo "$profile")
"$out/lianpu-content" build content/sources -o "$dir/demo.lpk" --key content/sources/keys/demo.key >/dev/null
cargo deb -p lianpu-player --profile "$profile" --no-build --strip
