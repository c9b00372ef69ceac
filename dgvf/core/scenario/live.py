"""What a running fleet can change: the formation, not the fleet.

A live reconfiguration (`dgvf command`) is a list of overrides in the `--set` syntax, applied by
every process to the scenario it runs. Only the formation may change: offsets, orbits and other
behaviour curves, speeds, gains, the robots' model parameters (not the model), parameters used by
expressions, and which group each robot is in. What was fixed when the processes started cannot
change: the number of robots or behaviours, the dimension, a robot's model or interception, the
graph (subscriptions and the access control follow it), the target, the network, faults, limits,
the plant, the tolerances, the duration and the initial conditions.

Each command carries every live override since the start (``merge``), so the latest command alone
says what the fleet runs: a process that starts late needs that one only.
"""

from __future__ import annotations

import math

import msgspec

from dgvf.core.scenario import Scenario, ScenarioError

# Top-level keys whose change a running fleet can apply; everything else must stay as it started.
LIVE_KEYS = ("description", "parameters", "robot", "gains", "speeds", "behaviours", "groups")


def override_key(item: str) -> str:
    return item.partition("=")[0].strip()


def merge(previous: list[str], new: list[str]) -> list[str]:
    """previous + new without earlier assignments to a key assigned again (they can no longer
    matter: the last write to a key, or to a key above it, decides its value)."""
    out = list(previous) + list(new)
    last = {override_key(o): j for j, o in enumerate(out)}
    return [o for j, o in enumerate(out) if last[override_key(o)] == j]


def _first_difference(a, b, key: str) -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            d = _first_difference(a.get(k), b.get(k), f"{key}.{k}" if key else str(k))
            if d is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_difference(x, y, f"{key}[{j}]")
            if d is not None:
                return d
        return None
    return None if a == b else key


def check_live(old: Scenario, new: Scenario) -> None:
    """Raise ScenarioError, naming the key, if ``new`` is not a formation change of ``old``."""
    src = new.source

    def refuse(key: str, why: str):
        raise ScenarioError(src, key, f"cannot change in a running fleet: {why}")

    a, b = msgspec.to_builtins(old.spec), msgspec.to_builtins(new.spec)
    for top in sorted(set(a) | set(b)):
        if top in LIVE_KEYS:
            continue
        d = _first_difference(a.get(top), b.get(top), top)
        if d is not None:
            refuse(d, "only the formation changes live (offsets, orbits, speeds, gains, groups); "
                      "the rest was fixed when the processes started")
    # the initial conditions inside the live sections (a group's `initial`, a behaviour's w_k at
    # t = 0) were used once, at the start. Matched by name; a group whose membership changes
    # may rewrite its per-robot lists, which no longer matter.
    for section in ("groups", "behaviours"):
        before = {x["name"]: x for x in a.get(section) or []}
        for j, y in enumerate(b.get(section) or []):
            x = before.get(y["name"])
            if x is None or x.get("count") != y.get("count"):
                continue
            d = _first_difference(x.get("initial"), y.get("initial"), f"{section}[{j}].initial")
            if d is not None:
                refuse(d, "initial conditions were used at the start")
    if new.count != old.count:
        refuse("groups", f"{new.count} robots instead of {old.count}: the fleet's processes are started "
                         "by `dgvf run`; change the membership of groups, not their total")
    if new.m != old.m or new.behaviour_names != old.behaviour_names:
        refuse("behaviours", f"the behaviours {list(new.behaviour_names[2:])} instead of "
                             f"{list(old.behaviour_names[2:])}: every robot sends as many coordinates as it "
                             "started with")
    for i in range(old.count):
        go, gn = old.group_of(i), new.group_of(i)
        mo, mn = go.dynamics.model, gn.dynamics.model
        if type(mo) is not type(mn):
            key = f"groups[{gn.index}].robot.model" if new.spec.groups[gn.index].robot else "robot.model"
            refuse(key, f"robot {i} is a {type(mo).__name__}, not a {type(mn).__name__}")
        io = old.spec.groups[go.index].interception or old.spec.interception
        inn = new.spec.groups[gn.index].interception or new.spec.interception
        if io != inn:
            refuse(f"groups[{gn.index}].interception", f"robot {i}'s interception (its f, or the target it "
                                                        "follows) is fixed at the start")


def phase(old: Scenario, new: Scenario, t: float, previous: tuple[float, ...]) -> tuple[float, ...]:
    """Where a coordinate's nominal value w_k*' t + w*_k + phase_k stands after a speed change at
    time t: it goes on from where it was, w_k*'(old) t + phase = w_k*'(new) t + phase'."""
    return tuple(p + (so - sn) * t for p, so, sn in zip(previous, old.speeds, new.speeds, strict=True))


def describe(old: Scenario, new: Scenario) -> list[str]:
    """What changes, in words (offsets and speeds), for logs and the recording."""
    out = []
    for k, name in enumerate(new.behaviour_names):
        ro, rn = old.w_ref[k], new.w_ref[k]
        if any(not math.isclose(x, y, abs_tol=1e-12) for x, y in zip(ro, rn, strict=True)):
            out.append(f"w{k + 1} offsets ({name}) {[round(v, 4) for v in rn]}")
        if old.speeds[k] != new.speeds[k]:
            out.append(f"w{k + 1}*' {old.speeds[k]:g} -> {new.speeds[k]:g}")
    if [(g.name, g.start, g.stop) for g in old.groups] != [(g.name, g.start, g.stop) for g in new.groups]:
        out.append("groups " + ", ".join(f"{g.name} {g.start}..{g.stop - 1}" for g in new.groups))
    return out or ["orbits, gains or model parameters"]
