"""The monitor's computation: errors on time-aligned samples, message statistics, faults, the summary.

Agents publish telemetry at ticks of a grid they all share (tick k at simulated time k T), so the
monitor compares values taken at one instant: a sample is the set of states with the same tick.
It is evaluated once every robot has reported, or when newer samples show that the missing
ones are not coming; with the epoch known, a tick at which nobody reported becomes an empty
sample once its time has passed, so a fleet that went silent is seen as such. A sample is
complete when every robot of the scenario reported; only complete samples can be within
tolerance. Path errors use the target's published positions interpolated to the sample's time
when the robots track the target.

Restarts are told by incarnation (an agent that reports with a new one started again), not by
liveliness, which a router restart takes away from every agent at once.

A live reconfiguration (dgvf.runtime.reconfig) is admitted as the agents admit it, and from its
tick on samples are compared with its references, speeds and curves: the monitor switches at the
tick the agents switch. Each robot's telemetry says which reconfiguration it runs, so one that
did not switch is named in the summary.

Inputs are believed as the agents believe theirs (dgvf.runtime.admission): nothing from the
future (once the epoch is known), no target position it could not have reached, no telemetry
whose tick and time disagree. Without that, one forged message could take over the view.
"""

from __future__ import annotations

import bisect
import math
import time
from collections import Counter, deque
from dataclasses import dataclass, field

from dgvf.core import metrics
from dgvf.core.backend import SCALAR
from dgvf.core.limits import derive
from dgvf.core.scenario import live
from dgvf.core.scenario.build import Scenario, load
from dgvf.runtime import protocol
from dgvf.runtime.admission import PoseAdmission
from dgvf.runtime.reconfig import Reconfigurations
from dgvf.runtime.schedule import windows


@dataclass
class Sample:
    tick: int
    t: float
    states: dict[int, protocol.State]
    path: list[float]            # per robot (nan when it did not report)
    coord: list[list[float]]     # per coordinate, per edge
    speed: list[list[float]]     # per coordinate, per robot
    target: tuple[float, ...] | None
    complete: bool               # every robot reported
    leader: float = math.nan     # a pinned target: max over robots |w1_i - w1*_i - w1_L(t)|
    min_distance: float = math.inf   # m, the closest pair of robots that reported
    formation: Formation | None = None   # the references it was compared with

    @property
    def path_max(self) -> float:
        return max((v for v in self.path if not math.isnan(v)), default=math.nan)

    @property
    def coord_max(self) -> float:
        vals = [v for c in self.coord for v in c if not math.isnan(v)]
        if not math.isnan(self.leader):
            vals.append(self.leader)
        return max(vals, default=0.0)


def _nanmax(values):
    vals = [v for v in values if not math.isnan(v)]
    return max(vals) if vals else math.nan


@dataclass
class Formation:
    """References, speeds and curves in force from tick ``tick`` on (seq 0: the scenario's)."""

    tick: int
    seq: int
    scenario: Scenario
    dynamics: list
    overrides: list[str] = field(default_factory=list)
    what: str = ""
    not_switched: set = field(default_factory=set)   # robots whose telemetry ran another one

    @classmethod
    def of(cls, s: Scenario, tick: int = 0, seq: int = 0, overrides=(), what: str = "") -> Formation:
        return cls(tick, seq, s, [s.robot_dynamics(i) for i in range(s.count)], list(overrides), what)


@dataclass
class Fault:
    """A scheduled fault as the monitor saw it: planned window, and the launcher's actual times."""

    index: int
    kind: str
    robots: list[int]
    text: str
    planned: tuple[float, float]
    started_at: float | None = None
    healed_at: float | None = None
    seen: set = field(default_factory=set)


