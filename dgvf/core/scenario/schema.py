"""The scenario file format (TOML), as typed structures; docs/scenarios.md documents every key.

Decoding with msgspec rejects unknown keys and wrong types and reports the key path; checks that
need several keys at once (counts against lists, the graph, expressions, curves in 2D) are done
in dgvf.core.scenario.resolve and .validate. Units: metres, seconds, radians; rates in Hz; faults in netem's units.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from msgspec import Meta, Struct

Positive = Annotated[float, Meta(gt=0)]
NonNegative = Annotated[float, Meta(ge=0)]
Percent = Annotated[float, Meta(ge=0, le=100)]
#: gains (1/s) and parametric speeds: a bound well past any robot's (1e6/s: steps of microseconds),
#: so that a mistyped exponent is refused here instead of making the derived limits inf or nan
MAX_GAIN = 1e6
Gain = Annotated[float, Meta(gt=0, le=MAX_GAIN)]
CoordGain = Annotated[float, Meta(ge=0, le=MAX_GAIN)]
Speed = Annotated[float, Meta(ge=-MAX_GAIN, le=MAX_GAIN)]
#: robots in a group: the simulator's scale (a fleet of processes is held to MAX_PROCESSES)
MAX_ROBOTS = 100_000
Vector = Annotated[list[float], Meta(min_length=2, max_length=3)]
Name = Annotated[str, Meta(pattern=r"^[A-Za-z0-9_-]+$", min_length=1, max_length=64)]


class _Strict(Struct, forbid_unknown_fields=True, kw_only=True, omit_defaults=True):
    pass


# --- curves ------------------------------------------------------------------------------------

class _Curve(_Strict, tag_field="type", kw_only=True):
    """Common keys of every curve: p = offset + scale * R(yaw, pitch, roll) p_family(s)."""

    offset: Vector | None = None
    scale: Positive = 1.0
    yaw: float = 0.0     # rad, about z
    pitch: float = 0.0   # rad, about y
    roll: float = 0.0    # rad, about x


class ConstantCurve(_Curve, tag="constant", kw_only=True):
    point: Vector


class PointsCurve(_Curve, tag="points", kw_only=True):
    points: list[Vector]  # one per robot of the group


class TextCurve(_Curve, tag="text", kw_only=True):
    text: Annotated[str, Meta(min_length=1, max_length=64)]
    height: Positive
    counts: list[Annotated[int, Meta(ge=1)]] | None = None  # robots per character
    spacing: Positive | None = None  # x distance between characters; None: all centred


class LineCurve(_Curve, tag="line", kw_only=True):
    direction: Vector
    origin: Vector | None = None


class SineCurve(_Curve, tag="sine", kw_only=True):
    amplitude: float
    wavelength: Positive
    phase: float = 0.0


class PolynomialCurve(_Curve, tag="polynomial", kw_only=True):
    x: list[float] = msgspec.field(default_factory=lambda: [0.0])
    y: list[float] = msgspec.field(default_factory=lambda: [0.0])
    z: list[float] = msgspec.field(default_factory=lambda: [0.0])


class CircleCurve(_Curve, tag="circle", kw_only=True):
    radius: Positive


class EllipseCurve(_Curve, tag="ellipse", kw_only=True):
    a: Positive
    b: Positive


class StarCurve(_Curve, tag="star", kw_only=True):
    radius: Positive
    ratio: float
    k: float


class PolarCurve(_Curve, tag="polar", kw_only=True):
    r: str | float  # expression in s, or a constant radius


class RoseCurve(_Curve, tag="rose", kw_only=True):
    a: Positive
    k: Positive


class LimaconCurve(_Curve, tag="limacon", kw_only=True):
    a: float
    b: float


class LissajousCurve(_Curve, tag="lissajous", kw_only=True):
    amplitude: Vector
    frequency: Vector
    phase: Vector | None = None


class ExpressionCurve(_Curve, tag="expression", kw_only=True):
    x: str | float = "0"
    y: str | float = "0"
    z: str | float = "0"
    period: Positive | None = None  # for drawing a closed orbit


Curve = (ConstantCurve | PointsCurve | TextCurve | LineCurve | SineCurve | PolynomialCurve
         | CircleCurve | EllipseCurve | StarCurve | PolarCurve | RoseCurve | LimaconCurve
         | LissajousCurve | ExpressionCurve)
CURVE_TYPES = ("constant", "points", "text", "line", "sine", "polynomial", "circle", "ellipse",
               "star", "polar", "rose", "limacon", "lissajous", "expression")


# --- per-robot values --------------------------------------------------------------------------

class Range(_Strict, kw_only=True):
    """Seeded uniform draw per robot in [range[0], range[1]]."""

    range: Annotated[list[float], Meta(min_length=2, max_length=2)]


#: A value per robot: one number for all, a list (one per robot), an expression in the robot's
#: index (i: in the fleet, k: in its group, n: group size, N: fleet size), or a seeded range.
PerRobot = float | list[float] | str | Range


class Box(_Strict, kw_only=True):
    """Seeded uniform positions in the box [box[0], box[1]] (corner vectors)."""

    box: Annotated[list[Vector], Meta(min_length=2, max_length=2)]


class Initial(_Strict, kw_only=True):
    position: Box | list[Vector] | None = None
    heading: PerRobot | None = None   # rad, unicycles
    w1: PerRobot | None = None
    w2: PerRobot | None = None


# --- robots, gains, interception ---------------------------------------------------------------

class Robot(_Strict, kw_only=True):
    model: Literal["single_integrator", "unicycle"] = "single_integrator"
    v_max: Positive | None = None        # m/s
    k_theta: Positive = 5.0              # 1/s, unicycle heading gain
    heading_law: Literal["proportional", "feed_forward"] = "feed_forward"
    omega_max: Positive | None = None    # rad/s
    climb_max: Positive | None = None    # m/s


class Gains(_Strict, kw_only=True):
    k: Gain | list[Gain] = 1.0  # path gains k_j (1/s): one value or one per axis
    kc1: CoordGain = 1.0        # coordination gains
    kc2: CoordGain = 1.0


class Speeds(_Strict, kw_only=True):
    w1: Speed = 0.0  # desired parametric speed w1*' (1/s)
    w2: Speed = 0.0


class Estimator(_Strict, kw_only=True):
    """Target velocity from positions: least-squares polynomial over a sliding window."""

    window: Positive = 0.5                       # s
    order: Literal[1, 2] = 2


class TargetTracking(_Strict, kw_only=True):
    feed_forward: bool = True  # add the estimated target velocity to chi_x (False: the paper's law)
    estimator: Estimator = msgspec.field(default_factory=Estimator)


class Interception(_Strict, kw_only=True):
    """f(w1): a curve, or the target's measured position."""

    curve: Curve | None = None
    target: TargetTracking | None = None


