"""Credentials and access control generated from the scenario (the live checks are in
tests/test_reliability.py: a stranger, a foreign CA, a forger and the monitor against a real router)."""

import json

from cryptography import x509
from cryptography.x509.oid import NameOID

from dgvf.core.scenario import load
from dgvf.runtime import security


def test_every_process_gets_a_certificate_of_the_swarms_ca(tmp_path):
    s = load("paper-experiment-circle")
    written = security.make(s, tmp_path, ["router", "127.0.0.1"], ["tls/0.0.0.0:7447"])
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.crt").read_bytes())
    names = security.identities(s)
    assert names[-5:] == [f"agent-{i}" for i in range(5)] and {"router", "monitor", "launcher"} <= set(names)
    for name in names:
        cert = x509.load_pem_x509_certificate((tmp_path / f"{name}.crt").read_bytes())
        cert.verify_directly_issued_by(ca)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        assert (tmp_path / f"{name}.key").stat().st_mode & 0o777 == 0o600
    router = x509.load_pem_x509_certificate((tmp_path / "router.crt").read_bytes())
    sans = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert sans.get_values_for_type(x509.DNSName) == ["router"]
    assert [str(a) for a in sans.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    cfg = json.loads((tmp_path / "router.json5").read_text())
    assert cfg["transport"]["link"]["protocols"] == ["tls"] and cfg["transport"]["link"]["tls"]["enable_mtls"]
    assert written[-1] == tmp_path / "router.json5"
    # a second call keeps the CA, so certificates can be added to a running swarm
    security.issue(tmp_path, ["agent-9"], {})
    assert x509.load_pem_x509_certificate((tmp_path / "ca.crt").read_bytes()) == ca


def test_access_control_denies_by_default_and_lets_each_identity_do_only_its_job():
    s = load("paper-experiment-circle")
    acl = security.access_control(s)
    assert acl["enabled"] and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    assert len(rules) == len(acl["rules"])  # zenoh refuses the whole ACL over one repeated id
    policy = {p["subjects"][0]: [rules[r] for r in p["rules"]] for p in acl["policies"]}

    def allowed(identity, flow, message):
        return sorted({k for r in policy[identity] if flow in r["flows"] and message in r["messages"]
                       for k in r["key_exprs"]})

    base = "dgvf/paper-experiment-circle"
    assert allowed("agent-2", "ingress", "put") == [f"{base}/agent/2/**", f"{base}/robot/2/cmd"]
    heard = allowed("agent-2", "ingress", "declare_subscriber")
    assert f"{base}/agent/1/coord" in heard and f"{base}/agent/3/coord" in heard
    assert f"{base}/agent/0/coord" not in heard and f"{base}/target/target/pose" in heard  # ring neighbours only
    assert allowed("monitor", "ingress", "put") == [] and allowed("monitor", "ingress", "declare_queryable") == []
    # the recorder hears everything and says only that it is there
    assert allowed("recorder", "ingress", "put") == [] and allowed("recorder", "ingress", "declare_queryable") == []
    assert allowed("recorder", "egress", "put") == [f"{base}/**"]
    assert allowed("recorder", "ingress", "liveliness_token") == [f"{base}/alive/recorder/recorder"]
    assert allowed("target", "ingress", "put") == [f"{base}/target/target/**"]
    assert allowed("launcher", "ingress", "declare_queryable") == [f"{base}/config", f"{base}/epoch"]
    for identity in ("agent-2", "target", "monitor", "commander"):
        assert allowed(identity, "ingress", "declare_queryable") == []  # only the launcher answers the start
    # live reconfiguration: only the commander puts a command; agents and the launcher hear it
    for identity in ("launcher", "monitor", "target", "agent-2"):
        assert f"{base}/command" not in allowed(identity, "ingress", "put")
    assert allowed("commander", "ingress", "put") == [f"{base}/command"]
    assert f"{base}/command" in allowed("agent-2", "egress", "put")
    assert f"{base}/command" in allowed("launcher", "egress", "put")
    assert allowed("commander", "ingress", "query") == allowed("agent-2", "ingress", "query")[:1] == [f"{base}/config"]


def test_ros2_formats_get_the_ros2_topics_keys_in_the_access_control():
    """With plant.format = rmw_zenoh the pose and command travel on ROS 2 keys, outside
    dgvf/<swarm>/**: agent-i may put only its robot's cmd_vel and hear only its robot's pose."""
    from dgvf.runtime.robot_io import RobotIO

    s = load("paper-experiment-circle", ["plant.kind=external", "plant.format=rmw_zenoh"])
    acl = security.access_control(s)
    rules = {r["id"]: r for r in acl["rules"]}
    assert len(rules) == len(acl["rules"])
    policy = {p["subjects"][0]: [rules[r] for r in p["rules"]] for p in acl["policies"]}

    def allowed(identity, flow, message):
        return {k for r in policy[identity] if flow in r["flows"] and message in r["messages"] for k in r["key_exprs"]}

    io = [RobotIO(s, i) for i in range(s.count)]
    assert io[2].cmd_key.startswith("0/robot2/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_")
    assert io[2].cmd_key in allowed("agent-2", "ingress", "put")
    assert io[1].cmd_key not in allowed("agent-2", "ingress", "put")
    assert io[2].pose_key in allowed("agent-2", "ingress", "declare_subscriber")
    assert io[1].pose_key not in allowed("agent-2", "ingress", "declare_subscriber")
    assert {r.pose_key for r in io} <= allowed("plant", "ingress", "put")
    assert {r.cmd_key for r in io} <= allowed("plant", "ingress", "declare_subscriber")
    assert "@ros2_lv/0/**" in allowed("plant", "ingress", "liveliness_token")
    assert io[0].pose_key in allowed("router", "ingress", "put")   # relayed between sites
