"""Record what the two-behaviour code computes, so a generalisation can be held to it bit for bit.

    python tests/golden/record_m2.py        # writes tests/golden/m2.json

Run once on the code before the m-behaviour generalisation (commit 80e7e7f; since then only the
Dynamics constructor call is ported to the m-behaviour form); tests/test_golden_m2.py compares the
current code against the file. It records, for each case, the `dgvf sim` summary
(without the wall time), the final state and SHA-256 digests of every recorded array; and the
outputs of the scalar building blocks (field, split and Dormand-Prince steps, the robot process's
fused step) on seeded inputs. Floats are stored with repr, which round-trips exactly.

The numbers depend on the machine's libm and numpy's SIMD kernels: ``fingerprint`` digests a few
transcendental functions, so the test knows when it runs where the file was not recorded.
"""

from __future__ import annotations

import hashlib
import json
import math
import random
import sys
from pathlib import Path

import numpy as np

from dgvf.core.backend import SCALAR
from dgvf.core.curves import Circle, ExpressionCurve, Polynomial, Sine, Star
from dgvf.core.expressions import Expression1D
from dgvf.core.field import coordination
from dgvf.core.integrate import dopri_step, split_step
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle
from dgvf.core.scalar_step import ScalarSplitStep
from dgvf.core.scenario import load
from dgvf.core.sim import simulate

OUT = Path(__file__).with_name("m2.json")

BUILTINS = ["paper-circumnavigation", "paper-enclosing", "paper-experiment-circle",
            "paper-experiment-star", "paper-formation"]
#: (scenario, overrides, duration or None for the scenario's): short runs for the fast test ...
FAST = [(name, [], 2.0) for name in BUILTINS] + [
    ("paper-circumnavigation", ["robot.heading_law=proportional"], 2.0),
    ("paper-experiment-circle", ["interception.target.feed_forward=false"], 2.0),
    ("paper-enclosing", ["robot.v_max=20.0"], 2.0),
    ("paper-enclosing", ["robot.model=unicycle", "integration.max_step=0.002"], 1.0),
    ("paper-enclosing", ["graph.type=ring", "gains.kc1=5.0", "gains.kc2=7.0"], 2.0),
]
#: ... and whole runs for the slow one.
FULL = [(name, [], None) for name in BUILTINS] + [
    ("paper-circumnavigation", ["robot.heading_law=proportional"], None),
    ("paper-experiment-circle", ["interception.target.feed_forward=false"], None),
    ("paper-experiment-star", ["interception.target.feed_forward=false"], None),
]


def fingerprint() -> str:
    s = np.linspace(-50.0, 50.0, 4001)
    parts = [np.sin(s), np.cos(s), np.arctan(s), np.sqrt(np.abs(s)), np.arctan2(s, 1.0 + s * s),
             np.array([math.sin(v) + math.cos(v) + math.atan(v) for v in s])]
    return hashlib.sha256(b"".join(p.tobytes() for p in parts)).hexdigest()


def digest(a) -> str | None:
    if a is None:
        return None
    return hashlib.sha256(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes()).hexdigest()


def sim_case(name, overrides, duration) -> dict:
    s = load(name, overrides)
    r = simulate(s, duration)
    summary = r.summary()
    for key in ("wall_time_s", "engine", "compile_s"):  # how long, and what ran it (numpy here)
        summary["integration"].pop(key, None)
    return {
        "scenario": name, "overrides": overrides, "duration": duration,
        "summary": summary,
        "final_state": [[float(v) for v in np.broadcast_to(c, (s.count,))] for c in r.final_state],
        "digests": {"times": digest(r.times), "path_error": digest(r.path_error),
                    "coord_error": digest(r.coord_error), "speed_error": digest(r.speed_error),
                    "positions": digest(r.positions), "target": digest(r.target)},
    }


G3 = ExpressionCurve(Expression1D("10*sin(s)*atan(s)"), Expression1D("0"),
                     Expression1D("10*cos(s)"))


