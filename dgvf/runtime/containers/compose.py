"""Sites and the generated docker-compose file.

A site is a container network with its own Zenoh router (zenohd) and the robots placed there;
with several sites, the routers of sites b, c, ... connect to site a's router over one more
network, ``wan`` (the inter-site link). Every process is a client of its own site's router,
multicast scouting off, endpoints explicit. Site a also holds the barrier (the shared epoch),
the target, the monitor and, with an external plant, `dgvf plant`. The same layout runs across
machines: a router per host or site, each connecting to site a's, every process
``--connect``-ing to its local router.

With ``secure``, the network is closed (dgvf.runtime.security): every service mounts the CA's
certificate and only its own identity's certificate and key from ``credentials/`` beside the
compose file, each router its own configuration (mutual TLS only, access control per identity),
and every endpoint is ``tls/``.
"""

from __future__ import annotations

import json
import string
from dataclasses import dataclass
from pathlib import Path

from dgvf.runtime.net import TX_QUEUE

ROUTER_PORT = 7447
WAN = "wan"
CREDENTIALS = "credentials"   # the folder beside the compose file that `dgvf up --secure` fills
CREDS_MOUNT = "/creds"        # where a container finds its own key files


@dataclass(frozen=True)
class Site:
    name: str
    robots: tuple[int, ...]

    @property
    def router(self) -> str:
        return f"router-{self.name}"

    @property
    def network(self) -> str:
        return f"site-{self.name}"


class SiteError(ValueError):
    """Sites that do not fit the scenario; the message names the option at fault."""


def split(robots: int, sites: int = 1, explicit: dict[str, list[int]] | None = None) -> tuple[Site, ...]:
    """Robots 0..robots-1 over sites a, b, ...: ``sites`` contiguous, near-equal parts (the first
    parts get one more), or ``explicit`` lists per site name with the rest in site a."""
    if explicit:
        bad = [n for n in explicit if n not in string.ascii_lowercase or n == "a"]
        if bad:
            raise SiteError(f"--site {bad[0]}=...: site names are single letters b..z "
                            "(robots not listed stay in site a)")
        placed: dict[int, str] = {}
        for name, ids in explicit.items():
            for i in ids:
                if not 0 <= i < robots:
                    raise SiteError(f"--site {name}=...: no robot {i} (robots 0..{robots - 1})")
                if i in placed:
                    raise SiteError(f"--site {name}=...: robot {i} is already in site {placed[i]}")
                placed[i] = name
        names = ["a", *sorted(explicit)]
        out = tuple(Site(n, tuple(i for i in range(robots) if placed.get(i, "a") == n)) for n in names)
    else:
        if not 1 <= sites <= min(26, robots):
            raise SiteError(f"--sites {sites}: between 1 and {min(26, robots)} for {robots} robots")
        size, extra = divmod(robots, sites)
        out, start = [], 0
        for k in range(sites):
            stop = start + size + (1 if k < extra else 0)
            out.append(Site(string.ascii_lowercase[k], tuple(range(start, stop))))
            start = stop
        out = tuple(out)
    empty = [s.name for s in out if not s.robots]
    if empty:
        raise SiteError(f"site {empty[0]} has no robots")
    return out


@dataclass(frozen=True)
class Plan:
    """Everything the compose file is made of."""

    name: str                        # the scenario's name (the Zenoh key prefix)
    scenario: str                    # what containers pass to --scenario
    robots: int
    target: bool
    duration: float
    sites: tuple[Site, ...]
    overrides: tuple[str, ...] = ()
    time_scale: float = 1.0
    mounts: tuple[str, ...] = ()     # volumes of every service that reads the scenario
    secure: bool = False             # mutual TLS and access control, a key per container
    plant: str | None = None         # an external plant's engine (kinematic, mujoco): its container
    mcap: bool = True                # the recorder's container, and agents that log their inputs

    def endpoint(self, site: Site) -> str:
        return f"{'tls' if self.secure else 'tcp'}/{site.router}:{ROUTER_PORT}"

    def site_of(self, robot: int) -> Site:
        return next(s for s in self.sites if robot in s.robots)

    @property
    def home(self) -> Site:
        return self.sites[0]


