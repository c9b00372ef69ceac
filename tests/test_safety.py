"""The CBF safety filter: feasible commands pass, unsafe ones are corrected minimally, no pair ever
closes below the safety distance, and symmetric deadlocks are broken."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgvf.core.safety import SafetyFilter, point_to_unicycle, point_velocity, unicycle_to_point

F = SafetyFilter(distance=0.2, gamma=2.0)


def test_a_command_away_from_everyone_is_left_alone():
    out = F((0.3, 0.0), [(-1.0, 0.0), (0.0, 2.0)])
    assert out.u == (0.3, 0.0) and out.active == 0 and out.nearest == 1.0


def test_one_constraint_is_the_projection_on_its_half_plane():
    r = (0.5, 0.0)  # a robot 0.5 m ahead; going at it at 1 m/s is too fast
    out = F((1.0, 0.3), [r])
    a, b = (-1.0, 0.0), -0.5 * 2.0 * (0.25 - 0.04)
    assert out.active == 1
    assert a[0] * out.u[0] + a[1] * out.u[1] == pytest.approx(b)     # on the boundary
    assert out.u[1] == pytest.approx(0.3)                           # the tangential part is kept


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), min_size=1, max_size=6),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_the_filtered_command_satisfies_every_constraint(others, u_nom):
    others = [r for r in others if math.hypot(*r) > 0.25]
    out = F(u_nom, others)
    for a, b in F.constraints(others):
        assert a[0] * out.u[0] + a[1] * out.u[1] >= b - 1e-6


def simulate_pair(f, p, q, goal_p, goal_q, steps=4000, dt=0.005, k=1.0, vmax=0.5):
    """Two single integrators driving to each other's start, both filtering."""
    closest = math.inf
    for _ in range(steps):
        def nominal(x, g):
            u = (k * (g[0] - x[0]), k * (g[1] - x[1]))
            s = math.hypot(*u)
            return u if s <= vmax else (u[0] * vmax / s, u[1] * vmax / s)
        up = f(nominal(p, goal_p), [(q[0] - p[0], q[1] - p[1])]).u
        uq = f(nominal(q, goal_q), [(p[0] - q[0], p[1] - q[1])]).u
        p = (p[0] + dt * up[0], p[1] + dt * up[1])
        q = (q[0] + dt * uq[0], q[1] + dt * uq[1])
        closest = min(closest, math.dist(p, q))
    return p, q, closest


def test_two_robots_sent_head_on_never_come_closer_than_the_distance_and_pass_each_other():
    p, q, closest = simulate_pair(F, (0.0, 0.0), (2.0, 0.0), (2.0, 0.0), (0.0, 0.0))
    assert closest >= F.distance - 1e-3
    assert math.dist(p, (2.0, 0.0)) < 0.05 and math.dist(q, (0.0, 0.0)) < 0.05  # no deadlock


def test_without_the_tie_break_a_head_on_pair_deadlocks():
    stuck = SafetyFilter(distance=0.2, gamma=2.0, sidestep=0.0)
    p, _q, closest = simulate_pair(stuck, (0.0, 0.0), (2.0, 0.0), (2.0, 0.0), (0.0, 0.0))
    assert closest >= 0.2 - 1e-3 and math.dist(p, (2.0, 0.0)) > 1.0  # safe, and stuck


def test_a_pair_without_room_to_stop_shares_from_rest():
    """0.6 m apart with D = 0.5: 0.1 m of room, which a robot at 3 m/s covers in 33 ms. With a
    horizon of 80 ms either robot stopping could bring them closer than D, so the pair uses the
    rows from rest, velocities or not."""
    r, v = (0.6, 0.0), (3.0, 0.0)
    tight = SafetyFilter(distance=0.5, gamma=6.0, stop_horizon=0.08)
    assert tight(v, [r], own=v, theirs=[v]).u == pytest.approx(tight(v, [r]).u)
    roomy = SafetyFilter(distance=0.5, gamma=6.0, stop_horizon=0.03)
    assert roomy(v, [r], own=v, theirs=[v]).u == pytest.approx(v)


def test_a_lookahead_point_moves_with_the_centre_and_the_turn():
    for theta in (0.0, 0.7, -2.5):
        v, w = 0.3, -1.2
        centre = (v * math.cos(theta), v * math.sin(theta))
        assert point_velocity(centre, w, theta, 0.05) == pytest.approx(unicycle_to_point(v, w, theta, 0.05))
    assert point_velocity((1.0, 2.0, 3.0), 0.0, 0.4, 0.05) == (1.0, 2.0, 3.0)   # 3D: the climb passes


def test_the_unicycle_lookahead_map_is_invertible():
    for theta in (0.0, 0.7, -2.5):
        ux, uy = unicycle_to_point(0.3, -1.2, theta, 0.05)
        v, w = point_to_unicycle(ux, uy, theta, 0.05)
        assert (v, w) == pytest.approx((0.3, -1.2))


