#!/usr/bin/env bash
# Set up (see setup.sh) and run the main job: a paper scenario, figures and a summary in ./out.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
SCENARIO="${1:-paper-experiment-circle}"
mkdir -p out
.venv/bin/dgvf sim "$SCENARIO" --plot "out/$SCENARIO" --summary "out/$SCENARIO/summary.json"