def _dollar(arg: str) -> str:
    return arg.replace("$", "$$")  # compose would substitute variables in commands


def key_files(identity: str) -> list[str]:
    """The files a container of this identity mounts: never another identity's key."""
    return ["ca.crt", f"{identity}.crt", f"{identity}.key"]


def _mounts(files: list[str]) -> list[str]:
    return [f"./{CREDENTIALS}/{f}:{CREDS_MOUNT}/{f}:ro" for f in files]  # per file, not the folder


def services(plan: Plan) -> dict:
    home = plan.home
    multi = len(plan.sites) > 1
    common = ["--scenario", plan.scenario]
    if plan.time_scale != 1.0:
        common += ["--time-scale", repr(plan.time_scale)]
    for o in plan.overrides:
        common += ["--set", o]
    common = [_dollar(a) for a in common]

    def dgvf(image: str, site, command: list[str], **extra) -> dict:
        svc = {"image": image, "command": command, "networks": [site.network],
               "depends_on": [site.router]}
        if plan.mounts:
            svc["volumes"] = list(plan.mounts)
        svc.update(extra)
        return svc

    def secured(svc: dict, identity: str) -> dict:
        if plan.secure:
            svc["command"] = [*svc["command"], "--credentials", CREDS_MOUNT]
            svc["volumes"] = [*svc.get("volumes", []), *_mounts(key_files(identity))]
        return svc

    robot_image = "${DGVF_ROBOT_IMAGE:-dgvf-robot:latest}"
    out: dict = {}
    for site in plan.sites:
        if plan.secure:  # listen, connect, TLS and access control are all in its configuration
            cmd = ["-c", f"{CREDS_MOUNT}/{site.router}.json5"]
        else:
            cmd = ["--listen", f"tcp/0.0.0.0:{ROUTER_PORT}", "--no-multicast-scouting",
                   "--cfg=scouting/gossip/enabled:false",
                   # the queue of dgvf's own sessions, as in a closed network's configuration
                   *(f"--cfg=transport/link/tx/queue/size/{p}:{n}" for p, n in TX_QUEUE.items())]
            if site is not home:
                cmd += ["--connect", plan.endpoint(home)]
        out[site.router] = {"image": "${DGVF_ROUTER_IMAGE:-dgvf-zenohd:latest}", "command": cmd,
                            "networks": [site.network, *([WAN] if multi else [])]}
        if plan.secure:
            out[site.router]["volumes"] = _mounts([*key_files(site.router), f"{site.router}.json5"])
    # the barrier answers the start signal, which only the launcher's identity may
    out["barrier"] = secured({"image": robot_image,
                              "entrypoint": ["python", "-m", "dgvf.runtime.containers.barrier"],
                              "command": ["--swarm", plan.name, "--agents", str(plan.robots),
                                          *(["--target"] if plan.target else []),
                                          *(["--plant"] if plan.plant else []),
                                          *(["--recorder"] if plan.mcap else []), "--connect", plan.endpoint(home)],
                              "networks": [home.network], "depends_on": [home.router]}, "launcher")
    if plan.target:
        out["target"] = secured(dgvf(robot_image, home, ["target", *common, "--connect", plan.endpoint(home)]),
                                "target")
    if plan.plant:   # the robots' stand-in hardware and motion capture, in site a
        image = "${DGVF_PLANT_IMAGE:-dgvf-plant:latest}" if plan.plant == "mujoco" else robot_image
        out["plant"] = secured(dgvf(image, home, ["plant", *common, "--connect", plan.endpoint(home)]), "plant")
    monitor = dgvf("${DGVF_MONITOR_IMAGE:-dgvf-monitor:latest}", home,
                   ["monitor", *common, "--connect", plan.endpoint(home), "--until", f"{plan.duration:g}",
                    "--record", "/out/recording.rrd", "--summary", "/out/summary.json"])
    observers = [("monitor", monitor)]
    if plan.mcap:   # every message, in the monitor's image (mcap); the agents say what each tick took
        observers.append(("recorder", dgvf("${DGVF_MONITOR_IMAGE:-dgvf-monitor:latest}", home,
                                           ["record", *common, "--connect", plan.endpoint(home), "--until",
                                            f"{plan.duration:g}", "--out", "/out/run.mcap"])))
    for name, svc in observers:
        svc["volumes"] = [*svc.get("volumes", []), "${DGVF_OUT:-./out}:/out"]
        # its files in $DGVF_OUT belong to who runs dgvf up, as do the keys (0600) it reads
        svc["user"] = "${DGVF_USER:-0:0}"
        out[name] = secured(svc, name)
    logging = ["--log-inputs"] if plan.mcap else []
    for i in range(plan.robots):
        site = plan.site_of(i)
        svc = dgvf(robot_image, site, ["agent", *common, "--connect", plan.endpoint(site), "--id", str(i),
                                       *logging])
        svc["depends_on"] = [site.router, *(name for name, _ in observers)]
        out[f"agent-{i}"] = secured(svc, f"agent-{i}")
    return out


