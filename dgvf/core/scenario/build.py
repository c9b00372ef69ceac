"""Load a scenario file, validate it completely, and resolve it into the objects a run needs.

Every error is a ScenarioError naming the file and the key path (``groups[1].orbit.r``), raised
before anything starts. Built-in scenarios are addressed by name (``paper-enclosing``).
"""

from __future__ import annotations

import itertools
import math
import random
import re
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import msgspec

from dgvf.core import curves as cv
from dgvf.core import graph as gr
from dgvf.core.expressions import FUNCTIONS, Expression1D, ExpressionError, evaluate
from dgvf.core.models import Dynamics, SingleIntegrator, Unicycle
from dgvf.core.scenario import schema as sc
from dgvf.core.shapes import glyph_points, text_points


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file and the key at fault."""

    def __init__(self, source: str, key: str, message: str):
        self.source, self.key, self.message = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


# The built-ins are files of the package (setuptools installs them with it); a plain path, not
# importlib.resources, which would cost every robot process half a megabyte of modules.
BUILTIN_DIR = Path(__file__).resolve().parent.parent / "scenarios"


def builtin_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def load(path_or_name: str | Path, overrides: list[str] = ()) -> Scenario:
    """Read, validate and resolve a scenario file, or a built-in scenario by name.

    ``overrides`` are ``key.path=value`` strings applied before validation, the value in TOML
    syntax (a bare word is a string): ``robot.heading_law=proportional``, ``groups[0].k=2``.
    """
    path = Path(path_or_name)
    if path.is_file():
        source, text, base = str(path), _read(path), path.resolve().parent
    elif str(path_or_name) in builtin_names():
        res = BUILTIN_DIR / f"{path_or_name}.toml"
        source, text, base = f"{path_or_name} (built-in)", res.read_text(), BUILTIN_DIR
    else:
        raise ScenarioError(str(path_or_name), "",
                            f"no such file and no built-in scenario of that name; built-ins: "
                            f"{', '.join(builtin_names())}")
    return parse(text, source, base, overrides)


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(str(path), "", f"cannot read: {e}") from None


def _apply_override(raw: dict, item: str, source: str) -> None:
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(source, item, "an override is key.path=value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word
    parts = []
    for chunk in key.split("."):
        m = re.fullmatch(r"([A-Za-z0-9_]+)((?:\[\d+\])*)", chunk)
        if not m:
            raise ScenarioError(source, key, f"cannot parse the key part {chunk!r}")
        parts.append(m.group(1))
        parts.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    node = raw
    for here, nxt in itertools.pairwise(parts):
        try:
            if isinstance(here, int):
                node = node[here]
            else:
                node = node.setdefault(here, [] if isinstance(nxt, int) else {})
        except (IndexError, TypeError, AttributeError):
            raise ScenarioError(source, key, f"no such key or index: {here!r}") from None
    try:
        node[parts[-1]] = value
    except (IndexError, TypeError):
        raise ScenarioError(source, key, f"no such key or index: {parts[-1]!r}") from None


_TAG_CHOICES = {"orbit": sc.CURVE_TYPES, "curve": sc.CURVE_TYPES, "graph": sc.GRAPH_TYPES,
                "motion": sc.MOTION_TYPES}


def parse(text: str, source: str = "<string>", base_dir: Path | None = None,
          overrides: list[str] = ()) -> Scenario:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(source, "", f"not valid TOML: {e}") from None
    for item in overrides:
        _apply_override(raw, item, source)
    _check_finite(raw, source)
    try:
        spec = msgspec.convert(raw, sc.ScenarioSpec)
    except msgspec.ValidationError as e:
        raise _explain(source, str(e)) from None
    return Scenario.build(spec, source, base_dir)


def _check_finite(node, source: str, key: str = "") -> None:
    """TOML has nan and inf; no key of a scenario means anything by them (omit a limit instead)."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ScenarioError(source, key or "(top level)", f"must be a finite number, not {node}")
    if isinstance(node, dict):
        for k, v in node.items():
            _check_finite(v, source, f"{key}.{k}" if key else str(k))
    elif isinstance(node, list):
        for j, v in enumerate(node):
            _check_finite(v, source, f"{key}[{j}]")


def _choices_at(key: str) -> tuple[str, ...] | None:
    """The allowed values of the Literal field at a key path of the schema, if it is one."""
    info = msgspec.inspect.type_info(sc.ScenarioSpec)
    for part in re.sub(r"\[\d+\]", "", key).split("."):
        while isinstance(info, msgspec.inspect.UnionType | msgspec.inspect.ListType):
            info = next((t for t in info.types if isinstance(t, msgspec.inspect.StructType)), None) \
                if isinstance(info, msgspec.inspect.UnionType) else info.item_type
        if not isinstance(info, msgspec.inspect.StructType):
            return None
        info = next((f.type for f in info.fields if f.encode_name == part), None)
    while isinstance(info, msgspec.inspect.UnionType):  # an optional Literal
        info = next((t for t in info.types if isinstance(t, msgspec.inspect.LiteralType)), None)
    return tuple(map(str, info.values)) if isinstance(info, msgspec.inspect.LiteralType) else None


