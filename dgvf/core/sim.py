"""`dgvf sim`: every robot of a scenario in one process, vectorized over robots (numpy).

The reference for the distributed runtime: the same field (dgvf.core.field), models and integrator
(dgvf.core.integrate) as the robot processes, with exact neighbour values. Arrays are one per state
component (x_1..x_n, theta, w_1..w_m), of shape (N,), robots numbered group by group so that a
group is a slice. Coordination runs over the graph's edges (undirected, or directed: only
listeners are pulled), plus the pinned target's directed edges to the robots that hear it.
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
from dgvf.core.field import coordination_all, coordination_directed, leader_coordination
from dgvf.core.integrate import make_stepper
from dgvf.core.scenario import Scenario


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
        key = (d.model, d.k, d.kc, d.speeds, d.target_feed_forward, d.f is None, g.tracking)
        if blocks and blocks[-1][0] == key:
            blocks[-1][1].append(g)
        else:
            blocks.append([key, [g]])
    out = []
    for _, groups in blocks:
        d = groups[0].dynamics
        if len(groups) > 1:
            sizes = tuple(g.count for g in groups)
            curves = []
            for q in range(d.m):
                cs = [g.dynamics.curves[q] for g in groups]
                same = all(c == cs[0] for c in cs)
                curves.append(cs[0] if same else cv.Stacked(tuple(cs), sizes))
            d = replace(d, curves=tuple(curves))
        out.append(Block(slice(groups[0].start, groups[-1].stop), d, groups[0].tracking))
    return out


@dataclass
class SimResult:
    """What a run recorded, at ``times``; m is the number of behaviours, E of edges."""

    scenario: Scenario
    times: np.ndarray                 # (T,)
    path_error: np.ndarray            # (T, N) |phi_i|   (or (T, 1) max only)
    coord_error: np.ndarray           # (T, m, E)        (or (T, m, 1) max only)
    speed_error: np.ndarray           # (T, m, N)        (or (T, m, 1))
    positions: np.ndarray | None      # (T, N, n)
    target: np.ndarray | None         # (T, n) true target positions
    steps: int
    rejected: int
    wall_time: float
    final_state: tuple = ()           # (x_1..x_n, theta, w_1..w_m) arrays at the end
    extra: dict = field(default_factory=dict)
    #: (T,) max_i |w1_i - w1*_i - w1_L(t)| over the robots, for a pinned target (else None)
    leader_error: np.ndarray | None = None
    #: (T, 2) distance (m) from the target to the robots' centroid and to the centroid of their
    #: interception points f(w1_i) (the target's position for robots that track it), or None
    target_distance: np.ndarray | None = None
    #: (T, m, N) the virtual coordinates w_k,i (with a full record), for figures at any instant
    coordinates: np.ndarray | None = None
    engine: str = "numpy"             # what integrated it (see simulate)
    compile_time: float = 0.0         # s, the compiled engine's start-up (in wall_time too)

    @property
    def path_max(self):
        return self.path_error.max(axis=1)

    @property
    def coord_max(self):
        """Max coordination error per sample, over coordinates, edges and the leader's edges."""
        c = self.coord_error.max(axis=2).max(axis=1) if self.coord_error.shape[2] else \
            np.zeros(len(self.times))
        return c if self.leader_error is None else np.maximum(c, self.leader_error)

    def summary(self) -> dict:
        s = self.scenario
        tol = s.spec.tolerances
        ce = self.coord_error[-1].max(axis=1) if self.coord_error.shape[2] else np.zeros(s.m)
        extra = dict(self.extra)
        extra["behaviours"] = list(s.behaviour_names)
        if self.leader_error is not None:
            extra["leader"] = {"robots": list(s.leader.robots), "kc": s.leader.kc,
                               "error_max": float(self.leader_error[-1])}
        if self.target_distance is not None:
            extra["target"] = target_distances(self.times, self.target_distance)
        return metrics.summary(
            scenario=s.name, mode="sim", robots=s.count, sim_time=float(self.times[-1]),
            path_error_max=float(self.path_error[-1].max()),
            coord_error_max=tuple(float(c) for c in ce),
            speed_error_max=tuple(float(v) for v in self.speed_error[-1].max(axis=1)),
            converged=metrics.converged_at(self.times, self.path_max, self.coord_max, tol.path,
                                           tol.coord),
            tolerances=(tol.path, tol.coord),
            integration={"steps": self.steps, "rejected": self.rejected,
                         "wall_time_s": round(self.wall_time, 3), "engine": self.engine,
                         "compile_s": round(self.compile_time, 3)},
            **extra)