class GroupBehaviour(_Strict, kw_only=True):
    """A group's own curve and/or offsets for a behaviour of [[behaviours]]."""

    curve: Curve | None = None
    offset: PerRobot | None = None     # per robot of the group, as w1_offset


class Group(_Strict, kw_only=True):
    name: Name
    count: Annotated[int, Meta(ge=1, le=MAX_ROBOTS)]
    orbit: Curve                       # g(w2)
    interception: Interception | None = None   # overrides the scenario's f
    w1_offset: PerRobot = 0.0          # reference configuration w1*_i
    w2_offset: PerRobot = 0.0
    k: Gain | list[Gain] | None = None  # overrides gains.k
    robot: Robot | None = None         # overrides [robot]
    initial: Initial | None = None     # overrides [initial] key by key
    behaviours: dict[str, GroupBehaviour] = msgspec.field(default_factory=dict)  # by name


class Behaviour(_Strict, kw_only=True):
    """A third, fourth, ... behaviour f_k(w_k): its own curve, clock, consensus and offsets.

    Lists in ``offset`` and ``initial`` hold one value per robot of the fleet; expressions see the
    robot's indices i (fleet), k (group), n (group size), N (fleet size).
    """

    name: Name
    curve: Curve | None = None         # the default f_k of every group
    speed: Speed = 0.0                 # w_k*' (1/s)
    kc: CoordGain = 1.0                # consensus gain kc_k
    offset: PerRobot = 0.0             # reference configuration w*_k,i
    initial: PerRobot = 0.0            # w_k at t = 0


# --- graph ---------------------------------------------------------------------------------------

class _Graph(_Strict, tag_field="type", kw_only=True):
    # An edge [i, j] of a directed graph means robot j listens to robot i.
    directed: bool = False


class RingGraph(_Graph, tag="ring", kw_only=True):
    pass


class PathGraph(_Graph, tag="path", kw_only=True):
    pass


