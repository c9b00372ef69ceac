"""`dgvf sim`: every robot of a scenario in one process, vectorized over robots (numpy).

The reference for the distributed runtime: the same field (dgvf.core.field), models and integrator
(dgvf.core.integrate) as the robot processes, with exact neighbour values. Arrays are one per state
component, of shape (N,), robots numbered group by group so that a group is a slice.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from dgvf.core import curves as cv
from dgvf.core import metrics
from dgvf.core.backend import array_backend
from dgvf.core.estimation import TargetEstimator
from dgvf.core.field import coordination_all
from dgvf.core.integrate import make_stepper
from dgvf.core.scenario.build import Scenario


@dataclass(frozen=True)
class Block:
    """Robots evaluated together: consecutive groups that differ at most in their curves."""

    slice: slice
    dynamics: object     # dgvf.core.models.Dynamics with (possibly stacked) curves
    tracking: object     # the groups' TargetTracking, or None


def merge_groups(scenario: Scenario) -> list[Block]:
    """Merge consecutive groups with the same model, gains and interception kind into blocks.

    Fewer, larger arrays: numpy's per-call overhead dominates for groups of a few robots.
    """
    blocks: list[list] = []
    for g in scenario.groups:
        d = g.dynamics
        key = (d.model, d.k, d.kc1, d.kc2, d.w1_speed, d.w2_speed, d.target_feed_forward,
               d.f is None, g.tracking)
        if blocks and blocks[-1][0] == key:
            blocks[-1][1].append(g)
        else:
            blocks.append([key, [g]])
    out = []
    for _, groups in blocks:
        d = groups[0].dynamics
        if len(groups) > 1:
            sizes = tuple(g.count for g in groups)
            fs = [g.dynamics.f for g in groups]
            f = fs[0] if all(fi == fs[0] for fi in fs) else cv.Stacked(tuple(fs), sizes)
            gs = [g.dynamics.g for g in groups]
            gg = gs[0] if all(gi == gs[0] for gi in gs) else cv.Stacked(tuple(gs), sizes)
            d = replace(d, f=f, g=gg)
        out.append(Block(slice(groups[0].start, groups[-1].stop), d, groups[0].tracking))
    return out


@dataclass
class SimResult:
    scenario: Scenario
    times: np.ndarray                 # (T,)
    path_error: np.ndarray            # (T, N) |phi_i|   (or (T, 1) max only)
    coord_error: np.ndarray           # (T, 2, E)        (or (T, 2, 1) max only)
    speed_error: np.ndarray           # (T, 2, N)        (or (T, 2, 1))
    positions: np.ndarray | None      # (T, N, n)
    target: np.ndarray | None         # (T, n) true target positions
    steps: int
    rejected: int
    wall_time: float
    final_state: tuple = ()           # (x_1..x_n, theta, w1, w2) arrays at the end
    extra: dict = field(default_factory=dict)

    @property
    def path_max(self):
        return self.path_error.max(axis=1)

    @property
    def coord_max(self):
        return self.coord_error.max(axis=2).max(axis=1) if self.coord_error.shape[2] else \
            np.zeros(len(self.times))

    def summary(self) -> dict:
        s = self.scenario
        tol = s.spec.tolerances
        ce = self.coord_error[-1].max(axis=1) if self.coord_error.shape[2] else np.zeros(2)
        return metrics.summary(
            scenario=s.name, mode="sim", robots=s.count, sim_time=float(self.times[-1]),
            path_error_max=float(self.path_error[-1].max()),
            coord_error_max=(float(ce[0]), float(ce[1])),
            speed_error_max=tuple(float(v) for v in self.speed_error[-1].max(axis=1)),
            converged=metrics.converged_at(self.times, self.path_max, self.coord_max, tol.path, tol.coord),
            tolerances=(tol.path, tol.coord),
            integration={"steps": self.steps, "rejected": self.rejected,
                         "wall_time_s": round(self.wall_time, 3)},
            **self.extra)


class Simulation:
    """The fleet's state and the right-hand sides the integrator needs."""

    def __init__(self, scenario: Scenario):
        self.s = scenario
        self.xp = array_backend()
        n, N = scenario.n, scenario.count
        init = np.array([scenario.initial_state(i) for i in range(N)], dtype=float)  # (N, n+3)
        self.y = tuple(np.ascontiguousarray(init[:, j]) for j in range(n + 3))
        edges = scenario.graph.edges
        self.ea = np.array([e[0] for e in edges], dtype=np.intp)
        self.eb = np.array([e[1] for e in edges], dtype=np.intp)
        self.degree = np.array([scenario.graph.degree(i) for i in range(N)], dtype=float)
        self.ref1 = np.array(scenario.w1_ref)
        self.ref2 = np.array(scenario.w2_ref)
        self.blocks = merge_groups(scenario)
        self.slices = [b.slice for b in self.blocks]
        # Split ROS2 when every robot is a single integrator; Dormand-Prince otherwise.
        self.implicit = all(g.dynamics.model.exact_transport for g in scenario.groups)
        self.motion = scenario.target_motion
        self.estimator = None
        tracking = [g.tracking for g in scenario.groups if g.tracking is not None]
        if tracking:
            est = tracking[0].estimator
            self.estimator = TargetEstimator(n, est.window, est.order)
            spec = scenario.spec.target
            self.target_period = 1.0 / spec.rate_hz
            self._noise = random.Random(f"{scenario.spec.seed}/target/noise")
            self.next_sample = 0

    # --- target measurements ----------------------------------------------------------------------

    def measure_target(self, t: float) -> None:
        """Feed the estimator every target sample taken by time t (the target's rate, not the tick's)."""
        if self.estimator is None:
            return
        std = self.s.spec.target.noise_std
        while self.next_sample * self.target_period <= t + 1e-12:
            ts = self.next_sample * self.target_period
            p = self.motion.position(ts)
            if std > 0:
                p = tuple(c + self._noise.gauss(0.0, std) for c in p)
            self.estimator.update(ts, p)
            self.next_sample += 1

    def next_update_time(self, t: float) -> float:
        """The next control tick at which new target samples reach the robots, as in the agents."""
        if self.estimator is None:
            return math.inf
        period = 1.0 / self.s.spec.network.rate_hz
        return (math.floor(t / period + 1e-9) + 1) * period

    def _target_for(self, g, t):
        if g.tracking is None:
            return None
        if g.tracking.feed_forward:
            return self.estimator.estimate(t)
        return self.estimator.latest(), None

    # --- right-hand sides --------------------------------------------------------------------------

    def _blocks(self, y):
        for b in self.blocks:
            yield b, b.slice, tuple(c[b.slice] for c in y)

    def _gather(self, parts):
        """One array per component from the blocks' results (floats broadcast over their slice)."""
        N = self.s.count
        if len(parts) == 1:
            return tuple(c if np.ndim(c) else np.full(N, c) for c in parts[0])
        out = np.empty((len(parts[0]), N))
        for p, sl in zip(parts, self.slices, strict=True):
            for j, c in enumerate(p):
                out[j, sl] = c
        return tuple(out)

    def coordination(self, y):
        n = self.s.n
        g = self.s.spec.gains
        return (coordination_all(y[n + 1], self.ref1, self.ea, self.eb, g.kc1),
                coordination_all(y[n + 2], self.ref2, self.ea, self.eb, g.kc2))

    def rates(self, t, y):
        """The relaxation part (split ROS2) or the full derivative (Dormand-Prince)."""
        c1, c2 = self.coordination(y)
        parts, aux = [], []
        for g, sl, ys in self._blocks(y):
            rates = g.dynamics.relaxation_rates if self.implicit else g.dynamics.rates
            F, fld = rates(ys, c1[sl], c2[sl], self._target_for(g, t), self.xp)
            parts.append(F)
            aux.append(fld)
        return self._gather(parts), aux

    def transport(self, t, y, dt):
        parts = [g.dynamics.transport(ys, dt, self._target_for(g, t), self.xp)
                 for g, sl, ys in self._blocks(y)]
        return self._gather(parts)

    def solver(self, y, aux, a):
        solves = [g.dynamics.solver(fld, self.degree[sl], a, self.xp)
                  for (g, sl, _), fld in zip(self._blocks(y), aux, strict=True)]

        def solve(r):
            return self._gather([sv(tuple(c[sl] if np.ndim(c) else c for c in r))
                                 for sv, sl in zip(solves, self.slices, strict=True)])
        return solve

    def error(self, y, est, aux):
        ig = self.s.spec.integration
        worst = 0.0
        for (g, sl, ys), fld in zip(self._blocks(y), aux, strict=True):
            e = g.dynamics.step_error(ys, tuple(c[sl] for c in est), fld, ig.atol, ig.rtol, self.xp)
            worst = max(worst, float(np.max(e)))
        return worst

    # --- observation -------------------------------------------------------------------------------

    def observe(self, t, y):
        """Path errors (true target), coordination errors per edge, speed errors per robot."""
        n = self.s.n
        p_true = self.motion.position(t) if (self.motion is not None and self.estimator) else None
        c1, c2 = self.coordination(y)
        phi, dw1, dw2 = [], [], []
        for g, sl, ys in self._blocks(y):
            target_true = (p_true, None) if g.tracking is not None else None
            fld = g.dynamics.field(ys, target_true, self.xp)
            phi.append(np.sqrt(sum(np.asarray(c) ** 2 for c in fld.phi)))
            F, _ = g.dynamics.rates(ys, c1[sl], c2[sl], self._target_for(g, t), self.xp)
            dw1.append(F[n + 1] + np.zeros(sl.stop - sl.start))
            dw2.append(F[n + 2] + np.zeros(sl.stop - sl.start))
        w1, w2 = y[n + 1], y[n + 2]
        ce1 = np.abs((w1[self.ea] - self.ref1[self.ea]) - (w1[self.eb] - self.ref1[self.eb]))
        ce2 = np.abs((w2[self.ea] - self.ref2[self.ea]) - (w2[self.eb] - self.ref2[self.eb]))
        sp = self.s.spec.speeds
        speed = np.stack([np.abs(np.concatenate(dw1) - sp.w1), np.abs(np.concatenate(dw2) - sp.w2)])
        return np.concatenate(phi), np.stack([ce1, ce2]), speed


