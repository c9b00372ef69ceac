"""The Zenoh keys of one swarm, and the incarnation that tells a restarted sender from a replay."""

from __future__ import annotations

import os
from dataclasses import dataclass


def new_incarnation() -> int:
    """A random 32-bit number for this process's life (os.urandom: the secrets module would
    load OpenSSL into every robot process)."""
    return int.from_bytes(os.urandom(4), "little")


@dataclass(frozen=True)
class Keys:
    """Key expressions of one swarm (docs/runtime.md, "Messages")."""

    swarm: str

    def coord(self, i: int) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/coord"

    def state(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/state"

    def stats(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/stats"

    def inputs(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/agent/{i}/inputs"

    def pose(self, name: str) -> str:
        return f"dgvf/{self.swarm}/target/{name}/pose"

    def alive(self, kind: str, name: int | str) -> str:
        return f"dgvf/{self.swarm}/alive/{kind}/{name}"

    @property
    def alive_all(self) -> str:
        return f"dgvf/{self.swarm}/alive/**"

    @property
    def everything(self) -> str:
        return f"dgvf/{self.swarm}/**"

    @property
    def epoch(self) -> str:
        return f"dgvf/{self.swarm}/epoch"

    @property
    def events(self) -> str:
        return f"dgvf/{self.swarm}/events"

    @property
    def plant_status(self) -> str:
        return f"dgvf/{self.swarm}/plant/status"

    @property
    def command(self) -> str:
        return f"dgvf/{self.swarm}/command"

    @property
    def config(self) -> str:
        """The latest reconfiguration: a query the launcher answers."""
        return f"dgvf/{self.swarm}/config"

    def leader(self, name: str) -> str:
        return f"dgvf/{self.swarm}/target/{name}/leader"

    def robot_pose(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/robot/{i}/pose"

    def robot_cmd(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/robot/{i}/cmd"

    def robot_sensed(self, i: int | str) -> str:
        return f"dgvf/{self.swarm}/robot/{i}/sensed"

    @staticmethod
    def agent_id(key: str) -> int | None:
        """The id in ``dgvf/<swarm>/agent/<id>/...`` or ``.../alive/agent/<id>``, else None."""
        return _id_after(key, ("agent",))

    @staticmethod
    def robot_id(key: str) -> int | None:
        """The robot a key is about: the id in ``.../agent/<id>/...`` or ``.../robot/<id>/...``."""
        return _id_after(key, ("agent", "robot"))


def _id_after(key: str, names: tuple[str, ...]) -> int | None:
    parts = str(key).split("/")
    for j, part in enumerate(parts[:-1]):
        if part in names and parts[j + 1].isdigit():
            return int(parts[j + 1])
    return None
