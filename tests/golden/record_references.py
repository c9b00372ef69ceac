"""Converged reference trajectories of the paper scenarios, for tests/test_sim_accuracy.py.

    python tests/golden/record_references.py          # writes tests/golden/references.npz (~10 min)
    python tests/golden/record_references.py --check  # the same, compared with the file (scripts/soak.sh)

For each paper scenario: the simulator with Dormand-Prince at an absolute local error of 1e-8 and
steps of at most 10 ms (4 ms where the scenario's own max_step is smaller), over the first 20 s,
at the scenario's record times. Before writing, it checks that the reference is converged:
tightening it again (1e-9, half the step) moves no robot by more than 1e-4 m over the first 6 s,
where the transient is (the largest deviations of the old defaults came at 0.3-3.3 s). It refuses
to write a reference that is not.

The references do not depend on the machine to any digit the test can see: they differ between
libm builds by far less than the 1e-4 m of their own convergence, against a bound of 1e-2 m.
Record again when a scenario, a curve or the model changes what the scenarios mean (the test's
own default run would then differ from the reference by more than the bound).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from dgvf.core.scenario import builtin_names, load
from dgvf.core.sim import simulate

OUT = Path(__file__).with_name("references.npz")
PAPER = [name for name in builtin_names() if name.startswith("paper-")]
DURATION = 20.0
CONVERGED_DURATION = 6.0
CONVERGED = 1e-4   # m: the reference against a tighter one, every robot, every sample
SAME = 1e-5        # m: --check, a reference computed again against the stored one (another libm)


def overrides(name: str, atol: float, step: float) -> list[str]:
    own = load(name).spec.integration.max_step
    return ["integration.accuracy=trajectory", f"integration.trajectory_atol={atol:g}",
            f"integration.max_step={min(own, step):g}"]


def positions(name: str, atol: float, step: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    r = simulate(load(name, overrides(name, atol, step)), duration, full_record=True)
    return r.times, r.positions      # (T,), (T, N, n)


def main() -> int:
    check = "--check" in sys.argv[1:]
    stored = np.load(OUT) if check else None
    arrays = {}
    for name in PAPER:
        t0 = time.perf_counter()
        times, ref = positions(name, 1e-8, 0.01, DURATION)
        t_tight, tight = positions(name, 1e-9, 0.005, CONVERGED_DURATION)
        if not np.array_equal(t_tight, times[:len(t_tight)]):
            print(f"{name}: the record times differ", file=sys.stderr)
            return 1
        moved = float(np.linalg.norm(ref[:len(t_tight)] - tight, axis=2).max())
        print(f"{name}: reference moved by {moved:.2e} m when tightened ({time.perf_counter() - t0:.0f} s)",
              flush=True)
        if moved > CONVERGED:
            print(f"{name}: the reference is not converged ({moved:.3g} m > {CONVERGED:g} m)", file=sys.stderr)
            return 1
        arrays[f"{name}/times"] = times
        arrays[f"{name}/positions"] = ref
        if check:
            off = float(np.linalg.norm(ref - stored[f"{name}/positions"], axis=2).max())
            print(f"{name}: {off:.2e} m from the stored reference", flush=True)
            if not np.array_equal(times, stored[f"{name}/times"]) or off > SAME:
                print(f"{name}: differs from {OUT} (record again?)", file=sys.stderr)
                return 1
    if check:
        return 0
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
