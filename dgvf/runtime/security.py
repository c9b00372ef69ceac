"""A closed network for one swarm: a CA, a certificate per process, and a router configuration
whose access control (default deny) follows the scenario.

Every process has one identity, the common name of its certificate: ``router``, ``launcher``,
``monitor``, ``recorder``, ``target``, ``commander``, ``plant`` and ``agent-<i>``. The router accepts only clients whose
certificate the swarm's CA signed (mutual TLS), and then lets each identity do only its job:

| identity   | may put / declare                                  | may hear                          |
|------------|----------------------------------------------------|-----------------------------------|
| agent-i    | agent/i/** (coord, state, stats), alive/agent/i    | its in-neighbours' coord, the     |
|            | robot/i/cmd; queries the epoch and config          | target's pose and parameter,      |
|            |                                                    | robot/i/{pose,sensed}, command    |
| target     | target/<name>/**, alive/target/<name>              | the epoch reply                   |
| monitor    | alive/monitor/monitor (it is listening)            | everything of the swarm           |
| recorder   | alive/recorder/recorder                            | everything of the swarm           |
| launcher   | the epoch reply, events, the config reply          | liveliness, the epoch query,      |
|            |                                                    | command, the config query         |
| commander  | command; queries config                            | the config reply                  |
| plant      | robot/*/pose, robot/*/sensed, plant/status,        | robot/*/cmd, the epoch reply      |
|            | alive/plant                                        |                                   |

With `plant.format` a ROS 2 layout, a robot's pose and command keys are the ROS 2 topics' keys
(dgvf.runtime.robot_io: rmw_zenoh's or zenoh-bridge-ros2dds's) instead of robot/i/{pose,cmd},
and the plant identity (the stand-in, or a real robot's bridge presenting that certificate)
also gets, with rmw_zenoh, its graph (liveliness on ``@ros2_lv/<domain>/**``).

Zenoh checks access control at the router, per message kind and direction: ``ingress`` is what
a client sends in, ``egress`` what the router delivers to it. Hearing a key needs the ingress
subscriber declaration and the egress delivery of the puts; and a declared publisher sends only
to subscribers it has been told of, so publishing needs the egress of subscriber declarations on
its own keys (likewise queryables for a query). Peers that link to each other directly bypass
a router's access control, so a secure swarm is clients of routers only.

Key files: ``ca.crt`` (+ ``ca.key``, which only this command needs), ``<identity>.crt`` and
``<identity>.key`` (EC P-256, PKCS#8), and ``router.json5``, the router's configuration (the
Python router, `dgvf router --config`, and zenohd, `zenohd -c`, both read it).
"""

from __future__ import annotations

import datetime
import ipaddress
import json
from dataclasses import dataclass
from pathlib import Path

from dgvf.core.scenario import Scenario
from dgvf.runtime.net import TX_QUEUE
from dgvf.runtime.protocol import Keys
from dgvf.runtime.robot_io import RobotIO

CA_NAME = "dgvf swarm CA"
ROLES = ("router", "launcher", "monitor", "recorder", "target", "commander", "plant")


def identities(s: Scenario) -> list[str]:
    """Every identity of a swarm: the fixed roles and one per robot."""
    return [*ROLES, *(agent_identity(i) for i in range(s.count))]


def agent_identity(i: int) -> str:
    return f"agent-{i}"


@dataclass(frozen=True)
class Credentials:
    """The key files of one identity in a credentials directory."""

    directory: Path
    identity: str

    @property
    def ca(self) -> Path:
        return self.directory / "ca.crt"

    @property
    def certificate(self) -> Path:
        return self.directory / f"{self.identity}.crt"

    @property
    def key(self) -> Path:
        return self.directory / f"{self.identity}.key"

    def check(self) -> None:
        """Fail early, naming the missing file (Zenoh's own error does not)."""
        for p in (self.ca, self.certificate, self.key):
            if not p.is_file():
                raise SystemExit(f"error: credentials for {self.identity!r}: {p} is missing "
                                 f"(make them with `dgvf credentials SCENARIO --out {self.directory}`)")

    def client_tls(self) -> dict:
        """transport/link/tls of a client presenting this identity (mutual TLS)."""
        return {"root_ca_certificate": str(self.ca), "enable_mtls": True,
                "connect_private_key": str(self.key), "connect_certificate": str(self.certificate)}

    def router_tls(self) -> dict:
        return {"root_ca_certificate": str(self.ca), "enable_mtls": True,
                "listen_private_key": str(self.key), "listen_certificate": str(self.certificate),
                "connect_private_key": str(self.key), "connect_certificate": str(self.certificate)}


# --- certificates ----------------------------------------------------------------------------------

