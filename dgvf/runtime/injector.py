"""The launcher's side of the fault schedule: process faults with real signals, on time.

``kill`` sends SIGKILL to the robots' agents and starts them again at the heal (they resume
their plant from their state file and rejoin from their neighbours); ``pause`` sends SIGSTOP
and SIGCONT; ``router_restart`` kills the router and starts it again on the same endpoint;
``target_blackout`` stops and continues the target process. Network faults (partition,
isolate, link) are applied by the agents themselves; the injector only announces them.

Every start and heal is published as an ``Event`` on the swarm's events key (the monitor
records it and measures when the fleet was back within tolerance) and kept for the summary.
The events so far are published again every REPEAT seconds: one sent while the router is down
(a partition that starts during a router restart) is lost, and the monitor reports a fault as
executed only once it has heard so; it takes each event once.
"""

from __future__ import annotations

import signal
from dataclasses import dataclass, field

from dgvf.runtime import protocol
from dgvf.runtime.clock import WALL
from dgvf.runtime.schedule import PROCESS_KINDS, Window

REPEAT = 1.0  # wall seconds between two repeats of the events so far


@dataclass(order=True)
class Action:
    t: float
    order: int
    window: Window = field(compare=False)
    phase: str = field(compare=False)     # "start" or "heal"


class Injector:
    def __init__(self, windows: list[Window], sup, publish, say, respawn_router=None, clock=WALL):
        """``sup`` acts on the processes: ``signal(name, sig)`` and ``restart_now(name, why, t)``
        (the launcher's dgvf.runtime.supervisor.Supervisor, or dgvf.runtime.lockstep's fleet)."""
        self.sup, self.publish, self.say, self.clock = sup, publish, say, clock
        self.respawn_router = respawn_router
        self.pending: list[Action] = []
        for j, w in enumerate(windows):
            self.pending.append(Action(w.start, 2 * j, w, "start"))
            if w.entry.duration is not None:
                self.pending.append(Action(w.end, 2 * j + 1, w, "heal"))
        self.pending.sort()
        self.done: list[dict] = []
        self._late_events: list[tuple[float, protocol.Event]] = []
        self._published: list[protocol.Event] = []
        self._next_repeat = clock.now() + REPEAT

    def _publish(self, event: protocol.Event) -> None:
        self._published.append(event)
        self.publish(event)

    def due(self, t_sim: float) -> None:
        """Execute every action due by simulated time t_sim."""
        while self.pending and self.pending[0].t <= t_sim:
            self._execute(self.pending.pop(0), t_sim)
        now = self.clock.now()
        for item in [e for e in self._late_events if e[0] <= now]:
            self._late_events.remove(item)
            self._publish(item[1])
        if now >= self._next_repeat:
            self._next_repeat = now + REPEAT
            for event in self._published:
                self.publish(event)

    def not_executed(self, until: float) -> list[dict]:
        """The starts and heals planned before simulated time ``until`` that are still pending."""
        return [{"index": a.window.index, "kind": a.window.kind, "phase": a.phase, "planned": round(a.t, 3)}
                for a in self.pending if a.t < until]

    def _execute(self, a: Action, t_sim: float) -> None:
        w, kind = a.window, a.window.kind
        if kind not in PROCESS_KINDS:
            t_sim = a.t  # the agents apply network faults themselves, exactly on time
        verb = "starts" if a.phase == "start" else "heals"
        text = f"fault {w.index} {verb}: {w.describe()}"
        event = protocol.Event(protocol.VERSION, t_sim, self.clock.now(), w.index, kind, a.phase, w.robots, text)
        self.done.append({"index": w.index, "kind": kind, "phase": a.phase, "t": round(t_sim, 3),
                          "planned": round(a.t, 3), "text": text})
        self.say(f"t = {t_sim:.1f} s: {text}")
        if a.phase == "start":  # told before it happens: a killed router carries nothing
            self._publish(event)
        if kind in PROCESS_KINDS and self._process(w, kind, a.phase, t_sim):
            # the router just came back: give every session a moment to reconnect first
            self._late_events.append((self.clock.now() + 1.5, event))
        elif a.phase == "heal":
            self._publish(event)

    def _process(self, w: Window, kind: str, phase: str, t_sim: float) -> bool:
        sup = self.sup
        if kind in ("kill", "pause"):
            for r in w.robots:
                name = f"agent-{r}"
                if kind == "kill" and phase == "start":
                    sup.signal(name, signal.SIGKILL)
                elif kind == "kill":
                    sup.restart_now(name, f"scheduled (fault {w.index})", t_sim)
                else:
                    sup.signal(name, signal.SIGSTOP if phase == "start" else signal.SIGCONT)
        elif kind == "target_blackout":
            sup.signal("target", signal.SIGSTOP if phase == "start" else signal.SIGCONT)
        elif kind == "router_restart":
            if phase == "start":
                sup.signal("router", signal.SIGKILL)
            else:
                self.respawn_router(t_sim)
                return True
        return False
