"""Writing a run's MCAP files: the messages on their channels (recorder/channels.py), each with the
time it was received (log time) and the time its sender stamped it (publish time), and the run's
facts (scenario, overrides, clock, the fleet's config at the start) as metadata.

Two files: ``RUN.mcap`` holds every channel (Foxglove, `dgvf replay`, `dgvf monitor --from`);
``RUN.ros2.mcap`` only the ROS 2 channels, what a ROS 2 reader opens as a bag (rosbags' MCAP
reader refuses a file whose schemas are not ROS 2 message definitions, so they cannot share one).
"""

from __future__ import annotations

import json
from pathlib import Path

from mcap.writer import CompressionType, Writer

from dgvf.runtime import protocol as P

from . import channels as C
from . import views

PROFILE = "ros2"
LIBRARY = "dgvf"
RUN_METADATA = "dgvf.run"


def ros2_path(path: Path) -> Path:
    """RUN.mcap -> RUN.ros2.mcap"""
    return path.with_name(path.name.removesuffix(".mcap") + ".ros2.mcap")


class _File:
    def __init__(self, path: Path):
        self.stream = open(path, "wb")  # noqa: SIM115 (closed in close())
        self.writer = Writer(self.stream, compression=CompressionType.ZSTD)
        self.writer.start(profile=PROFILE, library=LIBRARY)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}

    def channel(self, topic: str, schema_name: str, schema_encoding: str, schema: bytes, encoding: str,
                metadata: dict[str, str]) -> int:
        if topic not in self.channels:
            if schema_name not in self.schemas:
                self.schemas[schema_name] = self.writer.register_schema(schema_name, schema_encoding, schema)
            self.channels[topic] = self.writer.register_channel(topic, encoding, self.schemas[schema_name],
                                                                metadata)
        return self.channels[topic]

    def close(self) -> None:
        self.writer.finish()
        self.stream.close()


class RunWriter:
    """Messages in, two MCAP files out; ``close`` writes the indexes and summaries."""

    def __init__(self, path: str | Path, s):
        self.swarm = s.name
        self.unicycle = [not s.robot_dynamics(i).model.exact_transport for i in range(s.count)]
        self.internal_plant = s.spec.plant.kind != "external"
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.all = _File(self.path)
        self.ros = _File(ros2_path(self.path))
        self.messages = 0                        # off the wire
        self.undecoded = 0
        self.bytes_in = 0
        self._keys: dict[str, tuple[type | None, str, int | None, bool]] = {}

    def _key(self, key: str) -> tuple[type | None, str, int | None, bool]:
        """A key's message, channel, robot and whether that robot is a unicycle, worked out once."""
        if key not in self._keys:
            i = P.Keys.robot_id(key)
            self._keys[key] = (C.kind_of(self.swarm, key), C.topic_of(self.swarm, key), i,
                               i is not None and 0 <= i < len(self.unicycle) and self.unicycle[i])
        return self._keys[key]

    def _json_channel(self, topic: str, cls: type, key: str) -> int:
        return self.all.channel(topic, C.SCHEMA_NAMES[cls], "jsonschema", C.json_schema(cls), "json",
                                {"key": key})

    def message(self, recv_ns: int, key: str, payload: bytes) -> None:
        """One message as it came off the network at ``recv_ns`` (UNIX ns)."""
        self.bytes_in += len(payload)
        self.messages += 1
        cls, topic, i, unicycle = self._key(key)
        form = C.json_form(cls, payload) if cls is not None else None
        if form is None:
            self.undecoded += 1
            ch = self._json_channel(C.UNDECODED_TOPIC, C.Undecoded, f"dgvf/{self.swarm}/**")
            self.all.writer.add_message(ch, recv_ns, C.undecoded_json(key, payload), recv_ns)
            return
        msg, data = form
        stamp = getattr(msg, "t_wall", None)
        publish_ns = round(stamp * 1e9) if stamp is not None and 0 < stamp < 1e11 else recv_ns
        self.all.writer.add_message(self._json_channel(topic, cls, key), recv_ns, data, publish_ns)
        view = views.ros_view(msg, i, unicycle, self.internal_plant)
        if view is not None:
            for f in (self.all, self.ros):
                ch = f.channel(view.topic, view.type_name, "ros2msg", views.ROS2_SCHEMAS[view.type_name], "cdr",
                               {"key": key})
                f.writer.add_message(ch, recv_ns, view.data, publish_ns)

    def liveliness(self, recv_ns: int, key: str, put: bool) -> None:
        ch = self._json_channel(C.LIVELINESS_TOPIC, C.Liveliness, f"dgvf/{self.swarm}/alive/**")
        self.all.writer.add_message(ch, recv_ns, C.liveliness_json(key, put), recv_ns)

    def run_facts(self, facts: dict) -> None:
        """The run's metadata (values JSON-encoded: MCAP metadata is text to text)."""
        self.all.writer.add_metadata(RUN_METADATA, {k: json.dumps(v) for k, v in facts.items()})

    def close(self) -> None:
        try:
            self.all.close()
        finally:
            self.ros.close()
