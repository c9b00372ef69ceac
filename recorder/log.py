"""Reading a run's MCAP back: its facts, and its messages as the bytes that went over the wire."""

from __future__ import annotations

import json
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path

import msgspec
import zstandard
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader

from dgvf.core.scenario import Scenario, load
from dgvf.core.scenario.loading import parse
from dgvf.runtime import protocol as P

from . import channels as C
from .writer import RUN_METADATA


class LogError(Exception):
    """A file that is not a run's log (names the file and what is wrong)."""


@dataclass(frozen=True)
class Recorded:
    recv: float            # s, UNIX time the recorder received it
    sent: float            # s, the sender's stamp (the receive time where it has none)
    key: str
    payload: bytes | None  # None: a liveliness change
    put: bool = True
    kept_whole: bool = False   # on /undecoded: not decodable as its key's message, or not as dgvf writes it


# what a reader of a damaged file may raise: the file's fault, never ours
_UNREADABLE = (OSError, McapError, ValueError, EOFError, zstandard.ZstdError, struct.error)


def _reader(f):
    """The file's reader: through its summary and chunk indexes, or record by record where it has
    none (a recorder that was killed left no footer)."""
    reader = make_reader(f)
    try:
        if reader.get_summary() is not None:
            return reader
    except _UNREADABLE:
        pass
    f.seek(0)
    return NonSeekingReader(f)


class RunLog:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            with open(self.path, "rb") as f:
                meta = {m.name: m.metadata for m in _reader(f).iter_metadata()}
        except _UNREADABLE as e:
            raise LogError(f"{self.path}: not a readable MCAP file ({type(e).__name__}: {e})") from None
        if RUN_METADATA not in meta:
            raise LogError(f"{self.path}: no {RUN_METADATA!r} metadata: not written by `dgvf record` "
                           "(or its recorder never had the run's start)")
        try:
            self.facts = {k: json.loads(v) for k, v in meta[RUN_METADATA].items()}
            self.swarm: str = self.facts["swarm"]
            self.epoch: float | None = self.facts["epoch"]
            self.time_scale: float = self.facts["time_scale"]
        except (ValueError, KeyError) as e:
            raise LogError(f"{self.path}: the {RUN_METADATA!r} metadata is not the recorder's "
                           f"({type(e).__name__}: {e})") from None

    def fleet_config(self) -> P.FleetConfig | None:
        """The fleet's configuration the recorder was given at the start (None: no launcher answered)."""
        facts = self.facts.get("config")
        try:
            return None if facts is None else C.from_builtins(P.FleetConfig, facts)
        except (msgspec.ValidationError, TypeError) as e:
            raise LogError(f"{self.path}: the run's fleet config in its metadata is not one ({e})") from None

    def scenario(self, extra: list[str] = ()) -> Scenario:
        """The run's scenario with its overrides (and ``extra`` after them): a built-in by name, a
        file from the text the log holds (the file may have changed since; files it names are
        looked for beside it, if it is still there)."""
        f = self.facts
        overrides = [*f["overrides"], *extra]
        if f["builtin"]:
            return load(f["scenario"], overrides)
        where = Path(f["scenario"]).parent
        base = where if where.is_dir() else Path(tempfile.gettempdir())
        return parse(f["scenario_text"], f"{f['scenario']} (as logged in {self.path})", base, overrides)

    def loader(self):
        return lambda extra: self.scenario(list(extra))

    def messages(self):
        """Every message and liveliness change in the order received (Recorded)."""
        with open(self.path, "rb") as f:
            reader = _reader(f)
            messages = (reader.iter_messages(log_time_order=True) if not isinstance(reader, NonSeekingReader)
                        else iter(sorted(reader.iter_messages(), key=lambda m: m[2].log_time)))
            while True:
                try:
                    item = next(messages, None)
                except _UNREADABLE as e:
                    raise LogError(f"{self.path}: damaged ({type(e).__name__}: {e})") from None
                if item is None:
                    return
                _schema, channel, message = item
                if channel.message_encoding != "json":
                    continue   # the ROS 2 views: the same messages again
                recv, sent = message.log_time * 1e-9, message.publish_time * 1e-9
                try:
                    yield self._recorded(channel, recv, sent, message.data)
                except (msgspec.DecodeError, msgspec.ValidationError, KeyError) as e:
                    raise LogError(f"{self.path}: the message on {channel.topic} logged at {recv:.6f} "
                                   f"is not what its channel carries ({e})") from None

    def _recorded(self, channel, recv: float, sent: float, data: bytes) -> Recorded:
        if channel.topic == C.LIVELINESS_TOPIC:
            live = msgspec.json.decode(data, type=C.Liveliness)
            return Recorded(recv, sent, live.key, None, live.put)
        if channel.topic == C.UNDECODED_TOPIC:
            raw = msgspec.json.decode(data, type=C.Undecoded)
            return Recorded(recv, sent, raw.key, raw.payload, kept_whole=True)
        key = channel.metadata["key"]
        cls = C.kind_of(self.swarm, key)
        if cls is None:
            raise LogError(f"{self.path}: channel {channel.topic} has key {key!r}, which no message has")
        return Recorded(recv, sent, key, C.to_wire(cls, data))
