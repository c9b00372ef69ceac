"""A scenario resolved into what a run needs: its groups, graph, references, leader and target.

``Scenario`` is what every process and the simulator are given (dgvf.core.scenario.load makes it);
robot i's dynamics, references and initial state come from here, the same in every process (the
random ones seeded). ScenarioError is every refusal of a scenario: it names the file and the key.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from dgvf.core import graph as gr
from dgvf.core.expressions import ExpressionError, evaluate
from dgvf.core.models import Dynamics
from dgvf.core.scenario import schema as sc


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file and the key at fault."""

    def __init__(self, source: str, key: str, message: str):
        self.source, self.key, self.message = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


@dataclass(frozen=True)
class GroupPlan:
    """One group of robots: ids start..stop-1, sharing f, g, gains and model."""

    name: str
    index: int
    start: int
    stop: int
    dynamics: Dynamics          # for the whole group (array backend)
    tracking: sc.TargetTracking | None

    @property
    def count(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class Leader:
    """A pinned target: the virtual leader of the w1 consensus (target.leader).

    Its path is known, p_T(t) = f(w1_L(t)) with w1_L(t) = start + rate t (rate = w1*'); robot i in
    ``robots`` hears it as a directed edge and adds -kc (w1_i - w1*_i - w1_L(t)) to its w1
    consensus (dgvf.core.field.leader_coordination; the leader's offset is 0). With every robot
    reached from the leader (checked), w1_i - w1*_i -> w1_L(t): each robot's f(w1_i) is the target's
    position shifted along f by its offset w1*_i.
    """

    robots: tuple[int, ...]
    kc: float
    start: float
    rate: float

    def parameter(self, t: float) -> float:
        """w1_L(t), the target's own path parameter at simulated time t (s)."""
        return self.start + self.rate * t

    @cached_property
    def _heard(self) -> frozenset[int]:
        return frozenset(self.robots)

    def hears(self, i: int) -> bool:
        return i in self._heard


def behaviour_speeds(spec: sc.ScenarioSpec) -> tuple[float, ...]:
    """(w_1*', ..., w_m*'): [speeds] for w1 and w2, then each [[behaviours]] table's speed."""
    return (spec.speeds.w1, spec.speeds.w2, *(b.speed for b in spec.behaviours))


def behaviour_gains(spec: sc.ScenarioSpec) -> tuple[float, ...]:
    """(kc_1, ..., kc_m): [gains] for w1 and w2, then each [[behaviours]] table's kc."""
    return (spec.gains.kc1, spec.gains.kc2, *(b.kc for b in spec.behaviours))


@dataclass
class Scenario:
    spec: sc.ScenarioSpec
    source: str
    base_dir: Path | None
    n: int
    groups: list[GroupPlan]
    graph: gr.Graph
    #: reference configuration w*_k,i: w_ref[k][i] for coordinate k = 0..m-1 (w1, w2, w3, ...)
    w_ref: tuple[list[float], ...]
    leader: Leader | None = None
    #: the target's motion (dgvf.core.motion), or None without a [target]
    target_motion: object = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def count(self) -> int:
        return self.groups[-1].stop

    @property
    def m(self) -> int:
        """Number of behaviours (virtual coordinates per robot)."""
        return len(self.w_ref)

    @property
    def telemetry_ticks(self) -> int:
        """Ticks between two telemetry samples (the monitor closes one sample per telemetry tick)."""
        return max(1, round(self.spec.network.rate_hz / self.spec.network.telemetry_hz))

    def planned_samples(self, until: float) -> int:
        """How many samples a run to ``until`` has after t = 0, complete or not: one per telemetry
        tick, up to the first at or after ``until``."""
        step = self.telemetry_ticks / self.spec.network.rate_hz
        return math.ceil(until / step - 1e-9)

    @property
    def w1_ref(self) -> list[float]:
        return self.w_ref[0]

    @property
    def w2_ref(self) -> list[float]:
        return self.w_ref[1]

    @property
    def speeds(self) -> tuple[float, ...]:
        """Desired parametric speeds (w_1*', ..., w_m*'), 1/s."""
        return behaviour_speeds(self.spec)

    @property
    def kc(self) -> tuple[float, ...]:
        """Consensus gains (kc_1, ..., kc_m)."""
        return behaviour_gains(self.spec)

    @property
    def behaviour_names(self) -> tuple[str, ...]:
        """("interception", "orbit", then the [[behaviours]] names): what w_1..w_m drive."""
        return ("interception", "orbit", *(b.name for b in self.spec.behaviours))

    @property
    def tracks_target(self) -> bool:
        return any(g.tracking is not None for g in self.groups)

    def group_of(self, i: int) -> GroupPlan:
        for g in self.groups:
            if g.start <= i < g.stop:
                return g
        raise IndexError(f"robot {i} is not in this scenario (0..{self.count - 1})")

    def robot_dynamics(self, i: int) -> Dynamics:
        """The closed loop of robot i alone (scalar backend): its group's, with its own curves."""
        g = self.group_of(i)
        d = g.dynamics
        k = i - g.start
        curves = tuple(c.select(k) if c is not None else None for c in d.curves)
        return Dynamics(d.n, d.model, curves, d.k, d.kc, d.speeds, d.target_feed_forward)

    def references(self, i: int) -> tuple[float, ...]:
        """Robot i's reference offsets (w*_1,i, ..., w*_m,i)."""
        return tuple(ref[i] for ref in self.w_ref)

    def delta(self, i: int, j: int) -> tuple[float, ...]:
        """Desired differences (Delta_1,ij, ..., Delta_m,ij) = w*_i - w*_j."""
        return tuple(ref[i] - ref[j] for ref in self.w_ref)

    def leader_gain(self, i: int) -> float:
        """kc_L if robot i hears a pinned target, else 0."""
        return self.leader.kc if self.leader is not None and self.leader.hears(i) else 0.0

    def initial_state(self, i: int) -> tuple:
        """(x_1..x_n, theta, w_1..w_m) of robot i at t = 0 (seeded: the same in every process)."""
        return initial_state(self, i)


def per_robot_value(value, key: str, i: int, k: int, n: int, total: int, seed: int,
                    params: dict, source: str) -> float:
    """One robot's value of a PerRobot key (number, list, expression in i, k, n, N, or range)."""
    if isinstance(value, list):
        if len(value) != n:
            raise ScenarioError(source, key, f"{len(value)} values for a group of {n} robots")
        return float(value[k])
    if isinstance(value, str):
        try:
            return evaluate(value, {"i": i, "k": k, "n": n, "N": total}, params)
        except ExpressionError as e:
            raise ScenarioError(source, key, str(e)) from None
    if isinstance(value, sc.Range):
        lo, hi = value.range
        if lo > hi:
            raise ScenarioError(source, f"{key}.range", f"lower end {lo} is above upper end {hi}")
        return random.Random(f"{seed}/{key}/{i}").uniform(lo, hi)
    return float(value)


def fleet_value(value, key: str, i: int, k: int, n: int, total: int, seed: int,
                params: dict, source: str) -> float:
    """As per_robot_value, but a list has one value per robot of the fleet (robot i's is [i])."""
    if isinstance(value, list):
        if len(value) != total:
            raise ScenarioError(source, key, f"{len(value)} values for a fleet of {total} robots")
        return float(value[i])
    return per_robot_value(value, key, i, k, n, total, seed, params, source)


def merged_initial(spec: sc.ScenarioSpec, gi: int) -> sc.Initial:
    base, over = spec.initial, spec.groups[gi].initial
    if over is None:
        return base
    return sc.Initial(**{k: getattr(over, k) if getattr(over, k) is not None else getattr(base, k)
                         for k in ("position", "heading", "w1", "w2")})


def initial_state(s: Scenario, i: int) -> tuple:
    g = s.group_of(i)
    gspec = s.spec.groups[g.index]
    ini = merged_initial(s.spec, g.index)
    k = i - g.start
    own = gspec.initial is not None
    key = f"groups[{g.index}].initial" if own else "initial"
    pos = ini.position
    if pos is None:
        pos = sc.Box(box=[[-10.0] * s.n, [10.0] * s.n])  # documented default
    if isinstance(pos, sc.Box):
        rng = random.Random(f"{s.spec.seed}/position/{i}")
        x = tuple(rng.uniform(a, b) for a, b in zip(*pos.box, strict=True))
    else:
        x = tuple(float(c) for c in pos[k if (own and gspec.initial.position is not None) else i])

    def value(v, name, default):
        if v is None:
            return default
        return per_robot_value(v, f"{key}.{name}", i, k, g.count, s.count, s.spec.seed,
                               dict(s.spec.parameters), s.source)

    heading = ini.heading if ini.heading is not None else sc.Range(range=[-math.pi, math.pi])
    extra = tuple(fleet_value(b.initial, f"behaviours[{bi}].initial", i, k, g.count, s.count,
                              s.spec.seed, dict(s.spec.parameters), s.source)
                  for bi, b in enumerate(s.spec.behaviours))
    return (*x, value(heading, "heading", 0.0), value(ini.w1, "w1", 0.0), value(ini.w2, "w2", 0.0),
            *extra)