def _key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _write_key(key, path: Path) -> None:
    from cryptography.hazmat.primitives import serialization

    path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()))
    path.chmod(0o600)


def _load_key(path: Path):
    from cryptography.hazmat.primitives import serialization

    return serialization.load_pem_private_key(path.read_bytes(), password=None)


def _certificate(subject: str, key, issuer_name, issuer_key, ca: bool, hosts: list[str] = ()):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)])
    b = (x509.CertificateBuilder().subject_name(name).issuer_name(issuer_name or name)
         .public_key(key.public_key()).serial_number(x509.random_serial_number())
         .not_valid_before(now - datetime.timedelta(minutes=5))
         .not_valid_after(now + datetime.timedelta(days=3650 if ca else 825))
         .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
    if ca:
        b = b.add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                          content_commitment=False, key_encipherment=False,
                                          data_encipherment=False, key_agreement=False,
                                          encipher_only=False, decipher_only=False), critical=True)
    else:
        b = b.add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                   ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        sans = []
        for h in hosts:
            try:
                sans.append(x509.IPAddress(ipaddress.ip_address(h)))
            except ValueError:
                sans.append(x509.DNSName(h))
        if sans:
            b = b.add_extension(x509.SubjectAlternativeName(sans), critical=False)
    return b.sign(issuer_key, hashes.SHA256())


