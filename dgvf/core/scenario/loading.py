"""Reading a scenario: a file or a built-in by name, the ``--set`` overrides, and the schema's
errors turned into ScenarioErrors that name the file and the key (``groups[1].orbit.r``), all
before anything starts. The spec is then resolved (dgvf.core.scenario.resolve)."""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from pathlib import Path

import msgspec

from dgvf.core.scenario import schema as sc
from dgvf.core.scenario.model import Scenario, ScenarioError
from dgvf.core.scenario.resolve import resolve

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
    if path.is_dir():
        raise ScenarioError(str(path), "", "is a directory; give a scenario file (.toml) or a built-in name")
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


def apply_override(raw: dict, item: str, source: str) -> None:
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
        apply_override(raw, item, source)
    _check_finite(raw, source)
    try:
        spec = msgspec.convert(raw, sc.ScenarioSpec)
    except msgspec.ValidationError as e:
        raise _explain(source, str(e)) from None
    return resolve(spec, source, base_dir)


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
