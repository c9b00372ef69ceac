"""The MuJoCo plant (`dgvf plant --engine mujoco`, plant/physics.py): robots with mass, motors and
onboard controllers behind the same keys as the kinematic stand-in.

The robot models and their controllers alone; then whole fleets in lock step (the real agent,
plant, target and monitor loops on one virtual clock, dgvf.runtime.lockstep), where the world's
contacts are the collisions; last, real processes: `dgvf run --plant mujoco` and a plant that
cannot keep up with the clock. Numbers and the commands that measured them: docs/real-robots.md,
"Robots with mass". Cost: about 40 s of CPU in the parallel part, 25 s in the fleet part.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from runtime_helpers import dgvf_run, processes_with, run_env

from dgvf.core.scenario import ScenarioError, load
from dgvf.plant.onboard import QuadrotorCascade, WheelSpeedPI, allocation
from dgvf.plant.physics import PhysicsFleet
from dgvf.runtime.lockstep import Lockstep

MUJOCO = ["plant.kind=external", "plant.engine=mujoco"]
#: paper-enclosing at a quadrotor's scale: the circle f of radius 6 m (not 30) at 0.9 m/s, the
#: orbit a tenth of the paper's size times three, from starts in a box of 16 m, the speed held to
#: 3 m/s and the filter keeping the rotors apart (D = 0.7 m; a quadrotor spans 0.52 m)
QUADROTOR_ENCLOSING = [
    "interception.curve.radius=6", "target.motion.curve.radius=6", "groups[0].orbit.scale=0.3",
    "initial.position.box=[[-8.0, -8.0, -4.0], [8.0, 8.0, 4.0]]", "speeds.w1=0.15", "speeds.w2=0.3",
    "target.motion.rate=0.15", "robot.v_max=3", "safety.distance=0.7", "safety.sensing_range=3",
    "tolerances.path=0.05", "tolerances.coord=0.01"]


def drive(fleet: PhysicsFleet, command, seconds: float, period: float = 0.01) -> None:
    """Send every robot ``command(t)`` every tick, as a plant's loop does with its agents'."""
    for k in range(round(seconds / period)):
        t = k * period
        for r in fleet.robots:
            r.command(t, command(t))
        fleet.step(t, period)


# --- the robots -------------------------------------------------------------------------------


def test_the_onboard_controllers_hold_their_limits_and_hover():
    s = load("paper-enclosing", MUJOCO)
    q = s.spec.plant.quadrotor
    np.testing.assert_allclose(np.linalg.inv(allocation(q.arm, q.torque_coefficient)) @ allocation(
        q.arm, q.torque_coefficient), np.eye(4), atol=1e-12)
    cascade = QuadrotorCascade(3, q, 0.01, np.zeros(3))
    cascade.velocity(np.zeros((3, 3)), np.zeros((3, 3)))
    level = np.tile([1.0, 0.0, 0.0, 0.0], (3, 1))
    np.testing.assert_allclose(cascade.thrusts(level, np.zeros((3, 3))), q.mass * 9.81 / 4, rtol=1e-12)
    cascade.velocity(np.tile([50.0, 0.0, 0.0], (3, 1)), np.zeros((3, 3)))   # far beyond what it can do
    tilt = math.atan2(math.hypot(*cascade.accel[0, :2]), cascade.accel[0, 2])
    assert tilt == pytest.approx(q.tilt_max)
    assert cascade.thrusts(level, np.zeros((3, 3))).max() <= q.thrust_max

    g = load("safety-head-on", ["plant.engine=mujoco"]).spec.plant.ground
    wheels = WheelSpeedPI(1, g, 0.002)
    tau = wheels.torques(np.array([[10.0, 0.0]]), np.zeros((1, 2)))   # 10 m/s: the motors saturate
    np.testing.assert_array_equal(tau, [[g.wheel_torque_max, g.wheel_torque_max]])
    np.testing.assert_array_equal(wheels.integral, 0.0)                # and the integral holds


def test_a_ground_robot_drives_its_twist_and_a_quadrotor_flies_its_velocity():
    """Each robot's onboard loop makes the physics follow the command: a ground robot's speed and
    turn rate within 1 % after 3 s, a quadrotor's velocity within 0.05 m/s after 3 s (its velocity
    loop's integral overshoots a step by 6 % at 1.5 s before it settles)."""
    ground = PhysicsFleet(load("safety-head-on", ["plant.engine=mujoco"]))
    drive(ground, lambda t: (0.2, 0.4), 3.0)
    vx, vy, omega = ground.velocities[0]
    assert math.hypot(vx, vy) == pytest.approx(0.2, rel=0.01) and omega == pytest.approx(0.4, rel=0.01)
    assert ground.robots[0].x[0] < 0.5 and ground.robots[0].theta > math.pi / 2 + 1.0   # turned left

    air = PhysicsFleet(load("paper-enclosing", MUJOCO))
    start = np.array([r.x for r in air.robots])
    drive(air, lambda t: (1.0, 0.0, 0.5), 3.0)
    np.testing.assert_allclose(air.velocities[:, :3], np.tile([1.0, 0.0, 0.5], (10, 1)), atol=0.05)
    moved = np.array([r.x for r in air.robots]) - start
    assert (moved[:, 0] > 2.5).all() and (np.abs(moved[:, 1]) < 0.05).all()


