"""When the fleet was back within tolerance after each fault, from the monitor's recording.

The recording's error series (dgvf.monitor.series: every behaviour's coordination errors and the
leader's, as the monitor judges them) give, for each fault, its peak errors and its recovery:
the first *complete* sample (every robot reported) at or after its heal that is within the
scenario's tolerances, after which no reported error leaves them until the next fault starts
after it (or the recording ends): a fault that starts before the fleet is back only delays it.
A sample with reports missing says nothing either way (a report late under load, or a robot
cut off), so it neither counts as back nor resets the recovery.
"""

from __future__ import annotations

import math

from dgvf.monitor.series import Series, read

__all__ = ["read", "report"]


def report(series: Series, schedule: list, tol_path: float, tol_coord: float) -> list[dict]:
    """For each fault of the schedule (scenario.Fault): its peak errors from its start to the next
    fault's start, and when the fleet was back within tolerance after its heal (None: never)."""
    out = []
    starts = sorted(f.at for f in schedule)
    for f in schedule:
        nxt = min((s for s in starts if s > f.at), default=math.inf)
        back = None if f.heals_at is None else series.back_within(f.heals_at, starts, tol_path, tol_coord)
        peak_path, peak_coord = series.peak(f.at, nxt)
        out.append({"key": f.key, "fault": f.describe(), "at": f.at, "heals_at": f.heals_at,
                    "back_within_tolerance_at": back,
                    "recovery_s": None if back is None else round(back - f.heals_at, 3),
                    "peak_path_error": peak_path, "peak_coord_error": peak_coord})
    return out
