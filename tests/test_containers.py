"""Containers (`dgvf up`): the generator, sites, the fault schedule, and real runs in Docker.

The tests that need Docker run real images, containers, routers and faults. They are skipped
only where `docker` is not installed, and fail where it is installed but does not work.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import threading
import tomllib
import uuid
from dataclasses import dataclass
from pathlib import Path

import msgspec
import pytest
from runtime_helpers import DGVF, processes_with, run_env, wait_until

from dgvf.core.scenario import ScenarioError, load
from dgvf.runtime import protocol as P
from dgvf.runtime.containers import chaos, compose, recovery
from dgvf.runtime.containers import docker as dk
from dgvf.runtime.containers import images as im
from dgvf.runtime.containers.driver import cut_sites, steps
from dgvf.runtime.containers.project import Deployment
from dgvf.runtime.containers.scenario import prepare, to_toml
from dgvf.runtime.containers.up import Options, plan_for, write

ROOT = Path(__file__).resolve().parents[1]
BUILTIN = ROOT / "dgvf" / "core" / "scenarios" / "paper-experiment-circle.toml"

SCHEDULE = """
[[faults.schedule]]
kind = "kill"
at = 15.0
duration = 5.0
robots = [2]

[[faults.schedule]]
kind = "partition"
at = 35.0
duration = 10.0
groups = [[0, 1, 2], [3, 4]]
"""


def generate(tmp_path: Path, scenario: str, **opts) -> tuple[compose.Plan, Path]:
    o = Options(scenario=scenario, **opts)
    cache = tmp_path / "cache"
    prepared = prepare(scenario, o.all_overrides(), cache_dir=cache)
    plan = plan_for(prepared, o, cache)
    return plan, write(plan, prepared, cache, tmp_path, "docker-compose.yml", "test")


# --- the generator ---------------------------------------------------------------------------

def test_the_checked_in_compose_file_is_what_the_generator_writes(tmp_path):
    out = tmp_path / "deploy" / "docker-compose.yml"
    proc = subprocess.run([*DGVF, "up", "paper-experiment-circle", "--write-compose", str(out)],
                          capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == f"compose file: {out}"
    mine = out.read_text().replace(str(out), "deploy/docker-compose.yml")
    assert mine == (ROOT / "deploy" / "docker-compose.yml").read_text(), \
        "regenerate: dgvf up paper-experiment-circle --write-compose deploy/docker-compose.yml"
    assert sorted(p.name for p in out.parent.iterdir()) == ["docker-compose.yml"]  # nothing else to mount


def test_one_site_has_a_router_barrier_target_monitor_and_an_agent_per_robot(tmp_path):
    plan, path = generate(tmp_path, "paper-experiment-circle")
    services = compose.services(plan)
    assert list(services) == ["router-a", "barrier", "target", "monitor", "recorder",
                              *(f"agent-{i}" for i in range(5))]
    assert services["router-a"]["image"].endswith("dgvf-zenohd:latest}")
    assert "--connect" not in services["router-a"]["command"]
    assert services["monitor"]["volumes"] == ["${DGVF_OUT:-./out}:/out"]
    assert services["monitor"]["user"] == "${DGVF_USER:-0:0}"
    assert services["monitor"]["command"][-6:] == ["--until", "60", "--record", "/out/recording.rrd",
                                                   "--summary", "/out/summary.json"]
    # the recorder, in the monitor's image, writes the run's messages beside the summary
    recorder = services["recorder"]
    assert recorder["image"] == services["monitor"]["image"] and recorder["volumes"] == services["monitor"]["volumes"]
    assert recorder["command"][0] == "record"
    assert recorder["command"][-4:] == ["--until", "60", "--out", "/out/run.mcap"]
    assert "--recorder" in services["barrier"]["command"]   # the start waits for it
    for i in range(5):
        cmd = services[f"agent-{i}"]["command"]
        assert cmd[:3] == ["agent", "--scenario", "paper-experiment-circle"]
        assert cmd[cmd.index("--connect") + 1] == "tcp/router-a:7447" and cmd[-3:] == ["--id", str(i), "--log-inputs"]
        assert "--epoch" not in cmd  # the barrier gives the epoch
        assert "recorder" in services[f"agent-{i}"]["depends_on"]
    quiet = compose.services(dataclasses.replace(plan, mcap=False))   # dgvf up --no-mcap
    assert "recorder" not in quiet and "--recorder" not in quiet["barrier"]["command"]
    assert all("--log-inputs" not in quiet[f"agent-{i}"]["command"] for i in range(5))
    tool = dk.compose_tool()
    ok = subprocess.run([*tool, "-f", str(path), "config", "-q"], capture_output=True, text=True) if tool else None
    assert ok is None or ok.returncode == 0, ok.stderr


def test_the_compose_plugin_stands_in_where_docker_compose_is_missing(tmp_path, monkeypatch):
    """docker-compose 1.29 where it is installed; else `docker compose` (v2) if docker has it."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    docker = bin_dir / "docker"
    docker.write_text('#!/bin/sh\n[ "$1 $2" = "compose version" ] && echo "Docker Compose version v2.29.7" '
                      '&& exit 0\nexit 1\n')
    docker.chmod(0o755)
    monkeypatch.setenv("PATH", str(bin_dir))
    assert dk.compose_tool() == ["docker", "compose", "--ansi", "never"]
    legacy = bin_dir / "docker-compose"
    legacy.write_text("#!/bin/sh\nexit 0\n")
    legacy.chmod(0o755)
    assert dk.compose_tool() == ["docker-compose", "--no-ansi"]
    legacy.unlink()
    docker.write_text("#!/bin/sh\nexit 1\n")   # a docker without the plugin
    assert dk.compose_tool() is None


