"""How long `dgvf run` takes to bring a fleet up, agents forked or each its own program.

    python bench/agent_start.py [--scenario paper-formation] [--rounds 2]

Runs `dgvf run SCENARIO --duration 2 --agent-start fork` and `... exec` alternately (``--rounds``
times each; medians are printed) and times, from the launcher's start, the line in which it
says every agent is up (each has opened its session and answered the launcher), and the whole
run. Both cores; the fleet's own start-up is what is measured, so nothing else should run.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DGVF = [sys.executable, "-m", "dgvf.cli"]


def one_run(scenario: str, mode: str, out: Path) -> tuple[float, float]:
    t0 = time.monotonic()
    proc = subprocess.Popen([*DGVF, "run", scenario, "--duration", "2", "--agent-start", mode, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    up = None
    for line in proc.stdout:
        if up is None and " agents up" in line:
            up = time.monotonic() - t0
    if proc.wait() != 0 or up is None:
        raise SystemExit(f"`dgvf run {scenario} --agent-start {mode}` failed (see {out}/logs)")
    return up, time.monotonic() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-formation")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="dgvf-start-"))
    runs: dict[str, list[tuple[float, float]]] = {"fork": [], "exec": []}
    for k in range(args.rounds):
        for mode in runs:
            runs[mode].append(one_run(args.scenario, mode, tmp / f"{mode}-{k}"))
    print(f"# {args.scenario}, --duration 2, medians of {args.rounds} runs each; logs in {tmp}")
    print("| agents start by | every agent up after (s) | whole run (s) |")
    print("|---|---|---|")
    for mode, r in runs.items():
        print(f"| {mode} | {statistics.median(u for u, _ in r):.1f} | {statistics.median(w for _, w in r):.1f} |")


if __name__ == "__main__":
    main()
