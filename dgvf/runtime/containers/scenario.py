"""The scenario as containers get it, and its fault schedule.

The schedule is a list of ``[[faults.schedule]]`` tables (docs/deployment.md has the format).
It is parsed here, tolerantly, until the scenario schema validates it: keys this module does not
use are ignored, the ones it uses are checked, and errors name the file and the key. The
schedule is acted out on the containers from outside, so the containers get the scenario
without it: a copy with only ``faults.schedule`` removed, written next to the generated compose
file and mounted over the original inside the container (so files next to the scenario, such
as a replay CSV, are still found).
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from dgvf.core.scenario.build import Scenario, ScenarioError, builtin_names, parse

KINDS = ("partition", "isolate", "link", "kill", "pause", "router_restart", "target_blackout")


@dataclass(frozen=True)
class Fault:
    """One entry of the schedule; times in simulated seconds from the shared epoch."""

    index: int
    kind: str
    at: float
    duration: float | None = None
    robots: tuple[int, ...] = ()
    groups: tuple[tuple[int, ...], ...] = ()
    site: str | None = None
    to: tuple[int, ...] = ()
    from_: tuple[int, ...] = ()
    loss_percent: float | None = None
    ignored: tuple[str, ...] = ()      # what containers cannot do (said once, at the start)

    @property
    def key(self) -> str:
        return f"faults.schedule[{self.index}]"

    @property
    def heals_at(self) -> float | None:
        """When it heals (None: never); a router_restart without a duration restarts at once."""
        if self.duration is None:
            return self.at if self.kind == "router_restart" else None
        return self.at + self.duration

    def describe(self) -> str:
        what = {"partition": lambda: "groups " + " | ".join(",".join(map(str, g)) for g in self.groups),
                "link": lambda: (f"{self.loss_percent:g} % loss" +
                                 (f" into robot(s) {_ids(self.to)}" if self.to else "") +
                                 (f" from robot(s) {_ids(self.from_)}" if self.from_ else "")),
                "router_restart": lambda: f"router of site {self.site or 'a'}",
                "target_blackout": lambda: "the target"}.get(self.kind, lambda: f"robot(s) {_ids(self.robots)}")()
        span = f"for {self.duration:g} s" if self.duration is not None else "for ever"
        return f"{self.kind} {what} at t = {self.at:g} s {span}"


def _ids(ids) -> str:
    return ",".join(map(str, ids))


@dataclass
class Prepared:
    """A scenario loaded on the host, and what its containers need."""

    scenario: Scenario
    source: str                       # as given: a file path or a built-in name
    path: Path | None                 # the file, if not a built-in
    schedule: list[Fault] = field(default_factory=list)
    stripped_text: str | None = None  # the scenario without faults.schedule, if it had one

    @property
    def container_file(self) -> str:
        """What containers pass to --scenario."""
        if self.path is None and self.stripped_text is None:
            return self.source
        return f"/scenario/{self.file_name}"

    @property
    def file_name(self) -> str:
        return self.path.name if self.path is not None else f"{self.source}.toml"


def prepare(source: str, overrides: list[str] = (), cache_dir: Path | None = None) -> Prepared:
    """Read the scenario, take its schedule out, validate the rest as the containers will.

    With ``cache_dir``, the derivatives of the scenario's expressions are written there (the
    images have no sympy; the containers read them from a mount of this folder).
    """
    path = Path(source)
    if path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ScenarioError(str(path), "", f"cannot read: {e}") from None
        name, base, file = str(path), path.resolve().parent, path.resolve()
    elif source in builtin_names():
        res = resources.files("dgvf.core.scenarios") / f"{source}.toml"
        name, text, base, file = f"{source} (built-in)", res.read_text(), Path(str(res)).parent, None
    else:
        raise ScenarioError(source, "", "no such file and no built-in scenario of that name; "
                            f"built-ins: {', '.join(builtin_names())}")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(name, "", f"not valid TOML: {e}") from None
    faults = raw.get("faults")
    entries = faults.pop("schedule", None) if isinstance(faults, dict) else None
    stripped = None
    if entries is not None:
        if not faults:
            del raw["faults"]
        stripped = to_toml(raw)
    old = os.environ.get("DGVF_CACHE_DIR")
    if cache_dir is not None:
        os.environ["DGVF_CACHE_DIR"] = str(cache_dir)
    try:
        scenario = parse(stripped if stripped is not None else text, name, base, list(overrides))
    finally:
        if cache_dir is not None:
            if old is None:
                os.environ.pop("DGVF_CACHE_DIR", None)
            else:
                os.environ["DGVF_CACHE_DIR"] = old
    schedule = parse_schedule(entries, name, scenario.count) if entries is not None else []
    return Prepared(scenario, source, file, schedule, stripped)


def parse_schedule(entries, source: str, robots: int) -> list[Fault]:
    """The ``[[faults.schedule]]`` entries, checked; errors name ``source`` and the key."""
    if not isinstance(entries, list):
        raise ScenarioError(source, "faults.schedule", "expected a list of tables ([[faults.schedule]])")
    return [_Entry(e, j, source, robots).fault() for j, e in enumerate(entries)]


@dataclass
class _Entry:
    raw: object
    index: int
    source: str
    robots: int

    def fail(self, sub: str, msg: str):
        key = f"faults.schedule[{self.index}]"
        raise ScenarioError(self.source, f"{key}.{sub}" if sub else key, msg)

    def number(self, sub: str, required: bool, positive: bool = False) -> float | None:
        v = self.raw.get(sub)
        if v is None:
            if required:
                self.fail(sub, "missing (seconds of simulated time)")
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0 \
                or (positive and v == 0):
            self.fail(sub, f"expected a {'positive' if positive else 'non-negative'} number of seconds, "
                           f"got {v!r}")
        return float(v)

    def ids(self, sub: str, value=None) -> tuple[int, ...]:
        v = self.raw.get(sub) if value is None else value
        if v is None:
            return ()
        v = [v] if isinstance(v, int) and not isinstance(v, bool) else v
        if not isinstance(v, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in v):
            self.fail(sub, f"expected a robot id or a list of robot ids, got {v!r}")
        bad = [i for i in v if not 0 <= i < self.robots]
        if bad:
            self.fail(sub, f"no robot {bad[0]} in this scenario (robots 0..{self.robots - 1})")
        return tuple(v)

    def fault(self) -> Fault:
        e = self.raw
        if not isinstance(e, dict):
            self.fail("", "expected a table")
        kind = e.get("kind")
        if kind not in KINDS:
            self.fail("kind", f"{kind!r} is not a fault kind; expected one of: {', '.join(KINDS)}")
        fault = dict(index=self.index, kind=kind, at=self.number("at", True),
                     duration=self.number("duration", False, positive=True))
        ignored = []
        if kind in ("isolate", "kill", "pause"):
            fault["robots"] = self.ids("robots")
            if not fault["robots"]:
                self.fail("robots", f"a {kind} needs the robots it affects, e.g. robots = [2]")
        elif kind == "partition":
            groups = e.get("groups")
            if not isinstance(groups, list) or not groups:
                self.fail("groups", "expected a list of robot lists, e.g. groups = [[0, 1, 2], [3, 4]]")
            fault["groups"] = tuple(self.ids(f"groups[{g}]", v) for g, v in enumerate(groups))
            seen = [i for g in fault["groups"] for i in g]
            if len(seen) != len(set(seen)):
                self.fail("groups", "a robot is in more than one group")
        elif kind == "router_restart":
            site = e.get("site")
            if site is not None and not isinstance(site, str):
                self.fail("site", f"expected a site name such as \"b\", got {site!r}")
            fault["site"] = site
        elif kind == "link":
            fault["to"], fault["from_"] = self.ids("to"), self.ids("from")
            loss = e.get("loss")
            pct = loss.get("percent") if isinstance(loss, dict) else None
            if isinstance(pct, bool) or not isinstance(pct, int | float) or not 0 < pct <= 100:
                self.fail("loss", f"a link fault in containers needs loss = {{ percent = P }} with "
                                  f"0 < P <= 100, got {loss!r}")
            fault["loss_percent"] = float(pct)
            if e.get("delay") is not None:
                ignored.append("delay (no netem in this kernel: use the application's [faults] delay)")
        fault["ignored"] = tuple(ignored)
        return Fault(**fault)


# --- a TOML writer for the scenario copy: everything as key = value, tables inline ------------

def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")  # tomllib gives none else (dates aside)


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "-_" for c in k) else json.dumps(k)


def to_toml(raw: dict) -> str:
    lines = ["# Written by dgvf up: the scenario without faults.schedule (acted out on the containers)."]
    lines += [f"{_key(k)} = {_value(v)}" for k, v in raw.items()]
    return "\n".join(lines) + "\n"
