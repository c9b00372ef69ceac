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

`plant.engine` says what moves the robots: the kinematic stand-in (plant/robots.py) or MuJoCo
(plant/physics.py: mass, motors, onboard controllers, contacts). Twice a simulated second, and at
every new collision, the plant publishes its account on ``plant/status`` (protocol.PlantStatus)
for the monitor's summary (at once after a second behind or a reset of the world, too). On the
wall clock it also judges itself, whichever the engine: a simulated second in which its world
took longer than the run allows it in wall time (time scale included) is a second behind, said
in its log and counted, and the monitor fails a run whose plant fell behind: robots that move in
slow motion would make every number of the run a lie.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter

from dgvf.core.scenario import Scenario
from dgvf.runtime import protocol
from dgvf.runtime.clock import WALL, Grid
from dgvf.runtime.net import Stop, serve
from dgvf.runtime.protocol.keys import new_incarnation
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


class Plant:
    """The plant's loop: ``attach`` to a transport, ``begin`` at the epoch, then ``wake`` at
    every ``next_wake`` (dgvf.runtime.clock)."""

    def __init__(self, s: Scenario, time_scale: float = 1.0, clock=WALL, say=log):
        plant, safety = s.spec.plant, s.spec.safety
        self.s, self.clock, self.time_scale, self.log = s, clock, time_scale, say
        if plant.engine == "mujoco":
            try:
                from .physics import PhysicsFleet  # only this plant imports mujoco
            except ImportError as e:
                raise SystemExit(f"plant: plant.engine = \"mujoco\" needs MuJoCo and numba ({e}): install the "
                                 "physics extra, pip install -e '.[physics]'") from None

            PhysicsFleet.quiet(say)
            self.fleet = PhysicsFleet(s)
        else:
            self.fleet = Fleet(s)
        self.period = 1.0 / plant.pose_rate_hz
        self.period_wall = self.period / time_scale
        self.sensed_every = max(1, round(plant.pose_rate_hz / safety.sensed_rate_hz))
        self.validator = protocol.Validator()
        self.io = [RobotIO(s, i, clock=clock) for i in range(s.count)]
        self.lead = 2 * self.period + s.spec.limits.clock_skew * time_scale
        self.ages = Counter()        # commands by their age at arrival (sim ms)
        self.missed = 0              # ticks the plant missed
        self.closest = (math.inf, 0.0)   # (m, t): the closest two robots came, true positions, every tick
        self.status_at = 0.0     # s, simulated: the next status message (twice a second)
        self.inc, self.seq = new_incarnation(), 0
        self.busy = 0.0          # wall s the world took, this second of the clock and over the run
        self.busy_total = 0.0
        self.simulated = 0.0
        self.window_start: int | None = None
        self.behind = 0          # seconds of the clock in which the world could not keep up
        self.told = (0, 0, 0)    # collisions, seconds behind and resets the last status message told

    def attach(self, net) -> None:
        # not express: every robot's pose goes out at once, and batched they fit in one or two
        # batches of the link's queue instead of one batch each (dropped once the queue is full)
        self.pose_pubs = [net.publisher(r.pose_key) for r in self.io]
        self.sensed_pubs = [net.publisher(r.sensed_key) for r in self.io] if self.s.spec.safety.distance > 0 else None
        self.cmds = [net.ring(r.cmd_key, 8) for r in self.io]
        self.token = net.token(protocol.Keys(self.s.name).alive("plant", "plant"))
        self.status_pub = net.publisher(protocol.Keys(self.s.name).plant_status, reliable=True)

    def begin(self, epoch: float) -> None:
        for r in self.io:
            r.epoch, r.scale = epoch, self.time_scale
        self.grid = Grid(epoch, self.period_wall, self.clock.now())
        self.t_prev = self.grid.k * self.period
        plant = self.s.spec.plant
        self.log(f"{self.s.count} robots, poses at {plant.pose_rate_hz:g} Hz on {self.io[0].pose_key} ... "
            f"({plant.format}), commands on {self.io[0].cmd_key} ..., latency {plant.latency_ms:g} ms")

    def next_wake(self) -> float:
        return self.grid.deadline()

    def wake(self) -> None:
        """Take the commands, move every robot to now (over missed ticks too), publish the present."""
        jump, _ = self.grid.arrive(self.clock.now())
        self.missed += jump
        k, fleet, io = self.grid.k, self.fleet, self.io
        t = k * self.period
        for i, ring in enumerate(self.cmds):
            for payload in ring.payloads():
                cmd = io[i].decode_command(payload, self.validator, t)
                robot = fleet.robots[i]
                if cmd is None or cmd.t_sim > t + self.lead:
                    continue
                if io[i].topics is None:  # stamped (a ROS 2 Twist is not): an older one is stale
                    if cmd.t_sim < robot.last_stamp:
                        continue
                    robot.last_stamp = cmd.t_sim
                # the latency counts from the command's own time, whatever this loop's rate:
                # a robot polled at 25 Hz must not add 40 ms of its own
                robot.command(min(cmd.t_sim, t), cmd.u)
                self.ages[round(1e3 * (t - cmd.t_sim))] += 1   # ms
        began = time.perf_counter()
        fleet.step(self.t_prev, t - self.t_prev)
        self.busy += time.perf_counter() - began
        self.simulated += t - self.t_prev
        self.t_prev = t
        self._keep_up(k)
        self.closest = min(self.closest, (fleet.min_distance(), t))   # the truth the monitor's samples can miss
        poses = [fleet.measured(i) for i in range(self.s.count)]
        for i, (p, theta) in enumerate(poses):
            self.pose_pubs[i].put(io[i].encode_pose(t, p, theta), attachment=io[i].attachment)
        if self.sensed_pubs is not None and k % self.sensed_every == 0:
            now = self.clock.now()
            for i in range(self.s.count):
                msg = protocol.Sensed(protocol.VERSION, i, k, t, now, fleet.sensed(i, poses), fleet.own(i, poses))
                self.sensed_pubs[i].put(protocol.encode(msg))
        told = (sum(fleet.collisions.values()), self.behind, fleet.resets)
        if t >= self.status_at or told != self.told:   # news at once: the end of a run may come next
            self.told = told
            self.status_at = max(self.status_at, math.floor(2 * t) / 2 + 0.5)
            self.status_pub.put(protocol.encode(self.status(t)))
        self.grid.k += 1

    def _keep_up(self, k: int) -> None:
        """Whether the world kept up with the clock over the last simulated second (wall clock
        only: on a virtual clock, dgvf.runtime.lockstep, time is what the driver says)."""
        if self.window_start is None:
            self.window_start = k
        ticks = k - self.window_start
        if ticks * self.period < 1.0:
            return
        allowed = ticks * self.period_wall   # wall s the clock gave this window
        if self.clock is WALL and self.busy > allowed:
            self.behind += 1
            if self.behind == 1 or self.behind % 10 == 0:
                self.log(f"cannot keep up: the world took {self.busy:.2f} s of wall time for {allowed:.2f} s "
                         f"({ticks * self.period / self.busy:.2f} times real time; the run needs {self.time_scale:g}); "
                         f"{self.behind} s behind so far: the run will be reported failed")
        self.busy_total += self.busy
        self.busy, self.window_start = 0.0, k

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second of the plant's world over the run (0: not measured)."""
        busy = self.busy_total + self.busy
        return self.simulated / busy if busy > 0 else 0.0

    def status(self, t: float) -> protocol.PlantStatus:
        self.seq += 1
        fleet = self.fleet
        closest, when = self.closest
        return protocol.PlantStatus(
            protocol.VERSION, self.inc, self.seq, t, self.clock.now(), self.s.spec.plant.engine,
            self.real_time_factor, self.behind, self.missed, -1.0 if math.isinf(closest) else closest, when,
            [[i, j, n] for (i, j), n in sorted(fleet.collisions.items())],
            sum(fleet.contact_steps.values()) / self.s.spec.plant.physics_rate_hz, fleet.resets)

    def report(self, reason: str) -> None:
        robots, ages = self.fleet.robots, self.ages
        late = sum(r.late for r in robots)
        superseded = sum(r.superseded for r in robots)
        self.log(f"stopping ({reason}); dropped commands: {dict(self.validator.rejected) or 'none'}; "
            f"{late} came after the moment they were to act, {superseded} never acted (a newer one was due); "
            f"watchdog stops: {sum(r.watchdog for r in robots)}; ticks missed: {self.missed}")
        self.log(f"closest pair (true positions, every tick): {self.closest[0]:.4f} m at t = {self.closest[1]:.2f} s "
            f"(safety distance {self.s.spec.safety.distance:g} m)")
        if self.s.spec.plant.engine == "mujoco":
            pairs = ", ".join(f"{i}-{j}: {n}" for (i, j), n in sorted(self.fleet.collisions.items())) or "none"
            self.log(f"collisions (contacts between robots' bodies), per pair: {pairs}; the world diverged and "
                     f"was reset {self.fleet.resets} times")
        self.log(f"the world ran at {self.real_time_factor:.1f} times real time ({self.s.spec.plant.engine}); "
                 f"seconds behind the clock: {self.behind}")
        if ages:
            self.log(f"command age at arrival (sim ms): p50 {_quantile(ages, 0.5)}, p99 {_quantile(ages, 0.99)}, "
                f"max {max(ages)}")


def run(s: Scenario, connect: list[str], epoch: float | None = None, time_scale: float = 1.0,
        parent_pid: int | None = None, credentials=None, zenoh_config: str | None = None) -> int:
    plant, stop = Plant(s, time_scale), Stop(parent_pid)
    if serve(plant, connect, epoch, protocol.Keys(s.name), stop, credentials, zenoh_config, log):
        plant.report(stop.reason)
    return 0
