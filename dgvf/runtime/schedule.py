"""The fault schedule (`[[faults.schedule]]`): what happens when, and who makes it happen.

Every entry is a window [at, at + duration) of simulated time (no duration: to the end).

- Network faults act on the receive side of the links, like the static `[faults]`, so every
  agent applies them itself, by its own clock, with no message to trust: ``partition`` (robots in
  different groups cannot hear each other), ``isolate`` (the robots hear nobody, the target
  included, and nobody hears them), ``link`` (netem-like faults on some links for the window).
  In containers the orchestrator can make them real network faults instead; its agents then run
  with ``--external-faults``.
- Process faults are executed by the launcher with real signals on real processes: ``kill``
  (kill -9, started again at the heal), ``pause`` (SIGSTOP, SIGCONT at the heal),
  ``router_restart`` (kill -9 of the router, started again on the same endpoint) and
  ``target_blackout`` (SIGSTOP of the target process, SIGCONT at the heal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dgvf.core.scenario import links
from dgvf.core.scenario import schema as sc
from dgvf.core.scenario.links import LinkSpec
from dgvf.runtime.faults import LinkImpairment

NETWORK_KINDS = ("partition", "isolate", "link")
PROCESS_KINDS = ("kill", "pause", "router_restart", "target_blackout")


@dataclass(frozen=True)
class Window:
    index: int                   # position in faults.schedule
    entry: sc.ScheduledFault

    @property
    def kind(self) -> str:
        return type(self.entry).__struct_config__.tag

    @property
    def start(self) -> float:
        return self.entry.at

    @property
    def end(self) -> float:
        return math.inf if self.entry.duration is None else self.entry.at + self.entry.duration

    def active(self, t: float) -> bool:
        return self.start <= t < self.end

    @property
    def robots(self) -> list[int]:
        e = self.entry
        if isinstance(e, sc.PartitionFault):
            return sorted({r for g in e.groups for r in g})
        if isinstance(e, sc.LinkWindow):
            return sorted(set(e.to or []) | set(e.from_ or []))
        return list(getattr(e, "robots", []))

    def describe(self) -> str:
        e, kind = self.entry, self.kind
        span = f"for {e.duration:g} s" if e.duration is not None else "to the end"
        if isinstance(e, sc.PartitionFault):
            return f"partition {' | '.join(','.join(map(str, g)) for g in e.groups)} {span}"
        if isinstance(e, sc.LinkWindow):
            into = "all" if e.to is None else ",".join(map(str, e.to))
            out = "all" if e.from_ is None else ",".join(map(str, e.from_))
            return f"link faults into {into} from {out} {span}"
        if kind == "router_restart":
            return f"router kill -9, restart after {e.duration:g} s" if e.duration else "router kill -9"
        if kind == "target_blackout":
            return f"target blackout {span}"
        verb = {"kill": "kill -9", "pause": "SIGSTOP", "isolate": "isolate"}[kind]
        return f"{verb} robots {','.join(map(str, self.robots))} {span}"


def windows(faults: sc.Faults | None) -> list[Window]:
    return [Window(j, e) for j, e in enumerate(faults.schedule)] if faults is not None else []


def cuts(ws: list[Window], receiver: int, sender: int) -> list[Window]:
    """The windows during which messages from ``sender`` never reach ``receiver``."""
    return [w for w in ws if links.cuts(w.entry, receiver, sender)]


def target_cuts(ws: list[Window], receiver: int) -> list[Window]:
    """The windows during which ``receiver`` hears nothing from the target (isolated)."""
    return [w for w in ws if isinstance(w.entry, sc.IsolateFault) and receiver in w.entry.robots]


def link_windows(ws: list[Window], receiver: int, sender: int) -> list[tuple[Window, LinkSpec]]:
    out = []
    for w in ws:
        e = w.entry
        if isinstance(e, sc.LinkWindow) and (e.to is None or receiver in e.to) and (
                e.from_ is None or sender in e.from_):
            out.append((w, LinkSpec(e.delay, e.loss, e.loss_gemodel, e.duplicate, e.reorder)))
    return out


class LinkSchedule:
    """The scheduled faults of one directed link, looked up by the receiver's simulated time."""

    def __init__(self, ws: list[Window], receiver: int, sender: int, seed: int, time_scale: float,
                 network: bool = True):
        self.cuts = cuts(ws, receiver, sender) if network else []
        specs = link_windows(ws, receiver, sender)
        if not network:  # the network executes loss; never delay (no netem on these machines)
            specs = [(w, LinkSpec(delay=spec.delay)) for w, spec in specs if spec.delay is not None]
        self.impaired = [(w, LinkImpairment(spec, seed + 7919 * (w.index + 1), receiver, sender, time_scale))
                         for w, spec in specs]

    @property
    def empty(self) -> bool:
        return not self.cuts and not self.impaired

    def cut(self, t: float) -> bool:
        return any(w.active(t) for w in self.cuts)

    def impairment(self, t: float) -> LinkImpairment | None:
        for w, imp in self.impaired:
            if w.active(t):
                return imp
        return None
