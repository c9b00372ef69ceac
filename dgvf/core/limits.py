"""What a robot may expect of its inputs: bounds derived from the scenario (`[limits]` overrides).

A receiver checks every value it is sent against what the sender could physically have reached
(dgvf.runtime.admission), and the agent keeps its own state inside the same bounds. The bounds
are generous, so that they never bind in a run the scenario describes, and finite, so that no
message can drive a robot anywhere:

- clock_skew: how far (wall seconds) a sender's clock may lead the receiver's;
- w_deviation[k]: |w_k - w_k*' t - w*_k,i| <= W_k, how far a robot's coordinate can be from its
  nominal value. Consensus keeps w_k - w*_k near the fleet's common value, which starts within
  the initial spread and moves only while robots are off their paths (by about the distance to
  the path over |f_k'|). Default: 10 x (the larger of 2 pi, the initial spread of w - w*, and
  the largest |w*|) plus the workspace diagonal over the smallest nonzero |f_k'|;
- w_rate[k]: |w_k' - w_k*'| <= R_k, from the field: |sum_j k_j phi_j f_k,j'| <= k_max Phi |f_k'|_max
  with Phi = twice the largest initial path error (at least 1 m), plus the consensus term
  (kc_k d_max + kc_L) E_k, E_k = twice the largest initial coordination error plus 4 pi (kc_L: a
  pinned target's gain, on w1);
- workspace: a box that holds the target and every robot: the initial positions, the paths and
  orbits over the nominal w range of the run, and the target's motion, inflated by half its size
  (at least 1 m) on every side;
- target_speed: twice the target's largest speed over the run plus 0.05 m/s (5 x the typical
  speed of a random walk);
- robot_speed: what a robot's reported pose may move at: twice its model's v_max (plus 0.05 m/s),
  or, without one, twice the field's nominal speed plus k_max Phi.

Everything here is plain Python on the scalar backend: robot processes compute it at start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dgvf.core.backend import SCALAR
from dgvf.core.scenario import Scenario

SAMPLES = 240


@dataclass(frozen=True)
class Limits:
    clock_skew: float                       # s
    w_deviation: tuple[float, ...]          # per virtual coordinate
    w_rate: tuple[float, ...]               # 1/s, per virtual coordinate
    workspace: tuple[tuple[float, ...], tuple[float, ...]]   # (lo, hi) corners, m
    target_speed: float                     # m/s
    orbit_reach: float                      # m, largest |f_2| + ... + |f_m|: how far a robot may be from f
    robot_speed: float = math.inf           # m/s, a robot's own top speed (its reported pose)

    def inside(self, p, margin: float = 0.0) -> bool:
        lo, hi = self.workspace
        for c, a, b in zip(p, lo, hi, strict=True):  # noqa: SIM110 (a loop is 1.5x faster than all())
            if not a - margin <= c <= b + margin:
                return False
        return True

    @property
    def diagonal(self) -> float:
        lo, hi = self.workspace
        return math.dist(lo, hi)


def _grid(a: float, b: float, count: int = SAMPLES) -> list[float]:
    return [a + (b - a) * j / (count - 1) for j in range(count)]


def _per_coordinate(value, derived: tuple[float, ...]) -> tuple[float, ...]:
    if value is None:
        return derived
    if isinstance(value, list):
        return tuple(float(v) for v in value)
    return (float(value),) * len(derived)


def derive(s: Scenario) -> Limits:
    spec, n, m = s.spec, s.n, s.m
    T = spec.duration
    speeds, refs, kcs = s.speeds, s.w_ref, s.kc
    init = [s.initial_state(i) for i in range(s.count)]
    w0 = [[y[n + 1 + k] for y in init] for k in range(m)]

    points = [y[:n] for y in init]
    df_max, df_min_nonzero, reach = [0.0] * m, [math.inf] * m, 0.0
    sampled: dict = {}  # curve -> jets, so a curve shared by a group is sampled once

    def sample(curve, lo: float, hi: float, k: int):
        key = (curve, lo, hi)
        if key not in sampled:
            jets = [curve.jet(w, SCALAR) for w in _grid(lo, hi, 3)]
            if any(c != 0.0 for _, dp, _ in jets for c in dp):  # a constant needs no more samples
                jets = [curve.jet(w, SCALAR) for w in _grid(lo, hi)]
            sampled[key] = jets
            for _, dp, _ in jets:
                speed = math.sqrt(sum(c * c for c in dp[:n]))
                df_max[k] = max(df_max[k], speed)
                if speed > 1e-9:
                    df_min_nonzero[k] = min(df_min_nonzero[k], speed)
        return sampled[key]

    radius: dict = {}  # id(jets) -> the largest |p| of the curve's samples, once per curve

    def farthest(jets) -> float:
        if id(jets) not in radius:
            radius[id(jets)] = max(math.sqrt(sum(x * x for x in p[:n])) for p, _, _ in jets)
        return radius[id(jets)]

    for g in s.groups:
        ids = range(g.start, g.stop)
        # the nominal w range of the run, for the group: from the smallest start to the largest end
        ranges = [(min(min(w0[k][i], refs[k][i]) for i in ids) - 1.0,
                   max(max(w0[k][i], refs[k][i]) for i in ids) + abs(speeds[k]) * T + 1.0) for k in range(m)]
        for i in ids:
            dyn = s.robot_dynamics(i)
            extent = 0.0   # how far the behaviours k >= 2 take a robot from f(w1)
            orbits = []
            for k in range(1, m):
                c = dyn.curves[k]
                jets = sample(c, 0.0, c.period, k) if c.period else sample(c, *ranges[k], k)
                extent += farthest(jets)
                orbits.append(jets)
            reach = max(reach, extent)
            if dyn.curves[0] is not None:
                path = sample(dyn.curves[0], *ranges[0], 0)
                points.extend(p[:n] for p, _, _ in path[:: max(1, len(path) // 48)])
                start = path[0][0]
                points.extend(tuple(a + b for a, b in zip(start[:n], p[:n], strict=True))
                              for p, _, _ in orbits[0][::10])
    motion = s.target_motion
    target_speed = 0.05
    if motion is not None:
        times = _grid(0.0, T, 4 * SAMPLES)
        track = [motion.position(t) for t in times]
        points.extend(track)
        for (t0, p0), (t1, p1) in zip(zip(times, track, strict=True), zip(times[1:], track[1:], strict=True),
                                      strict=False):
            target_speed = max(target_speed, math.dist(p0, p1) / (t1 - t0))
        target_speed = 2.0 * target_speed + 0.05
        walk = getattr(motion, "turn_time", None)
        if walk is not None:
            target_speed = max(target_speed, 5.0 * motion.speed)
        if s.tracks_target:  # robots circle the target: its track plus the orbits
            points.extend(tuple(a + sign * reach for a in p) for p in track[::16] for sign in (-1.0, 1.0))
    lo = [min(p[j] for p in points) for j in range(n)]
    hi = [max(p[j] for p in points) for j in range(n)]
    margin = max(1.0, 0.5 * max(b - a for a, b in zip(lo, hi, strict=True)))
    box = (tuple(a - margin for a in lo), tuple(b + margin for b in hi))
    lim = spec.limits
    if lim.workspace is not None:
        box = (tuple(map(float, lim.workspace[0])), tuple(map(float, lim.workspace[1])))
    diagonal = math.dist(*box)

    # initial path errors and coordination errors, for the rate bound
    phi0 = 0.0
    for i, y in enumerate(init):
        dyn = s.robot_dynamics(i)
        target = (motion.position(0.0), None) if dyn.curves[0] is None and motion is not None else None
        if dyn.curves[0] is None and target is None:
            continue
        phi0 = max(phi0, math.sqrt(sum(c * c for c in dyn.field(y, target, SCALAR).phi)))
    phi_bound = max(1.0, 2.0 * phi0)
    d_max = max(len(nb) for nb in s.graph.neighbours) if s.count > 1 else 0
    k_max = max(max(g.dynamics.k) for g in s.groups)
    deviation, rate = [], []
    for k in range(m):
        e = [w0[k][i] - refs[k][i] for i in range(s.count)]
        spread = max(e) - min(e)
        e0 = max((abs(e[a] - e[b]) for a, b in s.graph.edges), default=0.0)
        big_ref = max(abs(r) for r in refs[k])
        slope = df_min_nonzero[k] if math.isfinite(df_min_nonzero[k]) else 1.0
        deviation.append(10.0 * max(2 * math.pi, spread, big_ref) + diagonal / max(slope, 0.1))
        pull = kcs[k] * d_max + (s.leader.kc if (k == 0 and s.leader is not None) else 0.0)
        rate.append(k_max * phi_bound * df_max[k] + pull * (2.0 * e0 + 4 * math.pi) + 1.0)
    # a robot's own speed (its reported pose): its model's limit, else the field's largest
    nominal = max(sum(abs(speeds[k]) * df_max[k] for k in range(m)), 0.0)
    v_limits = [g.dynamics.model.v_max for g in s.groups]
    robot_speed = 2.0 * max(v_limits) + 0.05 if all(math.isfinite(v) for v in v_limits) \
        else 2.0 * (nominal + k_max * phi_bound) + 0.05
    return Limits(
        clock_skew=lim.clock_skew,
        w_deviation=_per_coordinate(lim.w_deviation, tuple(deviation)),
        w_rate=_per_coordinate(lim.w_rate, tuple(rate)),
        workspace=box,
        target_speed=float(lim.target_speed) if lim.target_speed is not None else target_speed,
        orbit_reach=reach,
        robot_speed=robot_speed,
    )


def widen(a: Limits, b: Limits) -> Limits:
    """Bounds that hold both a and b: a live reconfiguration never tightens what a robot admits
    (values of the old formation are still on their way when the new one starts)."""
    return Limits(
        clock_skew=max(a.clock_skew, b.clock_skew),
        w_deviation=tuple(map(max, a.w_deviation, b.w_deviation)),
        w_rate=tuple(map(max, a.w_rate, b.w_rate)),
        workspace=(tuple(map(min, a.workspace[0], b.workspace[0])), tuple(map(max, a.workspace[1], b.workspace[1]))),
        target_speed=max(a.target_speed, b.target_speed),
        orbit_reach=max(a.orbit_reach, b.orbit_reach),
        robot_speed=max(a.robot_speed, b.robot_speed),
    )