def _explain(source: str, msg: str) -> ScenarioError:
    """Turn msgspec's 'Expected ... - at `$.groups[0].orbit`' into file, key and message."""
    m = re.match(r"(.*) - at `\$\.?(.*)`$", msg)
    text, key = (m.group(1), m.group(2)) if m else (msg, "")
    parent = re.sub(r"\[\d+\]", "", key.rsplit(".", 1)[0]) if "." in key else ""
    if key.endswith(".type") or key == "type":
        owner = parent.rsplit(".", 1)[-1] if parent else ""
        choices = _TAG_CHOICES.get(owner) or _TAG_CHOICES.get("curve")
        if text.startswith("Invalid value"):
            text += f"; expected one of: {', '.join(choices)}"
    elif key.endswith(".kind") and parent.endswith("schedule") and text.startswith("Invalid value"):
        text += f"; expected one of: {', '.join(sc.SCHEDULE_KINDS)}"
    elif text.startswith("Invalid enum value") and (choices := _choices_at(key)):
        text += f"; expected one of: {', '.join(choices)}"
    if text.startswith("Object contains unknown field"):
        text += " (keys are documented in docs/scenarios.md)"
    return ScenarioError(source, key or "(top level)", text)


# --- resolved scenario ---------------------------------------------------------------------------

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
    _initial: list = field(default_factory=list, repr=False)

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
        return _initial_state(self, i)

    @cached_property
    def target_motion(self):
        if self.spec.target is None:
            return None
        from dgvf.core.motion import make_motion

        return make_motion(self.spec.target.motion, self, "target.motion")

    @classmethod
    def build(cls, spec: sc.ScenarioSpec, source: str, base_dir: Path | None) -> Scenario:
        return _Builder(spec, source, base_dir).build()


