"""Errors a run is judged by, and the summary JSON every mode writes (DESIGN.md section 7).

- path error of robot i: |phi_i| = |x_i - f(w1_i) - g(w2_i)|, with f the true target position
  when the robots track a target (an observer's view, not the robot's estimate);
- coordination error of edge (i, j): |w_i - w_j - Delta_ij| for w1 and w2;
- speed error of robot i: |w_i' - w*'| for w1 and w2.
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


def converged_at(times: Sequence[float], path_max: Sequence[float],
                 coord_max: Sequence[float], tol_path: float, tol_coord: float) -> float | None:
    """First sample time after which both errors stay within tolerance to the end, else None."""
    t_conv = None
    for t, p, c in zip(times, path_max, coord_max, strict=True):
        ok = p <= tol_path and c <= tol_coord
        if ok and t_conv is None:
            t_conv = t
        elif not ok:
            t_conv = None
    return t_conv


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
