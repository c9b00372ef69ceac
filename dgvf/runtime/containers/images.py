"""dgvf's images, built when missing and reused when present.

    dgvf-base:bookworm-H    Debian bookworm + Python 3.11 from Debian packages (deploy/base-image.sh):
                            no registry needed; its root filesystem is also cached as a tarball
    dgvf-robot:H            agents, the target, the barrier (deploy/Dockerfile, target robot)
    dgvf-monitor:H          the monitor: the same plus the Rerun SDK (target monitor)
    dgvf-plant:H            `dgvf plant` with MuJoCo (target plant), built only for a run that needs it
    dgvf-zenohd:1.10.2-H    zenohd, the official router, on the base (deploy/zenohd.Dockerfile)

H is a hash of what goes into the image, so a change of the code gives a new tag and an
unchanged tree reuses the image in the daemon. The cache outside the checkout
(``$XDG_CACHE_HOME/dgvf/containers``, default ``~/.cache/dgvf/containers``) keeps the base
tarball, the zenohd binary and the build logs. zenohd comes from that cache, from PATH or
~/.cargo/bin (version checked), or is built once with ``cargo install`` (about 6 minutes on 2
cores, more under load). Each image is also tagged ``:latest``, which deploy/docker-compose.yml uses by default.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from dgvf.runtime.containers import docker as dk
from dgvf.runtime.containers.docker import DockerError

ZENOHD_VERSION = "1.10.2"
#: What goes into dgvf-robot, dgvf-monitor and dgvf-plant (the Dockerfile's build context, .dockerignore).
APP_INPUTS = ("deploy/Dockerfile", "deploy/requirements-robot.txt", "deploy/requirements-monitor.txt",
              "deploy/requirements-plant.txt", "pyproject.toml", "README.md", "dgvf", "agent", "target", "monitor",
              "plant", "recorder")


@dataclass(frozen=True)
class Images:
    base: str
    robot: str
    monitor: str
    router: str
    plant: str | None = None   # only for a physics plant

    def env(self) -> dict[str, str]:
        """The variables deploy/docker-compose.yml (and every generated file) reads its images from."""
        return {"DGVF_ROBOT_IMAGE": self.robot, "DGVF_MONITOR_IMAGE": self.monitor,
                "DGVF_ROUTER_IMAGE": self.router, **({"DGVF_PLANT_IMAGE": self.plant} if self.plant else {})}


def cache_dir() -> Path:
    root = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    path = Path(root) / "dgvf" / "containers"
    path.mkdir(parents=True, exist_ok=True)
    return path


def repo_root() -> Path:
    """The checkout the images are built from (this package installed editable from it)."""
    root = Path(__file__).resolve().parents[3]
    if not (root / "deploy" / "Dockerfile").is_file():
        raise DockerError(f"dgvf up builds its images from a checkout of the repository; "
                          f"{root / 'deploy' / 'Dockerfile'} is not there (install with `pip install -e .`)")
    return root


def digest(root: Path, inputs: tuple[str, ...], extra: str = "") -> str:
    """A hash of the files under ``inputs`` (paths and bytes; caches of Python left out)."""
    h = hashlib.sha256(extra.encode())
    for name in inputs:
        top = root / name
        files = [top] if top.is_file() else sorted(p for p in top.rglob("*") if p.is_file())
        for p in files:
            if "__pycache__" in p.parts or p.suffix == ".pyc":
                continue
            h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:12]


def _host_cas() -> list[Path]:
    return sorted(Path("/usr/local/share/ca-certificates").glob("*.crt"))


def _logged(args: list[str], log: Path, what: str, cwd: Path | None = None) -> None:
    """Run a long build with its output in ``log``; on failure, name the log and show its end."""
    with open(log, "w") as fh:
        proc = subprocess.run(args, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=cwd)
    if proc.returncode != 0:
        tail = "\n  ".join(log.read_text(errors="replace").splitlines()[-15:])
        raise DockerError(f"{what} failed (`{' '.join(args)}` exited with {proc.returncode}; "
                          f"log {log}):\n  {tail}")


def base_tag(root: Path) -> str:
    """The Debian base's tag: a hash of its recipe and of the host CAs it copies in."""
    h = digest(root, ("deploy/base-image.sh",), "".join(p.read_text() for p in _host_cas()))
    return f"dgvf-base:bookworm-{h}"


def ensure_base(say: Callable[[str], None], base_image: str | None = None) -> str:
    """The base image: ``base_image`` if given (pulled if absent), else the Debian one."""
    if base_image:
        if not dk.image_exists(base_image):
            say(f"pulling {base_image}")
            dk.docker("pull", base_image, timeout=900)
        return base_image
    root = repo_root()
    tag = base_tag(root)
    if dk.image_exists(tag):
        return tag
    cache = cache_dir()
    tarball = cache / f"base-{tag.split(':')[1]}.tar.gz"
    if tarball.exists():
        say(f"importing {tag} from {tarball}")
    else:
        say(f"building {tag} from Debian packages (debootstrap, about 1.5 min; log {cache / 'base.log'})")
    _logged(["bash", str(root / "deploy" / "base-image.sh"), tag, str(tarball)], cache / "base.log",
            f"building {tag}")
    return tag


