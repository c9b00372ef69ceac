"""Where an agent's tick goes, part by part, without the network (one core, Python floats).

    python bench/agent_tick.py [--scenario bench/ring-fleet.toml] [--id 0] [--ticks 2000]

Drives a real `Agent` of the scenario through the parts of its tick that are its own: decoding
and validating its neighbours' messages, choosing and predicting them, encoding its own message
and telemetry, and integrating to the next tick. Neighbours' messages are made as if they had
followed their orbits exactly. Zenoh's put and poll, and the sleep between ticks, are what the
bare agent does too and are not included. Prints microseconds per tick (median of 5 repeats).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from dgvf.runtime import protocol as P
from dgvf.agent.main import Agent
from dgvf.core.scenario.build import load


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(Path(__file__).with_name("ring-fleet.toml")))
    ap.add_argument("--id", type=int, default=0)
    ap.add_argument("--ticks", type=int, default=2000)
    args = ap.parse_args()
    s = load(args.scenario, [])
    agent = Agent(s, args.id, 1.0)
    T = agent.period
    sp = s.spec.speeds

    def message(j: int, k: int) -> bytes:  # neighbour j at tick k, on its reference trajectory
        t = k * T
        return P.encode(P.Coord(P.VERSION, j, k, t, 1e9 + t, s.w1_ref[j] + sp.w1 * t, s.w2_ref[j] + sp.w2 * t))

    parts = {"receive (decode, validate, predict)": [], "publish (encode own message, telemetry)": [],
             "integrate to the next tick": []}
    for _ in range(5):
        sums = dict.fromkeys(parts, 0.0)
        k0 = 10
        for k in range(k0, k0 + args.ticks):
            t = k * T
            raw = [(link, message(link.sender, k - 1)) for link in agent.links]
            c0 = time.perf_counter()
            for link, payload in raw:
                agent.accept(link, payload, t)
            agent.table.release(t, t)
            c1 = time.perf_counter()
            agent.coord_payload(k, t)
            if k % agent.telemetry_every == 0:
                agent.state_payload(k, t)
            c2 = time.perf_counter()
            agent.loop.advance(t, t + T)
            c3 = time.perf_counter()
            for name, dt in zip(parts, (c1 - c0, c2 - c1, c3 - c2), strict=True):
                sums[name] += dt
        for name in parts:
            parts[name].append(sums[name] / args.ticks * 1e6)
    total = 0.0
    print(f"{s.name}, robot {args.id} ({len(agent.links)} neighbours, {s.spec.network.rate_hz:g} Hz), "
          f"{args.ticks} ticks x 5, us per tick (median):")
    for name, values in parts.items():
        m = statistics.median(values)
        total += m
        print(f"  {name:42s} {m:7.1f}")
    print(f"  {'total':42s} {total:7.1f}")


if __name__ == "__main__":
    main()
