"""Live reconfiguration, the receiving side: which reconfigurations a process believes, and when
it applies them. The agents, the monitor and the launcher all use this, so they agree.

A ``Reconfigure`` message (dgvf.runtime.protocol) carries overrides in the `--set` syntax, a
sequence number and t_apply. A process admits it when its form is right, its number is above
the one it runs, its first tick at or after t_apply has not yet been run here, and the overrides
load into a scenario whose change is a formation change (dgvf.core.scenario.live); anything else
is counted by reason and dropped, never raised. An admitted one waits and is applied at the
first tick >= t_apply: on the shared grid every process switches at the same tick.

A command whose tick is already past is refused ("too late"): applying it now would have this
robot switch later than the others. The commander leaves a margin (1 s) so that this does not
happen on a working network; a robot that was cut off for longer keeps its formation until it
starts again (it then asks the launcher for the latest, ``restore``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable

from dgvf.core.scenario import Scenario, ScenarioError
from dgvf.core.scenario.live import check_live
from dgvf.runtime import protocol

PENDING = 8   # reconfigurations waiting for their tick, at most (the newest numbers kept)


def first_tick(t_apply: float, period: float) -> int:
    """The first tick of the shared grid at or after t_apply."""
    return max(0, math.ceil(t_apply / period - 1e-9))


class Reconfigurations:
    """``loader(overrides)`` loads the scenario this process runs with the live overrides added
    (its own `--set` ones first); ``rejected`` counts the drops by reason (the process's counter)."""

    def __init__(self, scenario: Scenario, loader: Callable[[list[str]], Scenario], period: float,
                 rejected: Counter | None = None):
        self.base = self.current = scenario
        self.loader = loader
        self.period = period
        self.validator = protocol.Validator()
        if rejected is not None:
            self.validator.rejected = rejected
        self.seq = 0                 # the reconfiguration applied (0: the scenario as started)
        self.t_apply = 0.0
        self.overrides: list[str] = []
        self.pending: dict[int, tuple[int, protocol.Reconfigure, Scenario]] = {}
        self.last_problem = ""       # why the last one was refused, in words (for a log line)

    def _refuse(self, reason: str, problem: str = "") -> str:
        self.last_problem = problem or reason
        self.validator.reject(reason)
        return reason

    def receive(self, payloads: list[bytes], tick: int) -> protocol.Reconfigure | None:
        """What arrived on the command key before ``tick`` runs. Only the newest number is loaded
        (a load takes a few ms; a flood must not cost a tick), older new ones are superseded
        (each carries every live override). Returns the admitted one, or None."""
        best = None
        for payload in payloads:
            msg = self.validator.reconfigure(payload)
            if msg is None:
                self.last_problem = self.validator.last
            elif msg.seq <= self.seq:
                self._refuse("replayed", f"reconfiguration {msg.seq} is not newer than {self.seq}")
            elif msg.seq not in self.pending and (best is None or msg.seq > best.seq):
                best = msg
        return best if best is not None and self.offer(best, tick) is None else None

    def offer(self, msg: protocol.Reconfigure, tick: int, late_ok: bool = False) -> str | None:
        """Admit one reconfiguration to wait for its tick; returns why not, or None."""
        k = first_tick(msg.t_apply, self.period)
        if k < tick and not late_ok:
            return self._refuse("too late", f"reconfiguration {msg.seq} was due at t = {msg.t_apply:g} s "
                                            f"(tick {k}), this process is at tick {tick}")
        try:
            new = self.loader(list(msg.overrides))
            check_live(self.base, new)
        except ScenarioError as e:
            return self._refuse("invalid reconfiguration", f"reconfiguration {msg.seq}: {e}")
        except Exception as e:  # no message may end a process
            return self._refuse("invalid reconfiguration", f"reconfiguration {msg.seq}: {type(e).__name__}: {e}")
        self.pending[msg.seq] = (k, msg, new)
        while len(self.pending) > PENDING:
            del self.pending[min(self.pending)]
        return None

    def due(self, tick: int) -> tuple[protocol.Reconfigure, Scenario, Scenario] | None:
        """The reconfiguration to apply at ``tick`` (the newest due), as (message, old, new)."""
        ready = [seq for seq, (k, _, _) in self.pending.items() if k <= tick]
        if not ready:
            return None
        top = max(ready)
        _, msg, new = self.pending[top]
        for seq in [s for s in self.pending if s <= top]:
            del self.pending[seq]
        old = self.current
        self.seq, self.t_apply, self.overrides, self.current = msg.seq, msg.t_apply, list(msg.overrides), new
        return msg, old, new

    def restore(self, cfg: protocol.FleetConfig, tick: int) -> str | None:
        """At the start of a process: the launcher's latest reconfiguration, applied at once if
        its tick is past (the fleet runs it already), else waiting for it like a live one."""
        if cfg.seq <= self.seq:
            return None
        msg = protocol.Reconfigure(protocol.VERSION, cfg.seq, cfg.t_apply, 0.0, list(cfg.overrides))
        return self.offer(msg, tick, late_ok=True)


def fleet_config(keys: protocol.Keys, net, timeout: float = 1.0) -> protocol.FleetConfig | None:
    """Ask the launcher for the latest reconfiguration over ``net`` (dgvf.runtime.transport);
    None if nobody answers in time."""
    validator = protocol.Validator()
    for payload in net.query(keys.config, timeout):
        cfg = validator.fleet_config(payload)
        if cfg is not None:
            return cfg
    return None