def test_wheels_on_a_slippery_floor_spin_faster_than_the_robot_drives():
    """plant.ground.friction is the wheels' grip: at 0.02 a hard start spins the wheels (the motors
    saturate against the robot's inertia) where at 1.0 the robot keeps up with them."""
    slip = []
    for mu in (1.0, 0.02):
        fleet = PhysicsFleet(load("safety-head-on", ["plant.engine=mujoco", f"plant.ground.friction={mu}"]))
        drive(fleet, lambda t: (0.3, 0.0), 0.3)
        g = fleet.s.spec.plant.ground
        rim = np.abs(fleet.data.qvel[fleet.wheel_idx[0]]).mean() * g.wheel_radius
        slip.append(rim - math.hypot(*fleet.velocities[0, :2]))
    assert slip[0] < 0.01 < slip[1], slip


def test_a_physics_plant_is_refused_where_it_has_no_robot_model():
    with pytest.raises(ScenarioError, match=r"plant\.engine.*ground robots for 2D unicycles"):
        load("table1-case1", MUJOCO)           # 2D single integrators
    with pytest.raises(ScenarioError, match=r"plant\.engine.*plant\.kind = \"external\""):
        load("paper-experiment-circle", ["plant.engine=mujoco"])
    with pytest.raises(ScenarioError, match=r"plant\.ground\.controller_rate_hz"):
        load("safety-head-on", ["plant.engine=mujoco", "plant.ground.controller_rate_hz=1000"])
    with pytest.raises(ScenarioError, match=r"plant\.quadrotor\.mass"):
        load("paper-enclosing", [*MUJOCO, "plant.quadrotor.mass=0"])
    with pytest.raises(ScenarioError, match=r"plant\.quadrotor\.velocity_rate_hz.*above"):
        load("paper-enclosing", [*MUJOCO, "plant.quadrotor.velocity_rate_hz=400",
                                 "plant.quadrotor.attitude_rate_hz=200"])
    with pytest.raises(ScenarioError, match=r"plant\.ground\.wheel_track.*stick out"):
        load("safety-head-on", ["plant.engine=mujoco", "plant.ground.wheel_track=0.07"])
    load("safety-head-on", ["plant.engine=mujoco", "plant.physics_rate_hz=250",
                            "plant.ground.controller_rate_hz=250"])   # the quadrotor's rates are not asked


# --- fleets in lock step ----------------------------------------------------------------------


def second_half(fleet: Lockstep, summary: dict) -> tuple[np.ndarray, np.ndarray]:
    """The second half's path errors (max over robots per sample) and which samples were within tolerance."""
    series, tol = fleet.monitor.obs.series, summary["tolerances"]
    t = np.array(series.t)
    half = t >= t[-1] / 2
    return np.array(series.maxima()[1])[half], np.array(series.within(tol["path"], tol["coord"]))[half]


def test_the_experiment_converges_with_ground_robots():
    """paper-experiment-circle driving MuJoCo ground robots, as tests/test_lockstep_robots.py
    drives the kinematic stand-in (30 ms latency, 5 mm pose noise judged at 30 mm, the filter at
    D = 0.02 m), judged the same way. The wheels' lag adds about 1e-4 m to the noise's 1.2e-2 m
    (docs/real-robots.md)."""
    fleet = Lockstep("paper-experiment-circle", [*MUJOCO, "plant.latency_ms=30", "plant.pose_noise_std=0.005",
                                                 "tolerances.path=0.03", "safety.distance=0.02", "duration=30"])
    summary = fleet.run()
    assert summary["status"] == "completed" and summary["safety"]["stopped_at_the_end"] == []
    path, ok = second_half(fleet, summary)
    assert ok.mean() >= 0.75, path[~ok]
    plant = summary["plant"]
    assert plant["engine"] == "mujoco" and plant["collisions"] == 0 and plant["seconds_behind"] == 0
    assert plant["closest"] >= 0.02 and plant["real_time_factor"] > 0


