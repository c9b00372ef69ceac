#!/usr/bin/env bash
# Start deploy/docker-compose.yml with a shared epoch 20 s ahead (time for every container to come
# up); the monitor stops itself after 60 simulated seconds; the containers are removed at exit.
# Usage: deploy/up.sh [compose args]
set -euo pipefail
cd "$(dirname "$0")"
mkdir -p out
export DGVF_EPOCH="$(python3 -c 'import time; print(time.time() + 20)')"
if docker compose version >/dev/null 2>&1; then COMPOSE=(docker compose); else COMPOSE=(docker-compose); fi
trap '"${COMPOSE[@]}" down --remove-orphans >/dev/null 2>&1' EXIT
"${COMPOSE[@]}" up --abort-on-container-exit --exit-code-from monitor "$@"
echo "summary: $PWD/out/summary.json; recording: $PWD/out/recording.rrd"
