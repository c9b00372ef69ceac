"""Where an agent's tick goes, part by part, without the network (one core, Python floats).

    python bench/agent_tick.py [--scenario bench/ring-fleet.toml] [--id 0] [--ticks 2000] [--cold]

Drives a real `Agent` of the scenario through the parts of its tick that are its own: decoding
and validating its neighbours' messages, choosing and predicting them, encoding its own message
and telemetry, and integrating to the next tick. Neighbours' messages are made as if they had
followed their orbits exactly. Zenoh's put and poll, and the sleep between ticks, are what the
bare agent does too and are not included. Prints microseconds per tick (median of 5 repeats).

``--cold`` writes through a buffer larger than this machine's L2 cache before every tick, as the
other processes of a fleet do between two ticks of one agent: the tick then pays for fetching
its code and data again, which is where much of an agent's CPU goes in a fleet
(bench/agent_gap.py).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from dgvf.agent.main import Agent
from dgvf.core.scenario import load
from dgvf.runtime import protocol as P


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(Path(__file__).with_name("ring-fleet.toml")))
    ap.add_argument("--id", type=int, default=0)
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--cold", action="store_true", help="evict the caches before every tick")
    args = ap.parse_args()
    evict = bytearray(16 << 20) if args.cold else None
    lines = bytes(len(range(0, 16 << 20, 64))) if args.cold else b""
    rate = load(args.scenario, []).spec.network.rate_hz
    # long enough that the robot stays inside the workspace its limits derive from the duration
    s = load(args.scenario, [f"duration={5 * args.ticks / rate + 10.0}"])
    agent = Agent(s, args.id, 1.0)
    T = agent.period
    wall0 = 1.7e9
    if agent.estimator is not None:  # a tracking robot starts once it has a target position
        agent.estimator.update(0.0, s.target_motion.position(0.0))
    agent.start(wall0, 0)

    def message(j: int, k: int) -> bytes:  # neighbour j at tick k, on its reference trajectory
        t = k * T
        return P.encode(P.Coord(P.VERSION, j, 1, k + 1, t, wall0 + t,
                                [ref[j] + v * t for ref, v in zip(s.w_ref, s.speeds, strict=True)]))

    parts = {"receive (decode, validate, admit, predict)": [],
             "tick (integrate to the next tick, encode own message, telemetry)": []}
    k = 0
    for _ in range(5):
        sums = dict.fromkeys(parts, 0.0)
        for _ in range(args.ticks):
            t = k * T
            now = wall0 + t
            raw = [(link, message(link.sender, k - 1)) for link in agent.links] if k else []
            if evict is not None:
                evict[::64] = lines  # one write per cache line
            c0 = time.perf_counter()
            for link, payload in raw:
                agent.accept(link, payload, now, t)
            agent.table.release(now, t)
            c1 = time.perf_counter()
            agent.tick(k, t, now)
            c2 = time.perf_counter()
            for name, dt in zip(parts, (c1 - c0, c2 - c1), strict=True):
                sums[name] += dt
            k += 1
        for name in parts:
            parts[name].append(sums[name] / args.ticks * 1e6)
    total = 0.0
    print(f"{s.name}, robot {args.id} ({len(agent.links)} neighbours, {s.spec.network.rate_hz:g} Hz), "
          f"{args.ticks} ticks x 5, {'caches evicted before each tick' if args.cold else 'warm caches'}, "
          f"us per tick (median):")
    for name, values in parts.items():
        m = statistics.median(values)
        total += m
        print(f"  {name:66s} {m:7.1f}")
    print(f"  {'total':66s} {total:7.1f}")


if __name__ == "__main__":
    main()
