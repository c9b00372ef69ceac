#!/usr/bin/env bash
# Set up (see setup.sh) and run the main job: a paper scenario with every robot its own process
# (router, target, 5 agents, monitor, recorder), ending with the summary and the paths of the Rerun
# recording and the run's messages (MCAP).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
SCENARIO="${1:-paper-experiment-circle}"
exec .venv/bin/dgvf run "$SCENARIO" --out "out/$SCENARIO"
