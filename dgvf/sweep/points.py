"""The points of a sweep: the product of the grids and the seeds, each a normal run's overrides.

A point's identity is a hash of everything that decides its result: the scenario as it resolves
with the point's overrides (its whole validated spec, so an edit of the file or of a built-in is a
new point) and the code that runs it (every source file of dgvf), so a rerun skips the points it
has and runs only what changed.
"""

from __future__ import annotations

import hashlib
import itertools
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path


class SweepError(ValueError):
    """A grid, a seed range or a key that cannot make a sweep (the message names it)."""


@dataclass(frozen=True)
class Grid:
    key: str                 # a scenario key, as for --set
    values: tuple[str, ...]  # TOML values, as written


def parse_grid(text: str) -> Grid:
    """``KEY=V1,V2,...``: commas inside brackets or braces belong to a value (``k=[1,2],[3,4]``)."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise SweepError(f"--grid {text!r}: expected KEY=V1,V2,...")
    values, depth, start = [], 0, 0
    for j, ch in enumerate(rest):
        if ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            values.append(rest[start:j].strip())
            start = j + 1
    values.append(rest[start:].strip())
    if any(not v for v in values):
        raise SweepError(f"--grid {text!r}: an empty value")
    if len(set(values)) != len(values):
        raise SweepError(f"--grid {text!r}: a value given twice")
    return Grid(key, tuple(values))


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0..99`` (both ends included), ``3`` or ``1,5,9``."""
    m = re.fullmatch(r"\s*(\d+)\s*\.\.\s*(\d+)\s*", text)
    try:
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if hi < lo:
                raise SweepError(f"--seeds {text!r}: the range ends before it starts")
            return tuple(range(lo, hi + 1))
        seeds = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise SweepError(f"--seeds {text!r}: expected A..B, N or N1,N2,...") from None
    if len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
        raise SweepError(f"--seeds {text!r}: seeds are distinct and not negative")
    return seeds


@dataclass(frozen=True)
class Point:
    values: tuple[tuple[str, str], ...]   # (key, value) of each grid, in the grids' order
    seed: int | None                      # None: the scenario's own seed

    @property
    def overrides(self) -> tuple[str, ...]:
        out = tuple(f"{k}={v}" for k, v in self.values)
        return out if self.seed is None else (*out, f"seed={self.seed}")

    @property
    def label(self) -> str:
        """The grid point (seeds left out): what the aggregates are grouped by."""
        return ", ".join(f"{k}={v}" for k, v in self.values) or "(scenario)"


def points(grids: list[Grid], seeds: tuple[int, ...] | None) -> list[Point]:
    combos = itertools.product(*[[(g.key, v) for v in g.values] for g in grids])
    return [Point(tuple(c), s) for c in combos for s in (seeds if seeds else (None,))]


@cache
def code_version() -> str:
    """A hash of every source file of dgvf (core, runtime, processes): results of other code are
    other points."""
    import dgvf
    import dgvf.agent
    import dgvf.monitor
    import dgvf.plant
    import dgvf.target

    h = hashlib.sha256()
    roots = sorted({Path(p.__file__).parent for p in (dgvf, dgvf.agent, dgvf.monitor, dgvf.plant,
                                                     dgvf.target)})
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def identity(scenario, mode: str, base: tuple[str, ...], point: Point) -> str:
    """The hash a point's result is kept under (raises ScenarioError for a point that does not
    load: a grid value the schema refuses)."""
    import msgspec

    from dgvf.core.scenario import load

    s = load(scenario, [*base, *point.overrides])
    h = hashlib.sha256()
    for part in (code_version(), mode, s.name, msgspec.json.encode(s.spec)):
        h.update(part if isinstance(part, bytes) else part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]