# --- sampled data: the filter as robots run it -------------------------------------------------

def simulate_sampled(f: SafetyFilter, starts, goals, unicycle: bool, period=0.04, age=0.04, latency=0.03,
                     speed=20.0, omega_max=math.inf, duration=6.0, dt=0.002, sampled=True, velocities=False):
    """Robots driving to goals at ``speed``, each acting every ``period`` on the others' positions
    sensed ``age`` ago (with ``velocities``, also their velocities then, and its own), its command
    taking effect ``latency`` later and held (as `dgvf plant` moves them); returns the closest two
    centres came and the final positions."""
    from dgvf.core.kinematics import move, saturate
    from dgvf.core.safety import unicycle_point

    n_robots = len(starts)
    poses = [((float(p[0]), float(p[1])), math.atan2(g[1] - p[1], g[0] - p[0]))
             for p, g in zip(starts, goals, strict=True)]
    history = []                 # (t, poses): what the sensor reports later
    queues = [[] for _ in poses]  # (t_acts, u)
    acting = [(0.0, 0.0)] * n_robots
    closest, t, next_tick = math.inf, 0.0, 0.0
    la = f.lookahead
    while t < duration:
        history.append((t, list(poses), list(acting)))
        if t >= next_tick - 1e-12:
            seen_t, seen, moving = max((h for h in history if h[0] <= t - age + 1e-12), default=history[0],
                                       key=lambda h: h[0])

            def velocity(j, th, moving=moving):   # robot j's filtered point's velocity when sensed
                return unicycle_to_point(*moving[j], th, la) if unicycle else moving[j]
            horizon = (t - seen_t) + latency + period if sampled else 0.0
            for i, ((x, th), g) in enumerate(zip(poses, goals, strict=True)):
                d = (g[0] - x[0], g[1] - x[1])
                dist = math.hypot(*d)
                if unicycle:
                    err = math.atan2(d[1], d[0]) - th
                    err = math.atan2(math.sin(err), math.cos(err))
                    u_nom = (min(speed, 2.0 * dist) * max(0.0, math.cos(err)), 8.0 * err)
                    point = unicycle_to_point(*u_nom, th, la)
                    mine = unicycle_point(0.0, 0.0, th, la)
                    rel, theirs = [], []
                    for j, (xj, thj) in enumerate(seen):
                        if j != i and math.dist(xj, seen[i][0]) <= f.sensing_range:
                            pj = unicycle_point(xj[0] - seen[i][0][0], xj[1] - seen[i][0][1], thj, la)
                            rel.append((pj[0] - mine[0], pj[1] - mine[1]))
                            theirs.append(velocity(j, thj))
                    own = velocity(i, th) if velocities else None
                    out = f(point, rel, horizon, own, theirs)
                    u = f.unicycle(out, th, omega_max=omega_max)
                else:
                    s = min(speed, 2.0 * dist) / dist if dist > 0 else 0.0
                    near = [j for j, (xj, _) in enumerate(seen)
                            if j != i and math.dist(xj, seen[i][0]) <= f.sensing_range]
                    rel = [(seen[j][0][0] - seen[i][0][0], seen[j][0][1] - seen[i][0][1]) for j in near]
                    own = velocity(i, 0.0) if velocities else None
                    u = f((d[0] * s, d[1] * s), rel, horizon, own, [velocity(j, 0.0) for j in near]).u
                queues[i].append((t + latency, saturate(u, unicycle, omega_max=omega_max)))
            next_tick += period
        for i in range(n_robots):
            while queues[i] and queues[i][0][0] <= t + 1e-12:
                acting[i] = queues[i].pop(0)[1]
            poses[i] = move(poses[i][0], poses[i][1], acting[i], dt, unicycle)
        closest = min(closest, min(math.dist(poses[a][0], poses[b][0])
                                   for a in range(n_robots) for b in range(a + 1, n_robots)))
        t += dt
        history = history[-200:]
    return closest, [p for p, _ in poses]


@pytest.mark.parametrize("velocities", [False, True])
@pytest.mark.parametrize("unicycle", [False, True])
def test_fast_robots_sampled_at_25_hz_keep_the_distance(unicycle, velocities):
    """Robots at 20 m/s, acting at 25 Hz on positions 40 ms old with 30 ms of latency (metres per
    tick, as paper-formation's robots move): the continuous-time filter alone lets them through
    each other; the sampled-data guards (the rate and the speed cap) keep them D apart."""
    kw = dict(lookahead=0.05 if unicycle else 0.0, sensing_range=2.0)
    starts, goals = [(-10.0, 0.0), (10.0, 0.01), (0.0, -10.0)], [(10.0, 0.0), (-10.0, 0.0), (0.0, 10.0)]
    omega = 20.0 if unicycle else math.inf
    closest, _ = simulate_sampled(SafetyFilter(distance=0.5, gamma=2.0, **kw), starts, goals, unicycle,
                                  omega_max=omega, velocities=velocities)
    assert closest >= 0.5
    # without the horizon (the continuous-time filter) the same robots come closer than D
    closest_naive, _ = simulate_sampled(SafetyFilter(distance=0.5, gamma=2.0, **kw), starts, goals, unicycle,
                                        omega_max=omega, sampled=False, velocities=velocities)
    assert closest_naive < 0.5