class CompleteGraph(_Graph, tag="complete", kw_only=True):
    pass


class StarGraph(_Graph, tag="star", kw_only=True):
    center: Annotated[int, Meta(ge=0)] = 0


class CirculantGraph(_Graph, tag="circulant", kw_only=True):
    offsets: Annotated[list[Annotated[int, Meta(ge=1)]], Meta(min_length=1)]


class EdgesGraph(_Graph, tag="edges", kw_only=True):
    edges: list[Annotated[list[Annotated[int, Meta(ge=0)]], Meta(min_length=2, max_length=2)]]


class RandomGraph(_Graph, tag="random", kw_only=True):
    probability: Annotated[float, Meta(ge=0, le=1)]
    seed: int | None = None


GraphSpec = (RingGraph | PathGraph | CompleteGraph | StarGraph | CirculantGraph | EdgesGraph
             | RandomGraph)
GRAPH_TYPES = ("ring", "path", "complete", "star", "circulant", "edges", "random")


# --- target --------------------------------------------------------------------------------------

class _Motion(_Strict, tag_field="type", kw_only=True):
    pass


class PathMotion(_Motion, tag="path", kw_only=True):
    """p(t) = curve(start + rate t)."""

    curve: Curve
    rate: float          # 1/s, parametric
    start: float = 0.0


class WaypointsMotion(_Motion, tag="waypoints", kw_only=True):
    points: Annotated[list[Vector], Meta(min_length=2)]
    speed: Positive      # m/s
    loop: bool = True


class RandomWalkMotion(_Motion, tag="random_walk", kw_only=True):
    """Velocity an Ornstein-Uhlenbeck process around ``speed``, seeded; kept inside ``bounds``."""

    speed: Positive                 # m/s, typical speed
    turn_time: Positive = 5.0       # s, correlation time of the velocity
    start: Vector | None = None
    bounds: Annotated[list[Vector], Meta(min_length=2, max_length=2)] | None = None
    seed: int | None = None


class ReplayMotion(_Motion, tag="replay", kw_only=True):
    file: str                       # CSV with columns t, x, y[, z]; relative to the scenario file
    loop: bool = False


class FixedMotion(_Motion, tag="fixed", kw_only=True):
    point: Vector


Motion = PathMotion | WaypointsMotion | RandomWalkMotion | ReplayMotion | FixedMotion
MOTION_TYPES = ("path", "waypoints", "random_walk", "replay", "fixed")


class Leader(_Strict, kw_only=True):
    """The target as a virtual leader of the w1 consensus (its path known: a pinned target)."""

    robots: list[Annotated[int, Meta(ge=0)]] | None = None  # robots that hear it (None: all)
    kc: CoordGain | None = None                             # gain kc_L (None: gains.kc1)


class Target(_Strict, kw_only=True):
    name: Name = "target"
    rate_hz: Positive = 50.0
    noise_std: NonNegative = 0.0    # m, measurement noise on published positions
    motion: Motion
    leader: Leader | bool = False   # true: pinned, heard by every robot; false: not pinned


# --- runtime -------------------------------------------------------------------------------------

class EventTrigger(_Strict, kw_only=True):
    """network.trigger = "event": an agent publishes w when what its neighbours predict of it is
    off by more than c0 + c1 exp(-alpha t) in some coordinate, and at least every heartbeat."""

    # Defaults tuned on paper-formation and paper-experiment-circle (docs/performance.md); c0 is
    # kept under tolerances.coord / 9 for paper-formation's graph (`dgvf check`), the heartbeat
    # well inside the default neighbour_timeout with 100 ms of delay.
    c0: NonNegative = 1e-4         # the threshold's constant part (units of w)
    c1: NonNegative = 0.5          # its decaying part at t = 0
    alpha: Positive = 0.35         # 1/s, how fast that part decays
    heartbeat: Positive = 0.35     # s, the longest silence of a live agent


class Network(_Strict, kw_only=True):
    rate_hz: Annotated[float, Meta(gt=0, le=1000)] = 25.0      # agent loop, coordination messages
    telemetry_hz: Annotated[float, Meta(gt=0, le=1000)] = 5.0  # state messages for the monitor
    neighbour_timeout: Positive = 0.5      # s; a silent neighbour leaves the consensus sum
    prediction: Literal["nominal", "none"] = "nominal"  # w_j + w*' (t - t_j), or hold
    trigger: Literal["periodic", "event"] = "periodic"  # publish w every tick, or on events
    # robot i of N runs its ticks i / N of a period after the shared grid, so that many processes
    # on one machine do not all wake at once (no effect with an external plant: its robots stay
    # on the grid, as their plant does)
    stagger: bool = False
    event: EventTrigger = msgspec.field(default_factory=EventTrigger)


