"""The fleet's real `Agent`s in one process, in lock step, to tune network.event.* quickly.

    python bench/event_lockstep.py paper-formation [--duration 60] [--set KEY=VALUE ...]

Every agent ticks on the shared grid as the processes do; what an agent publishes at tick k is
delivered to its neighbours before their tick k + 1 (a loopback network, no loss, no load). The
monitor's Observer reads the agents' telemetry and gives converged_at and the final errors as in
`dgvf run`'s summary. It prints periodic and event side by side (``--set`` goes to both). No
process, no router: the numbers are the rule's, not the machine's (bench/event_trigger.py
measures real runs).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import dgvf.agent.main as agent_main
from dgvf.agent.main import Agent
from dgvf.core.scenario.build import load
from dgvf.monitor import observer
from dgvf.monitor.observer import Observer
from dgvf.runtime import protocol

WALL0 = 1.7e9


class Clock:
    """The wall clock the agents read (their messages' t_wall): the grid's, not the machine's."""

    now = WALL0

    @classmethod
    def time(cls) -> float:
        return cls.now


agent_main.time = observer.time = Clock


def run(name: str, overrides: list[str], duration: float) -> dict:
    s = load(name, [*overrides, f"duration={duration}"])
    agents = [Agent(s, i, 1.0, loader=lambda extra: load(name, [*overrides, *extra])) for i in range(s.count)]
    keys = protocol.Keys(s.name)
    obs = Observer(s)
    obs.start_clock(0.0)
    motion = s.target_motion if s.tracks_target or s.spec.target is not None else None
    for a in agents:
        a.start(WALL0, 0)
    inbox: list[bytes | None] = [None] * s.count
    ticks = round(duration * s.spec.network.rate_hz)
    for k in range(ticks + 1):
        t = k * agents[0].period
        now = Clock.now = WALL0 + t
        out = []
        obs.start_clock(t)
        obs.ready(t_now=t)
        if motion is not None:
            obs.add_pose(protocol.encode(protocol.Pose(protocol.VERSION, 1, k, t, now, list(motion.position(t)))))
        for a in agents:
            for link in a.links:
                if inbox[link.sender] is not None:
                    a.accept(link, inbox[link.sender], now, t)
            if a.estimator is not None:
                a.estimator.update(t, tuple(motion.position(t)))
            o = a.tick(k, t, now)
            out.append(o.coord)
            if o.state is not None:
                obs.add_state(o.state, keys.state(a.i))
        inbox = out
    for a in agents:
        obs.add_stats(a.stats_payload(duration), keys.stats(a.i))
    obs.ready(final=True)
    summary = obs.summary()
    summary["sent"] = sum(a.sent for a in agents)
    summary["why"] = sum((a.trigger.why for a in agents if a.trigger is not None), start=Counter())
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--event-only", action="store_true")
    args = ap.parse_args()
    base = None
    for trigger in (["event"] if args.event_only else ["periodic", "event"]):
        t0 = time.perf_counter()
        r = run(args.scenario, [*args.set, f"network.trigger={trigger}"], args.duration)
        if base is None:
            base = r
        f = r["final"]
        conv, conv0 = r["converged_at"], base["converged_at"]
        print(f"{args.scenario} {trigger}: sent {r['sent']} ({100 * (1 - r['sent'] / base['sent']):.1f} % fewer; "
              f"{dict(r['why'])}), converged at {conv} (x{(conv / conv0) if conv and conv0 else float('nan'):.2f}), "
              f"final path {f['path_error_max']}, coord {f['coord_error_max']} "
              f"[{time.perf_counter() - t0:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
