"""The monitor's computation: its inputs, the samples they make, the summary.

    observer.py  what arrives (telemetry, statistics, poses, events, reconfigurations,
                 liveliness) and when a sample closes; the summary
    samples.py   one sample's errors
    series.py    the errors over the run (and read back from the recording)
    reports.py   message statistics, each fault's recovery, each reconfiguration's time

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
from collections import Counter, deque

from dgvf.core import metrics
from dgvf.core.limits import derive
from dgvf.core.scenario import Scenario, live, load
from dgvf.runtime import protocol
from dgvf.runtime.admission import PoseAdmission
from dgvf.runtime.clock import WALL
from dgvf.runtime.reconfig import Reconfigurations
from dgvf.runtime.schedule import windows

from .reports import Fault, fault_report, message_report, reconfiguration_report
from .samples import Formation, Sample, evaluate, nanmax
from .series import Series


class Observer:
    def __init__(self, scenario: Scenario, time_scale: float = 1.0, loader=None, clock=WALL,
                 run_key: bytes | None = None):
        s = self.s = scenario
        self.clock = clock   # dgvf.runtime.clock: what "now" is for the inputs' admission
        self.run_key = run_key  # with it, only the launcher's tagged events count (dgvf.runtime.signing)
        self.n = s.n
        self.edges = s.graph.edges
        self.telemetry_ticks = s.telemetry_ticks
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
        self.series = Series(s.count)   # the errors of every closed sample (monitor/series.py)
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
        self.plant: protocol.PlantStatus | None = None   # the plant's latest account (external plant)
        self.plant_gone: set[int] = set()                 # incarnations of the plant that were replaced
        self.plant_before = {"pairs": {}, "behind": 0, "resets": 0, "contact_time": 0.0}   # what they told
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

    def add_plant_status(self, payload: bytes) -> protocol.PlantStatus | None:
        """The plant's account, if it is the newest of its incarnation. A restarted plant (a new
        incarnation) counts from zero: what the earlier ones told is kept in ``plant_before``."""
        msg = self.validator.plant_status(payload, self.s.count)
        if msg is None or msg.inc in self.plant_gone:
            return None
        if self.plant is not None and msg.inc != self.plant.inc:
            self.plant_gone.add(self.plant.inc)
            old, before = self.plant, self.plant_before
            for i, j, n in old.collisions:
                before["pairs"][f"{i}-{j}"] = before["pairs"].get(f"{i}-{j}", 0) + n
            before["behind"] += old.behind
            before["resets"] += old.resets
            before["contact_time"] += old.contact_time
        elif self.plant is not None and msg.seq <= self.plant.seq:
            return None
        self.plant = msg
        return msg

    def plant_report(self) -> dict | None:
        """The summary's ``plant`` block (external plants): which engine moved the robots, how fast
        its world ran, and the collisions of the robots' bodies (mujoco; the kinematic stand-in has
        no bodies: null), over every incarnation of the plant."""
        spec = self.s.spec.plant
        if spec.kind != "external":
            return None
        msg, before = self.plant, self.plant_before
        if msg is None:
            return {"engine": spec.engine, "heard": False}
        pairs = dict(before["pairs"])
        for i, j, n in msg.collisions:
            pairs[f"{i}-{j}"] = pairs.get(f"{i}-{j}", 0) + n
        bodies = msg.engine != "kinematic"
        return {"engine": msg.engine, "heard": True, "t": round(msg.t_sim, 3),
                "real_time_factor": round(msg.real_time_factor, 2), "seconds_behind": msg.behind + before["behind"],
                "ticks_missed": msg.missed, "closest": None if msg.closest < 0 else round(msg.closest, 6),
                "closest_at": round(msg.closest_t, 3), "restarts": len(self.plant_gone),
                "collisions": sum(pairs.values()) if bodies else None,
                "collisions_per_pair": dict(sorted(pairs.items())) if bodies else None,
                "contact_time": round(msg.contact_time + before["contact_time"], 4) if bodies else None,
                "physics_resets": msg.resets + before["resets"] if bodies else None}

    @property
    def plant_failed(self) -> str | None:
        """Why the plant's world makes the run's numbers untrue, if it does."""
        report = self.plant_report()
        if report is None or not report["heard"]:
            return None
        if report["physics_resets"]:
            return (f"the plant's physics diverged {report['physics_resets']} times and MuJoCo reset its world "
                    "to the start (the plant's log says when)")
        if report["seconds_behind"]:
            return (f"the plant's world could not keep up with the clock for {report['seconds_behind']} simulated s "
                    f"(it ran at {report['real_time_factor']:g} times real time; the plant's log says when)")
        return None

    def add_pose(self, payload: bytes) -> None:
        msg = self.validator.pose(payload, self.n)
        if msg is None or self.pose_admission is None:
            return
        if self.t_now is not None:
            reason = self.pose_admission.check(msg, self.t_now, self.clock.now())
            if reason is not None:
                self.validator.reject(reason)
                return
            self.pose_admission.admit(msg)
        if not self.poses or msg.t_sim > self.poses[-1][0]:
            self.poses.append((msg.t_sim, tuple(msg.p)))

    def add_event(self, payload: bytes) -> str | None:
        """A fault event from the launcher; returns its text for the recording."""
        msg = self.validator.event_from(payload, self.run_key, self.s.name)
        if msg is None:
            return None
        if self.t_now is not None and msg.t_sim > self.t_now + self.lead:
            return self.validator.reject("from the future")
        f = self.faults.get(msg.index)
        if f is None or msg.phase not in ("start", "heal"):
            return None  # not a fault of this scenario's schedule
        if msg.phase in f.seen:
            return None  # the launcher repeats its events (dgvf.runtime.injector)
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
        if self.first_tick is not None:
            # every tick of the grid is a sample: those the clock says are over, and those older
            # than a report already here (a monitor that was held up, say while its router
            # restarted, must not close a newer sample and skip the silent ones before it)
            last_due = max(self.buckets, default=-1) - step
            if t_now is not None:
                last_due = max(last_due, math.floor((t_now - self.grace) / self.period / step) * step)
            # (from the first telemetry tick after t = 0: at tick 0 an agent may not report yet)
            tick = max(self.first_tick, step, self.done_tick + step)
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
        sample = evaluate(self.s, self.formation_at(tick), tick, states, complete, self.target_at)
        self._safety(sample.min_distance, [st.x for st in states.values()])
        self.series.add(sample.t, sample.path, sample.coord, sample.leader, len(states))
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

    def summary(self, status: str = "completed") -> dict:
        s = self.s
        tol = s.spec.tolerances
        last = self.last
        m = s.m
        if last is None:
            final_path, final_coord, final_speed, sim_time = math.nan, (math.nan,) * m, (math.nan,) * m, 0.0
        else:
            final_path = last.path_max
            final_coord = tuple(nanmax(c) for c in last.coord)
            final_speed = tuple(nanmax(c) for c in last.speed)
            sim_time = last.t
        extra = {}
        if s.leader is not None:
            extra["leader"] = {"robots": list(s.leader.robots), "kc": s.leader.kc,
                               "error_max": None if last is None or math.isnan(last.leader) else last.leader}
        if (plant := self.plant_report()) is not None:
            extra["plant"] = plant
        D = s.spec.safety.distance
        extra["safety"] = {"distance": D, "min_distance": None if math.isinf(self.min_distance) else
                           round(self.min_distance, 6), "violations": self.violations,
                           "samples_with_violations": self.violating_samples,
                           "stopped_at_the_end": sorted(i for i, st in (last.states.items() if last else ())
                                                        if st.stopped)}
        return metrics.summary(
            scenario=s.name, mode="distributed", robots=s.count, sim_time=sim_time,
            path_error_max=final_path, coord_error_max=final_coord, speed_error_max=final_speed,
            converged=self.series.converged_at(tol.path, tol.coord),
            tolerances=(tol.path, tol.coord),
            status=status,
            messages=message_report(s, self.stats, self.validator.rejected),
            agents={"alive": len(self.alive), "restarts": sum(self.restarts.values()),
                    "restarted": {str(i): c for i, c in sorted(self.restarts.items())},
                    "reporting": len(last.states) if last else 0,
                    "holding": sorted(i for i, st in (last.states.items() if last else ()) if st.holding)},
            samples={"total": len(self.series), "complete": sum(map(self.series.complete, range(len(self.series))))},
            faults=fault_report(s, self.faults, self.series),
            reconfigurations=reconfiguration_report(s, self.formations, self.faults, self.series),
            events=[{"t": round(t, 3), "level": lv, "text": tx} for t, lv, tx in self.events[-200:]],
            **extra)


