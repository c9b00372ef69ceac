"""Resolving a validated spec into a Scenario: each group's curves (with their derivatives), model,
gains and references, the graph, the pinned target's leader, the target's motion.

``resolve(spec, source, base_dir)`` is what dgvf.core.scenario.load ends with; every failure is a
ScenarioError naming the key. The checks that are not about building something are in
dgvf.core.scenario.validate.
"""

from __future__ import annotations

import math
from pathlib import Path

from dgvf.core import curves as cv
from dgvf.core import graph as gr
from dgvf.core import motion as mo
from dgvf.core.expressions import Expression1D, ExpressionError
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle
from dgvf.core.scenario import schema as sc
from dgvf.core.scenario.model import (
    GroupPlan,
    Leader,
    Scenario,
    ScenarioError,
    behaviour_gains,
    behaviour_speeds,
    fleet_value,
    per_robot_value,
)
from dgvf.core.scenario.validate import (
    check_behaviours,
    check_faults,
    check_initial,
    check_interception,
    check_limits,
    check_network,
    check_parameters,
    check_plant,
)
from dgvf.core.shapes import glyph_points, text_points


def resolve(spec: sc.ScenarioSpec, source: str, base_dir: Path | None) -> Scenario:
    return Resolver(spec, source, base_dir).scenario()


