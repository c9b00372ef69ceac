#!/usr/bin/env bash
# Create ./.venv (Python >= 3.11) and install dgvf with its test tools. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# PYTHONWARNINGS: setuptools warns about every editable install with a package-dir map
PYTHONWARNINGS=ignore .venv/bin/python -m pip install --quiet -e ".[test]"
