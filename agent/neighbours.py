"""What an agent knows about its neighbours: their last (w1, w2), held and predicted, per link.

A message becomes usable when the link's impairment (dgvf.runtime.faults) releases it; the newest sample
time wins, so reordered or duplicated copies never move a value back. A neighbour silent for
longer than the scenario's timeout leaves the consensus sum until it speaks again.
"""

from __future__ import annotations

import heapq
import itertools

from dgvf.runtime.faults import LinkImpairment
from dgvf.runtime.protocol import Coord, LinkStats, age_bin, empty_age_histogram, empty_histogram, latency_bin


class Link:
    """The link into this agent from one neighbour."""

    def __init__(self, sender: int, ref: tuple[float, float], impairment: LinkImpairment | None,
                 loss_gap_limit: int):
        self.sender = sender
        self.ref = ref                      # the neighbour's reference offsets (w1*_j, w2*_j)
        self.impairment = impairment
        self.loss_gap_limit = loss_gap_limit
        self.value: Coord | None = None     # the sample in use
        self._pending: list = []            # (release wall time, order, Coord)
        self._order = itertools.count()
        self.max_seq = -1
        self.received = self.lost = self.rejected = self.stale = 0
        self.latency = empty_histogram()
        self.age = empty_age_histogram()

    def arrive(self, msg: Coord, now: float) -> None:
        """A decoded message from the network at wall time ``now``."""
        self.received += 1
        if self.max_seq >= 0 and msg.seq > self.max_seq + 1:
            gap = msg.seq - self.max_seq - 1
            if gap <= self.loss_gap_limit:  # longer silences are outages, not losses
                self.lost += gap
        self.max_seq = max(self.max_seq, msg.seq)
        if self.impairment is None:  # no injected faults: usable at once
            self._use(msg, now)
            return
        for t in self.impairment.admit(now):
            heapq.heappush(self._pending, (t, next(self._order), msg))

    def _use(self, msg: Coord, now: float) -> None:
        if self.value is None or msg.t_sim > self.value.t_sim:
            self.value = msg
            self.latency[latency_bin((now - msg.t_wall) * 1000.0)] += 1
        elif msg.t_sim < self.value.t_sim:
            self.stale += 1

    def release(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            self._use(heapq.heappop(self._pending)[2], now)

    def fresh(self, t_sim: float, timeout: float) -> bool:
        return self.value is not None and t_sim - self.value.t_sim <= timeout

    def stats(self) -> LinkStats:
        imp = self.impairment
        return LinkStats(self.sender, self.received, self.lost, self.rejected,
                         imp.dropped if imp else 0, imp.duplicated if imp else 0, self.stale,
                         list(self.latency), list(self.age))


class NeighbourTable:
    def __init__(self, links: list[Link], speeds: tuple[float, float], timeout: float, predict: bool,
                 period: float):
        self.links = {link.sender: link for link in links}
        self.period = period  # simulated seconds per tick: information age is counted in periods
        self.speeds = speeds
        self.timeout = timeout
        self.predict = predict
        self._active: list[Link] = []

    def release(self, now: float, t_sim: float) -> None:
        """Apply messages due by wall time ``now``; choose the neighbours in the sum at ``t_sim``."""
        for link in self.links.values():
            link.release(now)
        self._active = [link for link in self.links.values() if link.fresh(t_sim, self.timeout)]
        for link in self._active:
            link.age[age_bin((t_sim - link.value.t_sim) / self.period)] += 1

    @property
    def active(self) -> int:
        return len(self._active)

    def sums_at(self, t_sim: float) -> tuple[int, float, float]:
        """(d, S1, S2): the neighbours in the sum and sum_j (w_m,j(t) - w*_m,j), predicted to t_sim."""
        s1, s2 = self.speeds if self.predict else (0.0, 0.0)
        S1 = S2 = 0.0
        for link in self._active:
            v = link.value
            age = t_sim - v.t_sim
            S1 += v.w1 + s1 * age - link.ref[0]
            S2 += v.w2 + s2 * age - link.ref[1]
        return len(self._active), S1, S2

    def values_at(self, t_sim: float) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
        """[(w1_j(t), w1*_j)], [(w2_j(t), w2*_j)] for the active neighbours, predicted to t_sim.

        Each sample is (w1, w2) at its own time t_j; on the path w_j grows at w*', so the value
        now is w_j + w*' (t - t_j) (holding it instead biases the consensus by w*' times the age).
        """
        s1, s2 = self.speeds if self.predict else (0.0, 0.0)
        out1, out2 = [], []
        for link in self._active:
            v = link.value
            age = t_sim - v.t_sim
            out1.append((v.w1 + s1 * age, link.ref[0]))
            out2.append((v.w2 + s2 * age, link.ref[1]))
        return out1, out2