def test_two_sites_link_their_routers_and_each_robot_uses_its_own_sites_router(tmp_path):
    plan, _ = generate(tmp_path, "paper-experiment-circle", sites=2)
    assert [(s.name, s.robots) for s in plan.sites] == [("a", (0, 1, 2)), ("b", (3, 4))]
    doc = compose.document(plan)
    svc = doc["services"]
    assert set(doc["networks"]) == {"site-a", "site-b", "wan"}
    assert svc["router-a"]["networks"] == ["site-a", "wan"] and svc["router-b"]["networks"] == ["site-b", "wan"]
    cmd = svc["router-b"]["command"]
    assert cmd[cmd.index("--connect") + 1] == "tcp/router-a:7447"
    assert "--no-multicast-scouting" in cmd
    for i, site in ((0, "a"), (2, "a"), (3, "b"), (4, "b")):
        agent = svc[f"agent-{i}"]
        assert agent["networks"] == [f"site-{site}"]
        assert agent["command"][agent["command"].index("--connect") + 1] == f"tcp/router-{site}:7447"
    for role in ("barrier", "target", "monitor"):
        assert svc[role]["networks"] == ["site-a"]


def test_secure_every_service_mounts_only_its_own_key_and_every_endpoint_is_tls(tmp_path):
    from cryptography import x509

    plan, path = generate(tmp_path, "paper-experiment-circle", sites=2, secure=True)
    svc = compose.services(plan)
    creds = path.parent / "credentials"
    identity = {"barrier": "launcher", "target": "target", "monitor": "monitor", "recorder": "recorder",
                "router-a": "router-a",
                "router-b": "router-b", **{f"agent-{i}": f"agent-{i}" for i in range(5)}}
    assert set(svc) == set(identity)
    for name, me in identity.items():
        mounted = {v.split(":")[1]: v for v in svc[name].get("volumes", []) if ":/creds/" in v}
        own = {"/creds/ca.crt", f"/creds/{me}.crt", f"/creds/{me}.key"}
        if name.startswith("router-"):
            own.add(f"/creds/{name}.json5")
            assert svc[name]["command"] == ["-c", f"/creds/{name}.json5"]
        else:
            cmd = svc[name]["command"]
            assert cmd[cmd.index("--credentials") + 1] == "/creds"
            assert cmd[cmd.index("--connect") + 1].startswith("tls/router-")
        assert set(mounted) == own, name  # per file, read-only: never the folder, never another's key
        for v in mounted.values():
            host, _, mode = v.split(":")
            assert mode == "ro" and host.startswith("./credentials/") and (path.parent / host).is_file()
    for key in creds.glob("*.key"):
        assert key.stat().st_mode & 0o777 == 0o600 and key.stat().st_uid == os.getuid()  # the monitor's user
    for site, connect in (("a", []), ("b", ["tls/router-a:7447"])):
        cfg = json.loads((creds / f"router-{site}.json5").read_text())
        assert cfg["listen"]["endpoints"] == ["tls/0.0.0.0:7447"] and cfg["connect"]["endpoints"] == connect
        assert cfg["transport"]["link"]["protocols"] == ["tls"]
        assert {v for k, v in cfg["transport"]["link"]["tls"].items() if k != "enable_mtls"} == \
            {"/creds/ca.crt", f"/creds/router-{site}.crt", f"/creds/router-{site}.key"}  # the container's paths
        acl = cfg["access_control"]
        assert acl["default_permission"] == "deny"
        assert {"router-a", "router-b"} <= {s["id"] for s in acl["subjects"]}  # they relay for each other
        cert = x509.load_pem_x509_certificate((creds / f"router-{site}.crt").read_bytes())
        sans = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert sans.get_values_for_type(x509.DNSName) == [f"router-{site}"]  # the name clients dial
    assert "# A closed network: each service mounts the CA and its own key from ./credentials/." in path.read_text()
    tool = dk.compose_tool()
    ok = subprocess.run([*tool, "-f", str(path), "config", "-q"], capture_output=True, text=True) if tool else None
    assert ok is None or ok.returncode == 0, ok.stderr


