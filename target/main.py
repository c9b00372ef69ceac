"""`dgvf target --scenario S`: publishes the target's pose at the scenario's rate.

Samples are taken at k / rate_hz of simulated time on the shared clock, with the scenario's
seeded measurement noise: the same stream the simulator feeds its robots.
"""

from __future__ import annotations

import gc
import math
import random
import sys
import time

from dgvf.core.scenario.build import Scenario
from dgvf.runtime import protocol
from dgvf.runtime.net import Stop, fetch_epoch, open_session


def run(s: Scenario, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None, credentials=None, zenoh_config: str | None = None) -> int:
    spec = s.spec.target
    if spec is None:
        print(f"target: {s.name} has no [target] section", file=sys.stderr)
        return 2
    import zenoh

    keys = protocol.Keys(s.name)
    motion = s.target_motion
    period = 1.0 / spec.rate_hz
    period_wall = period / time_scale
    noise = random.Random(f"{s.spec.seed}/target/noise")
    stop = Stop(parent_pid)
    inc = protocol.new_incarnation()
    seq = 0

    def say(text):
        print(f"target: {text}", file=sys.stderr, flush=True)

    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=zenoh_config,
                           announce=say)
    try:
        pub = session.declare_publisher(keys.pose(spec.name), congestion_control=zenoh.CongestionControl.DROP,
                                        priority=zenoh.Priority.REAL_TIME, express=True)
        # A pinned target is also the virtual leader of the w1 consensus: it publishes its own
        # path parameter w1_L(t) = start + rate t for the robots that hear it.
        leader = s.leader
        leader_pub = None if leader is None else session.declare_publisher(
            keys.leader(spec.name), congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.REAL_TIME, express=True)
        token = session.liveliness().declare_token(keys.alive("target", spec.name))
        if epoch is None:
            epoch = fetch_epoch(session, keys.epoch, stop, say)
            if epoch is None:
                return 0
        k = max(0, math.ceil((time.time() - epoch) / period_wall - 1e-9))
        # The noise stream is sequential in k: draw (and drop) the samples before a late start.
        for _ in range(k * s.n if spec.noise_std > 0 else 0):
            noise.gauss(0.0, spec.noise_std)
        gc.freeze()  # start-up objects never die
        while stop.wait_until(epoch + k * period_wall):
            behind = time.time() - (epoch + k * period_wall)
            if behind > period_wall:  # skip what cannot be sent in time, keeping the noise stream
                jump = int(behind / period_wall)
                for _ in range(jump * s.n if spec.noise_std > 0 else 0):
                    noise.gauss(0.0, spec.noise_std)
                k += jump
            t = k * period
            p = motion.position(t)
            if spec.noise_std > 0:
                p = tuple(c + noise.gauss(0.0, spec.noise_std) for c in p)
            pub.put(protocol.encode(protocol.Pose(protocol.VERSION, inc, seq, t, time.time(), list(p))))
            if leader_pub is not None:
                leader_pub.put(protocol.encode(protocol.Leader(protocol.VERSION, inc, seq, t, time.time(),
                                                               [leader.parameter(t)])))
            seq += 1
            k += 1
        token.undeclare()
        return 0
    finally:
        session.close()
