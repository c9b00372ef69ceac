#!/usr/bin/env bash
# Build a Debian bookworm base image (Python 3.11 + pip) without a container registry:
# debootstrap into a folder, then `docker import`. Usage: deploy/base-image.sh [TAG]
set -euo pipefail
TAG="${1:-dgvf-base:bookworm}"
ROOT="$(mktemp -d /tmp/dgvf-rootfs.XXXXXX)"
trap 'rm -rf "$ROOT"' EXIT
command -v debootstrap >/dev/null || { echo "needs debootstrap (apt-get install debootstrap)" >&2; exit 1; }
debootstrap --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates bookworm "$ROOT" \
    http://deb.debian.org/debian
# Trust the host's own extra CAs too (a TLS-intercepting proxy in front of PyPI, for one).
if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
    cp /usr/local/share/ca-certificates/*.crt "$ROOT/usr/local/share/ca-certificates/"
    chroot "$ROOT" update-ca-certificates >/dev/null
fi
rm -rf "$ROOT"/var/cache/apt/archives/*.deb "$ROOT"/var/lib/apt/lists/*
tar -C "$ROOT" -c . | docker import - "$TAG"
echo "built $TAG; now: docker build -f deploy/Dockerfile --build-arg BASE_IMAGE=$TAG -t dgvf ."
