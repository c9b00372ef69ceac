"""The monitor's reports in the summary: the message statistics, each scheduled fault's recovery
and each live reconfiguration's time to the new formation (docs/runtime.md, "The summary")."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol

from .samples import Formation
from .series import Series


@dataclass
class Fault:
    """A scheduled fault as the monitor saw it: planned window, and the launcher's actual times
    (from its events; None until it announces them)."""

    index: int
    kind: str
    robots: list[int]
    text: str
    planned: tuple[float, float]
    started_at: float | None = None
    healed_at: float | None = None
    seen: set = field(default_factory=set)


def message_report(s: Scenario, stats: dict[int, protocol.Stats], rejected_at_monitor: dict) -> dict:
    """The summary's ``messages``: the agents' own counters (their latest Stats), summed, and per link."""
    sent = received = lost = rejected = dropped = duplicated = stale = incarnations = 0
    ticks = late = skipped = guard = filtered = sidesteps = 0
    reasons: Counter[str] = Counter()
    latency = protocol.empty_histogram()
    age = protocol.empty_age_histogram()
    links, agents = {}, {}
    for i, st in sorted(stats.items()):
        sent += st.sent
        agents[str(i)] = {"ticks": st.ticks, "sent": st.sent}  # this incarnation's, cumulative
        ticks += st.ticks
        late += st.late_ticks
        skipped += st.skipped_ticks
        guard += st.guard_events
        filtered += st.filtered
        sidesteps += st.sidesteps
        reasons.update(st.rejected)
        for link in st.links:
            received += link.received
            lost += link.lost
            dropped += link.dropped_by_faults
            duplicated += link.duplicated
            stale += link.stale
            incarnations += link.incarnations
            latency = [a + b for a, b in zip(latency, link.latency, strict=True)]
            age = [a + b for a, b in zip(age, link.age, strict=True)]
            links[f"{link.sender}->{i}"] = {
                "received": link.received, "lost": link.lost, "rejected": link.rejected,
                "dropped_by_faults": link.dropped_by_faults, "incarnations": link.incarnations,
                "latency_ms": _quantiles(link.latency), "age_ms": age_quantiles(s, link.age)}
        rejected = sum(reasons.values())
    return {
        "sent": sent, "received": received, "lost": lost, "rejected": rejected,
        "rejected_by_reason": dict(sorted(reasons.items())),
        "dropped_by_faults": dropped, "duplicated": duplicated, "stale": stale,
        # changes of incarnation the receivers admitted: a robot's restart, seen by each neighbour
        "incarnations": incarnations,
        "latency_ms": _quantiles(latency), "information_age_ms": age_quantiles(s, age),
        # a deadline is on time if its tick started within half a period; skipped ones were not
        "ticks": {"total": ticks, "late": late, "skipped": skipped,
                  "on_time_pct": round(100.0 * (ticks - late) / (ticks + skipped), 3) if ticks else None},
        "guard_events": guard,
        "safety_filter": {"ticks_changed": filtered, "sidesteps": sidesteps},
        "rejected_at_monitor": dict(rejected_at_monitor),
        "links": links,
        "agents": agents,
    }

def age_quantiles(s: Scenario, hist: list[int]) -> dict:
    period_ms = 1000.0 / s.spec.network.rate_hz
    return _quantiles(hist, lambda h, q: protocol.age_quantile(h, q, period_ms))


def _starts(faults) -> list[float]:
    """Each fault's start: as the launcher announced it, else as planned."""
    return [f.started_at if f.started_at is not None else f.planned[0] for f in faults]


def fault_report(s: Scenario, faults: dict[int, Fault], series: Series) -> list[dict]:
    """Each scheduled fault: its planned window; when the launcher said it started and healed
    (None: it did not say, so the fault is not reported as executed); and when the fleet was back
    within tolerance after the heal, whatever the other faults do (metrics.back_within)."""
    tol = s.spec.tolerances
    faults = sorted(faults.values(), key=lambda f: f.planned[0])
    starts = _starts(faults)
    out = []
    for f in faults:
        healed = f.healed_at
        back = series.back_within(healed, starts, tol.path, tol.coord) if healed is not None else None
        out.append({"index": f.index, "kind": f.kind, "robots": f.robots, "what": f.text,
                    "planned": [round(t, 3) if math.isfinite(t) else None for t in f.planned],
                    "started_at": None if f.started_at is None else round(f.started_at, 3),
                    "healed_at": None if healed is None else round(healed, 3),
                    "back_within_tolerance_at": None if back is None else round(back, 3),
                    "recovery_s": None if back is None else round(back - healed, 3)})
    return out


def reconfiguration_report(s: Scenario, formations: list[Formation], faults: dict[int, Fault],
                           series: Series) -> list[dict]:
    """Each reconfiguration: when it applied, and when the fleet was within tolerance of the new
    formation before the next one applies (metrics.back_within); time_to_formation_s is the
    difference."""
    tol, period = s.spec.tolerances, 1.0 / s.spec.network.rate_hz
    forms = formations[1:]
    starts = _starts(faults.values())
    out = []
    for j, f in enumerate(forms):
        applied = f.tick * period
        until = forms[j + 1].tick * period if j + 1 < len(forms) else math.inf
        back = series.back_within(applied, starts, tol.path, tol.coord, until)
        out.append({"seq": f.seq, "overrides": f.overrides, "what": f.what, "applied_at": round(applied, 3),
                    "back_within_tolerance_at": None if back is None else round(back, 3),
                    "time_to_formation_s": None if back is None else round(back - applied, 3),
                    "robots_not_switched": sorted(f.not_switched)})
    return out


def _quantiles(hist: list[int], quantile=protocol.histogram_quantile) -> dict:
    def r(v):
        return None if v is None else round(v, 3)

    return {"p50": r(quantile(hist, 0.5)), "p99": r(quantile(hist, 0.99)), "count": sum(hist)}
