"""The compiled simulator (dgvf.core.kernel) against the numpy one and against solve_ivp.

    python bench/sim_kernel.py [--scenarios all|NAME ...] [--sizes 1000 10000 100000]
                               [--duration 5] [--bound 1e-2] [--skip-numpy]

Part 1, every built-in scenario over its whole duration at the default accuracy, each run in a
fresh process on one core: numpy; compiled on a cold kernel cache (the compile counted); compiled
again (the machine code loaded from the cache). ``wall`` is what the summary reports (stepping,
recording and, for compiled, the compile or the cache load); ``process`` is the whole command
from the interpreter's start. Goal: wall at most 1/30 of the simulated time.

Part 2, bench/sim_ivp.py's fleet (paper-enclosing's robots on a ring) at N robots for --duration
simulated seconds: the compiled engine and scipy's solve_ivp (RK45, LSODA up to --lsoda-max
robots) on numpy's vectorized right-hand side, each at the loosest tolerance of a ladder whose
trajectory stays within --bound m of a converged reference at every 1 Hz sample; and what the
curves' sines and cosines alone cost for the compiled run's evaluations (the bound on a step).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from sim_ivp import LADDER, error, ivp_run, scenario

RUN = """
import json, sys, time
t0 = time.perf_counter()
from dgvf.core.scenario import load
from dgvf.core.sim import simulate
r = simulate(load(sys.argv[1]), engine=sys.argv[2])
print(json.dumps({"wall": r.wall_time, "compile": r.compile_time, "steps": r.steps,
                  "process": time.perf_counter() - t0, "sim_time": float(r.times[-1]),
                  "engine": r.engine}))
"""


def one_run(name: str, engine: str, cache: str) -> dict:
    env = {**os.environ, "DGVF_KERNEL_CACHE": cache}
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", RUN, name, engine], capture_output=True,
                         text=True, env=env, check=True).stdout
    result = json.loads(out.strip().splitlines()[-1])
    result["command"] = time.perf_counter() - t0
    return result


def scenarios(names: list[str], skip_numpy: bool) -> None:
    from dgvf.core.scenario import builtin_names

    names = builtin_names() if names == ["all"] else names
    print(f"{'scenario':<24} {'T s':>5} {'steps':>6} {'numpy s':>8} {'cold s':>7} {'compile':>8}"
          f" {'warm s':>7} {'load':>6} {'process':>8} {'T/wall':>7} {'goal':>5}")
    with tempfile.TemporaryDirectory() as cache:
        for name in names:
            ref = None if skip_numpy else one_run(name, "numpy", cache)
            cold = one_run(name, "compiled", cache)
            warm = one_run(name, "compiled", cache)
            T = warm["sim_time"]
            ok = warm["wall"] <= T / 30
            print(f"{name:<24} {T:>5.0f} {warm['steps']:>6} "
                  f"{'-' if ref is None else format(ref['wall'], '.2f'):>8} {cold['wall']:>7.2f} "
                  f"{cold['compile']:>8.2f} {warm['wall']:>7.2f} {warm['compile']:>6.2f} "
                  f"{warm['process']:>8.2f} {T / warm['wall']:>7.1f} {'yes' if ok else 'no':>5}",
                  flush=True)


def compiled_run(n, duration, overrides):
    from dgvf.core.sim import simulate

    t0 = time.perf_counter()
    r = simulate(scenario(n, overrides), duration, full_record=True, engine="compiled")
    return time.perf_counter() - t0, r.times, r.positions, r.steps, r.compile_time


def trig_floor(n: int, evaluations: int) -> float:
    """Seconds that the fleet's curves' sines and cosines alone take on one core: a circle f and a
    rotated ellipse g need sin and cos of w1 and of w2 per robot and evaluation (libm, scalar, as
    in the kernel; the loop sums them so that nothing is optimised away)."""
    import numpy as np
    from numba import njit

    @njit
    def curves(w1, w2, evaluations):
        acc = 0.0
        for _ in range(evaluations):
            for i in range(w1.shape[0]):
                acc += np.sin(w1[i]) + np.cos(w1[i]) + np.sin(w2[i]) + np.cos(w2[i])
            w1 += 1e-9
        return acc

    w1, w2 = np.linspace(-3.0, 3.0, n), np.linspace(0.0, 6.0, n)
    curves(w1, w2, 1)
    t0 = time.perf_counter()
    curves(w1, w2, evaluations)
    return time.perf_counter() - t0


def sizes(ns: list[int], T: float, bound: float, lsoda_max: int) -> None:
    print(f"# {T:g} s simulated; trajectory bound {bound:g} m at every 1 Hz sample; compiled wall "
          "includes loading its kernel (compiled once before the first row)")
    print(f"{'N':>7} {'method':>8} {'tol':>7} {'wall s':>9} {'robot-s/s':>10} {'traj err m':>11}"
          f" {'work':>12}")
    for n in ns:
        _, times, ref, _, _ = compiled_run(n, T, ["integration.trajectory_atol=1e-8",
                                                  "integration.max_step=0.005"])
        best = {}
        for method in ["compiled", "RK45"] + (["LSODA"] if n <= lsoda_max else []):
            for tol in LADDER:
                if method == "compiled":
                    wall, _, pos, steps, _ = compiled_run(
                        n, T, [f"integration.trajectory_atol={tol:g}"])
                    work = f"{steps} steps"
                    floor = trig_floor(n, 7 * steps)  # six new stages and the error norm
                else:
                    wall, pos, nfev = ivp_run(n, T, method, tol, times)
                    work = f"{nfev} evals"
                err = error(pos, ref) if pos is not None else float("inf")
                ok = err <= bound
                print(f"{n:>7} {method:>8} {tol:>7.0e} {wall:>9.2f} {n * T / wall:>10.3e} "
                      f"{err:>11.2e} {work:>12}{'' if ok else '  (over the bound)'}", flush=True)
                if ok:
                    best[method] = wall
                    break
        if "compiled" in best:
            print(f"{n:>7} the curves' sin and cos alone: {floor:.2f} s, "
                  f"{floor / best['compiled']:.0%} of the compiled run", flush=True)
        for m in ("RK45", "LSODA"):
            if m in best and "compiled" in best:
                print(f"{n:>7} compiled / {m}: {best[m] / best['compiled']:.1f}x faster", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="*", default=["all"])
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 10_000, 100_000])
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--bound", type=float, default=1e-2)
    ap.add_argument("--lsoda-max", type=int, default=1000)
    ap.add_argument("--skip-numpy", action="store_true", help="part 1 without the numpy runs")
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core, children too
    print(f"# {time.strftime('%Y-%m-%d')}, one core, python {sys.version.split()[0]}")
    if args.scenarios:
        scenarios(args.scenarios, args.skip_numpy)
    if args.sizes:
        sizes(args.sizes, args.duration, args.bound, args.lsoda_max)


if __name__ == "__main__":
    main()
