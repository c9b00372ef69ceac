"""A run's errors over time: the monitor's own view, and the same read back from its recording.

One sample per telemetry tick of the shared grid (sample times t), with, per sample:

- ``path``: |phi_i| of every robot (NaN for a robot that did not report);
- ``coord``: for every behaviour k = 1..m, |w_k,i - w_k,j - Delta_k,ij| of every edge (NaN where
  an end did not report);
- ``leader``: a pinned target's max_i |w1_i - w1*_i - w1_L(t)| (NaN without one);
- ``reported``: how many robots reported; a sample is complete when all of them did.

The observer (monitor/observer.py) appends to a Series as it closes samples and writes them to
the recording (monitor/recording.py); ``read`` gives the same Series from the file, so `dgvf run`,
`dgvf up` and the tests judge a run (convergence, each fault's recovery) by one rule: every
behaviour's errors and the leader's count, and only a complete sample can be within tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from dgvf.core import metrics


@dataclass
class Series:
    robots: int
    t: list[float] = field(default_factory=list)
    path: list[list[float]] = field(default_factory=list)          # per sample, per robot
    coord: list[list[list[float]]] = field(default_factory=list)   # per sample, per behaviour, per edge
    leader: list[float] = field(default_factory=list)               # per sample (NaN: no leader)
    reported: list[int] = field(default_factory=list)               # per sample

    def add(self, t: float, path: list[float], coord: list[list[float]], leader: float, reported: int) -> None:
        self.t.append(t)
        self.path.append(list(path))
        self.coord.append([list(c) for c in coord])
        self.leader.append(leader)
        self.reported.append(reported)

    def __len__(self) -> int:
        return len(self.t)

    def path_max(self, k: int) -> float:
        """The largest path error reported in sample k (NaN if none was)."""
        return max((v for v in self.path[k] if not math.isnan(v)), default=math.nan)

    def coord_max(self, k: int) -> float:
        """The largest coordination error reported in sample k, over behaviours, edges and the
        leader's edges (0 if none was)."""
        vals = [v for c in self.coord[k] for v in c if not math.isnan(v)]
        if not math.isnan(self.leader[k]):
            vals.append(self.leader[k])
        return max(vals, default=0.0)

    def complete(self, k: int) -> bool:
        return self.reported[k] == self.robots

    def exceeds(self, k: int, tol_path: float, tol_coord: float) -> bool:
        """A reported error of sample k is out of tolerance (NaN compares False)."""
        return self.path_max(k) > tol_path or self.coord_max(k) > tol_coord

    def converged_at(self, tol_path: float, tol_coord: float) -> float | None:
        """dgvf.core.metrics.converged_at: the first time after which every sample is complete
        and within tolerance."""
        n = len(self)
        return metrics.converged_at(self.t, [self.path_max(k) for k in range(n)],
                                    [self.coord_max(k) for k in range(n)], tol_path, tol_coord,
                                    [self.complete(k) for k in range(n)]) if n else None

    def back_within(self, after: float, starts: Sequence[float], tol_path: float, tol_coord: float,
                    until: float = math.inf) -> float | None:
        """dgvf.core.metrics.back_within: after a heal at ``after``, the first complete sample
        from which no reported error leaves the tolerances until the next of ``starts`` after it."""
        n = len(self)
        return metrics.back_within(self.t, [self.exceeds(k, tol_path, tol_coord) for k in range(n)],
                                   [self.complete(k) for k in range(n)], after, starts, until)

    def within(self, tol_path: float, tol_coord: float, complete: bool = True) -> list[bool]:
        """Per sample: every reported error within both tolerances, at least one robot reported,
        and (``complete``) every robot reported."""
        return [not math.isnan(self.path_max(k)) and not self.exceeds(k, tol_path, tol_coord)
                and (self.complete(k) or not complete) for k in range(len(self))]

    def maxima(self) -> tuple[list[float], list[float], list[float]]:
        """(t, path_max, coord_max) per sample."""
        n = len(self)
        return self.t, [self.path_max(k) for k in range(n)], [self.coord_max(k) for k in range(n)]

    def peak(self, t0: float, t1: float) -> tuple[float, float]:
        """Largest path and coordination errors reported in [t0, t1] (NaN if none)."""
        ks = [k for k, t in enumerate(self.t) if t0 <= t <= t1]
        p = [self.path_max(k) for k in ks if not math.isnan(self.path_max(k))]
        c = [self.coord_max(k) for k in ks if self.reported[k]]
        return (max(p) if p else math.nan, max(c) if c else math.nan)


def read(recording: str | Path) -> Series:
    """The Series of a monitor recording (.rrd), in sample order."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    chunks = list(RrdReader(str(recording)).stream())
    entities = {c.entity_path for c in chunks}

    def rows(entity: str) -> dict[float, list[float]]:
        batches = [c.to_record_batch() for c in chunks if c.entity_path == entity and not c.is_static]
        if not batches:
            raise ValueError(f"{recording}: no {entity} series (not a monitor recording?)")
        out = {}
        for b in batches:
            tbl = pa.Table.from_batches([b])
            for t, v in zip(tbl.column("sim_time").to_pylist(), tbl.column("Scalars:scalars").to_pylist(),
                            strict=True):
                if v is not None:
                    out[round(t.total_seconds(), 9)] = [math.nan if x is None else float(x) for x in v]
        return out

    path, reported = rows("/errors/path"), rows("/samples/reported")
    m = 0
    while f"/errors/coord/w{m + 1}" in entities:
        m += 1
    coord = [rows(f"/errors/coord/w{k + 1}") for k in range(m)]
    leader = rows("/errors/leader") if "/errors/leader" in entities else {}
    robots = len(next(iter(path.values()))) if path else 0
    series = Series(robots)
    for t in sorted(set(path).intersection(reported, *coord)):
        series.add(t, path[t], [c[t] for c in coord], leader.get(t, [math.nan])[0], int(reported[t][0]))
    return series