def test_with_velocities_a_column_travels_at_its_speed():
    """Robot i 0.6 m behind j, both moving at 3 m/s in the direction from i to j: from rest the
    filter lets i approach j at only gamma h / (4 d); knowing that j moves away as fast, it lets i
    keep going."""
    f = SafetyFilter(distance=0.5, gamma=6.0)
    r, v = (0.6, 0.0), (3.0, 0.0)
    held = f(v, [r])
    assert held.u[0] == pytest.approx(6.0 * (0.36 - 0.25) / (4 * 0.6))
    free = f(v, [r], own=v, theirs=[v])
    assert free.u == pytest.approx(v) and free.active == 0
    # but not faster than the barrier allows on top of j's motion
    fast = f((5.0, 0.0), [r], own=v, theirs=[v])
    assert fast.u[0] == pytest.approx(3.0 + 6.0 * (0.36 - 0.25) / (4 * 0.6))


vectors = st.tuples(st.floats(-3, 3), st.floats(-3, 3))


@settings(max_examples=500, deadline=None)
@given(st.tuples(st.floats(-2, 2), st.floats(-2, 2)), vectors, vectors, vectors, vectors)
def test_two_robots_filtering_with_velocities_keep_the_pair_barrier(r, v_i, v_j, nom_i, nom_j):
    """Each robot takes half of the pair's slack from the present motion (or from rest, both
    alike): together their commands satisfy dh/dt >= -gamma h, whatever they wanted."""
    f = SafetyFilter(distance=0.2, gamma=2.0)
    if math.hypot(*r) <= 0.2:
        return
    minus = (-r[0], -r[1])
    u_i = f(nom_i, [r], own=v_i, theirs=[v_j]).u
    u_j = f(nom_j, [minus], own=v_j, theirs=[v_i]).u
    h = r[0] ** 2 + r[1] ** 2 - 0.04
    h_dot = 2.0 * (r[0] * (u_j[0] - u_i[0]) + r[1] * (u_j[1] - u_i[1]))
    assert h_dot >= -2.0 * h - 1e-6 * (1.0 + h)


def test_a_translating_formation_is_held_back_from_rest_but_not_with_velocities():
    """Three robots in a column 1 m apart, all sent 20 m along the column (a rigid
    translation, as paper-formation's letters move): from rest the filter slows the followers to
    the barrier's rate; with velocities the column arrives together and keeps its spacing."""
    f = SafetyFilter(distance=0.5, gamma=2.0, sensing_range=5.0, stop_horizon=0.11)
    starts = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]   # room for either robot to stop: 0.5 >= 0.11 x 3
    goals = [(x + 20.0, y) for x, y in starts]
    closest, end = simulate_sampled(f, starts, goals, False, speed=3.0, duration=10.0, velocities=True)
    assert closest >= 0.5
    assert all(math.dist(p, g) < 0.05 for p, g in zip(end, goals, strict=True))
    _, held = simulate_sampled(f, starts, goals, False, speed=3.0, duration=10.0)
    assert max(math.dist(p, g) for p, g in zip(held, goals, strict=True)) > 1.0


def test_a_unicycle_at_its_turn_limit_keeps_the_constraints():
    f = SafetyFilter(distance=0.2, gamma=2.0, lookahead=0.05)
    others = [(0.4, 0.02)]            # a point just ahead, slightly to the left
    out = f(unicycle_to_point(0.5, 0.0, 0.0, 0.05), others, 0.1)
    v, w = f.unicycle(out, 0.0, v_max=0.5, omega_max=1.0)
    assert abs(w) <= 1.0
    ux, uy = unicycle_to_point(v, w, 0.0, 0.05)
    for a, b in out.rows:
        assert a[0] * ux + a[1] * uy >= b - 1e-9


def test_the_speed_cap_follows_the_sensing_range_and_the_horizon():
    f = SafetyFilter(distance=0.5, sensing_range=5.0)
    assert f.speed_cap(0.1) == pytest.approx(4.5 / 0.4)
    assert f((100.0, 0.0), [], 0.1).u == pytest.approx((4.5 / 0.4, 0.0))
    assert SafetyFilter(distance=0.5).speed_cap(0.1) == math.inf