class Observer:
    def __init__(self, scenario: Scenario, time_scale: float = 1.0, loader=None):
        s = self.s = scenario
        self.n = s.n
        self.edges = s.graph.edges
        self.telemetry_ticks = max(1, round(s.spec.network.rate_hz / s.spec.network.telemetry_hz))
        self.period = 1.0 / s.spec.network.rate_hz
        # silence that closes a sample (s): 1 s, and at least two periods, since a staggered robot
        # reports up to a period after the grid
        self.grace = max(1.0, 2 * self.period)
        self.buckets: dict[int, dict[int, protocol.State]] = {}
        self.done_tick = -1
        self.first_tick: int | None = None   # empty samples are made from here on (set with the epoch)
        self.poses: deque[tuple[float, tuple[float, ...]]] = deque(maxlen=20000)
        self.stats: dict[int, protocol.Stats] = {}
        self.alive: set[int] = set()
        self.incarnation: dict[int, int] = {}
        self.restarts: Counter[int] = Counter()
        self.events: list[tuple[float, str, str]] = []  # (t_sim, level, text)
        self.faults = {w.index: Fault(w.index, w.kind, w.robots, w.describe(), (w.start, w.end))
                       for w in windows(s.spec.faults)}
        self.times: list[float] = []
        self.path_max: list[float] = []
        self.coord_max: list[float] = []
        self.complete: list[bool] = []
        self.last: Sample | None = None
        self.last_complete: Sample | None = None
        self.validator = protocol.Validator()
        self.reconfig = Reconfigurations(s, loader or (lambda extra: load(s.spec.name, extra)), self.period,
                                         self.validator.rejected)
        self.formations = [Formation.of(s)]
        # the monitor polls every 50 ms: what reached an agent in time may reach it a little later
        self.command_slack = 2 * self.period + 0.1 * time_scale
        self.latest_t = 0.0
        self.t_now: float | None = None   # the simulated clock, once the epoch is known
        self.min_distance = math.inf      # m, the closest two robots came over the run
        self.violations = self.violating_samples = 0
        limits = derive(s)
        self.lead = 2 * self.period + limits.clock_skew * time_scale
        self.pose_admission = None
        if s.spec.target is not None:
            self.pose_admission = PoseAdmission(limits, limits.target_speed, s.spec.target.noise_std, self.lead,
                                                1.0 / s.spec.target.rate_hz)

    # --- inputs -----------------------------------------------------------------------------------

    def add_state(self, payload: bytes, key: str) -> str | None:
        """A telemetry message; returns an event text when it shows a restart."""
        msg = self.validator.state(payload, protocol.Keys.agent_id(key), self.n, self.s.m)
        if msg is None or msg.tick <= self.done_tick or not 0 <= msg.id < self.s.count:
            return None
        if abs(msg.t_sim - msg.tick * self.period) > 1e-6 * (1.0 + msg.t_sim):
            return self.validator.reject("tick and time disagree")
        if self.t_now is not None and msg.t_sim > self.t_now + self.lead:
            return self.validator.reject("from the future")
        self.buckets.setdefault(msg.tick, {})[msg.id] = msg
        self.latest_t = max(self.latest_t, msg.t_sim)
        known = self.incarnation.get(msg.id)
        self.incarnation[msg.id] = msg.inc
        if known is not None and known != msg.inc:
            self.restarts[msg.id] += 1
            return self.event(msg.t_sim, "INFO", f"agent {msg.id} restarted (new incarnation {msg.inc:08x})")
        return None

    def add_stats(self, payload: bytes, key: str) -> None:
        msg = self.validator.stats(payload, protocol.Keys.agent_id(key))
        if msg is not None and 0 <= msg.id < self.s.count:
            self.stats[msg.id] = msg

    def add_pose(self, payload: bytes) -> None:
        msg = self.validator.pose(payload, self.n)
        if msg is None or self.pose_admission is None:
            return
        if self.t_now is not None:
            reason = self.pose_admission.check(msg, self.t_now, time.time())
            if reason is not None:
                self.validator.reject(reason)
                return
            self.pose_admission.admit(msg)
        if not self.poses or msg.t_sim > self.poses[-1][0]:
            self.poses.append((msg.t_sim, tuple(msg.p)))

    def add_event(self, payload: bytes) -> str | None:
        """A fault event from the launcher; returns its text for the recording."""
        msg = self.validator.event(payload)
        if msg is None:
            return None
        if self.t_now is not None and msg.t_sim > self.t_now + self.lead:
            return self.validator.reject("from the future")
        f = self.faults.get(msg.index)
        if f is not None and msg.phase in ("start", "heal") and msg.phase not in f.seen:
            f.seen.add(msg.phase)
            if msg.phase == "start":
                f.started_at = msg.t_sim
            else:
                f.healed_at = msg.t_sim
        level = "WARN" if msg.phase == "start" else "INFO"
        return self.event(msg.t_sim, level, msg.text)

    def add_commands(self, payloads: list[bytes]) -> str | None:
        """Reconfigurations off the network; returns the event text of one admitted."""
        t = self.t_now if self.t_now is not None else 0.0
        msg = self.reconfig.receive(payloads, math.floor((t - self.command_slack) / self.period))
        return None if msg is None else self._switch()

    def restore(self, cfg: protocol.FleetConfig) -> str | None:
        """At the start: the launcher's latest reconfiguration (a monitor started mid-run)."""
        if cfg.seq <= self.reconfig.seq or self.reconfig.restore(cfg, 0) is not None:
            return None
        return self._switch()

    def _switch(self) -> str | None:
        seq = max(self.reconfig.pending)
        k = self.reconfig.pending[seq][0]
        msg, old, new = self.reconfig.due(k)
        what = "; ".join(live.describe(old, new))
        self.formations.append(Formation.of(new, k, msg.seq, msg.overrides, what))
        self.formations.sort(key=lambda f: (f.tick, f.seq))
        return self.event(k * self.period, "INFO", f"reconfiguration {msg.seq} at t = {k * self.period:.3f} s: "
                                                   f"{what} ({' '.join(msg.overrides)})")

    def formation_at(self, tick: int) -> Formation:
        j = bisect.bisect_right([f.tick for f in self.formations], tick) - 1
        return self.formations[max(0, j)]

    def event(self, t: float, level: str, text: str) -> str:
        self.events.append((t, level, text))
        return text

    def liveliness(self, key: str, put: bool) -> str | None:
        """Record a join or a loss; returns the event text."""
        i = protocol.Keys.agent_id(key)
        if i is None:
            kind = str(key).split("/alive/", 1)[-1]
            text = f"{kind} {'up' if put else 'gone'}"
        elif put:
            text = f"agent {i} up"
            self.alive.add(i)
        else:
            self.alive.discard(i)
            text = f"agent {i} lost"
        return self.event(self.latest_t, "INFO" if put else "WARN", text)

    # --- samples ----------------------------------------------------------------------------------

    def start_clock(self, t_now: float) -> None:
        """The epoch is known (t_now: the simulated time now): inputs are checked against the
        clock, and from the tick at t_now on, silence makes empty samples."""
        self.t_now = t_now
        if self.first_tick is None:
            step = self.telemetry_ticks
            self.first_tick = math.ceil(t_now / self.period / step) * step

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

    def ready(self, final: bool = False, t_now: float | None = None) -> list[Sample]:
        """Samples that are complete, or that newer samples (or the clock) show will stay incomplete.

        ``t_now``: the simulated time now; ticks older than ``self.grace`` seconds of it with no
        report at all become empty samples (only once the clock is started, see start_clock).
        """
        out = []
        step = self.telemetry_ticks
        if t_now is not None and self.first_tick is not None:
            last_due = math.floor((t_now - self.grace) / self.period / step) * step
            tick = max(self.first_tick, self.done_tick + step if self.done_tick >= 0 else 0)
            while tick <= last_due:
                self.buckets.setdefault(tick, {})
                tick += step
        expected = set(range(self.s.count))
        newest = max(self.buckets, default=-1)
        for tick in sorted(self.buckets):
            states = self.buckets[tick]
            complete = expected <= states.keys()
            stale = newest - tick >= 2 * step
            overdue = t_now is not None and tick * self.period <= t_now - self.grace
            if not (complete or stale or overdue or final):
                break
            del self.buckets[tick]
            self.done_tick = tick
            out.append(self.evaluate(tick, states, complete))
        return out

    def evaluate(self, tick: int, states: dict[int, protocol.State], complete: bool) -> Sample:
        s, nan, m = self.s, math.nan, self.s.m
        form = self.formation_at(tick)
        w_ref, speeds = form.scenario.w_ref, form.scenario.speeds
        if form.seq:
            form.not_switched.update(i for i, st in states.items() if st.formation != form.seq)
        t = tick * self.period if not states else next(iter(states.values())).t_sim
        target = self.target_at(t) if s.tracks_target else None
        path = [nan] * s.count
        speed = [[nan] * s.count for _ in range(m)]
        for i, st in states.items():
            dyn = form.dynamics[i]
            if dyn.f is None and target is None:
                continue
            y = (*st.x, st.theta, *st.w)
            fld = dyn.field(y, (target, None) if dyn.f is None else None, SCALAR)
            path[i] = math.sqrt(sum(p * p for p in fld.phi))
            for k in range(m):
                speed[k][i] = abs(st.dw[k] - speeds[k])
        coord = [[] for _ in range(m)]
        for a, b in self.edges:
            for k in range(m):
                coord[k].append(abs((states[a].w[k] - w_ref[k][a]) - (states[b].w[k] - w_ref[k][b]))
                                if a in states and b in states else nan)
        leader = nan
        if s.leader is not None and states:
            w_l = s.leader.parameter(t)
            leader = max(abs(st.w[0] - w_ref[0][i] - w_l) for i, st in states.items())
        pts = [st.x for st in states.values()]
        closest = min((math.dist(a, b) for j, a in enumerate(pts) for b in pts[j + 1:]), default=math.inf)
        self._safety(closest, pts)
        sample = Sample(tick, t, states, path, coord, speed, target, complete, leader, closest, form)
        self.times.append(t)
        self.path_max.append(sample.path_max)
        self.coord_max.append(sample.coord_max)
        self.complete.append(complete)
        self.last = sample
        if complete:
            self.last_complete = sample
        return sample

    def _safety(self, closest: float, pts) -> None:
        """The closest pair over the run and the pairs below the safety distance, per sample."""
        self.min_distance = min(self.min_distance, closest)
        D = self.s.spec.safety.distance
        if D > 0 and closest < D:
            self.violations += sum(1 for j, a in enumerate(pts) for b in pts[j + 1:] if math.dist(a, b) < D)
            self.violating_samples += 1

    # --- summary ----------------------------------------------------------------------------------

    def messages(self) -> dict:
        sent = received = lost = rejected = dropped = duplicated = stale = 0
        ticks = late = skipped = guard = filtered = sidesteps = 0
        reasons: Counter[str] = Counter()
        latency = protocol.empty_histogram()
        age = protocol.empty_age_histogram()
        links, agents = {}, {}
        for i, st in sorted(self.stats.items()):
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
                latency = [a + b for a, b in zip(latency, link.latency, strict=True)]
                age = [a + b for a, b in zip(age, link.age, strict=True)]
                links[f"{link.sender}->{i}"] = {
                    "received": link.received, "lost": link.lost, "rejected": link.rejected,
                    "dropped_by_faults": link.dropped_by_faults,
                    "latency_ms": _quantiles(link.latency), "age_ms": self._age_quantiles(link.age)}
            rejected = sum(reasons.values())
        return {
            "sent": sent, "received": received, "lost": lost, "rejected": rejected,
            "rejected_by_reason": dict(sorted(reasons.items())),
            "dropped_by_faults": dropped, "duplicated": duplicated, "stale": stale,
            "latency_ms": _quantiles(latency), "information_age_ms": self._age_quantiles(age),
            # a deadline is on time if its tick started within half a period; skipped ones were not
            "ticks": {"total": ticks, "late": late, "skipped": skipped,
                      "on_time_pct": round(100.0 * (ticks - late) / (ticks + skipped), 3) if ticks else None},
            "guard_events": guard,
            "safety_filter": {"ticks_changed": filtered, "sidesteps": sidesteps},
            "rejected_at_monitor": dict(self.validator.rejected),
            "links": links,
            "agents": agents,
        }

    def _age_quantiles(self, hist: list[int]) -> dict:
        period_ms = 1000.0 / self.s.spec.network.rate_hz
        return _quantiles(hist, lambda h, q: protocol.age_quantile(h, q, period_ms))

    def fault_report(self) -> list[dict]:
        """Each scheduled fault: when it started and healed, and when the fleet was back within
        tolerance (checked up to the next fault's start, or the end)."""
        tol = self.s.spec.tolerances
        exceeds = [p > tol.path or c > tol.coord for p, c in zip(self.path_max, self.coord_max, strict=True)]
        faults = sorted(self.faults.values(), key=lambda f: f.planned[0])
        out = []
        for j, f in enumerate(faults):
            started = f.started_at if f.started_at is not None else f.planned[0]
            healed = f.healed_at if f.healed_at is not None else f.planned[1]
            nxt = min((g.started_at if g.started_at is not None else g.planned[0] for g in faults[j + 1:]
                       if (g.started_at if g.started_at is not None else g.planned[0]) > started), default=math.inf)
            back = (metrics.back_within(self.times, exceeds, self.complete, healed, nxt)
                    if math.isfinite(healed) else None)
            out.append({"index": f.index, "kind": f.kind, "robots": f.robots, "what": f.text,
                        "started_at": round(started, 3),
                        "healed_at": round(healed, 3) if math.isfinite(healed) else None,
                        "back_within_tolerance_at": None if back is None else round(back, 3),
                        "recovery_s": None if back is None else round(back - healed, 3),
                        "times_from_launcher": bool(f.seen)})
        return out

    def reconfiguration_report(self) -> list[dict]:
        """Each reconfiguration: when it applied, and when the fleet was within tolerance of the new
        formation (up to the next one, the next fault's start, or the end); time_to_formation_s is
        the difference."""
        tol = self.s.spec.tolerances
        exceeds = [p > tol.path or c > tol.coord for p, c in zip(self.path_max, self.coord_max, strict=True)]
        forms = self.formations[1:]
        starts = [f.started_at if f.started_at is not None else f.planned[0] for f in self.faults.values()]
        out = []
        for j, f in enumerate(forms):
            applied = f.tick * self.period
            until = min([forms[j + 1].tick * self.period] if j + 1 < len(forms) else [math.inf])
            until = min([until, *(s for s in starts if s > applied)])
            back = metrics.back_within(self.times, exceeds, self.complete, applied, until)
            out.append({"seq": f.seq, "overrides": f.overrides, "what": f.what, "applied_at": round(applied, 3),
                        "back_within_tolerance_at": None if back is None else round(back, 3),
                        "time_to_formation_s": None if back is None else round(back - applied, 3),
                        "robots_not_switched": sorted(f.not_switched)})
        return out

    def summary(self, status: str = "completed") -> dict:
        s = self.s
        tol = s.spec.tolerances
        last = self.last
        m = s.m
        if last is None:
            final_path, final_coord, final_speed, sim_time = math.nan, (math.nan,) * m, (math.nan,) * m, 0.0
        else:
            final_path = last.path_max
            final_coord = tuple(_nanmax(c) for c in last.coord)
            final_speed = tuple(_nanmax(c) for c in last.speed)
            sim_time = last.t
        extra = {}
        if s.leader is not None:
            extra["leader"] = {"robots": list(s.leader.robots), "kc": s.leader.kc,
                               "error_max": None if last is None or math.isnan(last.leader) else last.leader}
        D = s.spec.safety.distance
        extra["safety"] = {"distance": D, "min_distance": None if math.isinf(self.min_distance) else
                           round(self.min_distance, 6), "violations": self.violations,
                           "samples_with_violations": self.violating_samples,
                           "stopped_at_the_end": sorted(i for i, st in (last.states.items() if last else ())
                                                        if st.stopped)}
        return metrics.summary(
            scenario=s.name, mode="distributed", robots=s.count, sim_time=sim_time,
            path_error_max=final_path, coord_error_max=final_coord, speed_error_max=final_speed,
            converged=metrics.converged_at(self.times, self.path_max, self.coord_max, tol.path, tol.coord,
                                           self.complete) if self.times else None,
            tolerances=(tol.path, tol.coord),
            status=status,
            messages=self.messages(),
            agents={"alive": len(self.alive), "restarts": sum(self.restarts.values()),
                    "restarted": {str(i): c for i, c in sorted(self.restarts.items())},
                    "reporting": len(last.states) if last else 0,
                    "holding": sorted(i for i, st in (last.states.items() if last else ()) if st.holding)},
            samples={"total": len(self.times), "complete": sum(self.complete)},
            faults=self.fault_report(),
            reconfigurations=self.reconfiguration_report(),
            events=[{"t": round(t, 3), "level": lv, "text": tx} for t, lv, tx in self.events[-200:]],
            **extra)


def _quantiles(hist: list[int], quantile=protocol.histogram_quantile) -> dict:
    def r(v):
        return None if v is None else round(v, 3)

    return {"p50": r(quantile(hist, 0.5)), "p99": r(quantile(hist, 0.99)), "count": sum(hist)}
