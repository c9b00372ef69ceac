"""`dgvf sim` on the paper's scenarios: each converges within the issue's tolerances."""

import json
import subprocess
import sys

import numpy as np
import pytest
from simcache import simulated, until

from dgvf.core.backend import SCALAR
from dgvf.core.field import leader_coordination
from dgvf.core.integrate import make_stepper
from dgvf.core.scenario import load
from dgvf.core.sim import Simulation, simulate

# scenario: (path_error_max m, coord_error_max) at the end of the built-in duration
TABLE = {
    "paper-formation": (1e-3, 1e-3),
    "paper-enclosing": (1e-3, 1e-3),
    "paper-circumnavigation": (0.05, 1e-2),
    "paper-experiment-circle": (5e-3, 1e-2),
    "paper-experiment-star": (5e-3, 1e-2),
    "enclosing-wave": (1e-3, 1e-3),
    "table1-case1": (1e-3, 1e-3),
    "table1-case2": (1e-3, 1e-3),
    "table1-case3": (1e-3, 1e-3),
    "table1-case4": (1e-3, 1e-3),
    "safety-head-on": (5e-3, 1e-2),   # `dgvf sim` has no safety filter: they drive through each other
}


def test_every_built_in_scenario_is_in_the_convergence_table():
    from dgvf.core.scenario import builtin_names

    assert sorted(TABLE) == builtin_names()


@pytest.mark.parametrize("name", sorted(TABLE))
def test_paper_scenarios_converge(name):
    s = load(name)
    assert s.spec.duration <= 120
    summary = simulated(name).summary()
    path_tol, coord_tol = TABLE[name]
    assert summary["mode"] == "sim" and summary["robots"] == s.count
    assert summary["sim_time"] == pytest.approx(s.spec.duration)
    assert summary["converged_at"] is not None, summary
    assert summary["final"]["path_error_max"] <= path_tol, summary
    assert max(summary["final"]["coord_error_max"]) <= coord_tol, summary
    tol = s.spec.tolerances
    assert summary["tolerances"] == {"path": tol.path, "coord": tol.coord}
    final = summary["final"]
    assert len(final["coord_error_max"]) == len(final["speed_error_max"]) == s.m
    assert max(summary["final"]["speed_error_max"]) <= coord_tol, summary
    if s.leader is not None:
        assert summary["leader"]["error_max"] <= coord_tol, summary


def test_target_velocity_feed_forward_removes_the_lag():
    """Without the estimate the robots trail the target by about |v| / k; with it they do not."""
    with_ff = simulated("paper-experiment-circle").summary()["final"]["path_error_max"]
    without = simulated("paper-experiment-circle", ("interception.target.feed_forward=false",))
    lag = without.summary()["final"]["path_error_max"]
    assert lag > 5 * with_ff
    v = np.linalg.norm(np.diff(without.target, axis=0), axis=1).max() * 10  # record_hz = 10
    assert 0.3 * v / 2.0 < lag < 2 * v / 2.0  # ~ |v| / k with k = 2


@pytest.mark.parametrize("name, overrides", [
    ("paper-enclosing", ["target.leader=false"]),
    ("paper-enclosing", []),                        # pinned: the leader's edge on w1
    ("enclosing-wave", []),                         # m = 3, pinned
])
def test_one_robot_in_the_vectorized_sim_equals_the_scalar_loop(name, overrides):
    """N = 1 in the simulator (arrays) and the same robot integrated with floats agree.

    With integration.accuracy = "final" the simulator steps as a robot process does (split ROS2);
    that is the stepping compared here.
    """
    s = load(name, [*overrides, "groups[0].count=1", "graph.type=path",
                    "integration.accuracy=final"])
    result = simulate(s, duration=3.0)
    dyn = s.robot_dynamics(0)
    ig = s.spec.integration
    lead, kc_leader = s.leader, s.leader_gain(0)

    def c(t, y):
        w1 = y[s.n + 1]
        c1 = leader_coordination(w1, s.w1_ref[0], lead.parameter(t), kc_leader) if lead else 0.0
        return (c1, *(0.0,) * (s.m - 1))

    stepper = make_stepper(True, lambda t, y, dt: dyn.transport(y, dt, None, SCALAR),
                           lambda t, y: dyn.relaxation_rates(y, c(t, y), None, SCALAR),
                           lambda y, fld, a: dyn.solver(fld, 0.0, a, SCALAR,
                                                        leader_gain=kc_leader if lead else None),
                           lambda y, est, fld: dyn.step_error(y, est, fld, ig.atol, ig.rtol,
                                                              SCALAR),
                           h=1e-3, h_max=ig.max_step)
    y, t = s.initial_state(0), 0.0
    dt = 1.0 / ig.record_hz  # the simulator's steps end at its record times
    for k in range(1, round(3.0 / dt) + 1):
        y = stepper.advance(t, y, k * dt)
        t = k * dt
    assert np.allclose([float(c[0]) for c in result.final_state], y, rtol=1e-9, atol=1e-9)


