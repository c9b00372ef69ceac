"""`dgvf plant --scenario S`: the robots' hardware and motion capture, as one process.

It stands in for real robots: it integrates every robot's dynamics from the commands its agent
publishes (plant/robots.py: actuation latency, the model's speed and turn limits, a watchdog that
stops a robot without commands), and publishes each robot's measured pose at the motion-capture
rate (`plant.pose_rate_hz`, with `plant.pose_noise_std`) and what each robot's sensor sees (the
robots within `safety.sensing_range`), on that robot's own keys, in the scenario's
`plant.format` (dgvf.runtime.robot_io). Robots do not stop existing when their agent does: a
restarted agent finds its robot where it stopped.

It ticks on the shared clock (the launcher's epoch, or --epoch) like the agents. A command acts
`plant.latency_ms` after its own time stamp (a ROS 2 Twist has none: after its arrival), so the
latency a robot shows is the scenario's, not the plant's own polling period.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from collections import Counter

from dgvf.core.scenario.build import Scenario
from dgvf.runtime import protocol
from dgvf.runtime.net import Stop, fetch_epoch, open_session
from dgvf.runtime.robot_io import RobotIO

from .robots import Fleet


def log(text: str) -> None:
    print(f"plant: {text}", file=sys.stderr, flush=True)


def _quantile(counts: Counter, q: float) -> int:
    """The q-quantile of values counted in ``counts``."""
    total, seen = sum(counts.values()), 0
    for value in sorted(counts):
        seen += counts[value]
        if seen >= q * total:
            return value
    return max(counts)


def run(s: Scenario, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None, credentials=None, zenoh_config: str | None = None) -> int:
    import zenoh
    from zenoh.handlers import RingChannel

    plant, safety = s.spec.plant, s.spec.safety
    keys = protocol.Keys(s.name)
    fleet = Fleet(s)
    period = 1.0 / plant.pose_rate_hz
    sensed_every = max(1, round(plant.pose_rate_hz / safety.sensed_rate_hz))
    validator = protocol.Validator()
    stop = Stop(parent_pid)
    session = open_session("client", connect, stop=stop, credentials=credentials, config_file=zenoh_config,
                           announce=log)
    try:
        io = [RobotIO(s, i) for i in range(s.count)]
        drop = zenoh.CongestionControl.DROP
        # not express: every robot's pose goes out at once, and batched they fit in one or two
        # batches of the link's queue instead of one batch each (dropped once the queue is full)
        pose_pubs = [session.declare_publisher(r.pose_key, congestion_control=drop) for r in io]
        sensed_pubs = [session.declare_publisher(r.sensed_key, congestion_control=drop) for r in io] \
            if safety.distance > 0 else None
        cmds = [session.declare_subscriber(r.cmd_key, RingChannel(8)) for r in io]
        token = session.liveliness().declare_token(keys.alive("plant", "plant"))
        if epoch is None:
            epoch = fetch_epoch(session, keys.epoch, stop, log)
            if epoch is None:
                return 0
        for r in io:
            r.epoch, r.scale = epoch, time_scale
        period_wall = period / time_scale
        k = max(0, math.ceil((time.time() - epoch) / period_wall - 1e-9))
        log(f"{s.count} robots, poses at {plant.pose_rate_hz:g} Hz on {io[0].pose_key} ... "
            f"({plant.format}), commands on {io[0].cmd_key} ..., latency {plant.latency_ms:g} ms")
        gc.freeze()
        lead = 2 * period + s.spec.limits.clock_skew * time_scale
        t_prev = k * period
        ages, missed = Counter(), 0   # commands by their age at arrival (sim ms), ticks the plant missed
        closest = (math.inf, 0.0)    # (m, t): the closest two robots came, true positions, every tick
        while stop.wait_until(epoch + k * period_wall):
            behind = time.time() - (epoch + k * period_wall)
            if behind > period_wall:  # missed ticks: integrate over them, publish the present
                k += int(behind / period_wall)
                missed += int(behind / period_wall)
            t = k * period
            for i, sub in enumerate(cmds):
                while (sample := sub.try_recv()) is not None:
                    cmd = io[i].decode_command(sample.payload.to_bytes(), validator, t)
                    robot = fleet.robots[i]
                    if cmd is None or cmd.t_sim > t + lead:
                        continue
                    if io[i].topics is None:  # stamped (a ROS 2 Twist is not): an older one is stale
                        if cmd.t_sim < robot.last_stamp:
                            continue
                        robot.last_stamp = cmd.t_sim
                    # the latency counts from the command's own time, whatever this loop's rate:
                    # a robot polled at 25 Hz must not add 40 ms of its own
                    robot.command(min(cmd.t_sim, t), cmd.u)
                    ages[round(1e3 * (t - cmd.t_sim))] += 1   # ms
            fleet.step(t_prev, t - t_prev)
            t_prev = t
            closest = min(closest, (fleet.min_distance(), t))   # the truth the monitor's samples can miss
            poses = [fleet.measured(i) for i in range(s.count)]
            for i, (p, theta) in enumerate(poses):
                pose_pubs[i].put(io[i].encode_pose(t, p, theta), attachment=io[i].attachment)
            if sensed_pubs is not None and k % sensed_every == 0:
                for i in range(s.count):
                    msg = protocol.Sensed(protocol.VERSION, i, k, t, time.time(), fleet.sensed(i, poses),
                                          fleet.own(i, poses))
                    sensed_pubs[i].put(protocol.encode(msg))
            k += 1
        token.undeclare()
        late = sum(r.late for r in fleet.robots)
        superseded = sum(r.superseded for r in fleet.robots)
        log(f"stopping ({stop.reason}); dropped commands: {dict(validator.rejected) or 'none'}; "
            f"{late} came after the moment they were to act, {superseded} never acted (a newer one was due); "
            f"watchdog stops: {sum(r.watchdog for r in fleet.robots)}; ticks missed: {missed}")
        log(f"closest pair (true positions, every tick): {closest[0]:.4f} m at t = {closest[1]:.2f} s "
            f"(safety distance {safety.distance:g} m)")
        if ages:
            log(f"command age at arrival (sim ms): p50 {_quantile(ages, 0.5)}, p99 {_quantile(ages, 0.99)}, "
                f"max {max(ages)}")
        return 0
    finally:
        session.close()