def simulate(scenario: Scenario, duration: float | None = None, full_record: bool | None = None,
             on_progress: Callable[[float, float], None] | None = None) -> SimResult:
    """Integrate the scenario for ``duration`` (default: the scenario's) and record its errors."""
    T = scenario.spec.duration if duration is None else duration
    sim = Simulation(scenario)
    ig = scenario.spec.integration
    stepper = make_stepper(sim.implicit, sim.transport, sim.rates, sim.solver, sim.error,
                           h=min(1e-3, ig.max_step), h_max=ig.max_step)
    N, n = scenario.count, scenario.n
    full = N <= 2000 if full_record is None else full_record
    dt_rec = 1.0 / ig.record_hz
    n_rec = int(math.floor(T / dt_rec + 1e-9))
    times, paths, coords, speeds, positions, targets = [], [], [], [], [], []

    def record(t, y):
        phi, ce, sp = sim.observe(t, y)
        times.append(t)
        if full:
            paths.append(phi)
            coords.append(ce)
            speeds.append(sp)
            positions.append(np.stack(y[:n], axis=1).copy())
        else:
            paths.append(phi.max(keepdims=True))
            coords.append(ce.max(axis=1, keepdims=True) if ce.shape[1] else np.zeros((2, 1)))
            speeds.append(sp.max(axis=1, keepdims=True))
        if sim.motion is not None:
            targets.append(sim.motion.position(t))

    t0 = time.perf_counter()
    t, y = 0.0, sim.y
    sim.measure_target(0.0)
    record(0.0, y)
    for k in range(1, n_rec + 1):
        t_rec = k * dt_rec
        while t < t_rec - 1e-12:
            t_next = min(t_rec, sim.next_update_time(t))
            y = stepper.advance(t, y, t_next)
            t = t_next
            sim.measure_target(t)
        record(t, y)
        if on_progress is not None:
            on_progress(t, T)
    if n_rec * dt_rec < T - 1e-9:  # a duration that is not a multiple of the record period
        while t < T - 1e-12:
            t_next = min(T, sim.next_update_time(t))
            y = stepper.advance(t, y, t_next)
            t = t_next
            sim.measure_target(t)
        record(T, y)
    wall = time.perf_counter() - t0
    return SimResult(scenario, np.array(times), np.array(paths), np.array(coords), np.array(speeds),
                     np.array(positions) if full else None,
                     np.array(targets) if targets else None, stepper.steps, stepper.rejected, wall,
                     final_state=y)