def issue_credentials(plan: Plan, scenario, directory: Path) -> None:
    """The CA, a certificate per identity and per site router (its service name as the name
    clients dial), and each router's configuration with the paths its container sees."""
    from dgvf.runtime import security

    routers = [s.router for s in plan.sites]
    names = [i for i in security.identities(scenario) if i != "router"] + routers
    security.issue(directory, names, {r: [r] for r in routers})
    for site in plan.sites:
        connect = [] if site is plan.home else [plan.endpoint(plan.home)]
        cfg = security.router_config(scenario, security.Credentials(Path(CREDS_MOUNT), site.router),
                                     [f"tls/0.0.0.0:{ROUTER_PORT}"], connect, routers)
        (directory / f"{site.router}.json5").write_text(json.dumps(cfg, indent=2) + "\n")


def document(plan: Plan) -> dict:
    nets = {s.network: {} for s in plan.sites}
    if len(plan.sites) > 1:
        nets[WAN] = {}
    return {"services": services(plan), "networks": nets}


def _yaml(value, indent: int) -> list[str]:
    """Block mappings; lists and scalars in flow style as JSON (which YAML reads as is)."""
    pad = "  " * indent
    lines = []
    for key, v in value.items():
        if isinstance(v, dict) and v:
            lines.append(f"{pad}{key}:")
            lines += _yaml(v, indent + 1)
        else:
            lines.append(f"{pad}{key}: {json.dumps(v)}")
    return lines


def render(plan: Plan, origin: str) -> str:
    """The compose file's text; ``origin`` is the command that wrote it."""
    head = ["# Generated by", f"#   {origin}",
            "# Do not edit by hand: tests/test_containers.py checks that deploy/docker-compose.yml is what",
            "# the generator writes. `dgvf up` builds the images, starts this, follows it, prints the",
            "# summary and removes everything. By hand, once the images exist (`dgvf up --build-only`):",
            "#   docker-compose -f FILE up --exit-code-from monitor; docker-compose -f FILE down",
            "# The monitor writes its summary and recording into $DGVF_OUT (default ./out), the recorder",
            "# the run's messages (run.mcap, run.ros2.mcap).",
            f"# Sites: {'; '.join(f'{s.name}: robots ' + ','.join(map(str, s.robots)) for s in plan.sites)}."]
    if plan.secure:
        head.append(f"# A closed network: each service mounts the CA and its own key from ./{CREDENTIALS}/.")
    return "\n".join(head + _yaml(document(plan), 0)) + "\n"
