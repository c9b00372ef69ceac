"""Errors a run is judged by, and the summary JSON every mode writes (docs/scenarios.md, "The summary").

- path error of robot i: |phi_i| = |x_i - f(w1_i) - g(w2_i) - f_3(w3_i) - ...|, with f the true target position
  when the robots track a target (an observer's view, not the robot's estimate);
- coordination error of edge (i, j): |w_k,i - w_k,j - Delta_k,ij| for every behaviour k = 1..m
  (and, for a pinned target, its edges: |w1_i - w1*_i - w1_L(t)|);
- speed error of robot i: |w_k,i' - w_k*'| for every behaviour.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

SCHEMA_VERSION = 1


def coordination_errors(w: Sequence[float], ref: Sequence[float],
                        edges: Sequence[tuple[int, int]]) -> list[float]:
    """|w_i - w_j - (w*_i - w*_j)| for every edge (i, j)."""
    return [abs((w[i] - ref[i]) - (w[j] - ref[j])) for i, j in edges]


def within(path_max: Sequence[float], coord_max: Sequence[float], tol_path: float, tol_coord: float,
           complete: Sequence[bool] | None = None) -> list[bool]:
    """Per sample: both errors within tolerance (and, if given, every robot reported)."""
    ok = [p <= tol_path and c <= tol_coord for p, c in zip(path_max, coord_max, strict=True)]
    if complete is not None:
        ok = [a and b for a, b in zip(ok, complete, strict=True)]
    return ok


def converged_at(times: Sequence[float], path_max: Sequence[float],
                 coord_max: Sequence[float], tol_path: float, tol_coord: float,
                 complete: Sequence[bool] | None = None) -> float | None:
    """First sample time after which both errors stay within tolerance to the end, else None.

    A sample at which some robot did not report (``complete`` False) is not within tolerance:
    a fleet with a robot missing has not converged, whatever the others do.
    """
    t_conv = None
    for t, ok in zip(times, within(path_max, coord_max, tol_path, tol_coord, complete), strict=True):
        if ok and t_conv is None:
            t_conv = t
        elif not ok:
            t_conv = None
    return t_conv


def back_within(times: Sequence[float], exceeds: Sequence[bool], complete: Sequence[bool],
                heal: float, starts: Sequence[float] = (), until: float = math.inf) -> float | None:
    """After a fault healed at ``heal``: the first complete sample time from which no reported
    error leaves the tolerances until the next disturbance starts after it (``starts``: the
    start times of every fault of the run) or the end; None if there is none before ``until``
    (a reconfiguration's formation is judged only until the next one replaces it).

    Whatever other faults do: one that started before the fleet was back (overlapping, nested
    or back to back) only delays the answer, and one that starts after it does not undo it.
    ``exceeds[k]``: a reported error of sample k is out of tolerance. A sample with reports
    missing (late under load, or a robot being cut off as the next fault starts) says nothing
    either way: it neither counts as back nor resets the recovery."""
    t_back = None
    for t, bad, full in zip(times, exceeds, complete, strict=True):
        if t < heal - 1e-9:
            continue
        if t >= until - 1e-9:
            break
        if t_back is not None and any(t_back < s <= t + 1e-9 for s in starts):
            return t_back  # held until the next disturbance
        if bad:
            t_back = None
        elif t_back is None and full:
            t_back = t
    return t_back


def _finite(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def summary(*, scenario: str, mode: str, robots: int, sim_time: float, path_error_max: float,
            coord_error_max: tuple[float, float], speed_error_max: tuple[float, float],
            converged: float | None, tolerances: tuple[float, float], **extra) -> dict:
    out = {
        "schema": SCHEMA_VERSION,
        "scenario": scenario,
        "mode": mode,
        "robots": robots,
        "sim_time": round(sim_time, 6),
        "final": {
            "path_error_max": _finite(float(path_error_max)),
            "coord_error_max": [_finite(float(c)) for c in coord_error_max],
            "speed_error_max": [_finite(float(c)) for c in speed_error_max],
        },
        "converged_at": None if converged is None else round(float(converged), 6),
        "tolerances": {"path": tolerances[0], "coord": tolerances[1]},
    }
    out.update(extra)
    return out


def write_summary(data: dict, path: str | Path) -> None:
    """Write atomically, so a reader never sees half a summary."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)