class Plant(_Strict, kw_only=True):
    """Who moves the robots: the agents' own simulated plants (internal), or commands to robots
    that report their poses (external: `dgvf plant`, or real robots). The plant-side keys set the
    stand-in `dgvf plant`; the agent-side keys hold for real robots too."""

    kind: Literal["internal", "external"] = "internal"
    format: Literal["dgvf", "rmw_zenoh", "ros2dds"] = "dgvf"   # layouts and keys of poses and commands
    namespace: str = "robot{i}"          # ROS 2 formats: a robot's namespace ({i}: its id)
    domain_id: Annotated[int, Meta(ge=0, le=232)] = 0
    pose_timeout: Positive = 0.3         # s, agent: without a newer pose, stop the robot
    latency_ms: NonNegative = 0.0        # `dgvf plant`: actuation latency (ms, simulated)
    pose_rate_hz: Annotated[float, Meta(gt=0, le=2000)] = 100.0   # `dgvf plant`: poses per second
    pose_noise_std: NonNegative = 0.0    # m, `dgvf plant`: measurement noise on positions
    heading_noise_std: NonNegative = 0.0  # rad
    command_timeout: Positive = 0.3      # s, `dgvf plant`: a robot without a newer command stops
    # `dgvf plant`: kinematic (a command is the robot's velocity at once) or mujoco (robots with
    # mass, motors and an onboard controller: ground robots for 2D unicycles, quadrotors for 3D
    # single integrators; plant/physics.py)
    engine: Literal["kinematic", "mujoco"] = "kinematic"
    physics_rate_hz: Annotated[float, Meta(ge=100, le=10_000)] = 500.0   # mujoco: physics steps per second
    ground: GroundRobot = msgspec.field(default_factory=lambda: GroundRobot())
    quadrotor: Quadrotor = msgspec.field(default_factory=lambda: Quadrotor())


class GroundRobot(_Strict, kw_only=True):
    """A differential-drive robot (plant.engine = "mujoco", unicycle scenarios): two driven wheels
    and two ball casters under a cylindrical body, the size of a small lab robot (e-puck class).
    Onboard, a wheel-speed PI loop turns the Twist (v, omega) into motor torques."""

    radius: Positive = 0.035             # m, the body (what collides with other robots)
    mass: Positive = 0.2                 # kg, the body
    wheel_radius: Positive = 0.02        # m
    wheel_track: Positive = 0.053        # m, between the wheels' contact points
    wheel_mass: Positive = 0.01          # kg, each
    wheel_torque_max: Positive = 0.02    # N m, each motor
    armature: NonNegative = 1e-5         # kg m^2, each motor's rotor inertia seen at the wheel
    friction: Positive = 1.0             # wheel-floor sliding friction coefficient
    controller_rate_hz: Annotated[float, Meta(gt=0, le=10_000)] = 500.0   # the wheel-speed loop
    kp: NonNegative = 2e-3               # N m per rad/s of wheel-speed error
    ki: NonNegative = 2e-2               # N m per rad of integrated wheel-speed error


class Quadrotor(_Strict, kw_only=True):
    """A quadrotor in the plus configuration (plant.engine = "mujoco", 3D single-integrator
    scenarios), 1 kg class. Onboard, a velocity loop sets the thrust vector and an attitude and
    body-rate loop the torques (the cascade of PX4 or a Crazyflie); the rotors follow their
    thrust commands with a first-order lag."""

    mass: Positive = 1.0                 # kg
    arm: Positive = 0.2                  # m, centre to rotor
    rotor_radius: Positive = 0.06        # m (what collides: the body and the four rotors)
    inertia: Annotated[list[Positive], Meta(min_length=3, max_length=3)] = msgspec.field(
        default_factory=lambda: [0.01, 0.01, 0.018])   # kg m^2, about the body's x, y, z
    thrust_max: Positive = 5.0           # N, each rotor (thrust to weight 2.0 at 1 kg)
    torque_coefficient: Positive = 0.016  # m, a rotor's drag torque per newton of its thrust
    motor_time_constant: Positive = 0.02  # s
    drag: NonNegative = 0.1              # N per m/s, linear air drag
    velocity_rate_hz: Annotated[float, Meta(gt=0, le=10_000)] = 100.0
    attitude_rate_hz: Annotated[float, Meta(gt=0, le=10_000)] = 500.0
    velocity_gain: Positive = 3.0        # 1/s
    velocity_integral: NonNegative = 1.0  # 1/s^2 (takes up drag and a turning setpoint; overshoots a step by 6 %)
    tilt_max: Annotated[float, Meta(gt=0, lt=1.5)] = 0.6   # rad
    attitude_gain: Positive = 12.0       # 1/s, attitude error to body rate
    rate_gain: Positive = 50.0           # 1/s, body-rate error to angular acceleration


