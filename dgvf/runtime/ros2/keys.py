"""ROS 2 names and the Zenoh keys of rmw_zenoh and zenoh-bridge-ros2dds, and rmw_zenoh's
liveliness tokens (the ROS graph)."""

from __future__ import annotations

from dgvf.runtime.ros2.types import MessageType


def _check_name_tokens(what: str, name: str) -> None:
    """ROS 2 names: tokens of [A-Za-z0-9_], not starting with a digit, separated by single '/'."""
    for token in name.strip("/").split("/"):
        if (not token or token[0].isdigit()
                or not all(c == "_" or (c.isascii() and c.isalnum()) for c in token)):
            raise ValueError(f"not a valid ROS 2 {what}: {name!r}")


def fully_qualified_name(topic: str, namespace: str = "") -> str:
    """The topic's fully qualified ROS 2 name: a relative name goes under the namespace, an
    absolute one ('/...') stays as it is. ``("cmd_vel", "robot3") -> "/robot3/cmd_vel"``."""
    if topic.startswith("~"):
        raise ValueError(f"private topic names (~) are not supported: {topic!r}")
    if not topic or topic.endswith("/") or "//" in topic:
        raise ValueError(f"not a valid ROS 2 topic name: {topic!r}")
    _check_name_tokens("topic name", topic)
    if topic.startswith("/"):
        return topic
    ns = namespace.strip("/")
    if ns:
        if "//" in ns:
            raise ValueError(f"not a valid ROS 2 namespace: {namespace!r}")
        _check_name_tokens("namespace", ns)
        return f"/{ns}/{topic}"
    return f"/{topic}"


def rmw_zenoh_key(domain_id: int, fq_topic: str, message_type: MessageType) -> str:
    """rmw_zenoh's data key of a topic (fully qualified name) on a domain."""
    if not isinstance(domain_id, int) or domain_id < 0:
        raise ValueError(f"domain_id must be a non-negative int, got {domain_id!r}")
    return f"{domain_id}/{fq_topic.strip('/')}/{message_type.dds_name}/{message_type.type_hash}"


def ros2dds_key(fq_topic: str) -> str:
    """zenoh-bridge-ros2dds's key of a topic (fully qualified name, with the bridge's namespace
    when it has one): the name without its leading '/'."""
    return fq_topic.lstrip("/")


# Liveliness tokens (rmw_zenoh's design.md, "Graph Cache"; liveliness_utils.cpp, ``Entity``).
# Not needed for data to flow; they make an endpoint visible to `ros2 node list`/`topic info`.

_RELIABILITY = {"reliable": 1, "best_effort": 2}          # rmw/types.h
_DURABILITY = {"transient_local": 1, "volatile": 2}
_DEFAULT_RELIABILITY, _DEFAULT_DURABILITY, _DEFAULT_DEPTH = 1, 2, 42   # rmw_zenoh's qos.cpp


def _mangle(name: str) -> str:
    return name.replace("/", "%")


def qos_keyexpr(reliability: str = "reliable", durability: str = "volatile",
                depth: int = 10) -> str:
    """rmw_zenoh's ``qos_to_keyexpr`` for a KEEP_LAST history of this depth, with its default
    deadline, lifespan and liveliness. A field equal to rmw_zenoh's default (reliable, volatile,
    keep_last, depth 42, infinite durations, automatic liveliness) is left empty:
    ``"::,10:,:,:,,"`` is reliable, volatile, keep_last 10."""
    if reliability not in _RELIABILITY or durability not in _DURABILITY:
        raise ValueError(f"unknown QoS: reliability {reliability!r}, durability {durability!r}")
    if not isinstance(depth, int) or depth < 1:
        raise ValueError(f"depth must be a positive int, got {depth!r}")
    rel = _RELIABILITY[reliability]
    dur = _DURABILITY[durability]
    parts = ("" if rel == _DEFAULT_RELIABILITY else str(rel),
             "" if dur == _DEFAULT_DURABILITY else str(dur),
             "," + ("" if depth == _DEFAULT_DEPTH else str(depth)),
             ",", ",", ",,")
    return ":".join(parts)


def _token_prefix(domain_id: int, zid: str, node_id: int, entity_id: int, kind: str,
                  enclave: str, namespace: str, node_name: str) -> str:
    ns = "/" + namespace.strip("/")
    return (f"@ros2_lv/{domain_id}/{zid}/{node_id}/{entity_id}/{kind}/"
            f"{_mangle(enclave)}/{_mangle(ns)}/{_mangle(node_name)}")


def rmw_zenoh_node_token(domain_id: int, zid: str, node_id: int, namespace: str, node_name: str,
                         enclave: str = "/") -> str:
    """The liveliness token of a node:
    ``@ros2_lv/<domain>/<zid>/<node_id>/<node_id>/NN/<enclave>/<namespace>/<node name>``, names
    mangled ('/' -> '%', so the root namespace and enclave are '%'). zid is the Zenoh session
    id as text (``str(session.info.zid())``)."""
    return _token_prefix(domain_id, zid, node_id, node_id, "NN", enclave, namespace, node_name)


def rmw_zenoh_endpoint_token(kind: str, domain_id: int, zid: str, node_id: int, entity_id: int,
                             namespace: str, node_name: str, fq_topic: str,
                             message_type: MessageType, qos: str, enclave: str = "/") -> str:
    """The liveliness token of a publisher (kind "MP") or subscription ("MS"):
    ``@ros2_lv/<domain>/<zid>/<node_id>/<entity_id>/<kind>/<enclave>/<namespace>/<node name>/
    <topic>/<DDS type>/<type hash>/<qos>``, names mangled; qos from ``qos_keyexpr``."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"kind must be 'MP' (publisher) or 'MS' (subscription), got {kind!r}")
    prefix = _token_prefix(domain_id, zid, node_id, entity_id, kind, enclave, namespace, node_name)
    return (f"{prefix}/{_mangle(fq_topic)}/{_mangle(message_type.dds_name)}/"
            f"{_mangle(message_type.type_hash)}/{qos}")
