"""An experiment kept for the record: a stiff W-method in place of Dormand-Prince in `dgvf sim`.

    python bench/sim_wmethod.py [--duration 20]

The question: does an integrator that treats the stiff relaxation implicitly take fewer steps at
the trajectory accuracy `dgvf sim` promises (every robot within 1e-2 m of a converged reference
at every sample)? The candidate is ROS34PW2 (Rang & Angermann, BIT 45, 2005), a Rosenbrock
W-method of order 3 for *any* matrix W with an embedded order-2 solution, on the full
derivative, with W the model's structured relaxation Jacobian and its closed-form solve
(dgvf.core.models.Dynamics.solver, what the split step uses). It runs in the simulator's own
loop (`dgvf.core.sim.simulate`, its stepper replaced here), at several absolute tolerances,
against Dormand-Prince at the same tolerances; reference: Dormand-Prince at 1e-8 with at most
5 ms steps. Printed per run: steps, rejected steps, wall time, trajectory error (max over
robots and 1 Hz samples). One core.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from sim_step import fleet  # bench/ is on the path when this file runs

import dgvf.core.sim as sim_module
from dgvf.core.integrate import Stepper
from dgvf.core.scenario import load

# ROS34PW2 in the standard form (I - gamma h W) k_i = h F(y + sum_j alpha_ij k_j) + h W sum_j gamma_ij k_j
GAMMA = 0.43586652150845900
ALPHA = ((), (0.87173304301691801,), (0.84457060015369423, -0.11299064236484185), (0.0, 0.0, 1.0))
GAMMAS = ((), (-0.87173304301691801,), (-0.90338057013044082, 0.054180672388095326),
          (0.24212380706095346, -1.2232505839045147, 0.54526025533510214))
B = (0.24212380706095346, -1.2232505839045147, 1.54526025533510214, 0.43586652150845900)
BHAT = (0.37810903145819369, -0.096042292212423178, 0.5, 0.21793326075422950)


def transformed():
    """The form without products by W (Hairer & Wanner IV.7): u_i = sum_{j<=i} G_ij k_j gives
    (I - gamma h W) u_i = gamma h F(y + sum_j a_ij u_j) + gamma sum_j c_ij u_j, y+ = y + sum m_i u_i,
    with a = alpha G^-1, c = -G^-1 (below the diagonal), m = b G^-1."""
    G = np.array([[GAMMAS[i][j] if j < i else GAMMA if j == i else 0.0 for j in range(4)] for i in range(4)])
    Gi = np.linalg.inv(G)
    alpha = np.array([[ALPHA[i][j] if j < i else 0.0 for j in range(4)] for i in range(4)])
    a, c = alpha @ Gi, -Gi
    m, mhat = np.array(B) @ Gi, np.array(BHAT) @ Gi
    nodes = [sum(row) for row in ALPHA]
    return [list(a[i, :i]) for i in range(4)], [list(c[i, :i]) for i in range(4)], list(m), list(m - mhat), nodes


A, C, M, E, NODES = transformed()


def w_step(t, y, h, rates, solver):
    gh = GAMMA * h
    us, solve, aux0 = [], None, None
    for i in range(4):
        yi = tuple(yj + sum(a * u[j] for a, u in zip(A[i], us, strict=True)) for j, yj in enumerate(y)) if i else y
        F, aux = rates(t + NODES[i] * h, yi)
        if i == 0:
            aux0, solve = aux, solver(y, aux, gh)
        us.append(solve(tuple(gh * F[j] + GAMMA * sum(c * u[j] for c, u in zip(C[i], us, strict=True))
                              for j in range(len(y)))))
    y_new = tuple(yj + sum(m * u[j] for m, u in zip(M, us, strict=True)) for j, yj in enumerate(y))
    est = tuple(sum(e * u[j] for e, u in zip(E, us, strict=True)) for j in range(len(y)))
    return y_new, est, y, aux0


def run(scenario, duration, w_method: bool):
    original = sim_module.make_stepper
    if w_method:  # the simulator's loop with this stepper (order 2: the embedded solution's)
        sim_module.make_stepper = lambda implicit, transport, rates, solver, error, h, h_max: Stepper(
            lambda t, y, dt: w_step(t, y, dt, rates, solver), error, order=2, h=h, h_max=h_max)
    try:
        return sim_module.simulate(scenario, duration, full_record=True)
    finally:
        sim_module.make_stepper = original


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    T = args.duration
    cases = [("paper-formation", lambda extra: load("paper-formation", extra)),
             ("paper-enclosing", lambda extra: load("paper-enclosing", extra)),
             ("bench fleet, N = 100", lambda extra: fleet(100, extra))]
    print(f"# one core; {T:g} s simulated; trajectory error against Dormand-Prince at 1e-8, steps <= 5 ms")
    print("| case | method | atol | steps | rejected | wall (s) | trajectory error (m) |")
    print("|---|---|---|---|---|---|---|")
    for name, make in cases:
        common = ["integration.accuracy=trajectory", "integration.record_hz=1"]
        ref = run(make([*common, "integration.trajectory_atol=1e-8", "integration.max_step=0.005"]), T, False)
        for method, atols in (("W-method", ("1e-5", "1e-4", "1e-3")), ("Dormand-Prince", ("1e-5", "1e-4", "1e-3"))):
            for atol in atols:
                r = run(make([*common, f"integration.trajectory_atol={atol}"]), T, method == "W-method")
                err = float(np.linalg.norm(r.positions - ref.positions, axis=2).max())
                print(f"| {name} | {method} | {atol} | {r.steps} | {r.rejected} | {r.wall_time:.2f} | {err:.2e} |",
                      flush=True)


if __name__ == "__main__":
    main()
