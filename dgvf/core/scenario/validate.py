"""What a scenario must satisfy beyond its schema (dgvf.core.scenario.schema): names, the
interception, initial conditions, faults and their schedule, the event trigger, limits. Each check
raises a ScenarioError naming the file (``source``) and the key, before anything starts."""

from __future__ import annotations

from dgvf.core.expressions import FUNCTIONS
from dgvf.core.scenario import schema as sc
from dgvf.core.scenario.model import Scenario, ScenarioError, initial_state, merged_initial


def fail(source: str, key: str, message: str):
    raise ScenarioError(source, key, message)


def check_parameters(spec: sc.ScenarioSpec, source: str) -> None:
    for name in spec.parameters:
        if not name.isidentifier() or name in FUNCTIONS or name in ("s", "i", "k", "n", "N", "pi", "e", "E"):
            fail(source, f"parameters.{name}", "parameter names must be identifiers other than "
                 "function names, pi, e and the variables s, i, k, n, N")


def check_behaviours(spec: sc.ScenarioSpec, source: str) -> dict[str, int]:
    """Names of [[behaviours]] (k = 3, 4, ...) are unique; returns name -> index."""
    index = {}
    for bi, b in enumerate(spec.behaviours):
        if b.name in index:
            fail(source, f"behaviours[{bi}].name", f"duplicate behaviour name {b.name!r}")
        if b.name in ("interception", "orbit"):
            fail(source, f"behaviours[{bi}].name", f"{b.name!r} is the name of behaviour "
                 f"{1 if b.name == 'interception' else 2} ([interception], groups' orbit)")
        index[b.name] = bi
    return index


def check_interception(inter: sc.Interception, key: str, source: str) -> None:
    if (inter.curve is None) == (inter.target is None):
        fail(source, key, "give exactly one of `curve` (a path f(w1)) or `target` "
             "(follow the target's measured position)")


def check_initial(scenario: Scenario) -> None:
    spec, source, n = scenario.spec, scenario.source, scenario.n
    for g, gspec in zip(scenario.groups, spec.groups, strict=True):
        ini = merged_initial(spec, g.index)
        key = f"groups[{g.index}].initial" if gspec.initial else "initial"
        pos = ini.position
        if isinstance(pos, list):
            expected = g.count if (gspec.initial and gspec.initial.position is not None) else scenario.count
            if len(pos) != expected:
                fail(source, f"{key}.position", f"{len(pos)} positions for {expected} robots")
        vecs = pos.box if isinstance(pos, sc.Box) else (pos or [])
        for j, v in enumerate(vecs):
            if len(v) != n:
                fail(source, f"{key}.position[{j}]" if not isinstance(pos, sc.Box) else f"{key}.position.box",
                     f"{len(v)} coordinates in a {n}D scenario")
    for i in range(scenario.count):
        initial_state(scenario, i)


def _robot_ids(values, key: str, total: int, source: str) -> None:
    for r in values or []:
        if r >= total:
            fail(source, key, f"robot {r} does not exist (0..{total - 1})")


def _check_link(link, key: str, delayed: bool, source: str) -> None:
    """Loss given one way, and reordering only with a delay (as in netem)."""
    if link.loss is not None and link.loss_gemodel is not None:
        fail(source, key, "give `loss` or `loss_gemodel`, not both")
    if link.reorder is not None and link.reorder.percent > 0 and not delayed:
        fail(source, f"{key}.reorder", "reordering needs a delay (as in netem): set delay.time_ms")


def _delayed(link) -> bool:
    return link.delay is not None and link.delay.time_ms > 0


def check_faults(spec: sc.ScenarioSpec, source: str, total: int) -> None:
    f = spec.faults
    if f is None:
        return
    check_schedule(spec, source, total)
    for j, link in enumerate(f.links):
        _robot_ids(link.to, f"faults.links[{j}].to", total, source)
        _robot_ids(link.from_, f"faults.links[{j}].from", total, source)
    for j, link in enumerate([f, *f.links]):
        _check_link(link, "faults" if j == 0 else f"faults.links[{j - 1}]", _delayed(link) or _delayed(f), source)


