"""A sweep's results: one JSON file per finished point (what a rerun skips), the table of every
run (runs.csv) and the aggregates per grid point with 95 % intervals (aggregates.csv).

Intervals: for the fraction of runs that converged, Wilson's score interval; for medians (the time
to converge, the final errors), the distribution-free interval between the order statistics that
a binomial(n, 1/2) puts 95 % of the mass between (normal approximation, n >= 6; fewer runs give
no interval).
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from dgvf.sweep.execute import failed
from dgvf.sweep.points import Point

Z95 = 1.959963984540054


class Store:
    """``DIR/points/KEY.json`` per finished point, written whole (a killed sweep loses nothing)."""

    def __init__(self, folder: Path):
        self.folder = folder
        (folder / "points").mkdir(parents=True, exist_ok=True)

    def _path(self, key: str) -> Path:
        return self.folder / "points" / f"{key}.json"

    def has(self, key: str) -> bool:
        return self._path(key).exists()

    def put(self, key: str, point: Point, row: dict) -> None:
        path = self._path(key)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"values": point.values, "seed": point.seed, "row": row}))
        os.replace(tmp, path)

    def get(self, key: str) -> dict:
        return json.loads(self._path(key).read_text())["row"]


def rows(store: Store, plan: list[tuple[str, Point]], refused: list[tuple[Point, str]]) -> list[dict]:
    """Every point's row: the grid values, the seed, the results (a point whose values the schema
    refused is a row too, status "refused", with the reason), then the point's key."""
    out = []
    for key, p in plan:
        out.append({**dict(p.values), "seed": p.seed, **store.get(key), "key": key})
    for p, reason in refused:
        out.append({**dict(p.values), "seed": p.seed, **failed(reason, 0.0), "status": "refused",
                    "key": ""})
    return out


def write_csv(path: Path, table: list[dict]) -> None:
    if not table:
        return
    columns = list(table[0])
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, columns)
        w.writeheader()
        for r in table:
            w.writerow({k: "" if r.get(k) is None else r.get(k) for k in columns})


def wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1.0 + Z95 * Z95 / n
    centre = (p + Z95 * Z95 / (2 * n)) / d
    half = Z95 * math.sqrt(p * (1 - p) / n + Z95 * Z95 / (4 * n * n)) / d
    return (max(0.0, centre - half), min(1.0, centre + half))


def median_interval(values: list[float]) -> tuple[float, float, float]:
    """(median, low, high): low and high the order statistics around the median's 95 % interval."""
    xs = sorted(v for v in values if v is not None and math.isfinite(v))
    n = len(xs)
    if n == 0:
        return (math.nan, math.nan, math.nan)
    mid = xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])
    if n < 6:
        return (mid, math.nan, math.nan)
    half = Z95 * math.sqrt(n) / 2.0
    lo = max(0, math.floor(n / 2.0 - half))
    hi = min(n - 1, math.ceil(n / 2.0 + half) - 1)
    return (mid, xs[lo], xs[hi])


def aggregate(table: list[dict], keys: list[str]) -> list[dict]:
    """One row per grid point (the seeds pooled)."""
    groups: dict[tuple, list[dict]] = {}
    for r in table:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    out = []
    for values, rs in groups.items():
        ok = [r for r in rs if r["status"] not in ("failed", "refused")]
        conv = [r["converged_at"] for r in ok if r["converged_at"] is not None]
        lo, hi = wilson(len(conv), len(rs))
        row = dict(zip(keys, values, strict=True))
        row.update(runs=len(rs), failed=len(rs) - len(ok), converged=len(conv),
                   never_converged=len(ok) - len(conv),
                   converged_fraction=round(len(conv) / len(rs), 4),
                   converged_fraction_lo=round(lo, 4), converged_fraction_hi=round(hi, 4))
        for name in ("converged_at", "path_error_max", "coord_error_max"):
            src = conv if name == "converged_at" else [r[name] for r in ok]
            med, a, b = median_interval(src)
            row.update({f"{name}_median": med, f"{name}_lo": a, f"{name}_hi": b})
        sent = [r["messages_sent"] for r in ok if r["messages_sent"] is not None]
        row["messages_sent_mean"] = sum(sent) / len(sent) if sent else None
        dmin = [r["min_distance"] for r in ok if r["min_distance"] is not None]
        row["min_distance_min"] = min(dmin) if dmin else None
        out.append(row)
    return out


def fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def print_aggregates(agg: list[dict], keys: list[str]) -> None:
    head = [*keys, "runs", "converged (95% CI)", "converged_at median [95% CI] s",
            "path error median m", "failed"]
    print(" | ".join(head))
    for r in agg:
        conv = (f"{r['converged']}/{r['runs']} ({fmt(r['converged_fraction_lo'])}"
                f"..{fmt(r['converged_fraction_hi'])})")
        at = (f"{fmt(r['converged_at_median'])} [{fmt(r['converged_at_lo'])}, "
              f"{fmt(r['converged_at_hi'])}]")
        print(" | ".join([*(str(r[k]) for k in keys), str(r["runs"]), conv, at,
                          fmt(r["path_error_max_median"]), str(r["failed"])]))

