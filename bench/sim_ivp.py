"""`dgvf sim`'s integrator against scipy's solve_ivp, at the same trajectory accuracy.

    python bench/sim_ivp.py [--sizes 1000 10000 100000] [--duration 60] [--bound 1e-2]

Fleet: bench/sim_step.py's (paper-enclosing's robots scaled to N on a ring). Every method
integrates the same vectorized right-hand side, `dgvf.core.sim.Simulation.rates` (the field of
dgvf.core.field, nothing re-implemented); solve_ivp gets it on one flat vector. Each method's
tolerance is the loosest of a ladder (1e-3, 1e-4, ...) whose trajectory stays within ``bound`` m
of a converged reference (dgvf at trajectory_atol = 1e-8, max_step 5 ms) at every sample (1 Hz);
printed: wall time, robot-seconds per wall second, trajectory error, and dgvf / best solve_ivp.
One core. LSODA estimates a dense Jacobian by finite differences (6 N columns) when it turns
stiff, so it is skipped above --lsoda-max robots.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from sim_step import fleet

LADDER = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7)


def scenario(n: int, overrides=()):
    return fleet(n, ["integration.record_hz=1", *overrides])


def dgvf_run(n, duration, overrides):
    from dgvf.core.sim import simulate

    t0 = time.perf_counter()
    r = simulate(scenario(n, overrides), duration, full_record=True)
    return time.perf_counter() - t0, r.times, r.positions, r.steps


def ivp_run(n, duration, method, tol, times):
    from scipy.integrate import solve_ivp

    from dgvf.core.sim import Simulation

    sim = Simulation(scenario(n))   # accuracy = "trajectory": rates() is the full derivative
    width = len(sim.y)

    def rhs(t, flat):
        F, _ = sim.rates(t, tuple(flat.reshape(width, n)))
        return np.concatenate([np.broadcast_to(c, (n,)) for c in F])

    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, duration), np.concatenate(sim.y), method=method, t_eval=times,
                    rtol=tol, atol=tol)
    wall = time.perf_counter() - t0
    if not sol.success:
        return wall, None, sol.nfev
    pos = sol.y.reshape(width, n, -1)[:sim.s.n].transpose(2, 1, 0)   # (T, N, n)
    return wall, pos, sol.nfev


def error(a, b) -> float:
    return float(np.linalg.norm(a - b, axis=2).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--bound", type=float, default=1e-2)
    ap.add_argument("--lsoda-max", type=int, default=1000)
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    T = args.duration
    print(f"# one core; {T:g} s simulated; trajectory bound {args.bound:g} m at every 1 Hz sample")
    print(f"{'N':>7} {'method':>6} {'tol':>7} {'wall s':>9} {'robot-s/s':>10} {'traj err m':>11}"
          f" {'work':>12}")
    for n in args.sizes:
        _, times, ref, _ = dgvf_run(n, T, ["integration.trajectory_atol=1e-8",
                                           "integration.max_step=0.005"])
        best = {}
        methods = ["dgvf", "RK45"] + (["LSODA"] if n <= args.lsoda_max else [])
        for method in methods:
            for tol in LADDER:
                if method == "dgvf":
                    wall, _, pos, steps = dgvf_run(n, T, [f"integration.trajectory_atol={tol:g}"])
                    work = f"{steps} steps"
                else:
                    wall, pos, nfev = ivp_run(n, T, method, tol, times)
                    work = f"{nfev} evals"
                err = error(pos, ref) if pos is not None else float("inf")
                ok = err <= args.bound
                print(f"{n:>7} {method:>6} {tol:>7.0e} {wall:>9.2f} {n * T / wall:>10.3e} "
                      f"{err:>11.2e} {work:>12}{'' if ok else '  (over the bound)'}", flush=True)
                if ok:
                    best[method] = wall
                    break
        ivp = [best[m] for m in ("RK45", "LSODA") if m in best]
        if "dgvf" in best and ivp:
            ratio = min(ivp) / best['dgvf']
            print(f"{n:>7} dgvf / best solve_ivp: {ratio:.2f}x faster", flush=True)


if __name__ == "__main__":
    main()