class _Builder:
    def __init__(self, spec: sc.ScenarioSpec, source: str, base_dir: Path | None):
        self.spec, self.source, self.base_dir = spec, source, base_dir
        self.n = spec.dimension
        self.params = dict(spec.parameters)

    def fail(self, key: str, message: str):
        raise ScenarioError(self.source, key, message)

    def build(self) -> Scenario:
        spec = self.spec
        for name in self.params:
            if not name.isidentifier() or name in FUNCTIONS or name in ("s", "i", "k", "n", "N",
                                                                         "pi", "e", "E"):
                self.fail(f"parameters.{name}", "parameter names must be identifiers other than "
                          "function names, pi, e and the variables s, i, k, n, N")
        self._check_interception(spec.interception, "interception", required=True)
        behaviour_index = self._check_behaviours()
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
                self._check_interception(g.interception, ikey, required=True)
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
            model = self.model(robot, f"{key}.robot" if g.robot else "robot")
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
        scenario = Scenario(spec, self.source, self.base_dir, self.n, groups, graph, w_ref)
        self._check_initial(scenario)
        self._check_faults(total)
        self._check_limits()
        self._check_network()
        if spec.target is not None:
            _ = scenario.target_motion  # builds and checks the motion (and reads a replay file)
            scenario.leader = self._leader(scenario)
        return scenario

    def _check_behaviours(self) -> dict[str, int]:
        """Names of [[behaviours]] (k = 3, 4, ...) are unique; returns name -> index."""
        index = {}
        for bi, b in enumerate(self.spec.behaviours):
            if b.name in index:
                self.fail(f"behaviours[{bi}].name", f"duplicate behaviour name {b.name!r}")
            if b.name in ("interception", "orbit"):
                self.fail(f"behaviours[{bi}].name", f"{b.name!r} is the name of behaviour "
                          f"{1 if b.name == 'interception' else 2} ([interception], groups' orbit)")
            index[b.name] = bi
        return index

    def _leader(self, scenario: Scenario) -> Leader | None:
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

    def _check_interception(self, inter: sc.Interception, key: str, required: bool):
        if (inter.curve is None) == (inter.target is None):
            self.fail(key, "give exactly one of `curve` (a path f(w1)) or `target` "
                      "(follow the target's measured position)")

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

    def model(self, robot: sc.Robot, key: str):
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

    def _check_initial(self, scenario: Scenario):
        for g, gspec in zip(scenario.groups, self.spec.groups, strict=True):
            ini = _merged_initial(self.spec, g.index)
            key = f"groups[{g.index}].initial" if gspec.initial else "initial"
            pos = ini.position
            if isinstance(pos, list):
                expected = g.count if (gspec.initial and gspec.initial.position is not None) \
                    else scenario.count
                if len(pos) != expected:
                    self.fail(f"{key}.position", f"{len(pos)} positions for {expected} robots")
            vecs = pos.box if isinstance(pos, sc.Box) else (pos or [])
            for j, v in enumerate(vecs):
                if len(v) != self.n:
                    self.fail(f"{key}.position[{j}]" if not isinstance(pos, sc.Box)
                              else f"{key}.position.box",
                              f"{len(v)} coordinates in a {self.n}D scenario")
        for i in range(scenario.count):
            _initial_state(scenario, i)

    def _check_faults(self, total: int):
        f = self.spec.faults
        if f is None:
            return
        self._check_schedule(f, total)
        for j, link in enumerate(f.links):
            for side in ("to", "from_"):
                ids = getattr(link, side) or []
                for r in ids:
                    if r >= total:
                        self.fail(f"faults.links[{j}].{side.rstrip('_')}",
                                  f"robot {r} does not exist (0..{total - 1})")
        for j, link in enumerate([f, *f.links]):
            key = "faults" if j == 0 else f"faults.links[{j - 1}]"
            if link.loss is not None and link.loss_gemodel is not None:
                self.fail(key, "give `loss` or `loss_gemodel`, not both")
            no_delay = (link.delay is None or link.delay.time_ms == 0) and (
                f.delay is None or f.delay.time_ms == 0)
            if link.reorder is not None and link.reorder.percent > 0 and no_delay:
                self.fail(f"{key}.reorder",
                          "reordering needs a delay (as in netem): set delay.time_ms")


    def _check_schedule(self, f: sc.Faults, total: int):
        def ids(values, key):
            for r in values or []:
                if r >= total:
                    self.fail(key, f"robot {r} does not exist (0..{total - 1})")

        for j, e in enumerate(f.schedule):
            key = f"faults.schedule[{j}]"
            if e.at >= self.spec.duration:
                self.fail(f"{key}.at", f"starts at {e.at:g} s, after the end of the run "
                          f"(duration = {self.spec.duration:g} s)")
            if isinstance(e, sc.PartitionFault):
                seen: set[int] = set()
                for g, group in enumerate(e.groups):
                    ids(group, f"{key}.groups[{g}]")
                    if seen & set(group):
                        self.fail(f"{key}.groups[{g}]", f"robots {sorted(seen & set(group))} are in "
                                  "two groups; a robot is on one side of a partition")
                    seen |= set(group)
            elif isinstance(e, sc.LinkWindow):
                ids(e.to, f"{key}.to")
                ids(e.from_, f"{key}.from")
                if e.loss is not None and e.loss_gemodel is not None:
                    self.fail(key, "give `loss` or `loss_gemodel`, not both")
                if e.reorder is not None and e.reorder.percent > 0 and (e.delay is None or e.delay.time_ms == 0):
                    self.fail(f"{key}.reorder", "reordering needs a delay (as in netem): set delay.time_ms")
            elif isinstance(e, sc.TargetBlackout):
                if self.spec.target is None:
                    self.fail(key, "a target blackout needs a [target]")
            elif hasattr(e, "robots"):
                ids(e.robots, f"{key}.robots")

    def _check_network(self):
        net = self.spec.network
        if net.trigger != "event":
            return  # the event keys are not used
        ev, T = net.event, 1.0 / net.rate_hz
        if ev.heartbeat < T - 1e-12:
            self.fail("network.event.heartbeat", f"{ev.heartbeat:g} s is shorter than a tick "
                      f"(1 / rate_hz = {T:g} s): an agent cannot publish more often than it ticks")
        if net.neighbour_timeout <= ev.heartbeat:
            self.fail("network.neighbour_timeout", f"{net.neighbour_timeout:g} s is not longer than "
                      f"network.event.heartbeat = {ev.heartbeat:g} s: with trigger = event a quiet "
                      "neighbour speaks only every heartbeat, so it would leave the consensus sum "
                      "between heartbeats")

    def _check_limits(self):
        lim = self.spec.limits
        for name in ("w_deviation", "w_rate"):
            v = getattr(lim, name)
            m = 2 + len(self.spec.behaviours)
            if isinstance(v, list) and len(v) != m:
                self.fail(f"limits.{name}", f"give one value or one per virtual coordinate ({m}), not {len(v)}")
        if lim.workspace is not None:
            lo, hi = lim.workspace
            if len(lo) != self.n or len(hi) != self.n:
                self.fail("limits.workspace", f"give two corners of {self.n} coordinates")
            if any(a >= b for a, b in zip(lo, hi, strict=True)):
                self.fail("limits.workspace", "each lower corner coordinate must be below the upper one")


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


def _merged_initial(spec: sc.ScenarioSpec, gi: int) -> sc.Initial:
    base, over = spec.initial, spec.groups[gi].initial
    if over is None:
        return base
    return sc.Initial(**{k: getattr(over, k) if getattr(over, k) is not None else getattr(base, k)
                         for k in ("position", "heading", "w1", "w2")})


def _initial_state(s: Scenario, i: int) -> tuple:
    g = s.group_of(i)
    gspec = s.spec.groups[g.index]
    ini = _merged_initial(s.spec, g.index)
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
