#!/usr/bin/env bash
# Create ./.venv (Python >= 3.11) and install dgvf with its test tools, at the versions of
# requirements.lock (exact versions and hashes: the tests check numbers bit for bit where numpy
# and libm allow it, and a new release of a dependency must not change what they check). The
# installer is uv, pinned by requirements-setup.lock (a minute less than pip's on a fresh machine).
# Idempotent. After changing a dependency in pyproject.toml, write the lock again with
#     uv pip compile pyproject.toml --extra test --generate-hashes --python-version 3.11 \
#         --python-platform x86_64-manylinux_2_28 -o requirements.lock
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check --require-hashes -r requirements-setup.lock
# --compile-bytecode: byte-compile at install, once, so that no process compiles a library's
# source at start-up (where PYTHONDONTWRITEBYTECODE is set, Python never writes the cache itself:
# numba's import then took 1.8 s instead of 0.3 s, every robot process paid for zenoh and rerun)
.venv/bin/python -m uv pip install --quiet --python .venv/bin/python --require-hashes --compile-bytecode \
    -r requirements.lock
# PYTHONWARNINGS: setuptools warns about every editable install with a package-dir map
PYTHONWARNINGS=ignore .venv/bin/python -m uv pip install --quiet --python .venv/bin/python --no-deps -e .
# and dgvf's own modules, for the same reason (0.1 s of every robot process's start measured;
# a source edited later is compiled again in memory, the stale cache file is never used)
.venv/bin/python -m compileall -q dgvf agent target monitor plant
