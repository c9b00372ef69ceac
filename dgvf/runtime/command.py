"""`dgvf command SCENARIO --set KEY=VALUE ...`: change a running fleet's formation.

The commander checks the change before sending anything: the overrides must load (the same
`--set` syntax and validation as a scenario) and change only the formation
(dgvf.core.scenario.live); a change that cannot be applied live is refused, naming the key. It
then asks the launcher (``config``) for the run's own overrides, the latest reconfiguration and
the clock, checks again against those, and publishes a ``Reconfigure`` with the next sequence
number, every live override so far, and t_apply = now + margin on the tick grid, so that every
agent has it before its tick (dgvf.runtime.reconfig). It waits until the launcher has taken it.

The launcher's side is ``ConfigStore``: it admits reconfigurations as the agents do and answers
``config`` with the latest, for a commander and for processes that start later.
"""

from __future__ import annotations

import sys
import time

from dgvf.core.scenario import Scenario, ScenarioError, load
from dgvf.core.scenario.live import check_live, merge, phase
from dgvf.runtime import protocol
from dgvf.runtime.reconfig import Reconfigurations, fleet_config
from dgvf.runtime.transport import ZenohTransport

EXIT_REFUSED, EXIT_NO_FLEET = 2, 1


class ConfigStore:
    """The launcher's record of the fleet's latest reconfiguration, answered on ``config``."""

    def __init__(self, scenario: str, s: Scenario, base: list[str], time_scale: float):
        self.base, self.time_scale = list(base), time_scale
        self.epoch = 0.0
        self.reconfig = Reconfigurations(s, lambda extra: load(scenario, [*base, *extra]),
                                         1.0 / s.spec.network.rate_hz)
        self.period = self.reconfig.period
        self.phase = (0.0,) * s.m  # after the latest reconfiguration, as the running agents have it
        # what the queryable's callback (another thread) sends: replaced whole, never mutated
        self.reply = self._encode()

    def _encode(self) -> bytes:
        r = self.reconfig
        return protocol.encode(protocol.FleetConfig(protocol.VERSION, r.seq, r.t_apply, self.epoch,
                                                    self.time_scale, self.base, r.overrides, list(self.phase)))

    def started(self, epoch: float) -> None:
        self.epoch = epoch
        self.reply = self._encode()

    def receive(self, payloads: list[bytes], t_sim: float) -> protocol.Reconfigure | None:
        """Reconfigurations heard on ``command``; the admitted one is the latest from now on. A
        little slack: this loop polls every 50 ms, the agents at their ticks."""
        r = self.reconfig
        msg = r.receive(payloads, int((t_sim - 2 * self.period - 0.1 * self.time_scale) // self.period))
        if msg is None:
            return None
        for k in sorted({k for k, _, _ in r.pending.values()}):  # each at its tick, as the agents do
            if (due := r.due(k)) is not None:
                applied, old, new = due
                self.phase = phase(old, new, applied.t_apply, self.phase)
        self.reply = self._encode()
        return msg


def say(text: str) -> None:
    print(f"dgvf command: {text}", file=sys.stderr, flush=True)


def plan(scenario: str, s: Scenario, cfg: protocol.FleetConfig, overrides: list[str], t_now: float,
         margin: float) -> protocol.Reconfigure:
    """The next reconfiguration of a running fleet: every live override so far with these, checked
    against the run's own overrides, applying on the first tick ``margin`` wall seconds after the
    simulated time ``t_now``. Raises ScenarioError (a key that cannot change live, a bad value)
    or ValueError (more than a reconfiguration carries), with the reason."""
    live = merge(cfg.overrides, overrides)
    try:
        check_live(load(scenario, [*cfg.base, *cfg.overrides]), load(scenario, [*cfg.base, *live]))
    except ScenarioError as e:
        raise ScenarioError(f"with the run's own overrides ({' '.join(cfg.base) or 'none'}): {e}") from None
    period = 1.0 / s.spec.network.rate_hz
    t_apply = -(-(t_now + margin * cfg.time_scale) // period) * period   # onto the tick grid
    msg = protocol.Reconfigure(protocol.VERSION, cfg.seq + 1, t_apply, cfg.epoch + t_now / cfg.time_scale, live)
    if (why := protocol.overrides_problem(live)) is not None:
        raise ValueError(why)
    payload = protocol.encode(msg)
    if len(payload) > protocol.MAX_RECONFIG_BYTES or len(live) > protocol.MAX_OVERRIDES:
        raise ValueError(f"{len(live)} live overrides ({len(payload)} bytes) are more than a reconfiguration "
                         f"carries ({protocol.MAX_OVERRIDES}, {protocol.MAX_RECONFIG_BYTES} bytes)")
    return msg


def command(scenario: str, overrides: list[str], session_factory, margin: float = 1.0,
            timeout: float = 10.0) -> int:
    """Check, then send one reconfiguration; ``session_factory()`` opens the Zenoh session."""
    try:  # before any network: the overrides must load and change only the formation
        check_live(load(scenario), load(scenario, overrides))
    except ScenarioError as e:
        say(f"refused: {e}")
        return EXIT_REFUSED
    session = session_factory()
    net = ZenohTransport(session)
    try:
        s = load(scenario)
        keys = protocol.Keys(s.name)
        deadline = time.monotonic() + timeout
        cfg = None
        while cfg is None and time.monotonic() < deadline:
            cfg = fleet_config(keys, net, timeout=1.0)
        if cfg is None:
            say(f"no launcher answered on {keys.config} within {timeout:g} s (is `dgvf run {scenario}` "
                "running, and --connect its router?)")
            return EXIT_NO_FLEET
        if cfg.epoch <= 0:
            say("the fleet has not started yet (no epoch): try again once it runs")
            return EXIT_NO_FLEET
        now = (time.time() - cfg.epoch) * cfg.time_scale
        try:
            msg = plan(scenario, s, cfg, overrides, now, margin)
        except (ScenarioError, ValueError) as e:
            say(f"refused: {e}")
            return EXIT_REFUSED
        net.publisher(keys.command, reliable=True).put(protocol.encode(msg))
        # taken when the launcher answers with it (it admits it as the agents do)
        end = time.monotonic() + max(2.0, margin)
        while time.monotonic() < end:
            got = fleet_config(keys, net, timeout=0.5)
            if got is not None and got.seq >= msg.seq:
                break
            time.sleep(0.1)
        else:
            say(f"sent reconfiguration {msg.seq}, but the launcher did not take it (see its log and the "
                "agents': refused ones are counted by reason)")
            return EXIT_NO_FLEET
        print(f"reconfiguration {msg.seq} of {s.name}: applies at t = {msg.t_apply:.3f} s "
              f"({(msg.t_apply - now) / cfg.time_scale:.2f} s from now): {' '.join(msg.overrides)}", flush=True)
        return 0
    finally:
        session.close()
