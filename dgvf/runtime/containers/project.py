"""A compose project that is up: its containers and networks, their states and logs, its removal."""

from __future__ import annotations

import queue
import subprocess
import threading
from dataclasses import dataclass
from pathlib import Path

from dgvf.runtime.containers import docker as dk
from dgvf.runtime.containers.compose import Plan


@dataclass
class Deployment:
    """A compose project that is up: finds its containers and networks by compose's labels."""

    project: str
    plan: Plan

    def container(self, service: str) -> str:
        found = dk.ids("ps", {"com.docker.compose.project": self.project, "com.docker.compose.service": service})
        if len(found) != 1:
            raise dk.DockerError(f"{len(found)} containers for service {service} of project {self.project}")
        return found[0]

    def network(self, name: str) -> str:
        return f"{self.project}_{name}"  # docker-compose 1.29's naming


class Follower:
    """`docker logs -f` of one container, its lines into a queue as (service, line)."""

    def __init__(self, service: str, container: str, lines: queue.Queue):
        self.proc = subprocess.Popen(["docker", "logs", "-f", container], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
                                     start_new_session=True)
        self.thread = threading.Thread(target=self._read, args=(service, lines), daemon=True)
        self.thread.start()

    def _read(self, service: str, lines: queue.Queue) -> None:
        for line in self.proc.stdout:
            lines.put((service, line.rstrip("\n")))

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.thread.join(5)  # it reads to the end of the pipe, then ends
        self.proc.stdout.close()


def states(project: str) -> dict[str, tuple[str, int]]:
    """Service -> (state, exit code) of every container of the project."""
    ids = dk.ids("ps", {"com.docker.compose.project": project})
    if not ids:
        return {}
    fmt = '{{index .Config.Labels "com.docker.compose.service"}} {{.State.Status}} {{.State.ExitCode}}'
    out = dk.docker("inspect", "--format", fmt, *ids)
    result = {}
    for line in out.splitlines():
        service, state, code = line.split()
        result[service] = (state, int(code))
    return result


def teardown(project: str, file: Path, env: dict, logs: Path) -> list[str]:
    """Save every container's log, then remove the project's containers and networks.
    Returns what could not be removed (empty when all is gone)."""
    logs.mkdir(parents=True, exist_ok=True)
    for cid in dk.ids("ps", {"com.docker.compose.project": project}):
        service = dk.docker("inspect", "--format", '{{index .Config.Labels "com.docker.compose.service"}}',
                            cid, check=False).strip() or cid[:12]
        with open(logs / f"{service}.log", "w") as fh:
            subprocess.run(["docker", "logs", cid], stdout=fh, stderr=subprocess.STDOUT,
                           stdin=subprocess.DEVNULL, timeout=60, check=False)
    dk.compose(project, file, "down", "--remove-orphans", "--timeout", "10", env=env, check=False, timeout=180)
    left = []
    for cid in dk.ids("ps", {"com.docker.compose.project": project}):  # what `down` could not remove
        if dk.command(["docker", "rm", "-f", cid], check=False).returncode != 0:
            left.append(f"container {cid[:12]}")
    for nid in dk.ids("network", {"com.docker.compose.project": project}):
        if dk.command(["docker", "network", "rm", nid], check=False).returncode != 0:
            left.append(f"network {nid[:12]}")
    return left
