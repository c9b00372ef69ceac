"""`dgvf agent --scenario S --id I`: one robot as its own OS process.

The loop ticks at the scenario's rate on a grid shared by every process (tick k at wall time
epoch + k T / time_scale, simulated time k T; no drift, late ticks are counted and skipped ones
integrated over). At each tick it:

1. takes the coordination messages that arrived from its neighbours (polled, not called back:
   callbacks wake a Python thread per message), passes each through its link's injected faults,
   and applies the ones due;
2. publishes its own (w1, w2) at the tick's time, and telemetry for the monitor at a lower rate;
3. integrates its plant and virtual coordinates to the next tick with the field, each
   neighbour's value predicted to the present, neighbours silent past the timeout left out.

It knows only its own state and its neighbours' messages (and the target's published pose when
it tracks the target). SIGINT or SIGTERM ends it at the next tick with its session closed.
"""

from __future__ import annotations

import math
import os
import sys
import time

from dgvf import protocol
from dgvf.estimation import TargetEstimator
from dgvf.faults import LinkImpairment, link_spec
from dgvf.net import Stop, fetch_epoch, open_session
from dgvf.scenario.build import Scenario

from .neighbours import Link, NeighbourTable
from .plant import ClosedLoop


def log(i: int, text: str) -> None:
    print(f"agent {i}: {text}", file=sys.stderr, flush=True)


def run(s: Scenario, i: int, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None) -> int:
    if not 0 <= i < s.count:
        log(i, f"no robot {i} in {s.name} (0..{s.count - 1})")
        return 2
    import zenoh
    from zenoh.handlers import FifoChannel

    net = s.spec.network
    n = s.n
    keys = protocol.Keys(s.name)
    period = 1.0 / net.rate_hz                # simulated seconds per tick
    period_wall = period / time_scale
    telemetry_every = max(1, round(net.rate_hz / net.telemetry_hz))
    stats_every = max(1, round(net.rate_hz))  # about once per simulated second
    neighbours = s.graph.neighbours[i]
    faults = s.spec.faults
    links = []
    for j in neighbours:
        spec = link_spec(faults, i, j)
        imp = LinkImpairment(spec, faults.seed, i, j, time_scale) if spec.active else None
        links.append(Link(j, (s.w1_ref[j], s.w2_ref[j]), imp,
                          loss_gap_limit=max(1, math.ceil(net.neighbour_timeout * net.rate_hz))))
    table = NeighbourTable(links, (s.spec.speeds.w1, s.spec.speeds.w2), net.neighbour_timeout,
                           net.prediction == "nominal")
    group = s.group_of(i)
    estimator = None
    target_fn = None
    if group.tracking is not None:
        estimator = TargetEstimator(n, group.tracking.estimator.window, group.tracking.estimator.order)
        if group.tracking.feed_forward:
            target_fn = estimator.estimate
        else:
            def target_fn(t):
                return estimator.latest(), None
    loop = ClosedLoop(s, i, table, target_fn)
    validator = protocol.Validator()
    stop = Stop(parent_pid)

    session = open_session("client", connect)
    try:
        pub = session.declare_publisher(keys.coord(i), congestion_control=zenoh.CongestionControl.DROP,
                                        priority=zenoh.Priority.REAL_TIME, express=True)
        pub_state = session.declare_publisher(keys.state(i), congestion_control=zenoh.CongestionControl.DROP)
        pub_stats = session.declare_publisher(keys.stats(i), congestion_control=zenoh.CongestionControl.DROP)
        subs = [(links[k], session.declare_subscriber(keys.coord(j), FifoChannel(256)))
                for k, j in enumerate(neighbours)]
        target_sub = None
        if estimator is not None:
            target_sub = session.declare_subscriber(keys.pose(s.spec.target.name), FifoChannel(1024))
        token = session.liveliness().declare_token(keys.alive("agent", i))
        if epoch is None:
            epoch = fetch_epoch(session, keys.epoch, stop, lambda text: log(i, text))
            if epoch is None:
                return 0
        k = max(0, math.ceil((time.time() - epoch) / period_wall - 1e-9))
        joined = k == 0 or not links  # a late start joins from its neighbours' consensus
        join_deadline = k * period + net.neighbour_timeout
        t_state = k * period                   # the simulated time the plant state is at
        ticks = late = skipped = sent = substeps = 0
        rejected_other = 0
        subscribed = [keys.coord(j) for j in neighbours] + ([keys.pose(s.spec.target.name)] if target_sub else [])
        log(i, f"running as pid {os.getpid()}: {net.rate_hz:g} Hz from tick {k}; subscribes to: {' '.join(subscribed)}")
        while stop.wait_until(epoch + k * period_wall):
            now = time.time()
            lateness = now - (epoch + k * period_wall)
            if lateness > period_wall:         # whole periods missed: go on from the current tick
                jump = int(lateness / period_wall)
                skipped += jump
                k += jump
                lateness -= jump * period_wall
            if lateness > 0.5 * period_wall:
                late += 1
            ticks += 1
            t = k * period
            for link, sub in subs:
                while (sample := sub.try_recv()) is not None:
                    msg = validator.coord(sample.payload.to_bytes(), link.sender)
                    if msg is None:
                        link.rejected += 1
                    else:
                        link.arrive(msg, now)
            if target_sub is not None:
                while (sample := target_sub.try_recv()) is not None:
                    pose = validator.pose(sample.payload.to_bytes(), n)
                    if pose is None:
                        rejected_other += 1
                    else:
                        estimator.update(pose.t_sim, tuple(pose.p))
            table.release(now, t)
            if not joined:
                joined = loop.join(t) or t >= join_deadline
                if joined:
                    log(i, f"joined at t = {t:.2f} s from {table.active} neighbours")
            ready = joined and (estimator is None or estimator.ready)
            if ready and t_state < t - 1e-12:  # catch up over skipped ticks
                substeps = loop.advance(t_state, t)
            t_state = t
            if ready:
                y = loop.y
                pub.put(protocol.encode(protocol.Coord(protocol.VERSION, i, k, t, time.time(),
                                                       y[n + 1], y[n + 2])))
                sent += 1
                if k % telemetry_every == 0:
                    F = loop.rates(t)
                    pub_state.put(protocol.encode(protocol.State(
                        protocol.VERSION, i, k, t, time.time(), list(y[:n]), y[n], y[n + 1], y[n + 2],
                        F[n + 1], F[n + 2], table.active, substeps)))
            if k % stats_every == 0:
                pub_stats.put(protocol.encode(protocol.Stats(
                    protocol.VERSION, i, t, time.time(), ticks, late, skipped, sent, rejected_other,
                    [link.stats() for link in links])))
            if ready:
                substeps = loop.advance(t, t + period)
                t_state = t + period
            k += 1
        log(i, f"stopping ({stop.reason}) after {ticks} ticks, {late} late, {skipped} skipped")
        token.undeclare()
        return 0
    finally:
        session.close()