def target_distances(times: np.ndarray, distance: np.ndarray, samples: int = 11) -> dict:
    """The summary's view of the target against the formation's centre: final and over time."""
    picks = sorted({int(np.argmin(np.abs(times - tt)))
                    for tt in np.linspace(times[0], times[-1], samples)})
    return {
        "distance_to_centroid_m": float(distance[-1, 0]),
        "distance_to_f_centroid_m": float(distance[-1, 1]),
        "over_time": [{"t": round(float(times[j]), 6), "centroid_m": float(distance[j, 0]),
                       "f_centroid_m": float(distance[j, 1])} for j in picks],
    }


class Simulation:
    """The fleet's state and the right-hand sides the integrator needs."""

    def __init__(self, scenario: Scenario):
        self.s = scenario
        self.xp = array_backend()
        n, N, m = scenario.n, scenario.count, scenario.m
        init = np.array([scenario.initial_state(i) for i in range(N)], dtype=float)  # (N, n+1+m)
        self.y = tuple(np.ascontiguousarray(init[:, j]) for j in range(n + 1 + m))
        edges = scenario.graph.edges
        self.directed = scenario.graph.directed
        self.ea = np.array([e[0] for e in edges], dtype=np.intp)  # directed: sources
        self.eb = np.array([e[1] for e in edges], dtype=np.intp)  # directed: listeners
        self.degree = np.array([scenario.graph.degree(i) for i in range(N)], dtype=float)
        self.refs = tuple(np.array(ref) for ref in scenario.w_ref)
        self.ref1, self.ref2 = self.refs[0], self.refs[1]
        self.kc = scenario.kc
        self.leader = scenario.leader
        # kc_L for the robots that hear a pinned target, 0 for the others
        self.leader_gain = None if self.leader is None else \
            np.array([scenario.leader_gain(i) for i in range(N)])
        self.blocks = merge_groups(scenario)
        self.slices = [b.slice for b in self.blocks]
        # accuracy = "final": split ROS2 when every robot is a single integrator (as their
        # processes step), Dormand-Prince otherwise; "trajectory": Dormand-Prince for all, with an
        # absolute local error, because the split's error control (relative to |phi|, and blind
        # to the splitting error) lets a far robot's transient drift by metres.
        ig = scenario.spec.integration
        self.trajectory = ig.accuracy == "trajectory"
        self.implicit = not self.trajectory and all(
            g.dynamics.model.exact_transport for g in scenario.groups)
        self.atol, self.rtol = (ig.trajectory_atol, 0.0) if self.trajectory else (ig.atol, ig.rtol)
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
        """Feed the estimator every target sample taken by time t (the target's rate, not the
        tick's)."""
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

    # --- right-hand sides ------------------------------------------------------------------------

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

    def coordination(self, t, y):
        """The m coordination terms of every robot at time t: graph edges and the leader's."""
        w0 = self.s.n + 1
        if self.directed:
            c = [coordination_directed(y[w0 + q], self.refs[q], self.ea, self.eb, kc)
                 for q, kc in enumerate(self.kc)]
        else:
            c = [coordination_all(y[w0 + q], self.refs[q], self.ea, self.eb, kc)
                 for q, kc in enumerate(self.kc)]
        if self.leader is not None:
            c[0] = c[0] + leader_coordination(y[w0], self.refs[0], self.leader.parameter(t),
                                              self.leader_gain)
        return tuple(c)

    def rates(self, t, y):
        """The relaxation part (split ROS2) or the full derivative (Dormand-Prince)."""
        c = self.coordination(t, y)
        parts, aux = [], []
        for g, sl, ys in self._blocks(y):
            rates = g.dynamics.relaxation_rates if self.implicit else g.dynamics.rates
            F, fld = rates(ys, tuple(ck[sl] for ck in c), self._target_for(g, t), self.xp)
            parts.append(F)
            aux.append(fld)
        return self._gather(parts), aux

    def transport(self, t, y, dt):
        parts = [g.dynamics.transport(ys, dt, self._target_for(g, t), self.xp)
                 for g, sl, ys in self._blocks(y)]
        return self._gather(parts)

    def solver(self, y, aux, a):
        lg = self.leader_gain
        solves = [g.dynamics.solver(fld, self.degree[sl], a, self.xp,
                                    leader_gain=None if lg is None else lg[sl])
                  for (g, sl, _), fld in zip(self._blocks(y), aux, strict=True)]

        def solve(r):
            return self._gather([sv(tuple(c[sl] if np.ndim(c) else c for c in r))
                                 for sv, sl in zip(solves, self.slices, strict=True)])
        return solve

    def error(self, y, est, aux):
        worst = 0.0
        for (g, sl, ys), fld in zip(self._blocks(y), aux, strict=True):
            e = g.dynamics.step_error(ys, tuple(c[sl] for c in est), fld, self.atol, self.rtol,
                                      self.xp)
            e = float(np.max(e))
            if not e <= worst:  # NaN wins, so that the stepper refuses the step
                worst = e
        return worst

    # --- observation -----------------------------------------------------------------------------

    def observe(self, t, y):
        """Path errors (true target), coordination errors per coordinate and edge, speed errors
        per coordinate and robot."""
        n, m = self.s.n, self.s.m
        p_true = self.motion.position(t) if (self.motion is not None and self.estimator) else None
        coord = self.coordination(t, y)
        phi, dw = [], [[] for _ in range(m)]
        for g, sl, ys in self._blocks(y):
            target_true = (p_true, None) if g.tracking is not None else None
            fld = g.dynamics.field(ys, target_true, self.xp)
            phi.append(np.sqrt(sum(np.asarray(c) ** 2 for c in fld.phi)))
            F, _ = g.dynamics.rates(ys, tuple(ck[sl] for ck in coord), self._target_for(g, t),
                                    self.xp)
            for q in range(m):
                dw[q].append(F[n + 1 + q] + np.zeros(sl.stop - sl.start))
        ce = []
        for q in range(m):
            w, ref = y[n + 1 + q], self.refs[q]
            ce.append(np.abs((w[self.ea] - ref[self.ea]) - (w[self.eb] - ref[self.eb])))
        speeds = self.s.speeds
        speed = np.stack([np.abs(np.concatenate(dw[q]) - speeds[q]) for q in range(m)])
        return np.concatenate(phi), np.stack(ce), speed

    def leader_error(self, t, y) -> float | None:
        """max_i |w1_i - w1*_i - w1_L(t)|: how far the fleet's w1 is from the pinned target's."""
        if self.leader is None:
            return None
        return float(np.max(np.abs((y[self.s.n + 1] - self.ref1) - self.leader.parameter(t))))

    def target_distance(self, t, y) -> tuple[float, float] | None:
        """Distances (m) from the true target to the robots' centroid and to the centroid of their
        interception points f(w1_i) (the target itself for robots that track it)."""
        if self.motion is None:
            return None
        n = self.s.n
        p = np.array(self.motion.position(t)[:n])
        centroid = np.array([np.mean(c) for c in y[:n]])
        f_sum = np.zeros(n)
        for g, sl, ys in self._blocks(y):
            count = sl.stop - sl.start
            if g.dynamics.f is None:
                f_sum += count * p
            else:
                pos = g.dynamics.f.jet(ys[n + 1], self.xp)[0][:n]
                f_sum += np.array([np.sum(np.broadcast_to(c, (count,))) for c in pos])
        return (float(np.linalg.norm(p - centroid)),
                float(np.linalg.norm(p - f_sum / self.s.count)))