def test_sites_split_in_near_equal_parts_or_by_explicit_lists():
    assert [s.robots for s in compose.split(5, 2)] == [(0, 1, 2), (3, 4)]
    assert [s.robots for s in compose.split(7, 3)] == [(0, 1, 2), (3, 4), (5, 6)]
    explicit = compose.split(5, explicit={"b": [1, 4]})
    assert [(s.name, s.robots) for s in explicit] == [("a", (0, 2, 3)), ("b", (1, 4))]
    with pytest.raises(compose.SiteError, match="--sites 6: between 1 and 5"):
        compose.split(5, 6)
    with pytest.raises(compose.SiteError, match="no robot 9"):
        compose.split(5, explicit={"b": [9]})
    with pytest.raises(compose.SiteError, match="robot 1 is already in site b"):
        compose.split(5, explicit={"b": [1], "c": [1]})
    with pytest.raises(compose.SiteError, match="site a has no robots"):
        compose.split(2, explicit={"b": [0, 1]})


def test_bad_sites_exit_2_with_the_option_named():
    proc = subprocess.run([*DGVF, "up", "paper-experiment-circle", "--site", "b=7",
                           "--write-compose", "/dev/null"], capture_output=True, text=True)
    assert proc.returncode == 2 and "--site b=...: no robot 7" in proc.stderr