def issue(directory: Path, names: list[str], router_hosts: dict[str, list[str]]) -> list[Path]:
    """Write a CA (kept if it exists, so certificates can be added to a running swarm) and a
    certificate per name; routers get subject alternative names for the hosts clients dial."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    directory.mkdir(parents=True, exist_ok=True)
    ca_crt, ca_key = directory / "ca.crt", directory / "ca.key"
    if ca_crt.exists() and ca_key.exists():
        ca = x509.load_pem_x509_certificate(ca_crt.read_bytes())
        key = _load_key(ca_key)
    else:
        key = _key()
        ca = _certificate(CA_NAME, key, None, key, ca=True)
        _write_key(key, ca_key)
        ca_crt.write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    written = [ca_crt]
    for name in names:
        k = _key()
        cert = _certificate(name, k, ca.subject, key, ca=False, hosts=router_hosts.get(name, ()))
        _write_key(k, directory / f"{name}.key")
        (directory / f"{name}.crt").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        written.append(directory / f"{name}.crt")
    return written


# --- access control ----------------------------------------------------------------------------------

def _rule(rid: str, flow: str, messages: list[str], keys: list[str]) -> dict:
    return {"id": rid, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys}


def access_control(s: Scenario, routers: list[str] = ("router",)) -> dict:
    """The router's access_control section: default deny, one policy per identity."""
    k = Keys(s.name)
    swarm = f"dgvf/{s.name}/**"
    rules, subjects, policies = [], [], []

    def grant(identity: str, *granted: dict) -> None:
        subjects.append({"id": identity, "cert_common_names": [identity]})
        rules.extend(granted)
        policies.append({"rules": [r["id"] for r in granted], "subjects": [identity]})

    target = s.spec.target.name if s.spec.target is not None else None
    epoch_client = [_rule("{}-epoch-ask", "ingress", ["query"], [k.epoch]),
                    _rule("{}-epoch-answer", "egress", ["reply", "declare_queryable"], [k.epoch])]
    # the latest reconfiguration, asked by an agent at its start and by the commander
    config_client = [_rule("{}-config-ask", "ingress", ["query"], [k.config]),
                     _rule("{}-config-answer", "egress", ["reply", "declare_queryable"], [k.config])]
    # the robots' pose and command keys, in the scenario's format
    robots = [RobotIO(s, i) for i in range(s.count)]
    ros = s.spec.plant.format != "dgvf"
    for i in range(s.count):
        me = agent_identity(i)
        hears = [k.coord(j) for j in s.graph.neighbours[i]] + [k.command]
        if target is not None:
            hears += [k.pose(target), k.leader(target)]
        hears += [robots[i].pose_key, k.robot_sensed(i)]
        mine = [f"dgvf/{s.name}/agent/{i}/**", robots[i].cmd_key]
        own = [*epoch_client, *config_client,
               _rule("{}-put", "ingress", ["put"], mine),
               _rule("{}-heard-by", "egress", ["declare_subscriber"], mine),
               _rule("{}-alive", "ingress", ["liveliness_token"], [k.alive("agent", i)]),
               _rule("{}-listen", "ingress", ["declare_subscriber"], hears),
               _rule("{}-hear", "egress", ["put"], hears)]
        grant(me, *({**r, "id": r["id"].format(me)} for r in own))
    if target is not None:
        grant("target", *({**r, "id": r["id"].format("target")} for r in [
            *epoch_client,
            _rule("{}-put", "ingress", ["put"], [f"dgvf/{s.name}/target/{target}/**"]),
            _rule("{}-heard-by", "egress", ["declare_subscriber"], [f"dgvf/{s.name}/target/{target}/**"]),
            _rule("{}-alive", "ingress", ["liveliness_token"], [k.alive("target", target)])]))
    observe = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
    for observer in ("monitor", "recorder"):
        grant(observer,
              _rule(f"{observer}-observe", "ingress", [*observe, "query"], [swarm]),
              _rule(f"{observer}-alive", "ingress", ["liveliness_token"], [k.alive(observer, observer)]),
              _rule(f"{observer}-hear", "egress", ["put", "liveliness_token", "reply"], [swarm]))
    grant("launcher",
          _rule("launcher-observe", "ingress", observe, [k.alive_all]),
          _rule("launcher-hear", "egress", ["liveliness_token", "reply"], [k.alive_all]),
          _rule("launcher-epoch", "ingress", ["declare_queryable", "reply"], [k.epoch]),
          _rule("launcher-epoch-asked", "egress", ["query"], [k.epoch]),
          _rule("launcher-events", "ingress", ["put"], [k.events]),
          _rule("launcher-heard-by", "egress", ["declare_subscriber"], [k.events]),
          _rule("launcher-config", "ingress", ["declare_queryable", "reply"], [k.config]),
          _rule("launcher-config-asked", "egress", ["query"], [k.config]),
          _rule("launcher-commands", "ingress", ["declare_subscriber"], [k.command]),
          _rule("launcher-commands-heard", "egress", ["put"], [k.command]))
    # the only identity that may change the fleet's formation (dgvf.runtime.command)
    grant("commander", _rule("commander-put", "ingress", ["put"], [k.command]),
          _rule("commander-heard-by", "egress", ["declare_subscriber"], [k.command]),
          *({**r, "id": r["id"].format("commander")} for r in config_client))
    poses = [r.pose_key for r in robots] if ros else [f"dgvf/{s.name}/robot/*/pose"]
    commands = [r.cmd_key for r in robots] if ros else [f"dgvf/{s.name}/robot/*/cmd"]
    sensed = [f"dgvf/{s.name}/robot/*/sensed", k.plant_status]   # and the plant's account for the monitor
    # rmw_zenoh's graph (liveliness tokens); zenoh-bridge-ros2dds keeps the ROS graph in DDS
    graph = [f"@ros2_lv/{s.spec.plant.domain_id}/**"] if s.spec.plant.format == "rmw_zenoh" else []
    grant("plant",
          *({**r, "id": r["id"].format("plant")} for r in epoch_client),
          _rule("plant-put", "ingress", ["put"], [*poses, *sensed]),
          _rule("plant-heard-by", "egress", ["declare_subscriber"], [*poses, *sensed]),
          _rule("plant-alive", "ingress", ["liveliness_token"], [k.alive("plant", "plant")]),
          _rule("plant-listen", "ingress", ["declare_subscriber"], commands),
          _rule("plant-hear", "egress", ["put"], commands),
          *([_rule("plant-ros-graph-in", "ingress", ["liveliness_token", "declare_liveliness_subscriber",
                                                     "liveliness_query"], graph),
             _rule("plant-ros-graph-out", "egress", ["liveliness_token", "reply"], graph)] if graph else []))
    # Routers of other sites relay everything of the swarm in both directions.
    everything = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                  "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
    relayed = [swarm, *(poses + commands + graph if ros else [])]
    for r in routers:
        grant(r, _rule(f"{r}-relay-in", "ingress", everything, relayed),
              _rule(f"{r}-relay-out", "egress", everything, relayed))
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def router_config(s: Scenario, credentials: Credentials, listen: list[str], connect: list[str] = (),
                  routers: list[str] = ("router",)) -> dict:
    """A router configuration: mutual TLS only, multicast and gossip off, the swarm's ACL."""
    return {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        # the queue of dgvf's own sessions (dgvf.runtime.net.TX_QUEUE): with Zenoh's default of 2
        # batches the router dropped a few messages a second towards the recorder in a 5-robot run
        "transport": {"link": {"protocols": ["tls"], "tls": credentials.router_tls(),
                               "tx": {"queue": {"size": dict(TX_QUEUE)}}}},
        "access_control": access_control(s, routers),
    }


def make(s: Scenario, directory: Path, router_hosts: list[str], listen: list[str]) -> list[Path]:
    """`dgvf credentials`: every identity's certificate and the router's configuration."""
    written = issue(directory, identities(s), {"router": router_hosts})
    cfg = router_config(s, Credentials(directory, "router"), listen)
    path = directory / "router.json5"
    path.write_text(json.dumps(cfg, indent=2) + "\n")
    return [*written, path]
