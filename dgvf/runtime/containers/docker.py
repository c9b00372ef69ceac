"""The docker and docker-compose command lines, run as subprocesses (no Docker SDK).

Every failure raises DockerError with the command and the end of what it printed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path


class DockerError(RuntimeError):
    """A docker or docker-compose command that failed, or a Docker that is not usable."""


def _fail(args: list[str], proc: subprocess.CompletedProcess) -> DockerError:
    out = (proc.stderr or proc.stdout or "").strip().splitlines()
    tail = "\n  ".join(out[-8:]) or "(no output)"
    return DockerError(f"`{' '.join(args)}` exited with {proc.returncode}:\n  {tail}")


def command(args: list[str], check: bool = True, timeout: float | None = 120.0,
            env: dict | None = None) -> subprocess.CompletedProcess:
    """Run a command, capture its output as text; raise DockerError if it fails and ``check``."""
    try:
        proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env,
                              stdin=subprocess.DEVNULL)
    except FileNotFoundError:
        raise DockerError(f"`{args[0]}` is not installed (needed for `{' '.join(args[:3])}`)") from None
    except subprocess.TimeoutExpired:
        raise DockerError(f"`{' '.join(args)}` did not finish within {timeout:g} s") from None
    if check and proc.returncode != 0:
        raise _fail(args, proc)
    return proc


def docker(*args: str, check: bool = True, timeout: float | None = 120.0) -> str:
    return command(["docker", *args], check=check, timeout=timeout).stdout


def compose_tool() -> list[str] | None:
    """The compose command line: docker-compose (1.29, the Python tool) where it is installed,
    else Docker's `docker compose` plugin (v2, which reads the same files and labels its
    containers and names its networks the same way); None if neither is there."""
    if shutil.which("docker-compose") is not None:
        return ["docker-compose", "--no-ansi"]
    if shutil.which("docker") is not None and command(["docker", "compose", "version"], check=False,
                                                      timeout=30).returncode == 0:
        return ["docker", "compose", "--ansi", "never"]
    return None


def compose(project: str, file: Path, *args: str, env: dict | None = None, check: bool = True,
            timeout: float | None = 300.0) -> subprocess.CompletedProcess:
    """docker-compose (or the compose plugin) for one project and file."""
    tool = compose_tool()
    if tool is None:
        raise DockerError("neither docker-compose nor the `docker compose` plugin is installed")
    return command([*tool, "-p", project, "-f", str(file), *args], check=check, timeout=timeout, env=env)


def problem() -> str | None:
    """Why Docker cannot run containers here (None if it can): no docker, no daemon, no compose."""
    if shutil.which("docker") is None:
        return "docker is not installed"
    proc = command(["docker", "info", "--format", "{{.ServerVersion}}"], check=False, timeout=30)
    if proc.returncode != 0:
        return f"docker is installed but its daemon does not answer: {(proc.stderr or '').strip()[:300]}"
    if compose_tool() is None:
        return ("docker is installed but neither docker-compose (1.29) nor the `docker compose` plugin is "
                "(apt-get install docker-compose)")
    return None


def image_exists(tag: str) -> bool:
    return command(["docker", "image", "inspect", tag], check=False, timeout=30).returncode == 0


def image_size(tag: str) -> int:
    """Bytes, as `docker images` reports them (all layers, shared ones included)."""
    return int(docker("image", "inspect", "--format", "{{.Size}}", tag).strip())


def inspect(ref: str) -> dict:
    return json.loads(docker("inspect", ref))[0]


def ids(kind: str, labels: dict[str, str], all_states: bool = True) -> list[str]:
    """Ids of containers (kind "ps") or networks (kind "network") carrying all ``labels``."""
    filters = [x for k, v in labels.items() for x in ("--filter", f"label={k}={v}")]
    if kind == "ps":
        out = docker("ps", "-q", *(["-a"] if all_states else []), *filters)
    else:
        out = docker("network", "ls", "-q", *filters)
    return out.split()