def test_a_shorter_run_is_the_prefix_of_a_longer_one():
    """What tests/simcache.py relies on: a run ending at t is, bit for bit, the first t seconds of
    a longer one (record times are step boundaries; no step looks past its record time)."""
    s = load("table1-case1")
    full, part = simulate(s, duration=12.0), simulate(s, duration=5.0)
    head = until(full, 5.0)
    for a, b in [(head.times, part.times), (head.positions, part.positions), (head.path_error, part.path_error),
                 (head.coord_error, part.coord_error), (head.coordinates, part.coordinates)]:
        assert np.array_equal(a, b)


def test_cli_writes_summary_and_figures(tmp_path):
    out = tmp_path / "figs"
    summary = tmp_path / "summary.json"
    proc = subprocess.run([sys.executable, "-m", "dgvf.cli", "sim", "paper-experiment-star",
                           "--duration", "20", "--summary", str(summary), "--plot", str(out)],
                          capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(summary.read_text())
    assert data["scenario"] == "paper-experiment-star" and data["converged_at"] is not None
    for name in ("trajectories.png", "final.png", "errors.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_cli_refuses_a_bad_scenario_with_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ndimension = 4\n')
    proc = subprocess.run([sys.executable, "-m", "dgvf.cli", "sim", str(bad)], capture_output=True,
                          text=True)
    assert proc.returncode == 2
    assert f"{bad}: dimension:" in proc.stderr


def test_a_pinned_target_sits_at_the_formations_centre_and_an_unpinned_one_does_not():
    """paper-enclosing: pinned, the robots enclose the target; unpinned (the paper's DGVF), they
    enclose their own consensus point f(w1), which runs at the target's speed elsewhere."""
    pinned = until(simulated("paper-enclosing"), 30.0).summary()
    # unpinned: converged as a formation by 19.5 s (path 6.5e-4 m at 20 s), 55 m from the target
    unpinned = simulated("paper-enclosing", ("target.leader=false", "duration=20")).summary()
    assert pinned["target"]["distance_to_f_centroid_m"] < 1e-3
    assert pinned["target"]["distance_to_centroid_m"] < 1e-2
    assert pinned["leader"]["error_max"] < 1e-3 and "leader" not in unpinned
    assert unpinned["target"]["distance_to_f_centroid_m"] > 10.0
    # both converge as formations
    assert pinned["final"]["path_error_max"] < 1e-3 and unpinned["final"]["path_error_max"] < 1e-3


LEADER_FOLLOWER = """
name = "lf"
dimension = 2
duration = 40.0
[gains]
kc1 = 4.0
kc2 = 4.0
[speeds]
w1 = 0.5
w2 = 0.8
[interception]
curve = { type = "line", direction = [1.0, 0.0] }
[[groups]]
name = "a"
count = 6
orbit = { type = "circle", radius = 2.0 }
w1_offset = "-0.5*i"
w2_offset = "2*pi*i/6"
[initial]
w1 = { range = [-3.0, 3.0] }
w2 = { range = [-3.0, 3.0] }
"""


@pytest.mark.parametrize("graph", ['type = "star"\ndirected = true',
                                   'type = "path"\ndirected = true',
                                   'type = "ring"\ndirected = true'])
def test_directed_graphs_converge_in_the_simulator(graph):
    """Leader-follower (directed star), a chain and a directed cycle: the coordination errors
    vanish. In the star and the chain robot 0 hears nobody: it moves as if it were alone (its w
    runs at w*' once it is on its path) and the followers converge to its value plus offsets."""
    from dgvf.core.scenario import parse

    s = parse(LEADER_FOLLOWER + "[graph]\n" + graph)
    r = simulate(s)
    m = r.summary()
    assert m["converged_at"] is not None, m
    assert max(m["final"]["coord_error_max"]) < 1e-6
    assert max(m["final"]["speed_error_max"]) < 1e-6
    y = r.final_state
    for q in range(s.m):
        w = np.asarray(y[s.n + 1 + q]) - np.asarray(s.w_ref[q])
        assert np.abs(w - w[0]).max() < 1e-6
    if s.graph.roots == (0,):
        # the root is pulled by nobody, whatever the others do: it keeps its own clock
        rng = np.random.default_rng(2)
        sim = Simulation(s)
        for _ in range(5):
            y = tuple(rng.normal(size=s.count) for _ in sim.y)
            assert all(c[0] == 0.0 for c in sim.coordination(1.0, y))
            assert all(np.abs(c[1:]).min() > 0 for c in sim.coordination(1.0, y))


def test_a_leader_heard_by_one_robot_leads_a_directed_chain():
    """The pinned target heard by robot 0 only, robots in a directed chain 0 -> 1 -> ... -> 5:
    every robot's w1 - w1*_i reaches the target's parameter (a spanning tree rooted at it)."""
    from dgvf.core.scenario import parse

    motion = 'motion = { type = "path", curve = { type = "line", direction = [1.0, 0.0] }, '
    text = LEADER_FOLLOWER + f"""
[graph]
type = "path"
directed = true
[target]
{motion}rate = 0.5, start = 1.5 }}
leader = {{ robots = [0], kc = 4.0 }}
"""
    r = simulate(parse(text))
    m = r.summary()
    assert m["leader"]["robots"] == [0] and m["leader"]["error_max"] < 1e-6, m
    assert m["converged_at"] is not None
