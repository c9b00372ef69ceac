"""Real faults on running containers, each a small function with its undoing.

    kill / start          SIGKILL the container's process (as a crash), start it again
    pause / unpause       freeze every process of the container (cgroup freezer), thaw it
    disconnect / connect  take the container off a network and put it back (same aliases)
    add_loss / remove_loss  drop a share of its packets: iptables' statistic match inside the
                          container's network namespace (entered from the host with nsenter)

There is no delay here: this kernel has no netem qdisc, so delay stays in the application's
receive-side model ([faults] delay). Packet loss under TCP (Zenoh's links here) is repaired by
retransmission: it shows as latency and burstiness, not as lost messages.
"""

from __future__ import annotations

from dgvf.runtime.containers import docker as dk

LOSS_COMMENT = "dgvf-loss"


def kill(container: str) -> None:
    dk.docker("kill", "--signal", "KILL", container)


def start(container: str) -> None:
    dk.docker("start", container)


def pause(container: str) -> None:
    dk.docker("pause", container)


def unpause(container: str) -> None:
    dk.docker("unpause", container)


def state(container: str) -> str:
    """running, paused, exited, ... as docker reports it."""
    return dk.docker("inspect", "--format", "{{.State.Status}}", container).strip()


def aliases(container: str, network: str) -> list[str]:
    info = dk.inspect(container)
    nets = info["NetworkSettings"]["Networks"]
    if network not in nets:
        raise dk.DockerError(f"container {container} is not on network {network} (it is on {', '.join(nets)})")
    return [a for a in (nets[network].get("Aliases") or []) if not info["Id"].startswith(a)]


def disconnect(container: str, network: str) -> list[str]:
    """Take ``container`` off ``network``; returns its aliases there, for ``connect``."""
    names = aliases(container, network)
    dk.docker("network", "disconnect", "--force", network, container)
    return names


def connect(container: str, network: str, names: list[str] = ()) -> None:
    dk.docker("network", "connect", *(x for a in names for x in ("--alias", a)), network, container)


def _pid(container: str) -> int:
    pid = int(dk.docker("inspect", "--format", "{{.State.Pid}}", container).strip())
    if pid <= 0:
        raise dk.DockerError(f"container {container} is not running (no network namespace to add loss to)")
    return pid


def _loss_rule(percent: float, direction: str) -> list[str]:
    if direction not in ("in", "out"):
        raise ValueError(f"direction is 'in' or 'out', not {direction!r}")
    if not 0 < percent <= 100:
        raise ValueError(f"loss percent must be in (0, 100], got {percent}")
    chain, iface = ("INPUT", "-i") if direction == "in" else ("OUTPUT", "-o")
    return [chain, "!", iface, "lo", "-m", "statistic", "--mode", "random", "--probability",
            f"{percent / 100:.6f}", "-m", "comment", "--comment", LOSS_COMMENT, "-j", "DROP"]


def _iptables(container: str, *args: str, check: bool = True):
    return dk.command(["nsenter", "-t", str(_pid(container)), "-n", "iptables", "-w", *args], check=check)


def add_loss(container: str, percent: float, direction: str = "in") -> None:
    """Drop ``percent`` % of the packets the container receives ("in") or sends ("out")."""
    _iptables(container, "-A", *_loss_rule(percent, direction))


def remove_loss(container: str, percent: float, direction: str = "in") -> None:
    """Delete the rule of ``add_loss``; nothing to do if it is gone (a container started anew
    has a new namespace)."""
    rule = _loss_rule(percent, direction)
    if _iptables(container, "-C", *rule, check=False).returncode == 0:
        _iptables(container, "-D", *rule)


def loss_rules(container: str) -> list[str]:
    """The loss rules in the container's namespace (iptables -S lines)."""
    return [r for r in _iptables(container, "-S").stdout.splitlines() if LOSS_COMMENT in r]
