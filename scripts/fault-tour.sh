#!/usr/bin/env bash
# Every kind of real fault `dgvf up` acts out on containers, one after the other, 20 s apart, on
# paper-experiment-circle over two sites (robots 0-2 in site a, 3-4 in site b), for 170 s.
# docs/deployment.md quotes what it printed. Usage: scripts/fault-tour.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-out/fault-tour}"
mkdir -p "$(dirname "$OUT")"
SCENARIO="$OUT.toml"
{
    cat dgvf/core/scenarios/paper-experiment-circle.toml
    cat <<'TOML'

[[faults.schedule]]
kind = "kill"               # robot 2's container: SIGKILL, started again after 5 s
at = 15.0
duration = 5.0
robots = [2]

[[faults.schedule]]
kind = "isolate"            # robot 1's container off its site's network for 5 s
at = 35.0
duration = 5.0
robots = [1]

[[faults.schedule]]
kind = "pause"              # robot 3's container frozen for 5 s
at = 55.0
duration = 5.0
robots = [3]

[[faults.schedule]]
kind = "link"               # 30 % of the packets into robot 0's container dropped for 10 s
at = 75.0
duration = 10.0
to = [0]
loss = { percent = 30.0 }

[[faults.schedule]]
kind = "router_restart"     # site b's router killed, started again after 5 s
at = 100.0
duration = 5.0
site = "b"

[[faults.schedule]]
kind = "target_blackout"    # the target's container off the network for 5 s
at = 120.0
duration = 5.0

[[faults.schedule]]
kind = "partition"          # the link between the sites cut for 10 s
at = 140.0
duration = 10.0
groups = [[0, 1, 2], [3, 4]]
TOML
} > "$SCENARIO"
exec .venv/bin/dgvf up "$SCENARIO" --sites 2 --duration 170 --out "$OUT"
