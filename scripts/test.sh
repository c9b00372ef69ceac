#!/usr/bin/env bash
# Set up (see setup.sh) and run the whole test suite, in two parts:
#  1. everything that does not run in wall-clock time (the maths, the simulator, the codecs, fleets
#     in lock step), on both cores (pytest-xdist);
#  2. then the tests marked `fleet`: real processes, real routers and containers, whose timing is
#     the point, one at a time on an otherwise quiet machine.
# Arguments go to both parts (a part with nothing selected passes). Each prints its 25 slowest tests.
set -uo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh || exit 1
status=0
part() {
    .venv/bin/python -m pytest --durations=25 "$@"
    local code=$?
    [ $code -eq 0 ] || [ $code -eq 5 ] || status=1   # 5: nothing selected
}
part -n 2 -m "not fleet" "$@"
part -p no:xdist -m fleet "$@"
exit $status
