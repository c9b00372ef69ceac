"""What an agent knows about its neighbours: their last w, held and predicted, per link.

A message off the network is admitted (dgvf.runtime.admission) or counted and dropped; an
admitted one passes the link's faults (the static ones and the scheduled windows) and becomes
usable when they release it. The newest sample time wins, so reordered or duplicated copies
never move a value back. A neighbour silent for longer than the scenario's timeout leaves the
consensus sum until it speaks again.
"""

from __future__ import annotations

import heapq
import itertools
from collections import Counter

from dgvf.runtime.admission import CoordAdmission
from dgvf.runtime.faults import LinkImpairment
from dgvf.runtime.protocol import (
    Coord,
    LinkStats,
    age_bin,
    empty_age_histogram,
    empty_histogram,
    latency_bin,
)
from dgvf.runtime.schedule import LinkSchedule


def believed_speeds(speeds: tuple[float, ...], predict: bool) -> tuple[float, ...]:
    """The rates receivers predict with: w*' with network.prediction = "nominal", else zeros (held)."""
    return speeds if predict else (0.0,) * len(speeds)


def predicted(w, t_w: float, t: float, speeds) -> tuple[float, ...]:
    """What a receiver takes a neighbour's w to be at t from its sample w at t_w: on the path w
    grows at w*', so w + w*' (t - t_w) (speeds of zero: held; holding when it moves biases the
    consensus by w*' times the age). The sender's event trigger predicts itself with this too."""
    age = t - t_w
    return tuple(wk + s * age for wk, s in zip(w, speeds, strict=True))


class Link:
    """The link into this agent from one neighbour."""

    def __init__(self, sender: int, ref: tuple[float, ...], admission: CoordAdmission,
                 impairment: LinkImpairment | None, loss_gap_limit: int,
                 schedule: LinkSchedule | None = None, rejected: Counter | None = None,
                 loss_silence: float | None = None):
        self.sender = sender
        self.ref = ref                      # the neighbour's reference offsets w*_j
        self.admission = admission
        self.impairment = impairment
        self.schedule = schedule if schedule is not None and not schedule.empty else None
        self.loss_gap_limit = loss_gap_limit
        # with an event trigger (None: periodic): the longest interval (s) between two messages of
        # a live sender; g missing numbers over a silence longer than (g + 1) of them are an outage
        self.loss_silence = loss_silence
        self.reasons = rejected if rejected is not None else Counter()  # shared by the agent's inputs
        self.value: Coord | None = None     # the sample in use
        self._pending: list = []            # (release wall time, order, Coord)
        self._order = itertools.count()
        self.received = self.lost = self.rejected = self.stale = self.cut = 0
        self.latency = empty_histogram()
        self.age = empty_age_histogram()

    def reject(self, reason: str) -> None:
        self.rejected += 1
        self.reasons[reason] += 1

    def arrive(self, msg: Coord, now: float, t_sim: float) -> str | None:
        """A decoded message from the network at wall time ``now``, the receiver's sim time
        ``t_sim``; returns why it was refused, or None."""
        reason = self.admission.check(msg, t_sim, now)
        if reason is not None:
            self.reject(reason)
            return reason
        previous = self.admission.admit(msg)
        self.received += 1
        if previous is not None:
            gap = msg.seq - previous[1] - 1
            if 0 < gap <= self.loss_gap_limit and (  # longer silences are outages, not losses
                    self.loss_silence is None or msg.t_sim - previous[2] <= (gap + 1) * self.loss_silence):
                self.lost += gap
        impairment = self.impairment
        if self.schedule is not None:
            if self.schedule.cut(t_sim):
                self.cut += 1
                return None
            impairment = self.schedule.impairment(t_sim) or impairment
        if impairment is None:  # no injected faults: usable at once
            self._use(msg, now)
            return None
        for t in impairment.admit(now):
            heapq.heappush(self._pending, (t, next(self._order), msg))
        return None

    def _use(self, msg: Coord, now: float) -> None:
        if self.value is None or msg.t_sim > self.value.t_sim:
            self.value = msg
            self.latency[latency_bin(max(0.0, now - msg.t_wall) * 1000.0)] += 1
        elif msg.t_sim < self.value.t_sim:
            self.stale += 1

    def release(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            self._use(heapq.heappop(self._pending)[2], now)

    def _impairments(self):
        if self.impairment is not None:
            yield self.impairment
        if self.schedule is not None:
            yield from (imp for _, imp in self.schedule.impaired)

    def stats(self) -> LinkStats:
        dropped = self.cut + sum(imp.dropped for imp in self._impairments())
        duplicated = sum(imp.duplicated for imp in self._impairments())
        return LinkStats(self.sender, self.received, self.lost, self.rejected, dropped, duplicated,
                         self.stale, list(self.latency), list(self.age), self.admission.incarnations)


class NeighbourTable:
    def __init__(self, links: list[Link], speeds: tuple[float, ...], timeout: float, predict: bool,
                 period: float):
        self.links = {link.sender: link for link in links}
        self.period = period  # simulated seconds per tick: information age is counted in periods
        self.speeds = speeds
        self.timeout = timeout
        self.predict = predict
        self._active: list[Link] = []

    def release(self, now: float, t_sim: float) -> None:
        """Apply messages due by wall time ``now``; choose the neighbours in the sum at ``t_sim``."""
        active, timeout, period = [], self.timeout, self.period
        for link in self.links.values():  # every tick: only links with messages held release
            if link._pending:
                link.release(now)
            v = link.value
            if v is not None and t_sim - v.t_sim <= timeout:
                active.append(link)
                link.age[age_bin((t_sim - v.t_sim) / period)] += 1
        self._active = active

    @property
    def active(self) -> int:
        return len(self._active)

    def sums_at(self, t_sim: float) -> tuple[int, tuple[float, ...]]:
        """(d, S): the neighbours in the sum and S_k = sum_j (w_k,j(t) - w*_k,j) for each
        coordinate, every value predicted to t_sim (the fused step's form)."""
        speeds = believed_speeds(self.speeds, self.predict)
        S = [0.0] * len(speeds)
        for link in self._active:  # predicted(), inlined: the fused step calls this every substep
            w, age = link.value.w, t_sim - link.value.t_sim
            for k, s in enumerate(speeds):
                S[k] += w[k] + s * age - link.ref[k]
        return len(self._active), tuple(S)

    def values_at(self, t_sim: float) -> list[list[tuple[float, float]]]:
        """Per coordinate k, [(w_k,j(t), w*_k,j)] for the active neighbours, predicted to t_sim."""
        speeds = believed_speeds(self.speeds, self.predict)
        out: list[list[tuple[float, float]]] = [[] for _ in speeds]
        for link in self._active:
            for k, w in enumerate(predicted(link.value.w, link.value.t_sim, t_sim, speeds)):
                out[k].append((w, link.ref[k]))
        return out