def _steps(dyn, model, y, ref, nb, target, h) -> dict:
    """One seeded state through rates, the steps and the fused step."""
    n = dyn.n
    kc1, kc2 = dyn.kc1, dyn.kc2
    c1 = coordination(y[n + 1], ref[0], [(a, b) for a, b, _, _ in nb], kc1)
    c2 = coordination(y[n + 2], ref[1], [(e, f) for _, _, e, f in nb], kc2)
    F, fld = dyn.rates(y, c1, c2, target, SCALAR)
    case = {"c1": c1, "c2": c2, "rates": list(F), "phi": list(fld.phi),
            "chi_x": list(fld.chi_x), "chi_w": [fld.chi_w1, fld.chi_w2]}
    if not model.exact_transport:
        yd, est, _, _ = dopri_step(0.0, y, h, lambda t, yy: dyn.rates(yy, c1, c2, target, SCALAR))
        case["dopri"] = [list(yd), list(est), dyn.step_error(y, est, fld, 1e-6, 1e-2, SCALAR)]
        return case
    ys, est, ymid, fl = split_step(
        2.0, y, h, lambda t, yy, dt: dyn.transport(yy, dt, target, SCALAR),
        lambda t, yy: dyn.relaxation_rates(yy, c1, c2, target, SCALAR),
        lambda yy, f_, a: dyn.solver(f_, len(nb), a, SCALAR))
    case["split"] = [list(ys), list(est), dyn.step_error(ymid, est, fl, 1e-6, 1e-2, SCALAR)]
    fused = ScalarSplitStep(dyn, ref, 1e-6, 1e-2)
    sums = (len(nb), sum(a - b for a, b, _, _ in nb), sum(e - f for _, _, e, f in nb))
    fused.neighbours = lambda t: sums
    fused.target = (lambda t: target) if target is not None else None
    yf, estf, ymf, errf = fused(2.0, y, h)
    case["fused"] = [list(yf), list(estf), list(ymf), errf]
    return case


def scalar_cases() -> list[dict]:
    """Seeded states through the scalar building blocks of a robot process."""
    rng = random.Random(20261215)
    out = []
    for c in range(40):
        n = 2 + c % 2
        tracking = c % 4 == 3
        model = [SingleIntegrator(), Unicycle(k_theta=4.0), Unicycle(heading_law="proportional"),
                 SingleIntegrator()][c % 4]
        fcurve = None if tracking else (Circle(4.0) if n == 3 else Sine(2.0, 30.0))
        g = G3 if n == 3 else (Star(1.5, 0.2, 3.0) if c % 3
                               else Polynomial((0.0, 1.0), (0.0, 0.0, 0.3)))
        k = tuple(rng.uniform(0.3, 3.0) for _ in range(n))
        kc = rng.uniform(0.0, 5.0)
        speeds = (rng.uniform(-2, 2), rng.uniform(-2, 2))
        dyn = Dynamics(n, model, (fcurve, g), k, (kc, 0.5 * kc), speeds,
                       target_feed_forward=tracking and c % 8 == 3)
        y = tuple(rng.uniform(-3, 3) for _ in range(n + 3))
        ref = (rng.uniform(-1, 1), rng.uniform(-1, 1))
        nb = [tuple(rng.uniform(-3, 3) for _ in range(4)) for _ in range(c % 4)]
        target = ((0.3, -0.2, 0.1)[:n], (0.05, 0.02, -0.01)[:n]) if tracking else None
        h = [1e-3, 0.01, 0.05][c % 3]
        out.append(_steps(dyn, model, y, ref, nb, target, h))
    return out


def main() -> None:
    data = {"recorded_at": "80e7e7f", "numpy": np.__version__, "python": sys.version.split()[0],
            "fingerprint": fingerprint(), "scalar": scalar_cases(), "fast": [], "full": []}
    for kind, cases in (("fast", FAST), ("full", FULL)):
        for name, overrides, duration in cases:
            print(kind, name, overrides, flush=True)
            data[kind].append(sim_case(name, overrides, duration))
    OUT.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