class Resolver:
    def __init__(self, spec: sc.ScenarioSpec, source: str, base_dir: Path | None):
        self.spec, self.source, self.base_dir = spec, source, base_dir
        self.n = spec.dimension
        self.params = dict(spec.parameters)

    def fail(self, key: str, message: str):
        raise ScenarioError(self.source, key, message)

    def scenario(self) -> Scenario:
        spec, source = self.spec, self.source
        check_parameters(spec, source)
        check_interception(spec.interception, "interception", source)
        behaviour_index = check_behaviours(spec, source)
        kc, speeds = behaviour_gains(spec), behaviour_speeds(spec)
        m = len(kc)
        groups, w_ref = [], tuple([] for _ in range(m))
        start = 0
        names = set()
        total = sum(g.count for g in spec.groups)
        for gi, g in enumerate(spec.groups):
            key = f"groups[{gi}]"
            if g.name in names:
                self.fail(f"{key}.name", f"duplicate group name {g.name!r}")
            names.add(g.name)
            for bname in g.behaviours:
                if bname not in behaviour_index:
                    known = ", ".join(behaviour_index) or "none"
                    self.fail(f"{key}.behaviours.{bname}",
                              f"no behaviour named {bname!r} in [[behaviours]] (defined: {known})")
            stop = start + g.count
            inter = g.interception or spec.interception
            ikey = f"{key}.interception" if g.interception else "interception"
            if g.interception:
                check_interception(g.interception, ikey, source)
            f = self.curve(inter.curve, f"{ikey}.curve", g.count) if inter.curve else None
            curves = [f, self.curve(g.orbit, f"{key}.orbit", g.count)]
            for bi, b in enumerate(spec.behaviours):
                own = g.behaviours.get(b.name)
                if own is not None and own.curve is not None:
                    curves.append(self.curve(own.curve, f"{key}.behaviours.{b.name}.curve",
                                             g.count))
                elif b.curve is not None:
                    curves.append(self.curve(b.curve, f"behaviours[{bi}].curve", g.count))
                else:
                    self.fail(f"{key}.behaviours.{b.name}.curve",
                              f"behaviour {b.name!r} has no curve for group {g.name!r}: give "
                              f"behaviours[{bi}].curve (every group) or this key")
            robot = g.robot or spec.robot
            model = self.model(robot)
            kk = self.gains_k(g.k if g.k is not None else spec.gains.k,
                              f"{key}.k" if g.k is not None else "gains.k")
            tracking = inter.target
            if tracking is not None and spec.target is None:
                self.fail(f"{ikey}.target", "the interception follows the target, but the scenario "
                          "has no [target] section")
            dyn = Dynamics(self.n, model, tuple(curves), kk, kc, speeds,
                           target_feed_forward=bool(tracking and tracking.feed_forward))
            groups.append(GroupPlan(g.name, gi, start, stop, dyn, tracking))
            for k in range(g.count):
                i = start + k
                for q, offset in ((0, g.w1_offset), (1, g.w2_offset)):
                    w_ref[q].append(self.per_robot(offset, f"{key}.w{q + 1}_offset", i, k, g.count,
                                                   total))
                for bi, b in enumerate(spec.behaviours):
                    own = g.behaviours.get(b.name)
                    if own is not None and own.offset is not None:
                        value = self.per_robot(own.offset, f"{key}.behaviours.{b.name}.offset",
                                               i, k, g.count, total)
                    else:
                        value = self.fleet_value(b.offset, f"behaviours[{bi}].offset",
                                                 i, k, g.count, total)
                    w_ref[2 + bi].append(value)
            start = stop
        graph = self.graph(spec.graph, total)
        scenario = Scenario(spec, source, self.base_dir, self.n, groups, graph, w_ref)
        check_initial(scenario)
        check_faults(spec, source, total)
        check_limits(spec, source)
        check_network(spec, source)
        check_plant(spec, source)
        if spec.target is not None:
            scenario.target_motion = self.motion(spec.target.motion, "target.motion")  # reads a replay file
            scenario.leader = self.leader(scenario)
        return scenario

    def leader(self, scenario: Scenario) -> Leader | None:
        """Validate target.leader: a known path that is f itself, advancing at w1*', heard by
        robots from which every robot can be reached (a directed spanning tree rooted at it)."""
        spec = self.spec
        lead = spec.target.leader
        if lead is False:
            return None
        lead = sc.Leader() if lead is True else lead
        motion = spec.target.motion
        if not isinstance(motion, sc.PathMotion):
            self.fail("target.motion", "a pinned target (target.leader) needs its path known: "
                      "motion = { type = \"path\", curve, rate, start }, with curve = "
                      "interception.curve and rate = speeds.w1")
        for gi, g in enumerate(spec.groups):
            inter = g.interception or spec.interception
            key = f"groups[{gi}].interception" if g.interception else "interception"
            if inter.curve is None:
                self.fail(f"{key}.target", "a pinned target (target.leader) is followed through "
                          "its parameter w1_L, so f must be its path (interception.curve), not "
                          "its measured position; or set target.leader = false")
            if inter.curve != motion.curve:
                self.fail("target.motion.curve", f"differs from {key}.curve: a pinned target moves "
                          "on f itself (the leader's parameter w1_L is a point of f)")
        if motion.rate != spec.speeds.w1:
            self.fail("target.motion.rate", f"{motion.rate:g} differs from speeds.w1 = "
                      f"{spec.speeds.w1:g}: a pinned target's parameter must advance at w1*'")
        total = scenario.count
        robots = tuple(range(total)) if lead.robots is None else tuple(lead.robots)
        if not robots:
            self.fail("target.leader.robots", "give at least one robot that hears the target")
        for r in robots:
            if r >= total:
                self.fail("target.leader.robots", f"robot {r} does not exist (0..{total - 1})")
        if len(set(robots)) != len(robots):
            self.fail("target.leader.robots", "a robot is listed twice")
        missing = sorted(set(range(total)) - scenario.graph.reached_from(robots))
        if missing:
            self.fail("target.leader.robots",
                      f"robots {gr.format_ids(missing)} cannot be reached from the leader (the "
                      f"pinned target) through the robots that hear it: consensus on w1 needs a "
                      f"directed spanning tree rooted at the leader; add them here or add graph "
                      f"edges")
        kc = spec.gains.kc1 if lead.kc is None else lead.kc
        return Leader(tuple(sorted(robots)), float(kc), float(motion.start), float(motion.rate))

    # --- curves -----------------------------------------------------------------------------------

    def vec3(self, v, key: str) -> tuple[float, float, float]:
        if len(v) == 2:
            return (float(v[0]), float(v[1]), 0.0)
        if self.n == 2 and v[2] != 0.0:
            self.fail(key, "this 2D scenario cannot use a non-zero z component")
        return (float(v[0]), float(v[1]), float(v[2]))

    def expr(self, text, key: str) -> Expression1D:
        try:
            return Expression1D(str(text), "s", tuple(sorted(self.params.items())))
        except ExpressionError as e:
            self.fail(key, str(e))

    def curve(self, spec, key: str, count: int) -> cv.Curve:
        base = self._family(spec, key, count)
        if spec.offset is not None or spec.scale != 1.0 or spec.yaw or spec.pitch or spec.roll:
            offset = (self.vec3(spec.offset, f"{key}.offset") if spec.offset is not None
                      else (0.0,) * 3)
            base = cv.Transformed(base, cv.rotation_matrix(spec.yaw, spec.pitch, spec.roll),
                                  spec.scale, offset)
        if self.n == 2 and not base.planar:
            self.fail(key, "the curve leaves the plane, but the scenario has dimension = 2")
        self._probe(base, key, count)
        return base

    def _probe(self, curve: cv.Curve, key: str, count: int):
        """Evaluate at a few points so a curve that cannot be evaluated fails now, not mid-run."""
        from dgvf.core.backend import SCALAR

        probe = curve.select(0) if isinstance(curve, cv.Points | cv.Transformed) else curve
        for s in (0.0, 0.37, 1.0, 2.5, -1.3):
            try:
                jet = probe.jet(s, SCALAR)
            except (ValueError, ZeroDivisionError, OverflowError) as e:
                self.fail(key, f"cannot be evaluated at s = {s}: {e}")
            if not all(math.isfinite(c) for part in jet for c in part):
                self.fail(key, f"is not finite at s = {s}")

    def _family(self, spec, key: str, count: int) -> cv.Curve:
        if isinstance(spec, sc.ConstantCurve):
            return cv.Constant(self.vec3(spec.point, f"{key}.point"))
        if isinstance(spec, sc.PointsCurve):
            if len(spec.points) != count:
                self.fail(f"{key}.points",
                          f"{len(spec.points)} points for a group of {count} robots")
            return cv.Points(tuple(self.vec3(p, f"{key}.points[{j}]")
                                   for j, p in enumerate(spec.points)))
        if isinstance(spec, sc.TextCurve):
            chars = [c for c in spec.text if c != " "]
            counts = spec.counts
            if counts is None:
                if len(chars) != 1:
                    self.fail(f"{key}.counts", "give `counts` (robots per character) for a text "
                              "of more than one character")
                counts = [count]
            if sum(counts) != count:
                self.fail(f"{key}.counts",
                          f"counts add up to {sum(counts)}, the group has {count} robots")
            try:
                pts = (text_points(spec.text, counts, spec.height, spec.spacing) if len(chars) > 1
                       else glyph_points(chars[0], count, spec.height))
            except ValueError as e:
                self.fail(f"{key}.text", str(e))
            return cv.Points(tuple(pts))
        if isinstance(spec, sc.LineCurve):
            origin = self.vec3(spec.origin, f"{key}.origin") if spec.origin else (0.0, 0.0, 0.0)
            return cv.Line(self.vec3(spec.direction, f"{key}.direction"), origin)
        if isinstance(spec, sc.SineCurve):
            return cv.Sine(spec.amplitude, spec.wavelength, spec.phase)
        if isinstance(spec, sc.PolynomialCurve):
            for axis in ("x", "y", "z"):
                if not getattr(spec, axis):
                    self.fail(f"{key}.{axis}", "give at least one coefficient")
            return cv.Polynomial(tuple(spec.x), tuple(spec.y), tuple(spec.z))
        if isinstance(spec, sc.CircleCurve):
            return cv.Circle(spec.radius)
        if isinstance(spec, sc.EllipseCurve):
            return cv.Ellipse(spec.a, spec.b)
        if isinstance(spec, sc.StarCurve):
            return cv.Star(spec.radius, spec.ratio, spec.k)
        if isinstance(spec, sc.PolarCurve):
            r = spec.r
            radius = cv.RadiusExpression(self.expr(r, f"{key}.r"))
            return cv.Polar(radius)
        if isinstance(spec, sc.RoseCurve):
            return cv.Polar(cv.RoseRadius(spec.a, spec.k))
        if isinstance(spec, sc.LimaconCurve):
            return cv.Polar(cv.LimaconRadius(spec.a, spec.b))
        if isinstance(spec, sc.LissajousCurve):
            phase = spec.phase or [0.0, 0.0, 0.0]
            return cv.Lissajous(self.vec3(spec.amplitude, f"{key}.amplitude"),
                                self.vec3(spec.frequency, f"{key}.frequency"),
                                self.vec3(phase, f"{key}.phase"))
        if isinstance(spec, sc.ExpressionCurve):
            xyz = [self.expr(getattr(spec, a), f"{key}.{a}") for a in ("x", "y", "z")]
            return cv.ExpressionCurve(*xyz, period=spec.period)
        raise AssertionError(spec)  # unreachable: msgspec decoded a known tag

    # --- robots -----------------------------------------------------------------------------------

    def model(self, robot: sc.Robot):
        inf = math.inf
        if robot.model == "single_integrator":
            return SingleIntegrator(v_max=robot.v_max or inf)
        return Unicycle(k_theta=robot.k_theta, heading_law=robot.heading_law,
                        v_max=robot.v_max or inf, omega_max=robot.omega_max or inf,
                        climb_max=robot.climb_max or inf)

    def gains_k(self, k, key: str) -> tuple[float, ...]:
        if isinstance(k, list):
            if len(k) != self.n:
                self.fail(key, f"give one path gain or {self.n} (one per axis), not {len(k)}")
            return tuple(float(v) for v in k)
        return (float(k),) * self.n

    def per_robot(self, value, key: str, i: int, k: int, n: int, total: int) -> float:
        return per_robot_value(value, key, i, k, n, total, self.spec.seed, self.params, self.source)

    def fleet_value(self, value, key: str, i: int, k: int, n: int, total: int) -> float:
        """A per-robot value given for the whole fleet: a list holds one value per robot."""
        return fleet_value(value, key, i, k, n, total, self.spec.seed, self.params, self.source)

    def graph(self, spec, total: int) -> gr.Graph:
        directed = spec.directed
        try:
            if isinstance(spec, sc.RingGraph):
                return gr.ring(total, directed)
            if isinstance(spec, sc.PathGraph):
                return gr.path(total, directed)
            if isinstance(spec, sc.CompleteGraph):
                return gr.complete(total, directed)
            if isinstance(spec, sc.StarGraph):
                if spec.center >= total:
                    self.fail("graph.center",
                              f"robot {spec.center} does not exist (0..{total - 1})")
                return gr.star(total, spec.center, directed)
            if isinstance(spec, sc.CirculantGraph):
                return gr.circulant(total, spec.offsets, directed)
            if isinstance(spec, sc.EdgesGraph):
                return gr.Graph(total, tuple((e[0], e[1]) for e in spec.edges), directed)
            if isinstance(spec, sc.RandomGraph):
                seed = spec.seed if spec.seed is not None else self.spec.seed
                return gr.random_connected(total, spec.probability, seed, directed)
        except gr.GraphError as e:
            self.fail("graph", str(e))
        raise AssertionError(spec)

    def motion(self, spec, key: str) -> mo.Motion:
        """The target's motion (dgvf.core.motion) from the [target] section."""
        n = self.n

        def vec(v, k):  # a 2-vector in 3D lies at z = 0
            return self.vec3(v, k)[:n]

        if isinstance(spec, sc.FixedMotion):
            return mo.FixedMotion(n, vec(spec.point, f"{key}.point"))
        if isinstance(spec, sc.PathMotion):
            return mo.PathMotion(n, self.curve(spec.curve, f"{key}.curve", 1), spec.rate, spec.start)
        if isinstance(spec, sc.WaypointsMotion):
            pts = tuple(vec(p, f"{key}.points[{j}]") for j, p in enumerate(spec.points))
            return mo.WaypointsMotion(n, pts, spec.speed, spec.loop)
        if isinstance(spec, sc.RandomWalkMotion):
            start = vec(spec.start, f"{key}.start") if spec.start else (0.0,) * n
            bounds = None
            if spec.bounds is not None:
                bounds = (vec(spec.bounds[0], f"{key}.bounds[0]"), vec(spec.bounds[1], f"{key}.bounds[1]"))
                if any(lo >= hi for lo, hi in zip(*bounds, strict=True)):
                    self.fail(f"{key}.bounds", "each lower bound must be below its upper bound")
                if any(not lo <= p <= hi for p, lo, hi in zip(start, *bounds, strict=True)):
                    self.fail(f"{key}.start", "the start lies outside the bounds")
            seed = spec.seed if spec.seed is not None else self.spec.seed
            return mo.RandomWalkMotion(n, spec.speed, spec.turn_time, start, bounds, seed)
        if isinstance(spec, sc.ReplayMotion):
            path = Path(spec.file)
            if not path.is_absolute() and self.base_dir is not None:
                path = self.base_dir / path
            try:
                times, pts = mo.read_trajectory(path, n)
            except (OSError, ValueError) as e:
                self.fail(f"{key}.file", str(e))
            return mo.ReplayMotion(n, times, pts, spec.loop)
        raise AssertionError(spec)
