"""The clock every process loop reads: the wall clock in real processes, a virtual one in lock step.

Agents, target, plant and monitor tick on a grid shared by the whole fleet: tick k at wall time
epoch + k T / time_scale, with the epoch a UNIX time that every host agrees on. So the real clock
is UNIX time (``time.time()``), not CLOCK_MONOTONIC, which no two hosts share.

A process loop is written once against this seam:

    while clock.sleep_until(process.next_wake(), stop):
        process.wake()

and a test drives many processes in one Python process on a ``VirtualClock`` (dgvf.runtime.lockstep)
with the same code: the loop's only contact with time is ``now()`` and ``sleep_until()``.
"""

from __future__ import annotations

import math
import time


class WallClock:
    """UNIX time; sleeping ends early when the process is asked to stop."""

    def now(self) -> float:
        return time.time()

    def sleep_until(self, deadline: float, stop) -> bool:
        """Until ``deadline``; False if ``stop`` (dgvf.runtime.net.Stop) was set meanwhile."""
        return stop.wait_until(deadline)


class VirtualClock:
    """Time that moves only when its driver moves it: a fleet in lock step, a replay."""

    def __init__(self, t0: float = 1.7e9):
        self.t = t0

    def now(self) -> float:
        return self.t

    def set(self, t: float) -> None:
        if t < self.t:
            raise ValueError(f"a virtual clock never goes back ({t!r} < {self.t!r})")
        self.t = t

    def sleep_until(self, deadline: float, stop=None) -> bool:
        """A process run alone on virtual time: the sleep is over at once."""
        if stop is not None and stop.stopped:
            return False
        self.set(max(self.t, deadline))
        return True


WALL = WallClock()


class Grid:
    """One process's ticks on the fleet's drift-free grid: tick k at wall time start + k T_wall.

    A process that wakes whole periods late goes on from the current tick (``arrive`` says how
    many it skipped); one that starts late starts at the first tick not yet past.
    """

    def __init__(self, start: float, period_wall: float, now: float):
        self.start, self.period_wall = start, period_wall
        self.k = max(0, math.ceil((now - start) / period_wall - 1e-9))

    def deadline(self) -> float:
        return self.start + self.k * self.period_wall

    def arrive(self, now: float) -> tuple[int, float]:
        """At a wake for tick k: (ticks skipped, lateness in wall seconds after the tick now due)."""
        lateness = now - self.deadline()
        jump = 0
        if lateness > self.period_wall:
            jump = int(lateness / self.period_wall)
            self.k += jump
            lateness -= jump * self.period_wall
        return jump, lateness
