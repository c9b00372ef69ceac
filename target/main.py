"""`dgvf target --scenario S`: publishes the target's pose at the scenario's rate.

Samples are taken at k / rate_hz of simulated time on the shared clock, with the scenario's
seeded measurement noise: the same stream the simulator feeds its robots. A pinned target is
also the virtual leader of the w1 consensus: it publishes its own path parameter w1_L(t) too.
"""

from __future__ import annotations

import random
import sys

from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol
from dgvf.runtime.clock import WALL, Grid
from dgvf.runtime.net import Stop, serve


def say(text: str) -> None:
    print(f"target: {text}", file=sys.stderr, flush=True)


class Target:
    """The target's loop: ``attach`` to a transport, ``begin`` at the epoch, then ``wake`` at
    every ``next_wake`` (dgvf.runtime.clock)."""

    def __init__(self, s: Scenario, time_scale: float = 1.0, clock=WALL):
        self.s, self.clock = s, clock
        self.spec = spec = s.spec.target
        self.motion = s.target_motion
        self.leader = s.leader
        self.period = 1.0 / spec.rate_hz
        self.period_wall = self.period / time_scale
        self.noise = random.Random(f"{s.spec.seed}/target/noise")
        self.inc = protocol.new_incarnation()
        self.seq = 0

    def attach(self, net) -> None:
        keys = protocol.Keys(self.s.name)
        self.pub = net.publisher(keys.pose(self.spec.name), realtime=True, express=True)
        self.leader_pub = None if self.leader is None else net.publisher(keys.leader(self.spec.name),
                                                                          realtime=True, express=True)
        self.token = net.token(keys.alive("target", self.spec.name))

    def begin(self, epoch: float) -> None:
        self.grid = Grid(epoch, self.period_wall, self.clock.now())
        self._draw(self.grid.k)  # the noise stream is sequential in k: skip the samples before a late start

    def _draw(self, ticks: int) -> None:
        if self.spec.noise_std > 0:
            for _ in range(ticks * self.s.n):
                self.noise.gauss(0.0, self.spec.noise_std)

    def next_wake(self) -> float:
        return self.grid.deadline()

    def wake(self) -> None:
        jump, _ = self.grid.arrive(self.clock.now())
        self._draw(jump)  # what cannot be sent in time is skipped, keeping the noise stream
        t = self.grid.k * self.period
        p = self.motion.position(t)
        if self.spec.noise_std > 0:
            p = tuple(c + self.noise.gauss(0.0, self.spec.noise_std) for c in p)
        now = self.clock.now()
        self.pub.put(protocol.encode(protocol.Pose(protocol.VERSION, self.inc, self.seq, t, now, list(p))))
        if self.leader_pub is not None:
            self.leader_pub.put(protocol.encode(protocol.Leader(protocol.VERSION, self.inc, self.seq, t, now,
                                                                [self.leader.parameter(t)])))
        self.seq += 1
        self.grid.k += 1


def run(s: Scenario, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None, credentials=None, zenoh_config: str | None = None) -> int:
    if s.spec.target is None:
        say(f"{s.name} has no [target] section")
        return 2
    serve(Target(s, time_scale), connect, epoch, protocol.Keys(s.name), Stop(parent_pid), credentials,
          zenoh_config, say)
    return 0
