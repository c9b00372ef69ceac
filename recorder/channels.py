"""The channels of a run's MCAP: which message each key carries, its schema, and the codecs.

Every message dgvf sends is written once on its own channel, named by its key without the swarm's
prefix (``dgvf/<swarm>/agent/3/coord`` -> ``/agent/3/coord``), as JSON with a JSON schema (field
names, not msgpack's arrays, so a plot of ``/agent/3/state.w[1]`` is one click in Foxglove).
The JSON gives the msgpack payload back byte for byte (``to_wire``): floats are written to the
shortest text that reads back the same, bytes in base64. A payload that does not decode, or
would not come back the same (``json_form`` checks every one), goes on ``/undecoded`` whole, in
base64.

Robots' poses and commands, and the target's pose, are written a second time as ROS 2 messages
(recorder/views.py).
"""

from __future__ import annotations

import functools
import json
import typing

import msgspec

from dgvf.runtime import protocol as P

# (the last chunks of a key under dgvf/<swarm>/) -> the message it carries; "*" is any one chunk
KINDS: dict[tuple[str, ...], type] = {
    ("agent", "*", "coord"): P.Coord,
    ("agent", "*", "state"): P.State,
    ("agent", "*", "stats"): P.Stats,
    ("agent", "*", "inputs"): P.Inputs,
    ("target", "*", "pose"): P.Pose,
    ("target", "*", "leader"): P.Leader,
    ("robot", "*", "pose"): P.RobotPose,
    ("robot", "*", "cmd"): P.Command,
    ("robot", "*", "sensed"): P.Sensed,
    ("plant", "status"): P.PlantStatus,
    ("events",): P.Event,
    ("command",): P.Reconfigure,
}

UNDECODED_TOPIC = "/undecoded"
LIVELINESS_TOPIC = "/alive"


class Undecoded(msgspec.Struct):
    """A payload kept whole: it did not decode as its key's message, or would not come back the same."""

    key: str
    payload: bytes


class Liveliness(msgspec.Struct):
    """A process's liveliness token appeared (put) or went."""

    key: str
    put: bool


def kind_of(swarm: str, key: str) -> type | None:
    prefix = f"dgvf/{swarm}/"
    if not key.startswith(prefix):
        return None
    parts = tuple(key[len(prefix):].split("/"))
    for pattern, cls in KINDS.items():
        if len(pattern) == len(parts) and all(p in ("*", c) for p, c in zip(pattern, parts, strict=True)):
            return cls
    return None


def topic_of(swarm: str, key: str) -> str:
    return "/" + key.removeprefix(f"dgvf/{swarm}/")


# --- JSON twins: the wire's structs with named fields ---------------------------------------------

_TWINS: dict[type, type] = {}


def _twin_type(tp):
    """A field's type with every wire struct in it replaced by its twin."""
    if isinstance(tp, type) and issubclass(tp, msgspec.Struct):
        return twin(tp)
    args = typing.get_args(tp)
    if args and typing.get_origin(tp) is list:
        return list[_twin_type(args[0])]
    return tp


def twin(cls: type) -> type:
    """``cls`` as a struct encoded as a JSON object (not an array), fields and defaults the same."""
    if cls not in _TWINS:
        fields = []
        for f in msgspec.structs.fields(cls):
            if f.default is not msgspec.NODEFAULT:
                fields.append((f.name, _twin_type(f.type), f.default))
            elif f.default_factory is not msgspec.NODEFAULT:
                fields.append((f.name, _twin_type(f.type), msgspec.field(default_factory=f.default_factory)))
            else:
                fields.append((f.name, _twin_type(f.type)))
        _TWINS[cls] = msgspec.defstruct(cls.__name__, fields, frozen=True)
    return _TWINS[cls]


def _inline(node, defs):
    """A JSON schema with its $refs replaced by their definitions (readers differ on $ref)."""
    if isinstance(node, dict):
        if "$ref" in node:
            return _inline(defs[node["$ref"].rsplit("/", 1)[-1]], defs)
        return {k: _inline(v, defs) for k, v in node.items() if k != "$defs"}
    if isinstance(node, list):
        return [_inline(v, defs) for v in node]
    return node


@functools.cache
def json_schema(cls: type) -> bytes:
    """The JSON schema of ``cls``'s JSON form, with the docstring as its description."""
    schema = msgspec.json.schema(twin(cls))
    out = _inline(schema, schema.get("$defs", {}))
    out["title"] = f"dgvf.{cls.__name__}"
    return json.dumps(out).encode()


SCHEMA_NAMES = {cls: f"dgvf.{cls.__name__}" for cls in (*KINDS.values(), Undecoded, Liveliness)}

_decoders = {cls: msgspec.msgpack.Decoder(cls) for cls in KINDS.values()}
_encoder = msgspec.json.Encoder()


def json_form(cls: type, payload: bytes) -> tuple[object, bytes] | None:
    """A wire payload of message ``cls``, decoded and as JSON; None where it does not decode or
    its JSON would not give it back the same (not written as dgvf writes it: extra fields, other
    integer widths; or a float JSON has no number for, NaN or infinite)."""
    try:
        msg = _decoders[cls].decode(payload)
        data = to_json(msg)
        if to_wire(cls, data) == payload:
            return msg, data
    except (msgspec.DecodeError, msgspec.ValidationError):
        pass
    return None


def _as_twin(msg):
    return msgspec.convert(msg, twin(type(msg)), from_attributes=True)


def _from_twin(cls: type, msg):
    return msgspec.convert(msg, cls, from_attributes=True)


def to_json(msg) -> bytes:
    return _encoder.encode(_as_twin(msg))


def to_wire(cls: type, data: bytes) -> bytes:
    """The msgpack payload of a JSON message: the bytes that were sent."""
    return P.encode(_from_twin(cls, msgspec.json.decode(data, type=twin(cls))))


def as_builtins(msg) -> dict:
    """A wire message as a dict of its named fields (what its JSON holds)."""
    return msgspec.to_builtins(_as_twin(msg))


def from_builtins(cls: type, obj: dict):
    """``as_builtins`` the other way."""
    return _from_twin(cls, msgspec.convert(obj, twin(cls)))


def undecoded_json(key: str, payload: bytes) -> bytes:
    return _encoder.encode(Undecoded(key, payload))


def liveliness_json(key: str, put: bool) -> bytes:
    return _encoder.encode(Liveliness(key, put))