class Safety(_Strict, kw_only=True):
    """Collision avoidance from sensing (a CBF safety filter in each agent; external plant only)."""

    distance: NonNegative = 0.0          # m, no two robots closer than this; 0: no filter
    gamma: Positive = 2.0                # 1/s, how fast a robot may approach the boundary
    sensing_range: Positive = 1.0        # m, the robots a robot's sensor sees
    lookahead: Positive = 0.05           # m, unicycles: the filtered point ahead of the centre
    sensed_rate_hz: Annotated[float, Meta(gt=0, le=1000)] = 30.0  # `dgvf plant`: sensed messages per second
    share_motion: bool = True            # use the sensed velocities (a moving pair shares from its motion)


class Delay(_Strict, kw_only=True):
    time_ms: NonNegative = 0.0
    jitter_ms: NonNegative = 0.0
    correlation_pct: Percent = 0.0
    distribution: Literal["uniform", "normal", "pareto", "paretonormal"] = "uniform"


class Loss(_Strict, kw_only=True):
    percent: Percent = 0.0
    correlation_pct: Percent = 0.0


class LossGemodel(_Strict, kw_only=True):
    """Gilbert-Elliott, netem's parameters in percent: p (good->bad), r (bad->good), 1-h, 1-k."""

    p: Percent
    r: Percent | None = None      # default 100 - p
    one_h: Percent = 100.0        # loss probability in the bad state
    one_k: Percent = 0.0          # loss probability in the good state


class Duplicate(_Strict, kw_only=True):
    percent: Percent = 0.0


class Reorder(_Strict, kw_only=True):
    percent: Percent = 0.0
    gap: Annotated[int, Meta(ge=1)] | None = None


class LinkFaults(_Strict, kw_only=True):
    delay: Delay | None = None
    loss: Loss | None = None
    loss_gemodel: LossGemodel | None = None
    duplicate: Duplicate | None = None
    reorder: Reorder | None = None


class LinkOverride(LinkFaults, kw_only=True):
    """Faults on the links into ``to`` from ``from_`` (robot ids; omitted: all)."""

    to: list[Annotated[int, Meta(ge=0)]] | None = None
    from_: list[Annotated[int, Meta(ge=0)]] | None = msgspec.field(default=None, name="from")


RobotIds = list[Annotated[int, Meta(ge=0)]]


class _Scheduled(_Strict, tag_field="kind", kw_only=True):
    """A fault with a start and, optionally, a heal: [at, at + duration) in simulated seconds."""

    at: NonNegative                      # s, simulated time of the start
    duration: Positive | None = None     # s; then it heals; omitted: until the end of the run


class PartitionFault(_Scheduled, tag="partition", kw_only=True):
    """Robots in different groups cannot hear each other (robots in no group hear everyone)."""

    groups: Annotated[list[Annotated[RobotIds, Meta(min_length=1)]], Meta(min_length=2)]


class IsolateFault(_Scheduled, tag="isolate", kw_only=True):
    """The robots hear nobody (neither robots nor the target), and nobody hears them."""

    robots: Annotated[RobotIds, Meta(min_length=1)]


class LinkWindow(_Scheduled, tag="link", kw_only=True):
    """Link faults (as in [faults]) on the links into ``to`` from ``from`` during the window."""

    delay: Delay | None = None
    loss: Loss | None = None
    loss_gemodel: LossGemodel | None = None
    duplicate: Duplicate | None = None
    reorder: Reorder | None = None
    to: RobotIds | None = None
    from_: RobotIds | None = msgspec.field(default=None, name="from")