def check_schedule(spec: sc.ScenarioSpec, source: str, total: int) -> None:
    for j, e in enumerate(spec.faults.schedule):
        key = f"faults.schedule[{j}]"
        if e.at >= spec.duration:
            fail(source, f"{key}.at", f"starts at {e.at:g} s, after the end of the run "
                 f"(duration = {spec.duration:g} s)")
        if isinstance(e, sc.PartitionFault):
            seen: set[int] = set()
            for g, group in enumerate(e.groups):
                _robot_ids(group, f"{key}.groups[{g}]", total, source)
                if seen & set(group):
                    fail(source, f"{key}.groups[{g}]", f"robots {sorted(seen & set(group))} are in "
                         "two groups; a robot is on one side of a partition")
                seen |= set(group)
        elif isinstance(e, sc.LinkWindow):
            _robot_ids(e.to, f"{key}.to", total, source)
            _robot_ids(e.from_, f"{key}.from", total, source)
            _check_link(e, key, _delayed(e), source)
        elif isinstance(e, sc.TargetBlackout):
            if spec.target is None:
                fail(source, key, "a target blackout needs a [target]")
        elif hasattr(e, "robots"):
            _robot_ids(e.robots, f"{key}.robots", total, source)


def check_network(spec: sc.ScenarioSpec, source: str) -> None:
    net = spec.network
    if net.trigger != "event":
        return  # the event keys are not used
    ev, T = net.event, 1.0 / net.rate_hz
    if ev.heartbeat < T - 1e-12:
        fail(source, "network.event.heartbeat", f"{ev.heartbeat:g} s is shorter than a tick "
                  f"(1 / rate_hz = {T:g} s): an agent cannot publish more often than it ticks")
    if net.neighbour_timeout <= ev.heartbeat:
        fail(source, "network.neighbour_timeout", f"{net.neighbour_timeout:g} s is not longer than "
                  f"network.event.heartbeat = {ev.heartbeat:g} s: with trigger = event a quiet "
                  "neighbour speaks only every heartbeat, so it would leave the consensus sum "
                  "between heartbeats")


def check_limits(spec: sc.ScenarioSpec, source: str) -> None:
    lim, n = spec.limits, spec.dimension
    for name in ("w_deviation", "w_rate"):
        v = getattr(lim, name)
        m = 2 + len(spec.behaviours)
        if isinstance(v, list) and len(v) != m:
            fail(source, f"limits.{name}", f"give one value or one per virtual coordinate ({m}), not {len(v)}")
    if lim.workspace is not None:
        lo, hi = lim.workspace
        if len(lo) != n or len(hi) != n:
            fail(source, "limits.workspace", f"give two corners of {n} coordinates")
        if any(a >= b for a, b in zip(lo, hi, strict=True)):
            fail(source, "limits.workspace", "each lower corner coordinate must be below the upper one")


#: m, half the width of a ground robot's wheel (plant/models/ground.xml)
WHEEL_HALF_WIDTH = 0.004


def check_plant(spec: sc.ScenarioSpec, source: str) -> None:
    """A physics plant has a robot model for each kind of robot it is asked to move."""
    plant = spec.plant
    if plant.engine != "mujoco":
        return
    if plant.kind != "external":
        fail(source, "plant.engine", "a physics plant moves the robots of an external plant: "
             'set plant.kind = "external"')
    wanted = {"unicycle": 2, "single_integrator": 3}   # ground robots, quadrotors
    for key, robot in [("robot", spec.robot), *((f"groups[{j}].robot", g.robot) for j, g in enumerate(spec.groups))]:
        if robot is not None and wanted[robot.model] != spec.dimension:
            fail(source, "plant.engine", f"{key}.model = {robot.model!r} in {spec.dimension}D has no physics "
                 "model: mujoco has ground robots for 2D unicycles and quadrotors for 3D single integrators")
    rate, g, q = plant.physics_rate_hz, plant.ground, plant.quadrotor
    loops = [("ground.controller_rate_hz", g.controller_rate_hz)] if spec.dimension == 2 else \
        [("quadrotor.attitude_rate_hz", q.attitude_rate_hz), ("quadrotor.velocity_rate_hz", q.velocity_rate_hz)]
    for key, value in loops:
        if value > rate + 1e-9:
            fail(source, f"plant.{key}", f"{value:g} Hz is above plant.physics_rate_hz = {rate:g} Hz: "
                 "an onboard loop runs at most once a physics step")
    if spec.dimension == 3 and q.velocity_rate_hz > q.attitude_rate_hz + 1e-9:
        fail(source, "plant.quadrotor.velocity_rate_hz", f"{q.velocity_rate_hz:g} Hz is above "
             f"plant.quadrotor.attitude_rate_hz = {q.attitude_rate_hz:g} Hz: the velocity loop sets the attitude's")
    if spec.dimension == 2 and g.wheel_track / 2 + WHEEL_HALF_WIDTH > g.radius:
        fail(source, "plant.ground.wheel_track", f"wheels {g.wheel_track:g} m apart stick out of a body of radius "
             f"{g.radius:g} m, and only the body collides with other robots")