def _zenohd_version(binary: Path) -> str | None:
    try:
        out = subprocess.run([str(binary), "--version"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    m = re.search(r"^zenohd v(\S+)", out.stdout, re.MULTILINE)  # after a log line, on a line of its own
    return m.group(1) if m else None


def ensure_zenohd(say: Callable[[str], None]) -> Path:
    """A zenohd binary of ZENOHD_VERSION in the cache: copied from PATH or ~/.cargo/bin, or built."""
    cache = cache_dir()
    target = cache / f"zenohd-{ZENOHD_VERSION}" / "zenohd"
    if target.is_file() and _zenohd_version(target) == ZENOHD_VERSION:
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    cargo_home = Path(os.environ.get("CARGO_HOME") or "~/.cargo").expanduser()
    candidates = [Path(p) for p in (shutil.which("zenohd"),) if p] + [cargo_home / "bin" / "zenohd"]
    found = next((c for c in candidates if c.is_file() and _zenohd_version(c) == ZENOHD_VERSION), None)
    if found is None:
        cargo = shutil.which("cargo") or str(cargo_home / "bin" / "cargo")
        if not Path(cargo).is_file():
            raise DockerError(f"zenohd {ZENOHD_VERSION} is needed for the router containers: not in {target}, "
                              f"on PATH or in {cargo_home / 'bin'}, and there is no cargo to build it "
                              f"(install Rust with rustup, or put zenohd {ZENOHD_VERSION} on PATH)")
        build = cache / "zenohd-build"
        log = cache / "zenohd-build.log"
        say(f"building zenohd {ZENOHD_VERSION} with cargo, once (6 to 17 min on 2 cores; log {log})")
        _logged([cargo, "install", "zenohd", "--version", ZENOHD_VERSION, "--locked", "--root", str(build)],
                log, f"building zenohd {ZENOHD_VERSION}")
        found = build / "bin" / "zenohd"
    tmp = target.with_suffix(".tmp")
    shutil.copy2(found, tmp)
    os.replace(tmp, target)
    return target


def _build(tag: str, dockerfile: Path, context: Path, base: str, target: str | None, log: Path,
           say: Callable[[str], None]) -> None:
    say(f"building {tag} (log {log})")
    _logged(["docker", "build", "-f", str(dockerfile), "--build-arg", f"BASE_IMAGE={base}",
             *(["--target", target] if target else []), "-t", tag, str(context)], log, f"building {tag}")


def ensure_images(say: Callable[[str], None], base_image: str | None = None, plant: bool = False) -> Images:
    """Every image a run needs (``plant``: the physics plant's too), built if missing; each also
    tagged :latest. A zenohd that must be built with cargo builds meanwhile (it needs no image)."""
    root = repo_root()
    cache = cache_dir()
    base = base_image or base_tag(root)
    router = f"dgvf-zenohd:{ZENOHD_VERSION}-{digest(root, ('deploy/zenohd.Dockerfile',), base)}"
    with ThreadPoolExecutor(1) as pool:
        binary = None if dk.image_exists(router) else pool.submit(ensure_zenohd, say)
        base = ensure_base(say, base_image)
        h = digest(root, APP_INPUTS, base)
        robot, monitor, physics = f"dgvf-robot:{h}", f"dgvf-monitor:{h}", f"dgvf-plant:{h}" if plant else None
        for tag, stage in ((robot, "robot"), (monitor, "monitor"), (physics, "plant")):
            if tag is not None and not dk.image_exists(tag):
                _build(tag, root / "deploy" / "Dockerfile", root, base, stage, cache / f"build-{stage}.log", say)
        if binary is not None:
            _router_image(router, binary.result(), base, root, cache, say)
    images = Images(base, robot, monitor, router, physics)
    for tag in (robot, monitor, router, physics):
        if tag is not None:
            dk.docker("tag", tag, tag.split(":")[0] + ":latest")
    return images


def _router_image(tag: str, binary: Path, base: str, root: Path, cache: Path, say: Callable[[str], None]) -> None:
    with tempfile.TemporaryDirectory(prefix="dgvf-zenohd-") as ctx:
        shutil.copy2(binary, Path(ctx) / "zenohd")
        _build(tag, root / "deploy" / "zenohd.Dockerfile", Path(ctx), base, None, cache / "build-zenohd.log", say)
    # the binary was built on this host: check that it runs on the base (its C library)
    proc = dk.command(["docker", "run", "--rm", tag, "--version"], check=False, timeout=60)
    if proc.returncode != 0:
        dk.docker("rmi", tag, check=False)
        raise DockerError(f"{binary} does not run in {base} (built against a newer C library?): "
                          f"{(proc.stderr or proc.stdout).strip()[-300:]}")