class KillFault(_Scheduled, tag="kill", kw_only=True):
    """kill -9 of the robots' processes; restarted after ``duration`` (omitted: not restarted)."""

    robots: Annotated[RobotIds, Meta(min_length=1)]


class PauseFault(_Scheduled, tag="pause", kw_only=True):
    """SIGSTOP of the robots' processes, SIGCONT after ``duration``."""

    robots: Annotated[RobotIds, Meta(min_length=1)]


class RouterRestart(_Scheduled, tag="router_restart", kw_only=True):
    """kill -9 of the router, started again after ``duration``."""

    site: Name | None = None   # in a run over several sites: whose router


class TargetBlackout(_Scheduled, tag="target_blackout", kw_only=True):
    """The target publishes nothing during the window (its process is stopped)."""


ScheduledFault = (PartitionFault | IsolateFault | LinkWindow | KillFault | PauseFault | RouterRestart
                  | TargetBlackout)
SCHEDULE_KINDS = ("partition", "isolate", "link", "kill", "pause", "router_restart", "target_blackout")


class Faults(LinkFaults, kw_only=True):
    seed: int = 0
    links: list[LinkOverride] = msgspec.field(default_factory=list)
    schedule: list[ScheduledFault] = msgspec.field(default_factory=list)


class Limits(_Strict, kw_only=True):
    """What a receiver accepts (dgvf.core.limits derives what is omitted; `dgvf check` prints it)."""

    clock_skew: NonNegative = 0.25                          # s, how far a sender's clock may lead
    w_deviation: Positive | list[Positive] | None = None    # max |w_k - w_k*' t - w*_k,i|
    w_rate: Positive | list[Positive] | None = None         # max |w_k' - w_k*'| (1/s)
    workspace: Annotated[list[Vector], Meta(min_length=2, max_length=2)] | None = None  # box (m)
    target_speed: Positive | None = None                    # m/s


class Tolerances(_Strict, kw_only=True):
    path: Positive = 1e-3     # m, max_i |phi_i|
    coord: Positive = 1e-3    # max over edges |w_i - w_j - Delta_ij|


class Integration(_Strict, kw_only=True):
    # `dgvf sim`: "trajectory" steps every model with Dormand-Prince 5(4) at an absolute local
    # error of trajectory_atol, so the whole trajectory is accurate (tests/test_sim_accuracy.py:
    # within 1e-2 m of a converged reference at every sample); "final" steps as the robot
    # processes do (split ROS2 for single integrators, Dormand-Prince for unicycles, atol + rtol
    # |phi|): the same final errors in fewer steps, but a robot that starts far from its path
    # may leave the accurate transient by metres.
    accuracy: Literal["trajectory", "final"] = "trajectory"
    trajectory_atol: Positive = 1e-6  # m, rad: local error per step with accuracy = "trajectory"
    atol: Positive = 1e-6        # robot processes (and "final"): local error per step on the path
    rtol: Positive = 1e-2        # ... plus this fraction of the robot's path error
    max_step: Positive = 0.05    # s
    record_hz: Positive = 10.0   # sim: samples of errors and trajectories


class ScenarioSpec(_Strict, kw_only=True):
    name: Name
    description: str = ""
    dimension: Literal[2, 3]
    duration: Annotated[float, Meta(gt=0, le=1e6)]   # s, simulated
    seed: int = 0
    parameters: dict[str, float] = msgspec.field(default_factory=dict)  # names for expressions
    robot: Robot = msgspec.field(default_factory=Robot)
    gains: Gains = msgspec.field(default_factory=Gains)
    speeds: Speeds = msgspec.field(default_factory=Speeds)
    interception: Interception
    behaviours: list[Behaviour] = msgspec.field(default_factory=list)  # k = 3, 4, ...
    groups: Annotated[list[Group], Meta(min_length=1)]
    graph: GraphSpec
    initial: Initial = msgspec.field(default_factory=Initial)
    target: Target | None = None
    network: Network = msgspec.field(default_factory=Network)
    faults: Faults | None = None
    limits: Limits = msgspec.field(default_factory=Limits)
    plant: Plant = msgspec.field(default_factory=Plant)
    safety: Safety = msgspec.field(default_factory=Safety)
    tolerances: Tolerances = msgspec.field(default_factory=Tolerances)
    integration: Integration = msgspec.field(default_factory=Integration)
