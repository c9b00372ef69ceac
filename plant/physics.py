"""`dgvf plant --engine mujoco`: every robot of the scenario in one MuJoCo world, with mass,
motors and the onboard controller a real one carries, behind the same keys as the kinematic
stand-in (plant/robots.py), so an agent cannot tell it from hardware.

- A unicycle scenario (2D) gets differential-drive ground robots on a floor
  (plant/models/ground.xml): the agent's Twist (v, omega) becomes wheel speeds, a PI loop per
  wheel the motor torques (plant/onboard.py), at ``plant.ground.controller_rate_hz``.
- A 3D single-integrator scenario gets quadrotors (plant/models/quadrotor.xml): the agent's
  velocity is the setpoint of a velocity, attitude and body-rate cascade, the rotors follow their
  thrust with a lag, and linear drag slows the body.

Commands keep the stand-in's rules (actuation latency from the command's stamp, the model's
limits, the watchdog: plant/robots.Robot), taken at every onboard controller tick. Poses are
read from the physics state, and every contact between two robots' bodies is a collision,
counted per pair (a pair's collision begins when they touch and ends when they part).

The world steps at ``plant.physics_rate_hz`` (500 Hz by default) to the plant's clock (the plant
times it: plant/main.py). Only this module and plant/onboard.py import mujoco and numba.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from string import Template

import mujoco
import numpy as np

from .onboard import QuadrotorCascade, WheelSpeedPI, any_near
from .robots import Fleet

MODELS = Path(__file__).parent / "models"
CLEARANCE = 0.005   # m, a ground robot's body above the floor
#: the warnings of a world whose state blew up (MuJoCo resets it to its start after each)
DIVERGED = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


def _ground_values(p, i: int, x: list[float], theta: float) -> dict:
    caster = p.wheel_radius / 4
    return dict(i=i, x=x[0], y=x[1], qw=math.cos(theta / 2), qz=math.sin(theta / 2),
                radius=p.radius, half_height=0.02, body_z=-p.wheel_radius + CLEARANCE + 0.02, mass=p.mass,
                caster_radius=caster, caster_x=max(p.radius - caster - 0.002, p.radius / 2),
                caster_z=-(p.wheel_radius - caster), half_track=p.wheel_track / 2, wheel_radius=p.wheel_radius,
                wheel_mass=p.wheel_mass, armature=p.armature, friction=p.friction, torque_max=p.wheel_torque_max)


def _quadrotor_values(q, i: int, x: list[float]) -> dict:
    ixx, iyy, izz = q.inertia
    return dict(i=i, x=x[0], y=x[1], z=x[2], mass=q.mass, ixx=ixx, iyy=iyy, izz=izz, arm=q.arm,
                rotor_radius=q.rotor_radius, thrust_max=q.thrust_max, torque_coefficient=q.torque_coefficient,
                motor_time_constant=q.motor_time_constant)


def world_xml(s, poses: list[tuple[list[float], float]]) -> str:
    """The scenario's world as MJCF: one robot model per robot at its start pose (and a floor for
    ground robots)."""
    plant = s.spec.plant
    ground = s.n == 2
    template = Template((MODELS / ("ground.xml" if ground else "quadrotor.xml")).read_text())
    world = ET.fromstring(
        f'<mujoco model="dgvf-{s.name}"><option timestep="{1.0 / plant.physics_rate_hz!r}" '
        'integrator="Euler" solver="CG"/><worldbody/><actuator/></mujoco>')
    body, actuators = world.find("worldbody"), world.find("actuator")
    if ground:
        # no friction of its own: a contact takes the larger of its geoms' (the wheels' plant.ground.friction)
        ET.SubElement(body, "geom", name="floor", type="plane", size="0 0 1", contype="0", conaffinity="1",
                      condim="1", friction="0 0 0")
    for i, (x, theta) in enumerate(poses):
        values = _ground_values(plant.ground, i, x, theta) if ground else _quadrotor_values(plant.quadrotor, i, x)
        robot = ET.fromstring(template.substitute(values))
        body.extend(robot.find("worldbody"))
        actuators.extend(robot.find("actuator"))
    return ET.tostring(world, encoding="unicode")


def _turn_rate(quat: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """The turn rate about the world's z axis: the last row of the body-to-world rotation of
    each unit quaternion (N, 4: w, x, y, z) times the body rates (N, 3)."""
    w, x, y, z = quat.T
    wx, wy, wz = omega.T
    return 2 * (x * z - w * y) * wx + 2 * (y * z + w * x) * wy + (1 - 2 * (x * x + y * y)) * wz


def _yaw(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class PhysicsFleet(Fleet):
    """The robots of plant/robots.Fleet (commands, latency, limits, watchdog, noise, sensing),
    moved by MuJoCo instead of kinematics."""

    def __init__(self, s):
        super().__init__(s)
        plant, count = s.spec.plant, s.count
        self.ground = s.n == 2
        self.model = m = mujoco.MjModel.from_xml_string(world_xml(s, [(r.x, r.theta) for r in self.robots]))
        self.data = d = mujoco.MjData(m)
        self.h = m.opt.timestep
        joints = [m.joint(f"robot{i}").id for i in range(count)]
        qpos, qvel = m.jnt_qposadr[joints], m.jnt_dofadr[joints]
        self.pos_idx = qpos[:, None] + np.arange(3)       # position, world frame
        self.quat_idx = qpos[:, None] + np.arange(3, 7)   # orientation (w, x, y, z)
        self.lin_idx = qvel[:, None] + np.arange(3)       # linear velocity, world frame
        self.ang_idx = qvel[:, None] + np.arange(3, 6)    # angular velocity, body frame
        self.bodies = np.array([m.body(f"robot{i}").id for i in range(count)])
        # the robot each colliding geom belongs to (-1: the floor, wheels and casters)
        self.geom_robot = np.full(m.ngeom, -1)
        root = {b: i for i, b in enumerate(self.bodies)}
        for g in range(m.ngeom):
            if m.geom_contype[g] & 2:
                self.geom_robot[g] = root[m.body_rootid[m.geom_bodyid[g]]]
        self.setpoint = np.zeros((count, 2 if self.ground else 3))
        if self.ground:
            p = plant.ground
            self.wheel_idx = np.array([[m.jnt_dofadr[m.joint(f"wheel_{side}{i}").id] for side in ("left", "right")]
                                       for i in range(count)])
            self.every = max(1, round(plant.physics_rate_hz / p.controller_rate_hz))
            self.wheels = WheelSpeedPI(count, p, self.every * self.h)
            self.reach = 2 * max(p.radius, p.wheel_track / 2 + p.wheel_radius) + 0.01
        else:
            q = plant.quadrotor
            self.every = max(1, round(plant.physics_rate_hz / q.attitude_rate_hz))
            # the velocity loop every so many attitude ticks (its rate rounded to a whole number of them)
            self.velocity_ticks = max(1, round(plant.physics_rate_hz / q.velocity_rate_hz / self.every))
            self.flight = QuadrotorCascade(count, q, self.velocity_ticks * self.every * self.h,
                                           _yaw(d.qpos[self.quat_idx]))
            d.act[:] = d.ctrl[:] = q.mass * 9.81 / 4   # the rotors already at hover thrust
            self.drag = q.drag
            self.reach = 2 * math.hypot(q.arm + q.rotor_radius, 0.05) + 0.01
        mujoco.mj_forward(m, d)
        self.start: float | None = None   # the plant's time of physics step 0
        self.k = 0                         # physics steps taken
        self.touching: set[tuple[int, int]] = set()
        self.collisions: Counter[tuple[int, int]] = Counter()      # contacts begun, per pair
        self.contact_steps: Counter[tuple[int, int]] = Counter()   # physics steps in contact, per pair
        self.changes = np.zeros(count)   # when each robot's command in force may change
        self._control(0.0, False)        # load the compiled loops now, not in the first step
        any_near(d.xpos[self.bodies], self.reach)
        self.velocities = np.zeros((count, s.n + 1))
        self.resets = 0        # times MuJoCo found the world diverging (DIVERGED) and reset it

    @staticmethod
    def quiet(say) -> None:
        """MuJoCo's warnings to ``say`` (the plant's log) instead of a MUJOCO_LOG.TXT in the working directory."""
        mujoco.set_mju_user_warning(lambda text: say(f"mujoco: {text}"))

    # --- the world's time -----------------------------------------------------------------------

    def step(self, t: float, dt: float) -> None:
        """Run the world from t to t + dt (the physics step nearest to it)."""
        if self.start is None:
            self.start = t
        target = round((t + dt - self.start) / self.h)
        m, d = self.model, self.data
        self.changes = np.array([r.next_change() for r in self.robots])   # the plant queued new commands
        while self.k < target:
            if self.k % self.every == 0:
                tick = self.start + self.k * self.h
                # a command due before the step's start came late, unless the controller's own
                # period (a tick later than the start) is what makes it wait
                self._control(tick, first=tick <= t + 1e-9)
            mujoco.mj_step(m, d)
            self.k += 1
            self._contacts()
        for kind in DIVERGED:   # MuJoCo then resets the world to its start
            if d.warning[kind].number:
                self.resets += d.warning[kind].number
                d.warning[kind].number = 0
        self._sync()

    def _control(self, t: float, first: bool) -> None:
        """One tick of every robot's onboard controller: the commands in force now, then the motors."""
        setpoint, robots = self.setpoint, self.robots
        # only the robots whose command or watchdog is due look at their queue (27 robots asked
        # every physics step cost as much as a fifth of the physics)
        for i in np.flatnonzero(self.changes <= t + 1e-12).tolist():
            r = robots[i]
            r.take(t, first)
            setpoint[i] = 0.0 if r.stopped else r.u[: setpoint.shape[1]]
            self.changes[i] = r.next_change()
        d = self.data
        if self.ground:
            d.ctrl[:] = self.wheels.torques(setpoint, d.qvel[self.wheel_idx]).ravel()
            return
        v = d.qvel[self.lin_idx]
        if (self.k // self.every) % self.velocity_ticks == 0:
            self.flight.velocity(setpoint, v)
        d.ctrl[:] = self.flight.thrusts(d.qpos[self.quat_idx], d.qvel[self.ang_idx]).ravel()
        d.xfrc_applied[self.bodies, :3] = -self.drag * v

    def _contacts(self) -> None:
        d = self.data
        n = d.ncon
        pairs: set[tuple[int, int]] = set()
        # the contacts are read only when two robots are within reach (the floor's are always there)
        if n and any_near(d.xpos[self.bodies], self.reach):
            g = d.contact.geom[:n]
            a, b = self.geom_robot[g[:, 0]], self.geom_robot[g[:, 1]]
            hit = (a >= 0) & (b >= 0) & (a != b)
            if hit.any():
                pairs = {(min(i, j), max(i, j)) for i, j in zip(a[hit].tolist(), b[hit].tolist(), strict=True)}
        for pair in pairs - self.touching:
            self.collisions[pair] += 1
        for pair in pairs:
            self.contact_steps[pair] += 1
        self.touching = pairs

    def _sync(self) -> None:
        """The robots' poses and velocities from the physics state (what motion capture sees)."""
        d = self.data
        pos, quat = d.qpos[self.pos_idx], d.qpos[self.quat_idx]
        yaw = _yaw(quat)
        lin = d.qvel[self.lin_idx]
        turn = _turn_rate(quat, d.qvel[self.ang_idx])
        n = self.n
        self.velocities = np.column_stack([lin[:, :n], turn])
        for i, r in enumerate(self.robots):
            r.x[:] = pos[i, :n].tolist()
            r.theta = float(yaw[i])

    def velocity(self, i: int) -> list[float]:
        return self.velocities[i].tolist()
