"""When the fleet was back within tolerance after each fault, from the monitor's recording.

The monitor records, per sample of the shared grid, every robot's path error (``errors/path``)
and every edge's coordination errors (``errors/coord/w1``, ``/w2``), with NaN for a robot or an
edge whose report had not arrived. A fault's recovery time is the first *complete* sample (every
robot and edge reported) at or after its heal that is within the scenario's tolerances, after
which no reported error leaves them until the next fault starts (or the recording ends). A
sample with reports missing says nothing either way (a report late under load, or a robot cut
off), so it neither counts as back nor resets the recovery.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from dgvf.core import metrics


@dataclass(frozen=True)
class Series:
    t: list[float]
    path: list[list[float]]        # per sample, per robot
    coord: list[list[float]]       # per sample, per edge, w1 then w2

    def complete(self, k: int) -> bool:
        return all(math.isfinite(v) for v in self.path[k]) and all(math.isfinite(v) for v in self.coord[k])

    def exceeds(self, k: int, tol_path: float, tol_coord: float) -> bool:
        """A reported error of sample k is out of tolerance (NaN compares False)."""
        return any(v > tol_path for v in self.path[k]) or any(v > tol_coord for v in self.coord[k])

    def peak(self, t0: float, t1: float) -> tuple[float, float]:
        """Largest path and coordination errors reported in [t0, t1] (NaN if none)."""
        p = [v for k, t in enumerate(self.t) if t0 <= t <= t1 for v in self.path[k] if math.isfinite(v)]
        c = [v for k, t in enumerate(self.t) if t0 <= t <= t1 for v in self.coord[k] if math.isfinite(v)]
        return (max(p) if p else math.nan, max(c) if c else math.nan)


def read(recording: str | Path) -> Series:
    """The error series of a monitor recording (.rrd), in sample order."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    chunks = list(RrdReader(str(recording)).stream())

    def rows(entity: str) -> dict[float, list[float]]:
        batches = [c.to_record_batch() for c in chunks if c.entity_path == entity and not c.is_static]
        if not batches:
            raise ValueError(f"{recording}: no {entity} series (not a monitor recording?)")
        out = {}
        for b in batches:
            tbl = pa.Table.from_batches([b])
            times = tbl.column("sim_time").to_pylist()
            values = tbl.column("Scalars:scalars").to_pylist()
            for t, v in zip(times, values, strict=True):
                if v is not None:
                    sec = t.total_seconds() if hasattr(t, "total_seconds") else t / 1e9
                    out[round(sec, 9)] = [math.nan if x is None else float(x) for x in v]
        return out

    path, w1, w2 = rows("/errors/path"), rows("/errors/coord/w1"), rows("/errors/coord/w2")
    times = sorted(set(path) & set(w1) & set(w2))
    return Series(times, [path[t] for t in times], [w1[t] + w2[t] for t in times])


def back_within(series: Series, after: float, until: float, tol_path: float, tol_coord: float) -> float | None:
    """dgvf.core.metrics.back_within over the recording's series."""
    n = len(series.t)
    return metrics.back_within(series.t, [series.exceeds(k, tol_path, tol_coord) for k in range(n)],
                               [series.complete(k) for k in range(n)], after, until)


def report(series: Series, schedule: list, tol_path: float, tol_coord: float) -> list[dict]:
    """For each fault of the schedule (scenario.Fault): its peak errors from its start to the next
    fault's start, and when the fleet was back within tolerance after its heal (None: never)."""
    out = []
    starts = sorted(f.at for f in schedule)
    for f in schedule:
        nxt = min((s for s in starts if s > f.at), default=math.inf)
        back = None if f.heals_at is None else back_within(series, f.heals_at, nxt, tol_path, tol_coord)
        peak_path, peak_coord = series.peak(f.at, nxt)
        out.append({"key": f.key, "fault": f.describe(), "at": f.at, "heals_at": f.heals_at,
                    "back_within_tolerance_at": back,
                    "recovery_s": None if back is None else round(back - f.heals_at, 3),
                    "peak_path_error": peak_path, "peak_coord_error": peak_coord})
    return out
