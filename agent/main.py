"""`dgvf agent --scenario S --id I`: one robot as its own OS process.

The loop ticks at the scenario's rate on a grid shared by every process (tick k at wall time
epoch + k T / time_scale, simulated time k T): no drift; late ticks are counted, and periods
missed entirely are skipped and integrated over. At each tick the agent

1. receives: takes the coordination messages that arrived from its neighbours (polled, not
   called back: callbacks wake a Python thread per message), passes each through its link's
   injected faults, and applies the ones that are due (and the target's positions, if it tracks
   the target);
2. publishes its own (w1, w2) at the tick's time, and telemetry for the monitor at a lower rate;
3. integrates its plant and virtual coordinates to the next tick with the field, each
   neighbour's value predicted to the present and silent neighbours left out.

It knows only its own state and its neighbours' messages. SIGINT or SIGTERM ends it at the next
tick with its session closed.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time

from dgvf.runtime import protocol
from dgvf.core.estimation import TargetEstimator
from dgvf.runtime.faults import LinkImpairment, link_spec
from dgvf.runtime.net import Stop, fetch_epoch, open_session
from dgvf.core.scenario.build import Scenario

from .neighbours import Link, NeighbourTable
from .plant import ClosedLoop


def log(i: int, text: str) -> None:
    print(f"agent {i}: {text}", file=sys.stderr, flush=True)


class Agent:
    def __init__(self, s: Scenario, i: int, time_scale: float):
        net = s.spec.network
        self.s, self.i, self.n = s, i, s.n
        self.keys = protocol.Keys(s.name)
        self.period = 1.0 / net.rate_hz           # simulated seconds per tick
        self.period_wall = self.period / time_scale
        self.telemetry_every = max(1, round(net.rate_hz / net.telemetry_hz))
        self.stats_every = max(1, round(net.rate_hz))  # about once per simulated second
        self.neighbours = s.graph.neighbours[i]
        faults = s.spec.faults
        self.links = []
        for j in self.neighbours:
            spec = link_spec(faults, i, j)
            imp = LinkImpairment(spec, faults.seed, i, j, time_scale) if spec.active else None
            self.links.append(Link(j, (s.w1_ref[j], s.w2_ref[j]), imp,
                                   loss_gap_limit=max(1, math.ceil(net.neighbour_timeout * net.rate_hz))))
        self.table = NeighbourTable(self.links, (s.spec.speeds.w1, s.spec.speeds.w2),
                                    net.neighbour_timeout, net.prediction == "nominal", self.period)
        self.estimator = None
        target_fn = None
        tracking = s.group_of(i).tracking
        if tracking is not None:
            est = self.estimator = TargetEstimator(self.n, tracking.estimator.window, tracking.estimator.order)
            target_fn = est.estimate if tracking.feed_forward else (lambda t: (est.latest(), None))
        self.loop = ClosedLoop(s, i, self.table, target_fn)
        self.validator = protocol.Validator()
        self.ticks = self.late = self.skipped = self.sent = self.substeps = self.rejected_other = 0

    def declare(self, session) -> None:
        import zenoh
        from zenoh.handlers import FifoChannel

        keys, drop = self.keys, zenoh.CongestionControl.DROP
        self.pub = session.declare_publisher(keys.coord(self.i), congestion_control=drop,
                                             priority=zenoh.Priority.REAL_TIME, express=True)
        self.pub_state = session.declare_publisher(keys.state(self.i), congestion_control=drop)
        self.pub_stats = session.declare_publisher(keys.stats(self.i), congestion_control=drop)
        self.subs = [(link, session.declare_subscriber(keys.coord(link.sender), FifoChannel(256)))
                     for link in self.links]
        self.target_sub = None
        self.subscribed = [keys.coord(j) for j in self.neighbours]
        if self.estimator is not None:
            key = keys.pose(self.s.spec.target.name)
            self.target_sub = session.declare_subscriber(key, FifoChannel(1024))
            self.subscribed.append(key)
        self.token = session.liveliness().declare_token(keys.alive("agent", self.i))

    def receive(self, now: float, t: float) -> None:
        for link, sub in self.subs:
            while (sample := sub.try_recv()) is not None:
                self.accept(link, sample.payload.to_bytes(), now)
        if self.target_sub is not None:
            while (sample := self.target_sub.try_recv()) is not None:
                pose = self.validator.pose(sample.payload.to_bytes(), self.n)
                if pose is None:
                    self.rejected_other += 1
                else:
                    self.estimator.update(pose.t_sim, tuple(pose.p))
        self.table.release(now, t)

    def accept(self, link: Link, payload: bytes, now: float) -> None:
        """One coordination message off the network: validated, or counted and dropped."""
        msg = self.validator.coord(payload, link.sender)
        if msg is None:
            link.rejected += 1
        else:
            link.arrive(msg, now)

    def coord_payload(self, k: int, t: float) -> bytes:
        n, y, P = self.n, self.loop.y, protocol
        return P.encode(P.Coord(P.VERSION, self.i, k, t, time.time(), y[n + 1], y[n + 2]))

    def state_payload(self, k: int, t: float) -> bytes:
        n, y, P = self.n, self.loop.y, protocol
        F = self.loop.rates(t)
        return P.encode(P.State(P.VERSION, self.i, k, t, time.time(), list(y[:n]), y[n], y[n + 1], y[n + 2],
                                F[n + 1], F[n + 2], self.table.active, self.substeps))

    def publish(self, k: int, t: float) -> None:
        self.pub.put(self.coord_payload(k, t))
        self.sent += 1
        if k % self.telemetry_every == 0:
            self.pub_state.put(self.state_payload(k, t))

    def publish_stats(self, t: float) -> None:
        P = protocol
        self.pub_stats.put(P.encode(P.Stats(P.VERSION, self.i, t, time.time(), self.ticks, self.late,
                                            self.skipped, self.sent, self.rejected_other,
                                            [link.stats() for link in self.links])))

    def run(self, epoch: float, stop: Stop) -> None:
        period, period_wall, net = self.period, self.period_wall, self.s.spec.network
        k = max(0, math.ceil((time.time() - epoch) / period_wall - 1e-9))
        joined = k == 0 or not self.links   # a late start joins from its neighbours' consensus
        join_deadline = k * period + net.neighbour_timeout
        t_state = k * period                # the simulated time the plant state is at
        log(self.i, f"running as pid {os.getpid()}: {net.rate_hz:g} Hz from tick {k}; "
                    f"subscribes to: {' '.join(self.subscribed)}")
        gc.freeze()  # start-up objects never die: keep collections from walking them every tick
        while stop.wait_until(epoch + k * period_wall):
            now = time.time()
            lateness = now - (epoch + k * period_wall)
            if lateness > period_wall:      # whole periods missed: go on from the current tick
                jump = int(lateness / period_wall)
                self.skipped += jump
                k += jump
                lateness -= jump * period_wall
            if lateness > 0.5 * period_wall:
                self.late += 1
            self.ticks += 1
            t = k * period
            self.receive(now, t)
            if not joined:
                joined = self.loop.join(t) or t >= join_deadline
                if joined:
                    log(self.i, f"joined at t = {t:.2f} s from {self.table.active} neighbours")
            ready = joined and (self.estimator is None or self.estimator.ready)
            if ready:
                if t_state < t - 1e-12:     # catch up over skipped ticks
                    self.loop.advance(t_state, t)
                self.publish(k, t)
            if k % self.stats_every == 0:
                self.publish_stats(t)
            if ready:
                self.substeps = self.loop.advance(t, t + period)
                t_state = t + period
            else:
                t_state = t + period        # a robot waiting to start stays where it is
            k += 1
        log(self.i, f"stopping ({stop.reason}) after {self.ticks} ticks, {self.late} late, "
                    f"{self.skipped} skipped")


def run(s: Scenario, i: int, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None) -> int:
    if not 0 <= i < s.count:
        log(i, f"no robot {i} in {s.name} (0..{s.count - 1})")
        return 2
    agent = Agent(s, i, time_scale)
    stop = Stop(parent_pid)
    session = open_session("client", connect, stop=stop)
    try:
        agent.declare(session)
        if epoch is None:
            epoch = fetch_epoch(session, agent.keys.epoch, stop, lambda text: log(i, text))
        if epoch is not None:
            agent.run(epoch, stop)
        agent.token.undeclare()
        return 0
    finally:
        session.close()