ENGINES = ("auto", "compiled", "numpy")


class EngineError(ValueError):
    """The engine asked for cannot run this scenario (the message says why)."""


def choose_engine(sim: Simulation, engine: str) -> str:
    """"compiled" (dgvf.core.kernel) where it applies and numba is installed, else "numpy";
    ``engine`` "compiled" insists (an error says why it cannot), "numpy" is the reference."""
    from dgvf.core import kernel

    if engine not in ENGINES:
        raise EngineError(f"engine {engine!r}: expected one of {', '.join(ENGINES)}")
    if engine == "numpy":
        return "numpy"
    why = None
    if sim.implicit:
        why = 'integration.accuracy = "final" with single integrators steps split ROS2 (numpy only)'
    elif not kernel.available():
        why = "numba is not installed (pip install 'dgvf[fast]')"
    if why is None:
        return "compiled"
    if engine == "compiled":
        raise EngineError(f"the compiled engine cannot run {sim.s.name}: {why}")
    return "numpy"


def simulate(scenario: Scenario, duration: float | None = None, full_record: bool | None = None,
             on_progress: Callable[[float, float], None] | None = None,
             engine: str = "numpy") -> SimResult:
    """Integrate the scenario for ``duration`` (default: the scenario's) and record its errors.

    ``engine``: "numpy" (the reference), "compiled" (dgvf.core.kernel: the same field and the same
    Dormand-Prince steps in one numba kernel) or "auto" (compiled where it applies)."""
    T = scenario.spec.duration if duration is None else duration
    sim = Simulation(scenario)
    ig = scenario.spec.integration
    requested, engine = engine, choose_engine(sim, engine)
    compile_time = 0.0
    if engine == "compiled":
        from dgvf.core.kernel import CompiledStepper
        from dgvf.core.trace import Untraceable

        try:
            stepper = CompiledStepper(sim, h=min(1e-3, ig.max_step), h_max=ig.max_step)
            compile_time = stepper.compile_time
        except Untraceable as e:
            if requested == "compiled":
                raise EngineError(f"the compiled engine cannot run {scenario.name}: {e}") from None
            engine = "numpy"
    if engine == "numpy":
        stepper = make_stepper(sim.implicit, sim.transport, sim.rates, sim.solver, sim.error,
                               h=min(1e-3, ig.max_step), h_max=ig.max_step)
    N, n = scenario.count, scenario.n
    full = N <= 2000 if full_record is None else full_record
    dt_rec = 1.0 / ig.record_hz
    n_rec = math.floor(T / dt_rec + 1e-9)
    m = scenario.m
    times, paths, coords, speeds, positions, targets = [], [], [], [], [], []
    leader_errors, distances, coordinates = [], [], []

    observer = stepper if engine == "compiled" else sim

    def record(t, y):
        phi, ce, sp = observer.observe(t, y)
        times.append(t)
        if sim.leader is not None:
            leader_errors.append(sim.leader_error(t, y))
        if sim.motion is not None:
            distances.append(observer.target_distance(t, y))
        if full:
            paths.append(phi)
            coords.append(ce)
            speeds.append(sp)
            positions.append(np.stack(y[:n], axis=1).copy())
            coordinates.append(np.stack(np.broadcast_arrays(*y[n + 1:])).copy())
        else:
            paths.append(phi.max(keepdims=True))
            coords.append(ce.max(axis=1, keepdims=True) if ce.shape[1] else np.zeros((m, 1)))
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
    wall = time.perf_counter() - t0 + compile_time
    return SimResult(scenario, np.array(times), np.array(paths), np.array(coords), np.array(speeds),
                     np.array(positions) if full else None,
                     np.array(targets) if targets else None, stepper.steps, stepper.rejected, wall,
                     final_state=y,
                     leader_error=np.array(leader_errors) if leader_errors else None,
                     target_distance=np.array(distances) if distances else None,
                     coordinates=np.array(coordinates) if full else None,
                     engine=engine, compile_time=compile_time)
