"""One sample of the fleet: the states reported for one telemetry tick, and their errors.

Agents publish telemetry at ticks of a grid they all share (tick k at simulated time k T), so a
sample compares values taken at one instant. Path errors use the target's published positions
interpolated to the sample's time when the robots track the target; every error is against the
formation in force at that tick (a live reconfiguration changes it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from dgvf.core.backend import SCALAR
from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol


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


def nanmax(values):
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


def evaluate(s: Scenario, form: Formation, tick: int, states: dict[int, protocol.State], complete: bool,
             target_at) -> Sample:
    """The errors of the states reported for ``tick`` against formation ``form``; ``target_at(t)``
    is the target's position at t (for robots that track it)."""
    nan, m = math.nan, s.m
    w_ref, speeds = form.scenario.w_ref, form.scenario.speeds
    if form.seq:
        form.not_switched.update(i for i, st in states.items() if st.formation != form.seq)
    t = tick * (1.0 / s.spec.network.rate_hz) if not states else next(iter(states.values())).t_sim
    target = target_at(t) if s.tracks_target else None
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
    for a, b in s.graph.edges:
        for k in range(m):
            coord[k].append(abs((states[a].w[k] - w_ref[k][a]) - (states[b].w[k] - w_ref[k][b]))
                            if a in states and b in states else nan)
    leader = nan
    if s.leader is not None and states:
        w_l = s.leader.parameter(t)
        leader = max(abs(st.w[0] - w_ref[0][i] - w_l) for i, st in states.items())
    pts = [st.x for st in states.values()]
    closest = min((math.dist(a, b) for j, a in enumerate(pts) for b in pts[j + 1:]), default=math.inf)
    return Sample(tick, t, states, path, coord, speed, target, complete, leader, closest, form)
