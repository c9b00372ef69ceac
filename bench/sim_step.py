"""Robot-steps per second of `dgvf sim`'s step, on one core, against a naive per-robot loop.

A step of the whole fleet as `dgvf sim` takes it: with integration.accuracy = "final" one split
ROS2 step (transport, two relaxation evaluations, the closed-form solve, the error norm), with
the default "trajectory" one Dormand-Prince 5(4) step (seven evaluations of the field, the error
norm). Fleet: paper-enclosing's robots
(single integrators, 3D, circle f, ellipse-like g) scaled to N on a ring.

    python bench/sim_step.py [--sizes 100 1000 10000 100000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def fleet(n: int, overrides=()):
    from dgvf.core.scenario import load

    return load("paper-enclosing", [f"groups[0].count={n}", "graph.type=ring",
                                    'groups[0].orbit={type="ellipse", a=15.7, b=10.0, pitch=1.5707963267948966}',
                                    f'groups[0].w2_offset="2*pi*i/{n}"', *overrides])


def vectorized_rate(n: int, steps: int, repeats: int, accuracy: str = "final") -> float:
    """accuracy = "final": the split ROS2 step; "trajectory" (the default): Dormand-Prince."""
    from dgvf.core.integrate import dopri_step, split_step
    from dgvf.core.sim import Simulation

    sim = Simulation(fleet(n, [f"integration.accuracy={accuracy}"]))
    if sim.implicit:
        def step(y, h):
            return split_step(0.0, y, h, sim.transport, sim.rates, sim.solver)
    else:
        def step(y, h):
            return dopri_step(0.0, y, h, sim.rates)
    y, h = sim.y, 0.01 if sim.implicit else 0.002
    for _ in range(3):  # warm-up
        y = step(y, h)[0]
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            y_new, est, y_mid, aux = step(y, h)
            sim.error(y_mid, est, aux)
            y = y_new
        rates.append(n * steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def naive_rate(n: int, steps: int, repeats: int) -> float:
    """The same step, robot by robot, with Python floats (each robot its own scalar step)."""
    from dgvf.core.backend import SCALAR
    from dgvf.core.field import coordination
    from dgvf.core.integrate import split_step

    s = fleet(n)
    dyns = [s.robot_dynamics(i) for i in range(n)]
    ys = [s.initial_state(i) for i in range(n)]
    nb = s.graph.neighbours
    kc = s.spec.gains.kc1
    ig = s.spec.integration
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            new = []
            for i, (dyn, y) in enumerate(zip(dyns, ys, strict=True)):
                degree = len(nb[i])
                c1 = coordination(y[4], s.w1_ref[i], [(ys[j][4], s.w1_ref[j]) for j in nb[i]], kc)
                c2 = coordination(y[5], s.w2_ref[i], [(ys[j][5], s.w2_ref[j]) for j in nb[i]], kc)
                y_new, est, y_mid, fld = split_step(
                    0.0, y, 0.01, lambda t, y, dt, dyn=dyn: dyn.transport(y, dt, None, SCALAR),
                    lambda t, y, dyn=dyn, c1=c1, c2=c2: dyn.relaxation_rates(y, c1, c2, None, SCALAR),
                    lambda y, fld, a, dyn=dyn, d=degree: dyn.solver(fld, d, a, SCALAR))
                dyn.step_error(y_mid, est, fld, ig.atol, ig.rtol, SCALAR)
                new.append(y_new)
            ys = new
        rates.append(n * steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10_000, 100_000])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core
    print(f"# one core (cpu {sorted(os.sched_getaffinity(0))[0]}), median of {args.repeats} repeats")
    print(f"{'N':>8} {'split robot-steps/s':>20} {'ms/step':>9} {'dopri robot-steps/s':>20} "
          f"{'ms/step':>9}")
    results = {}
    for n in args.sizes:
        steps = max(3, min(200, 2_000_000 // n // 10))
        r = vectorized_rate(n, steps, args.repeats)
        d = vectorized_rate(n, steps, args.repeats, "trajectory")
        results[n] = r
        print(f"{n:>8} {r:>20.3e} {n / r * 1e3:>9.3f} {d:>20.3e} {n / d * 1e3:>9.3f}", flush=True)
    n = min(args.sizes)
    naive = naive_rate(n, 20, args.repeats)
    print(f"naive per-robot Python loop at N = {n}: {naive:.3e} robot-steps/s; "
          f"vectorized / naive = {results[n] / naive:.1f}x")
    big = max(args.sizes)
    goal = 1e7
    print(f"goal >= {goal:.0e} robot-steps/s at N = {big}: "
          f"{'met' if results[big] >= goal else 'NOT met'} ({results[big]:.3e})")


if __name__ == "__main__":
    main()
