#!/usr/bin/env bash
# The base image of dgvf's containers, from Debian packages only (no container registry needed):
# bookworm minbase with Python 3.11 and venv, debootstrapped into a folder, then `docker import`.
# `dgvf up` runs this by itself when the image is missing (dgvf/runtime/containers/images.py).
#
# Usage: deploy/base-image.sh TAG [TARBALL]
#   TARBALL: a cache of the root filesystem (.tar.gz). Imported if it exists; else written, then
#   imported. Building needs root, debootstrap (apt-get install debootstrap) and a Debian mirror
#   (DEBIAN_MIRROR, default http://deb.debian.org/debian); importing needs only docker.
set -euo pipefail
TAG="${1:?usage: deploy/base-image.sh TAG [TARBALL]}"
TARBALL="${2:-}"
MIRROR="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"

import() { docker import --change 'CMD ["python3"]' "$1" "$TAG" >/dev/null; echo "base image $TAG from $1"; }

if [ -n "$TARBALL" ] && [ -s "$TARBALL" ]; then
    import "$TARBALL"
    exit 0
fi
[ "$(id -u)" = 0 ] || { echo "deploy/base-image.sh: debootstrap needs root" >&2; exit 1; }
command -v debootstrap >/dev/null || {
    echo "deploy/base-image.sh: needs debootstrap (apt-get install debootstrap)" >&2; exit 1; }
ROOT="$(mktemp -d /tmp/dgvf-rootfs.XXXXXX)"
OUT="${TARBALL:-$ROOT.tar.gz}"
trap 'rm -rf "$ROOT" "$ROOT.tar.gz" "$OUT.tmp"' EXIT
debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates bookworm "$ROOT" "$MIRROR"
# Trust the host's own extra CAs too (a TLS-intercepting proxy in front of PyPI, for one).
if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
    cp /usr/local/share/ca-certificates/*.crt "$ROOT/usr/local/share/ca-certificates/"
    chroot "$ROOT" update-ca-certificates >/dev/null
fi
# What no container reads: package caches and lists, documentation, translations.
rm -rf "$ROOT"/var/cache/apt/archives/*.deb "$ROOT"/var/lib/apt/lists/* \
       "$ROOT"/usr/share/doc/* "$ROOT"/usr/share/man/* "$ROOT"/usr/share/info/* "$ROOT"/usr/share/locale/*
mkdir -p "$(dirname "$OUT")"
tar --numeric-owner -C "$ROOT" -c . | gzip -1 > "$OUT.tmp"
mv "$OUT.tmp" "$OUT"
import "$OUT"
