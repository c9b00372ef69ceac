#!/usr/bin/env bash
# The volume that the test suite (scripts/test.sh) leaves out, so that nothing exercised before is
# dropped: well over an hour on 2 cores (the fuzz stage alone is most of an hour; docs/reliability.md
# has the last numbers). Each stage prints its own numbers and the script stops at the first that
# fails. Stages can be picked by name: ./scripts/soak.sh fuzz plant
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
PY=.venv/bin/python
LONG="faults.schedule=[{kind='kill', at=10.0, duration=3.0, robots=[2]}, {kind='pause', at=20.0, duration=5.0, robots=[4]},
{kind='partition', at=32.0, duration=8.0, groups=[[0,1],[2,3,4]]}, {kind='router_restart', at=48.0, duration=3.0},
{kind='target_blackout', at=58.0, duration=5.0}, {kind='isolate', at=70.0, duration=5.0, robots=[1]},
{kind='kill', at=82.0, duration=3.0, robots=[0,3]}, {kind='link', at=92.0, duration=8.0, delay={time_ms=150, jitter_ms=30}, loss={percent=30}}]"

stage() { # name, then the command
    local name=$1; shift
    if [ ${#STAGES[@]} -gt 0 ] && [[ ! " ${STAGES[*]} " =~ " $name " ]]; then return 0; fi
    echo "== $name: $*"
    local t0=$SECONDS
    "$@"
    echo "== $name: passed in $((SECONDS - t0)) s"
}
STAGES=("$@")
out=$(mktemp -d /tmp/dgvf-soak-XXXX)

# every decoder at 1e5 payloads of any content; the agent's input path at 300 sequences per scenario
stage fuzz $PY bench/fuzz.py --payloads 100000 --sequences 300
# the converged references of tests/test_sim_accuracy.py computed again and compared; every
# two-behaviour whole run bit for bit (the suite leaves one out)
stage references $PY tests/golden/record_references.py --check
stage golden env DGVF_GOLDEN_ALL=1 $PY -m pytest -q -p no:cacheprovider tests/test_golden_m2.py -k whole
# 60 s of every paper scenario in lock step, periodic against event-triggered
for s in paper-experiment-circle paper-experiment-star paper-enclosing paper-circumnavigation paper-formation; do
    stage events $PY bench/event_lockstep.py "$s" --duration 60
done
# the external-plant experiment over 30 seeds in lock step and 5 real runs
stage plant $PY bench/plant_convergence.py --runs 30 --real 5
# one real run per fault kind and attack, and a 110 s schedule of eight overlapping kinds
stage faults $PY bench/reliability.py
stage schedule $PY -m dgvf.cli run paper-experiment-circle --duration 110 --set "$LONG" --out "$out/schedule"
# the 3D enclosing fleet, every agent its own program, 45 s
stage enclosing $PY -m dgvf.cli run paper-enclosing --duration 45 --agent-start exec --out "$out/enclosing"
# paper-formation's 82 agents at 50 Hz on this machine, periodic and event-triggered
stage formation $PY bench/agents.py --sizes --formation-rate 50 --rounds 1 --no-bare
stage formation $PY bench/agents.py --sizes --formation-rate 50 --rounds 1 --no-bare --trigger event
rm -rf "$out"
