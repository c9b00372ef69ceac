"""The monitor's computation: errors on time-aligned samples, message statistics, the summary.

Agents publish telemetry at ticks of a grid they all share (tick k at simulated time k T), so the
monitor compares values taken at one instant: a sample is the set of states with the same tick.
It is evaluated once every live agent has reported, or when newer samples show that the missing
ones are not coming. Path errors use the target's published positions interpolated to the
sample's time when the robots track the target.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

from dgvf.core import metrics
from dgvf.runtime import protocol
from dgvf.core.backend import SCALAR
from dgvf.core.scenario.build import Scenario


@dataclass
class Sample:
    tick: int
    t: float
    states: dict[int, protocol.State]
    path: list[float]            # per robot (nan when it did not report)
    coord1: list[float]          # per edge
    coord2: list[float]
    speed1: list[float]          # per robot
    speed2: list[float]
    target: tuple[float, ...] | None

    @property
    def path_max(self) -> float:
        return max((v for v in self.path if not math.isnan(v)), default=math.nan)

    @property
    def coord_max(self) -> float:
        vals = [v for v in self.coord1 + self.coord2 if not math.isnan(v)]
        return max(vals, default=0.0)


def _nanmax(values):
    vals = [v for v in values if not math.isnan(v)]
    return max(vals) if vals else math.nan


class Observer:
    def __init__(self, scenario: Scenario):
        s = self.s = scenario
        self.n = s.n
        self.edges = s.graph.edges
        self.dynamics = [s.robot_dynamics(i) for i in range(s.count)]
        self.telemetry_ticks = max(1, round(s.spec.network.rate_hz / s.spec.network.telemetry_hz))
        self.buckets: dict[int, dict[int, protocol.State]] = {}
        self.done_tick = -1
        self.poses: deque[tuple[float, tuple[float, ...]]] = deque(maxlen=20000)
        self.stats: dict[int, protocol.Stats] = {}
        self.alive: set[int] = set()
        self.seen: set[int] = set()
        self.restarts = 0
        self.events: list[tuple[float, str, str]] = []  # (t_sim, level, text)
        self.times: list[float] = []
        self.path_max: list[float] = []
        self.coord_max: list[float] = []
        self.last: Sample | None = None
        self.validator = protocol.Validator()
        self.latest_t = 0.0

    # --- inputs -----------------------------------------------------------------------------------

    def add_state(self, payload: bytes, key: str) -> None:
        msg = self.validator.state(payload, protocol.Keys.agent_id(key), self.n)
        if msg is None or msg.tick <= self.done_tick or not 0 <= msg.id < self.s.count:
            return
        self.buckets.setdefault(msg.tick, {})[msg.id] = msg
        self.latest_t = max(self.latest_t, msg.t_sim)

    def add_stats(self, payload: bytes, key: str) -> None:
        msg = self.validator.stats(payload, protocol.Keys.agent_id(key))
        if msg is not None and 0 <= msg.id < self.s.count:
            self.stats[msg.id] = msg

    def add_pose(self, payload: bytes) -> None:
        msg = self.validator.pose(payload, self.n)
        if msg is not None and (not self.poses or msg.t_sim > self.poses[-1][0]):
            self.poses.append((msg.t_sim, tuple(msg.p)))

    def liveliness(self, key: str, put: bool) -> str | None:
        """Record a join, loss or restart; returns the event text."""
        i = protocol.Keys.agent_id(key)
        if i is None:
            kind = str(key).split("/alive/", 1)[-1]
            text = f"{kind} {'up' if put else 'gone'}"
        elif put:
            text = f"agent {i} {'restarted' if i in self.seen else 'joined'}"
            if i in self.seen:
                self.restarts += 1
            self.seen.add(i)
            self.alive.add(i)
        else:
            self.alive.discard(i)
            text = f"agent {i} lost"
        self.events.append((self.latest_t, "INFO" if put else "WARN", text))
        return text

    # --- samples ----------------------------------------------------------------------------------

    def target_at(self, t: float) -> tuple[float, ...] | None:
        if not self.poses:
            return None
        times = [p[0] for p in self.poses]
        j = bisect.bisect_left(times, t)
        if j == 0:
            return self.poses[0][1]
        if j >= len(self.poses):
            return self.poses[-1][1]
        (t0, p0), (t1, p1) = self.poses[j - 1], self.poses[j]
        u = (t - t0) / (t1 - t0)
        return tuple(a + u * (b - a) for a, b in zip(p0, p1, strict=True))

    def ready(self, final: bool = False) -> list[Sample]:
        """Samples that are complete, or that newer samples show will stay incomplete."""
        out = []
        expected = self.alive if self.alive else set(range(self.s.count))
        newest = max(self.buckets, default=-1)
        for tick in sorted(self.buckets):
            states = self.buckets[tick]
            complete = expected <= states.keys()
            stale = newest - tick >= 2 * self.telemetry_ticks
            if not (complete or stale or final):
                break
            del self.buckets[tick]
            self.done_tick = tick
            out.append(self.evaluate(tick, states))
        return out

    def evaluate(self, tick: int, states: dict[int, protocol.State]) -> Sample:
        s, n, nan = self.s, self.n, math.nan
        t = next(iter(states.values())).t_sim
        target = self.target_at(t) if s.tracks_target else None
        path = [nan] * s.count
        speed1 = [nan] * s.count
        speed2 = [nan] * s.count
        sp = s.spec.speeds
        for i, st in states.items():
            dyn = self.dynamics[i]
            if dyn.f is None and target is None:
                continue
            y = (*st.x, st.theta, st.w1, st.w2)
            fld = dyn.field(y, (target, None) if dyn.f is None else None, SCALAR)
            path[i] = math.sqrt(sum(p * p for p in fld.phi))
            speed1[i] = abs(st.dw1 - sp.w1)
            speed2[i] = abs(st.dw2 - sp.w2)
        coord1, coord2 = [], []
        for a, b in self.edges:
            if a in states and b in states:
                coord1.append(abs((states[a].w1 - s.w1_ref[a]) - (states[b].w1 - s.w1_ref[b])))
                coord2.append(abs((states[a].w2 - s.w2_ref[a]) - (states[b].w2 - s.w2_ref[b])))
            else:
                coord1.append(nan)
                coord2.append(nan)
        sample = Sample(tick, t, states, path, coord1, coord2, speed1, speed2, target)
        self.times.append(t)
        self.path_max.append(sample.path_max)
        self.coord_max.append(sample.coord_max)
        self.last = sample
        return sample

    # --- summary ----------------------------------------------------------------------------------

    def messages(self) -> dict:
        sent = received = lost = rejected = dropped = duplicated = stale = 0
        ticks = late = skipped = 0
        latency = protocol.empty_histogram()
        age = protocol.empty_age_histogram()
        links = {}
        for i, st in sorted(self.stats.items()):
            sent += st.sent
            ticks += st.ticks
            late += st.late_ticks
            skipped += st.skipped_ticks
            rejected += st.rejected_other
            for link in st.links:
                received += link.received
                lost += link.lost
                rejected += link.rejected
                dropped += link.dropped_by_faults
                duplicated += link.duplicated
                stale += link.stale
                latency = [a + b for a, b in zip(latency, link.latency, strict=True)]
                age = [a + b for a, b in zip(age, link.age, strict=True)]
                links[f"{link.sender}->{i}"] = {
                    "received": link.received, "lost": link.lost, "rejected": link.rejected,
                    "dropped_by_faults": link.dropped_by_faults,
                    "latency_ms": _quantiles(link.latency), "age_ms": self._age_quantiles(link.age)}
        return {
            "sent": sent, "received": received, "lost": lost, "rejected": rejected,
            "dropped_by_faults": dropped, "duplicated": duplicated, "stale": stale,
            "latency_ms": _quantiles(latency), "information_age_ms": self._age_quantiles(age),
            # a deadline is on time if its tick started within half a period; skipped ones were not
            "ticks": {"total": ticks, "late": late, "skipped": skipped,
                      "on_time_pct": round(100.0 * (ticks - late) / (ticks + skipped), 3) if ticks else None},
            "rejected_at_monitor": dict(self.validator.rejected),
            "links": links,
        }

    def _age_quantiles(self, hist: list[int]) -> dict:
        period_ms = 1000.0 / self.s.spec.network.rate_hz
        return _quantiles(hist, lambda h, q: protocol.age_quantile(h, q, period_ms))

    def summary(self) -> dict:
        s = self.s
        tol = s.spec.tolerances
        last = self.last
        if last is None:
            final_path, final_coord, final_speed, sim_time = math.nan, (math.nan, math.nan), (math.nan, math.nan), 0.0
        else:
            final_path = last.path_max
            final_coord = (_nanmax(last.coord1), _nanmax(last.coord2))
            final_speed = (_nanmax(last.speed1), _nanmax(last.speed2))
            sim_time = last.t
        return metrics.summary(
            scenario=s.name, mode="distributed", robots=s.count, sim_time=sim_time,
            path_error_max=final_path, coord_error_max=final_coord, speed_error_max=final_speed,
            converged=metrics.converged_at(self.times, self.path_max, self.coord_max, tol.path, tol.coord)
            if self.times else None,
            tolerances=(tol.path, tol.coord),
            messages=self.messages(),
            agents={"alive": len(self.alive), "restarts": self.restarts,
                    "reporting": len(last.states) if last else 0},
            samples=len(self.times),
            events=[{"t": round(t, 3), "level": lv, "text": tx} for t, lv, tx in self.events[-200:]])


def _quantiles(hist: list[int], quantile=protocol.histogram_quantile) -> dict:
    def r(v):
        return None if v is None else round(v, 3)

    return {"p50": r(quantile(hist, 0.5)), "p99": r(quantile(hist, 0.99)), "count": sum(hist)}