def test_ground_robots_sent_head_on_touch_only_without_the_filter():
    """safety-head-on with bodies: with the filter (D = 0.1 m) the two robots (0.07 m across)
    never touch; without it they meet head on and push against each other, and the world's
    contacts are counted as collisions in the summary, with the time spent touching."""
    filtered = Lockstep("safety-head-on", ["plant.engine=mujoco", "duration=12"]).run()
    assert filtered["plant"]["collisions"] == 0 and filtered["plant"]["closest"] >= 0.1
    fleet = Lockstep("safety-head-on", ["plant.engine=mujoco", "safety.distance=0", "duration=12"])
    unfiltered = fleet.run()
    plant = unfiltered["plant"]
    assert plant["collisions"] >= 1 and plant["collisions_per_pair"] == {"0-1": plant["collisions"]}
    assert plant["contact_time"] > 0.5 and plant["closest"] < 2 * fleet.s.spec.plant.ground.radius
    assert unfiltered["status"] == "completed"


def test_quadrotors_enclose_the_target_with_the_filter_and_no_contact():
    """paper-enclosing at a quadrotor's scale (QUADROTOR_ENCLOSING): the ten quadrotors converge
    to the lag their velocity loop leaves. A velocity setpoint that turns at |a| is followed
    |a| / k_v behind (k_v = plant.quadrotor.velocity_gain = 3 /s), and the field, of gain k = 1 /s,
    holds the path error at about that lag over k: at most 0.113 m in the second half of 60 s
    (bench/plant_engines.py, docs/real-robots.md). Coordination is unaffected."""
    fleet = Lockstep("paper-enclosing", [*MUJOCO, *QUADROTOR_ENCLOSING, "duration=30"])
    summary = fleet.run()
    assert summary["status"] == "completed" and summary["safety"]["stopped_at_the_end"] == []
    path, _ = second_half(fleet, summary)
    assert path.max() < 0.15, path.max()
    assert max(summary["final"]["coord_error_max"]) < 0.01
    assert summary["plant"]["collisions"] == 0 and summary["plant"]["closest"] > 0.52


def test_a_world_that_blows_up_fails_the_run_and_says_why(tmp_path, monkeypatch):
    """A physics state gone to infinity makes MuJoCo reset the world to its start (the robots
    jump back): the plant counts it, its log says MuJoCo's warning (not a MUJOCO_LOG.TXT in the
    working directory), and the run is failed."""
    monkeypatch.chdir(tmp_path)
    fleet = Lockstep("safety-head-on", ["plant.engine=mujoco", "duration=4"])
    fleet.script.at(2.0, lambda: fleet.plant.fleet.data.qvel.fill(1e30))
    summary = fleet.run()
    assert summary["status"] == "failed" and summary["plant"]["physics_resets"] >= 1
    assert any("mujoco: Nan, Inf or huge value" in line for line in fleet.logs["plant"])
    assert list(tmp_path.iterdir()) == []


# --- real processes ---------------------------------------------------------------------------


@pytest.mark.fleet
def test_dgvf_run_with_a_physics_plant_counts_collisions_and_fails_when_the_world_falls_behind(tmp_path):
    """`dgvf run --plant mujoco`: the plant process runs the world and the summary says what it
    saw (collisions of two robots driven into each other without the filter). Then the same
    world stepped at 10 kHz in a run ten times faster than real time, which its two robots' physics
    cannot do on this machine (about 4 times real time at 10 kHz): the plant says so in its log,
    and the run is reported failed instead of measured in slow motion."""
    env = run_env()
    try:
        proc, summary = dgvf_run(["safety-head-on", "--plant", "mujoco", "--duration", "8", "--set",
                                  "safety.distance=0"], tmp_path / "touch", env, 120)
        assert proc.returncode == 0, proc.stderr[-3000:]
        plant = summary["plant"]
        assert plant["engine"] == "mujoco" and plant["collisions"] >= 1 and plant["seconds_behind"] == 0

        # 20 s at time scale 10: 2 s of wall time, in which the world covers a few simulated seconds
        proc, summary = dgvf_run(["safety-head-on", "--plant", "mujoco", "--duration", "20", "--time-scale", "10",
                                  "--set", "plant.physics_rate_hz=10000"], tmp_path / "slow", env, 120)
        assert summary["status"] == "failed" and summary["plant"]["seconds_behind"] >= 1, summary.get("plant")
        assert proc.returncode != 0
        plant_log = (tmp_path / "slow" / "logs" / "plant.log").read_text()
        assert "cannot keep up" in plant_log
    finally:
        assert processes_with(env) == []
