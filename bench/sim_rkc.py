"""An experiment kept for the record: a stabilized explicit method (RKC) in place of Dormand-Prince.

    python bench/sim_rkc.py [--duration 10] [--cases paper-formation paper-enclosing fleet100]

The question: on the fleets where Dormand-Prince's steps are held by stability (~2 ms, by the
relaxation's k |f'|^2 ~ 1e3/s), does a method whose stability interval grows with its number of
stages take longer steps at the trajectory accuracy `dgvf sim` promises? The candidate is RKC
(Sommeijer, Shampine & Verwer, J. Comput. Appl. Math. 88, 1997): second order, s stages with
damping 2/13 (real stability interval ~0.65 s^2), its own error estimate, the spectral radius by
a nonlinear power iteration (every 25 steps, times 1.2). It runs in the simulator's own loop
(`dgvf.core.sim.simulate`, its stepper replaced here) against Dormand-Prince at 1e-6 (the
default); reference: Dormand-Prince at 1e-8 with at most 5 ms steps. Printed per run: steps,
rejected steps, wall time, trajectory error (max over robots and 1 Hz samples), RKC's
evaluations and its last spectral radius. One core. First it checks RKC's order (second) on a
forced linear problem.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os

import numpy as np
from sim_step import fleet

import dgvf.core.sim as sim_module
from dgvf.core.integrate import Stepper
from dgvf.core.scenario import load

EPS_DAMP = 2.0 / 13.0


def coefficients(s):
    w0 = 1.0 + EPS_DAMP / (s * s)
    # Chebyshev T_j, T_j', T_j'' at w0
    T = [1.0, w0]
    dT = [0.0, 1.0]
    ddT = [0.0, 0.0]
    for j in range(2, s + 1):
        T.append(2 * w0 * T[j - 1] - T[j - 2])
        dT.append(2 * T[j - 1] + 2 * w0 * dT[j - 1] - dT[j - 2])
        ddT.append(4 * dT[j - 1] + 2 * w0 * ddT[j - 1] - ddT[j - 2])
    w1 = dT[s] / ddT[s]
    b = [0.0] * (s + 1)
    for j in range(2, s + 1):
        b[j] = ddT[j] / (dT[j] ** 2)
    b[0] = b[1] = b[2]
    a = [1.0 - b[j] * T[j] for j in range(s + 1)]
    c = [0.0] * (s + 1)
    for j in range(2, s + 1):
        c[j] = dT[s] * ddT[j] / (ddT[s] * dT[j])
    c[1] = c[2] / dT[2]
    c[s] = 1.0
    mu_t1 = b[1] * w1
    stages = []
    for j in range(2, s + 1):
        mu = 2 * b[j] * w0 / b[j - 1]
        nu = -b[j] / b[j - 2]
        mu_t = 2 * b[j] * w1 / b[j - 1]
        gam_t = -a[j - 1] * mu_t
        stages.append((mu, nu, mu_t, gam_t, c[j - 1]))
    return mu_t1, c[1], stages


def norm(v):
    """Euclidean norm of a state tuple (arrays or floats)."""
    return math.sqrt(sum(float(np.dot(c, c)) if np.ndim(c) else c * c for c in v))


def comb(*terms):
    """sum of coef * tuple"""
    out = None
    for coef, v in terms:
        if coef == 0.0:
            continue
        if out is None:
            out = [coef * vi for vi in v]
        else:
            for j, vi in enumerate(v):
                out[j] = out[j] + coef * vi
    return tuple(out)


class RKC:
    def __init__(self, rates):
        self.rates = rates
        self.rho = None
        self.since = 0
        self.v = None
        self.held = None
        self.evals = 0
        self._cand = None

    def F(self, t, y):
        self.evals += 1
        return self.rates(t, y)

    def spectral_radius(self, t, y, F0):
        v = self.v if self.v is not None else F0
        dyn = math.sqrt(np.finfo(float).eps) * (norm(y) + 1.0)
        vn = norm(v)
        if vn == 0.0:
            v = tuple(np.ones_like(c) if np.ndim(c) else 1.0 for c in y)
            vn = math.sqrt(sum(float(np.size(c)) for c in y))
        v = tuple(c * (dyn / vn) for c in v)
        rho = 0.0
        for _ in range(30):
            Fv, _ = self.F(t, tuple(a + b for a, b in zip(y, v, strict=True)))
            d = tuple(a - b for a, b in zip(Fv, F0, strict=True))
            dn = norm(d)
            old, rho = rho, dn / dyn
            if dn == 0.0:
                break
            v = tuple(c * (dyn / dn) for c in d)
            if abs(rho - old) <= 0.01 * rho:
                break
        self.v = v
        return 1.2 * rho

    def forget(self):
        self.held = None

    def __call__(self, t, y, h):
        held = self.held
        first = held[2] if held is not None and held[0] == t and held[1] is y else None
        if first is None:
            first = self.F(t, y)
        F0, aux0 = first
        if self.rho is None or self.since >= 25:
            self.rho = self.spectral_radius(t, y, F0)
            self.since = 0
        s = 1 + int(math.sqrt(1.0 + 1.54 * h * self.rho))
        s = max(s, 2)
        mu_t1, _, stages = coefficients(s)
        y_prev2 = y
        y_prev = comb((1.0, y), (mu_t1 * h, F0))
        for mu, nu, mu_t, gam_t, cj1 in stages:
            Fp, _ = self.F(t + cj1 * h, y_prev)
            y_new = comb((1.0 - mu - nu, y), (mu, y_prev), (nu, y_prev2), (mu_t * h, Fp), (gam_t * h, F0))
            y_prev2, y_prev = y_prev, y_new
        y_new = y_prev
        last = self.F(t + h, y_new)
        est = tuple((12.0 * (a - b) + 6.0 * h * (f0 + f1)) / 15.0
                    for a, b, f0, f1 in zip(y, y_new, F0, last[0], strict=True))
        self._cand = ((t + h, y_new, last), (t, y, first))
        return y_new, est, y, aux0

    def accepted(self, ok):
        self.held = self._cand[0 if ok else 1]
        if ok:
            self.since += 1
        else:
            self.since = 25


def order_check() -> None:
    """RKC's order on y1' = -2 (y1 - cos t) - sin t, y2' = y1 (exact: cos t, sin t) at t = 1, with
    the number of stages held at s: the error should fall 4x per halving of the step."""
    def rates(t, y):
        return (-2.0 * (y[0] - math.cos(t)) - math.sin(t), y[0]), None

    for s in (2, 5, 9):
        errors = []
        for h in (0.1, 0.05, 0.025, 0.0125):
            step = RKC(rates)
            step.rho = ((s - 1) ** 2 - 1) / (1.54 * h) + 1e-9   # the radius that gives s stages
            step.since = -10**9                                  # never re-estimated
            t, y = 0.0, (1.0, 0.0)
            for _ in range(round(1.0 / h)):
                y = step(t, y, h)[0]
                step.accepted(True)
                t += h
            errors.append(abs(y[0] - math.cos(1.0)) + abs(y[1] - math.sin(1.0)))
        ratios = ", ".join(f"{a / b:.2f}" for a, b in itertools.pairwise(errors))
        print(f"# order check, s = {s}: error ratios per halving of the step {ratios}")


def run(scenario, duration, rkc: bool):
    original = sim_module.make_stepper
    holder = {}
    if rkc:
        def mk(implicit, transport, rates, solver, error, h, h_max):
            step = RKC(rates)
            holder["s"] = step
            return Stepper(step, error, order=2, h=h, h_max=h_max)
        sim_module.make_stepper = mk
    try:
        r = sim_module.simulate(scenario, duration, full_record=True)
        return r, holder.get("s")
    finally:
        sim_module.make_stepper = original


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--cases", nargs="*", default=["paper-formation", "paper-enclosing", "fleet100"])
    ap.add_argument("--atols", nargs="*", default=["1e-6", "1e-5", "1e-4"])
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    T = args.duration
    order_check()
    print(f"# one core; {T:g} s simulated; trajectory error against Dormand-Prince at 1e-8, steps <= 5 ms")
    print("| case | method | atol | steps | rejected | wall (s) | trajectory error (m) | work |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.cases:
        if name.startswith("fleet"):
            def make(extra, n=int(name[5:])):
                return fleet(n, extra)
        else:
            def make(extra, name=name):
                return load(name, extra)
        common = ["integration.accuracy=trajectory", "integration.record_hz=1"]
        ref, _ = run(make([*common, "integration.trajectory_atol=1e-8", "integration.max_step=0.005"]), T, False)
        dp, _ = run(make([*common, "integration.trajectory_atol=1e-6"]), T, False)
        err = float(np.linalg.norm(dp.positions - ref.positions, axis=2).max())
        print(f"| {name} | Dormand-Prince | 1e-6 | {dp.steps} | {dp.rejected} | {dp.wall_time:.2f} | {err:.2e} | |",
              flush=True)
        for atol in args.atols:
            r, st = run(make([*common, f"integration.trajectory_atol={atol}"]), T, True)
            err = float(np.linalg.norm(r.positions - ref.positions, axis=2).max())
            print(f"| {name} | RKC | {atol} | {r.steps} | {r.rejected} | {r.wall_time:.2f} | {err:.2e} | "
                  f"{st.evals} evaluations, rho {st.rho:.0f}/s |", flush=True)


if __name__ == "__main__":
    main()