def test_a_folder_that_is_not_a_run_is_never_replaced(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    proc = subprocess.run([*DGVF, "up", "paper-experiment-circle", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "is not the results of a run" in proc.stderr
    assert (tmp_path / "notes.txt").read_text() == "mine"


# --- the scenario the containers read, and its schedule ---------------------------------------

def test_the_schedule_is_parsed_and_the_containers_get_the_scenario_without_it(tmp_path):
    user = tmp_path / "user" / "circle.toml"
    user.parent.mkdir()
    user.write_text(BUILTIN.read_text() + SCHEDULE)
    assert len(load(user).spec.faults.schedule) == 2  # the schema validates it, like `dgvf run`
    prepared = prepare(str(user))  # acted out from outside: the containers' copy has none
    kill, part = prepared.schedule
    assert (kill.kind, kill.at, kill.duration, kill.robots, kill.heals_at) == ("kill", 15.0, 5.0, (2,), 20.0)
    assert (part.kind, part.groups, part.key) == ("partition", ((0, 1, 2), (3, 4)), "faults.schedule[1]")
    copy = tomllib.loads(prepared.stripped_text)
    assert copy == tomllib.loads(BUILTIN.read_text())  # all else kept, value for value
    assert load(BUILTIN).spec == prepared.scenario.spec
    plan, path = generate(tmp_path / "run", str(user))
    agent = compose.services(plan)["agent-0"]
    assert agent["command"][:3] == ["agent", "--scenario", "/scenario/circle.toml"]
    assert agent["volumes"] == [f"{user.parent}:/scenario:ro", "./scenario/circle.toml:/scenario/circle.toml:ro"]
    assert tomllib.loads((path.parent / "scenario" / "circle.toml").read_text()) == copy


def test_the_toml_writer_keeps_every_value():
    raw = {"name": "a \"quoted\" ñame", "x": 1, "y": -2.5e-300, "z": [1.0, float("inf")], "b": True,
           "t": {"inner": {"deep": "v", "list": [{"k": 1}]}, "weird key": 3}, "e": {}}
    back = tomllib.loads(to_toml(raw))
    assert back == raw


def test_expression_derivatives_are_computed_on_the_host_and_mounted(tmp_path):
    user = tmp_path / "petals.toml"
    user.write_text("""name = "petals"
dimension = 2
duration = 20.0
[[groups]]
name = "r"
count = 3
orbit = { type = "polar", r = "0.3*(1 + 0.2*cos(3*s))" }
w2_offset = "2*pi*i/3"
[speeds]
w2 = 0.5
[interception]
curve = { type = "line", direction = [1.0, 0.0] }
[graph]
type = "ring"
""")
    plan, path = generate(tmp_path / "run", str(user))
    cached = list((path.parent / "cache" / "expressions").glob("*.json"))
    assert len(cached) == 1 and json.loads(cached[0].read_text())["text"] == "0.3*(1 + 0.2*cos(3*s))"
    assert "./cache:/var/cache/dgvf:ro" in compose.services(plan)["agent-0"]["volumes"]


@pytest.mark.parametrize("entry, key, message", [
    ('kind = "explode"\nat = 1.0', "faults.schedule[0].kind", "expected one of: partition"),
    ('kind = "kill"\nrobots = [1]', "faults.schedule[0]", "missing required field `at`"),
    ('kind = "kill"\nat = -1.0\nrobots = [1]', "faults.schedule[0].at", ">= 0.0"),
    ('kind = "kill"\nat = 1.0\nduration = 0.0\nrobots = [1]', "faults.schedule[0].duration", "> 0.0"),
    ('kind = "pause"\nat = 1.0\nrobots = [5]', "faults.schedule[0].robots", "robot 5 does not exist"),
    ('kind = "isolate"\nat = 1.0', "faults.schedule[0]", "missing required field `robots`"),
    ('kind = "partition"\nat = 1.0\ngroups = [[0, 1], [1, 2]]', "faults.schedule[0].groups[1]", "in two groups"),
    ('kind = "link"\nat = 1.0\nto = [1]\nloss = { percent = 120 }', "faults.schedule[0].loss.percent", "<= 100"),
    ('kind = "link"\nat = 1.0\nto = [1]\ndelay = { time_ms = 50.0 }', "faults.schedule[0].loss", "needs loss"),
    ('kind = "router_restart"\nat = 1.0\nsite = 2', "faults.schedule[0].site", "str"),
])
def test_schedule_errors_name_the_file_and_the_key(tmp_path, entry, key, message):
    user = tmp_path / "bad.toml"
    user.write_text(BUILTIN.read_text() + "\n[[faults.schedule]]\n" + entry + "\n")
    with pytest.raises(ScenarioError) as e:
        prepare(str(user))
    assert e.value.source == str(user) and e.value.key == key and message in e.value.message


def test_an_external_plant_gets_a_plant_container_and_a_physics_plant_its_own_image(tmp_path):
    """`dgvf up --plant external` adds `dgvf plant` in site a on the robot image, `--plant mujoco`
    on the plant image (MuJoCo is in no other); the barrier waits for it too."""
    plan, _ = generate(tmp_path / "k", "paper-experiment-circle", plant="external")
    services = compose.services(plan)
    assert services["plant"]["image"] == services["agent-0"]["image"]
    assert services["plant"]["command"][:3] == ["plant", "--scenario", "paper-experiment-circle"]
    assert "--plant" in services["barrier"]["command"]
    plan, _ = generate(tmp_path / "m", "safety-head-on", plant="mujoco", sites=2)
    services = compose.services(plan)
    assert services["plant"]["image"] == "${DGVF_PLANT_IMAGE:-dgvf-plant:latest}"
    assert services["plant"]["networks"] == ["site-a"]
    cmd = services["plant"]["command"]
    assert "plant.engine=mujoco" in cmd and "plant.engine=mujoco" in services["agent-1"]["command"]
    assert "plant" not in compose.services(generate(tmp_path / "i", "paper-experiment-circle")[0])


def test_faults_containers_cannot_act_out_are_refused_before_anything_starts(tmp_path):
    user = tmp_path / "p.toml"
    user.write_text(BUILTIN.read_text() + SCHEDULE)
    prepared = prepare(str(user))
    one = plan_for(prepared, Options(scenario=str(user)), tmp_path)
    with pytest.raises(ScenarioError, match="this run has one site"):
        steps(prepared.schedule, Deployment("p", one), str(user))
    two = plan_for(prepared, Options(scenario=str(user), sites=2), tmp_path)
    timeline = steps(prepared.schedule, Deployment("p", two), str(user))
    assert [(s.t, s.heal, s.fault.kind) for s in timeline] == [
        (15.0, False, "kill"), (20.0, True, "kill"), (35.0, False, "partition"), (45.0, True, "partition")]
    assert [s.name for s in cut_sites(prepared.schedule[1], two, "x")] == ["b"]
    split = prepared.schedule[1].__class__(index=0, kind="partition", at=1.0, groups=((0, 1), (2, 3, 4)))
    with pytest.raises(ScenarioError, match="splits a site"):
        cut_sites(split, two, "x")
    three = plan_for(prepared, Options(scenario=str(user), sites=3), tmp_path)
    both = split.__class__(index=0, kind="partition", at=1.0, groups=((0, 1),))
    with pytest.raises(ScenarioError, match="spans sites"):
        cut_sites(both, three, "x")  # b and c together without a: their routers meet only at a's


def test_container_requirements_pin_what_pyproject_pins():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    pins = {re.split(r"[<>=!~ ]", d, maxsplit=1)[0]: d.replace(" ", "") for d in deps}
    deps += tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["physics"]
    pins = {re.split(r"[<>=!~ ]", d, maxsplit=1)[0]: d.replace(" ", "") for d in deps}
    for name in ("requirements-robot.txt", "requirements-monitor.txt", "requirements-plant.txt"):
        for line in (ROOT / "deploy" / name).read_text().splitlines():
            line = line.split("#")[0].strip()
            if line and not line.startswith("-r"):
                package = re.split(r"[<>=!~ ]", line, maxsplit=1)[0]
                assert pins.get(package) == line, f"deploy/{name}: {line}, pyproject.toml: {pins.get(package)}"


# --- with Docker -----------------------------------------------------------------------------

@pytest.fixture(scope="session")
def docker_ready():
    problem = dk.problem()
    if problem == "docker is not installed":
        pytest.skip("docker is not installed: no container tests on this machine")
    if problem:
        pytest.fail(f"docker is here but not usable: {problem}")


def docker_test(f):
    """Containers in wall-clock time; the first test that needs the images pays for building them
    (minutes on a fresh machine), hence the long timeout."""
    return pytest.mark.fleet(pytest.mark.timeout(2400)(f))


@pytest.fixture(scope="session")
def images(docker_ready):
    """Every image, built if missing (cold: base ~1.5 min, images ~2 min, zenohd ~6 min with cargo)."""
    return im.ensure_images(lambda text: print(f"images: {text}", flush=True))


@docker_test
def test_the_robot_image_is_lean_and_the_monitor_image_records(images):
    sizes = {tag: dk.image_size(tag) / 1e6 for tag in (images.robot, images.monitor, images.router)}
    print(f"image sizes (MB): {sizes}")
    assert sizes[images.robot] < 500 and sizes[images.router] < 500
    probe = ("import importlib.util as u, shutil\n"
             "print(*[n for n in ('numpy', 'sympy', 'matplotlib', 'rich', 'rerun', 'mujoco', 'numba', 'pip',"
             " 'setuptools')"
             " if u.find_spec(n)], *[c for c in ('gcc', 'cc', 'pip') if shutil.which(c)])\n")
    found = dk.docker("run", "--rm", "--entrypoint", "python", images.robot, "-c", probe).split()
    assert found == []  # a robot needs neither numpy, sympy, matplotlib, rich, physics nor a compiler
    found = dk.docker("run", "--rm", "--entrypoint", "python", images.monitor, "-c", probe).split()
    assert sorted(found) == ["numpy", "rerun"]
    assert "zenohd v1.10.2" in dk.docker("run", "--rm", images.router, "--version")


@pytest.fixture
def two_containers(images):
    """A server (TCP and UDP echo on port 9000) and a client on a private network; removed after."""
    label = f"dgvf.test={uuid.uuid4().hex[:8]}"
    net = f"dgvf-test-{label.split('=')[1]}"
    server = ("import socket, threading\n"
              "t = socket.socket(); t.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)\n"
              "t.bind(('', 9000)); t.listen()\n"
              "def serve():\n    while True:\n        t.accept()[0].close()\n"
              "threading.Thread(target=serve, daemon=True).start()\n"
              "u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); u.bind(('', 9000))\n"
              "while True:\n    data, peer = u.recvfrom(64); u.sendto(data, peer)\n")
    dk.docker("network", "create", "--label", label, net)
    made = []
    try:
        for name, code in (("server", server), ("client", "import time; time.sleep(600)")):
            made.append(dk.docker("run", "-d", "--label", label, "--network", net, "--network-alias", name,
                                  "--entrypoint", "python", images.robot, "-c", code).strip())
        yield made[0], made[1], net
    finally:
        for cid in made:
            dk.docker("rm", "-f", cid, check=False)
        dk.docker("network", "rm", net, check=False)
        assert dk.ids("ps", {"dgvf.test": label.split("=")[1]}) == []


def _client(client: str, code: str) -> str:
    return dk.docker("exec", client, "python", "-c", code, check=False).strip()


TCP = ("import socket\ntry:\n    socket.create_connection(('server', 9000), timeout=1).close(); print('ok')\n"
       "except OSError as e:\n    print('fail', e)\n")
def _udp(client: str, n: int) -> int:
    """Datagrams echoed of ``n`` sent, one at a time (50 ms for each reply)."""
    code = ("import socket\ns = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(0.05)\n"
            f"got = 0\nfor k in range({n}):\n    s.sendto(b'x', ('server', 9000))\n"
            "    try:\n        s.recv(64); got += 1\n    except OSError:\n        pass\nprint(got)\n")
    return int(_client(client, code))


@docker_test
def test_real_faults_on_real_containers(two_containers):
    server, client, net = two_containers
    assert wait_until(lambda: _client(client, TCP) == "ok", 20)
    # partition: off the network, then back with the same alias
    names = chaos.disconnect(server, net)
    assert names == ["server"] and _client(client, TCP).startswith("fail")
    chaos.connect(server, net, names)
    assert _client(client, TCP) == "ok"
    # loss: iptables' statistic match in the server's namespace, on what it receives
    assert _udp(client, 100) >= 99
    chaos.add_loss(server, 50.0, "in")
    assert len(chaos.loss_rules(server)) == 1
    got = _udp(client, 400)
    assert 140 <= got <= 260, got  # 200 expected; 6 standard deviations either side
    chaos.remove_loss(server, 50.0, "in")
    assert chaos.loss_rules(server) == [] and _udp(client, 100) >= 99
    # pause freezes the server: nothing is echoed; unpause thaws it
    chaos.pause(server)
    assert chaos.state(server) == "paused" and _udp(client, 20) == 0
    chaos.unpause(server)
    assert chaos.state(server) == "running" and _udp(client, 100) >= 99
    # kill: SIGKILL, exit code 137; start: running again, reachable again
    chaos.kill(server)
    assert wait_until(lambda: chaos.state(server) == "exited", 10)
    assert dk.docker("inspect", "--format", "{{.State.ExitCode}}", server).strip() == "137"
    chaos.start(server)
    assert chaos.state(server) == "running"
    assert wait_until(lambda: _client(client, TCP) == "ok", 20)
    chaos.remove_loss(server, 50.0, "in")  # a new namespace, no rule: nothing to undo


def _project(stderr: str) -> str:
    m = re.search(r"project (dgvf-[0-9a-f]+)", stderr)
    assert m, stderr[-2000:]
    return m.group(1)


def _left(project: str) -> list[str]:
    """Containers and networks of a compose project that still exist."""
    labels = {"com.docker.compose.project": project}
    return dk.ids("ps", labels) + dk.ids("network", labels)


# The container run: two sites (robots 0-2 | 3-4), a closed network (--secure: the routers relay
# through each other's access control), robot 2's container killed at 8 s and started at 11 s
# (from its start pose: containers keep no state file, so it takes up to 12 s to be back), the
# link between the sites cut at 24 s and healed at 30 s.
RUN_SCHEDULE = """
[[faults.schedule]]
kind = "kill"
at = 8.0
duration = 3.0
robots = [2]

[[faults.schedule]]
kind = "partition"
at = 24.0
duration = 6.0
groups = [[0, 1, 2], [3, 4]]
"""

# A stranger on a site's network: the router is reachable, but neither plain TCP nor TLS without
# a certificate of the swarm's CA gets a Zenoh session (mutual TLS), so it can publish nothing.
# The commander's key does get one (the control), yet may not put on an agent's key.
STRANGER = """import json, socket, zenoh
socket.create_connection(("router-a", 7447), timeout=5).close()
print("reachable")
ca = {"root_ca_certificate": "/creds/ca.crt"}
commander = {**ca, "enable_mtls": True, "connect_private_key": "/creds/commander.key",
             "connect_certificate": "/creds/commander.crt"}
for endpoint, tls in (("tcp/router-a:7447", None), ("tls/router-a:7447", ca), ("tls/router-a:7447", commander)):
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if tls:
        c.insert_json5("transport/link/tls", json.dumps(tls))
    try:
        s = zenoh.open(c)
    except zenoh.ZError:
        print(endpoint, "refused")
    else:
        for _ in range(10):
            s.put("dgvf/paper-experiment-circle/agent/0/coord", b"junk")
        print(endpoint, "connected")
        s.close()
"""


@dataclass
class ContainerRun:
    code: int
    stdout: str
    stderr: str
    summary: dict
    out: Path
    stranger: subprocess.CompletedProcess | None
    left: list[str]          # containers and networks of the run still there
    processes: list[int]     # processes of the run still there


@pytest.fixture(scope="module")
def container_run(images, tmp_path_factory) -> ContainerRun:
    """paper-experiment-circle for 40 s in containers with RUN_SCHEDULE, over two sites, --secure;
    while it runs, a container of no service tries site a's router (STRANGER)."""
    tmp = tmp_path_factory.mktemp("containers")
    user = tmp / "circle.toml"
    user.write_text(BUILTIN.read_text() + RUN_SCHEDULE)
    out = tmp / "out"
    env = run_env()
    up = subprocess.Popen([*DGVF, "up", str(user), "--secure", "--sites", "2", "--duration", "40", "--out", str(out)],
                          env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(up.stderr), daemon=True)
    reader.start()
    label = f"dgvf.test={uuid.uuid4().hex[:8]}"
    stranger, stdout = None, ""
    try:
        assert wait_until(lambda: any("agents up" in line for line in err), 180), "".join(err)
        project = _project("".join(err))
        creds = next(tmp.glob("out.partial-*/credentials"))
        mounts = [x for f in ("ca.crt", "commander.crt", "commander.key") for x in ("-v", f"{creds / f}:/creds/{f}:ro")]
        stranger = dk.command(["docker", "run", "--rm", "--label", label, "--network", f"{project}_site-a",
                               *mounts, "--entrypoint", "python", images.robot, "-c", STRANGER],
                              check=False, timeout=60)
        up.wait(300)
        stdout = up.stdout.read()  # a few lines, the summary: they fit in the pipe meanwhile
    finally:
        if up.poll() is None:
            up.send_signal(signal.SIGINT)  # dgvf up removes its containers on an interrupt
            up.wait(120)
        for cid in dk.ids("ps", {"dgvf.test": label.split("=")[1]}):
            dk.docker("rm", "-f", cid, check=False)
        up.stdout.close()
    reader.join(10)
    stderr = "".join(err)
    print(stdout, stderr[-4000:])
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    left = _left(_project(stderr)) + dk.ids("ps", {"dgvf.test": label.split("=")[1]})
    return ContainerRun(up.returncode, stdout, stderr, summary, out, stranger, left, processes_with(env))


@docker_test
def test_two_sites_come_back_within_tolerance_after_a_kill_and_a_cut_link(container_run):
    run = container_run
    summary = run.summary
    assert run.code == 0, run.stderr[-3000:]
    assert summary["robots"] == 5 and summary["containers"]["sites"] == {"a": [0, 1, 2], "b": [3, 4]}
    assert summary["converged_at"] is not None, summary  # within tolerance at the end
    applied = summary["containers"]["faults_applied"]
    assert [(a["key"], a["heal"]) for a in applied] == [
        ("faults.schedule[0]", False), ("faults.schedule[0]", True),
        ("faults.schedule[1]", False), ("faults.schedule[1]", True)]
    for a, t in zip(applied, (8.0, 11.0, 24.0, 30.0), strict=True):
        assert t <= a["t"] < t + 1.0, applied
    assert summary["containers"]["exited_early"] == [] and summary["agents"]["reporting"] == 5
    assert summary["agents"]["restarts"] >= 1  # robot 2 came back
    # the faults are in the data: robot 2 sent nothing while killed; site b reached no one while cut off
    series = recovery.read(run.out / "recording.rrd")
    assert series.back_within(0.0, [8.0], 5e-3, 1e-2, until=8.0) is not None  # converged before the kill
    killed = [series.path[k][2] for k, t in enumerate(series.t) if 9.5 <= t <= 10.5]
    assert killed and all(math.isnan(v) for v in killed), killed
    cut = [series.path[k][3:] for k, t in enumerate(series.t) if 25.5 <= t <= 29.5]
    assert cut and all(math.isnan(v) for row in cut for v in row), cut
    for r in summary["containers"]["recovery"]:
        assert r["back_within_tolerance_at"] is not None, r
        assert r["recovery_s"] < 12.0, r
        assert f"{r['key']}: " in run.stdout and "back within tolerance at t = " in run.stdout
    assert (run.out / "logs" / "agent-2.log").exists() and (run.out / "logs" / "router-b.log").exists()
    assert list(run.out.parent.glob("out.partial-*")) == []


@docker_test
def test_a_closed_network_in_containers_refuses_a_stranger(container_run):
    stranger = container_run.stranger
    assert stranger.stdout.split("\n")[:4] == ["reachable", "tcp/router-a:7447 refused", "tls/router-a:7447 refused",
                                                "tls/router-a:7447 connected"], (stranger.stdout, stranger.stderr)
    # the commander's junk on agent 0's key never reached anyone
    assert container_run.summary["messages"]["rejected"] == 0


@docker_test
def test_a_container_run_logs_its_messages_and_a_robot_replays_from_them(container_run):
    """The recorder's container wrote the run's messages beside the summary; robot 0 (site a,
    never killed, hearing robot 2's two incarnations) replays on them byte for byte."""
    from dgvf.recorder.log import RunLog
    from dgvf.runtime.replay import replay_robot_log

    log = RunLog(container_run.out / "run.mcap")
    assert (container_run.out / "run.ros2.mcap").stat().st_size > 10_000
    assert log.facts["robots"] == 5 and log.epoch is not None and log.facts["scenario_text"]
    coord2 = {msgspec.msgpack.decode(r.payload, type=P.Coord).inc for r in log.messages()
              if r.key == f"dgvf/{log.swarm}/agent/2/coord"}
    assert len(coord2) == 2   # killed and started again
    r = replay_robot_log(log, 0)
    # every tick the same bytes; should the recorder have missed an input robot 0 took (none in the
    # runs here since the routers queue 8 batches), the replay stops there, at least half-way
    assert r.divergence is None and r.unlogged == 0 and r.ticks > 600, r
    assert r.problem is None or ("not in the log" in r.problem and r.compared > 600), r
    assert f"log: {container_run.out / 'run.mcap'}" in container_run.stdout


@docker_test
def test_a_container_run_leaves_nothing_behind(container_run):
    assert container_run.left == [] and container_run.processes == []


@docker_test
def test_robots_with_mass_in_containers(images, tmp_path):
    """`dgvf up safety-head-on --plant mujoco`: the plant container (its own image, built here if
    missing: about 2 minutes on a fresh machine) runs the MuJoCo world; two robots driven into
    each other without the filter collide, and the summary counts it as in `dgvf run`."""
    env = run_env()
    out = tmp_path / "out"
    proc = subprocess.run([*DGVF, "up", "safety-head-on", "--plant", "mujoco", "--duration", "8", "--set",
                           "safety.distance=0", "--out", str(out)], env=env, capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    plant = summary["plant"]
    assert plant["engine"] == "mujoco" and plant["collisions"] >= 1 and plant["seconds_behind"] == 0, plant
    assert plant["collisions_per_pair"] == {"0-1": plant["collisions"]}
    assert "2 robots, poses at 100 Hz" in (out / "logs" / "plant.log").read_text()
    assert _left(_project(proc.stderr)) == [] and processes_with(env) == []


@docker_test
def test_ctrl_c_removes_everything_and_keeps_the_last_complete_results(images, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"complete": true}\n')
    env = run_env()
    up = subprocess.Popen([*DGVF, "up", "paper-experiment-circle", "--out", str(out)], env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(up.stderr), daemon=True)
    reader.start()
    try:
        assert wait_until(lambda: any("agents up" in line for line in err), 180), "".join(err)
        up.send_signal(signal.SIGINT)
        assert up.wait(120) == 130
    finally:
        if up.poll() is None:
            up.kill()
            up.wait()
    reader.join(10)
    text = "".join(err)
    assert "interrupted (SIGINT)" in text
    assert _left(_project(text)) == []
    assert json.loads((out / "summary.json").read_text()) == {"complete": True}
    partial = list(tmp_path.glob("out.partial-*"))
    assert len(partial) == 1 and (partial[0] / "logs" / "monitor.log").exists()
    assert wait_until(lambda: processes_with(env) == [], 10), processes_with(env)


@docker_test
def test_a_failed_start_removes_everything_and_says_why(images, tmp_path):
    env = run_env()
    proc = subprocess.run([*DGVF, "up", "paper-experiment-circle", "--out", str(tmp_path / "out"),
                           "--start-timeout", "0.5"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 1
    assert "the agents did not all come up within 0.5 s" in proc.stderr, proc.stderr
    assert _left(_project(proc.stderr)) == []
    assert not (tmp_path / "out").exists()
    assert processes_with(env) == []
