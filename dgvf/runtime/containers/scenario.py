"""The scenario as containers get it, and its fault schedule.

The schedule is a list of ``[[faults.schedule]]`` tables (docs/deployment.md has the format),
validated by the scenario schema like the rest of the file. The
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

from dgvf.core.scenario import Scenario, ScenarioError, builtin_names, parse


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
        # The whole file is validated (the schedule too, with errors naming the file and key);
        # the containers' copy without the schedule is then parsed as they will parse it.
        whole = parse(text, name, base, list(overrides))
        schedule = container_faults(whole, name)
        scenario = whole if stripped is None else parse(stripped, name, base, list(overrides))
    finally:
        if cache_dir is not None:
            if old is None:
                os.environ.pop("DGVF_CACHE_DIR", None)
            else:
                os.environ["DGVF_CACHE_DIR"] = old
    return Prepared(scenario, source, file, schedule, stripped)


def container_faults(scenario: Scenario, source: str) -> list[Fault]:
    """The schema-validated ``[[faults.schedule]]`` as the host acts it out on containers.

    A link window becomes iptables loss, which is all a kernel without netem can do: it needs
    ``loss = { percent = P }``, and what else it asks (delay, duplicates, reordering) is said
    once at the start instead of silently dropped.
    """
    faults = scenario.spec.faults
    out = []
    for j, f in enumerate(faults.schedule if faults is not None else ()):
        kind = type(f).__struct_config__.tag
        fault = dict(index=j, kind=kind, at=float(f.at),
                     duration=None if f.duration is None else float(f.duration))
        ignored = []
        if kind in ("isolate", "kill", "pause"):
            fault["robots"] = tuple(f.robots)
        elif kind == "partition":
            fault["groups"] = tuple(tuple(g) for g in f.groups)
        elif kind == "router_restart":
            fault["site"] = f.site
        elif kind == "link":
            fault["to"], fault["from_"] = tuple(f.to or ()), tuple(f.from_ or ())
            if f.loss is None or not f.loss.percent > 0:
                raise ScenarioError(source, f"faults.schedule[{j}].loss",
                                    "a link fault in containers needs loss = { percent = P } with 0 < P <= 100")
            fault["loss_percent"] = float(f.loss.percent)
            ignored += [f"{name} (no netem in this kernel: use the application's [faults] {name})"
                        for name in ("delay", "loss_gemodel", "duplicate", "reorder") if getattr(f, name) is not None]
        fault["ignored"] = tuple(ignored)
        out.append(Fault(**fault))
    return out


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
