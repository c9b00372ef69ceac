"""`dgvf sim`'s two accuracies against the converged references: steps, time, and how far off.

    python bench/sim_accuracy.py [--only NAME ...]

For each paper scenario, the first 20 s with integration.accuracy = "trajectory" (the default:
Dormand-Prince at an absolute local error) and "final" (the robot processes' stepping), against
the converged reference of tests/golden/references.npz (tests/golden/record_references.py says
how it was made): steps, wall time, and the largest deviation of any robot at any recorded sample.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from dgvf.core.scenario import load
from dgvf.core.sim import simulate

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from golden import record_references as rec  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="scenario names (default: every paper scenario)")
    args = ap.parse_args()
    refs = np.load(rec.OUT)
    print("| scenario | accuracy | steps | wall (s) | largest deviation from the reference (m) |")
    print("|---|---|---|---|---|")
    for name in args.only or rec.PAPER:
        for accuracy in ("trajectory", "final"):
            t0 = time.perf_counter()
            r = simulate(load(name, [f"integration.accuracy={accuracy}"]), rec.DURATION, full_record=True)
            wall = time.perf_counter() - t0
            ref = refs[f"{name}/positions"]
            off = float(np.linalg.norm(r.positions - ref, axis=2).max()) if r.positions.shape == ref.shape else \
                float("nan")
            print(f"| {name} | {accuracy} | {r.steps} | {wall:.1f} | {off:.2e} |", flush=True)


if __name__ == "__main__":
    main()
