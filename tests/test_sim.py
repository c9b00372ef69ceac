"""`dgvf sim` on the paper's scenarios: each converges within the issue's tolerances."""

import json
import subprocess
import sys

import numpy as np
import pytest

from dgvf.core.backend import SCALAR
from dgvf.core.integrate import make_stepper
from dgvf.core.scenario.build import load
from dgvf.core.sim import simulate

# scenario: (path_error_max m, coord_error_max) at the end of the built-in duration
TABLE = {
    "paper-formation": (1e-3, 1e-3),
    "paper-enclosing": (1e-3, 1e-3),
    "paper-circumnavigation": (0.05, 1e-2),
    "paper-experiment-circle": (5e-3, 1e-2),
    "paper-experiment-star": (5e-3, 1e-2),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TABLE))
def test_paper_scenarios_converge(name):
    s = load(name)
    assert s.spec.duration <= 120
    summary = simulate(s).summary()
    path_tol, coord_tol = TABLE[name]
    assert summary["mode"] == "sim" and summary["robots"] == s.count
    assert summary["sim_time"] == pytest.approx(s.spec.duration)
    assert summary["converged_at"] is not None, summary
    assert summary["final"]["path_error_max"] <= path_tol, summary
    assert max(summary["final"]["coord_error_max"]) <= coord_tol, summary
    assert summary["tolerances"] == {"path": s.spec.tolerances.path, "coord": s.spec.tolerances.coord}


@pytest.mark.slow
def test_target_velocity_feed_forward_removes_the_lag():
    """Without the estimate the robots trail the target by about |v| / k; with it they do not."""
    with_ff = simulate(load("paper-experiment-circle")).summary()["final"]["path_error_max"]
    without = simulate(load("paper-experiment-circle", ["interception.target.feed_forward=false"]))
    lag = without.summary()["final"]["path_error_max"]
    assert lag > 5 * with_ff
    v = np.linalg.norm(np.diff(without.target, axis=0), axis=1).max() * 10  # record_hz = 10
    assert 0.3 * v / 2.0 < lag < 2 * v / 2.0  # ~ |v| / k with k = 2


def test_one_robot_in_the_vectorized_sim_equals_the_scalar_loop(tmp_path):
    """N = 1 in the simulator (arrays) and the same robot integrated with floats agree."""
    s = load("paper-enclosing", ["groups[0].count=1", "graph.type=path"])
    result = simulate(s, duration=3.0)
    dyn = s.robot_dynamics(0)
    ig = s.spec.integration
    stepper = make_stepper(True, lambda t, y, dt: dyn.transport(y, dt, None, SCALAR),
                           lambda t, y: dyn.relaxation_rates(y, 0.0, 0.0, None, SCALAR),
                           lambda y, fld, a: dyn.solver(fld, 0.0, a, SCALAR),
                           lambda y, est, fld: dyn.step_error(y, est, fld, ig.atol, ig.rtol, SCALAR),
                           h=1e-3, h_max=ig.max_step)
    y, t = s.initial_state(0), 0.0
    for k in range(1, 31):
        y = stepper.advance(t, y, k * 0.1)
        t = k * 0.1
    assert np.allclose([float(c[0]) for c in result.final_state], y, rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_cli_writes_summary_and_figures(tmp_path):
    out = tmp_path / "figs"
    summary = tmp_path / "summary.json"
    proc = subprocess.run([sys.executable, "-m", "dgvf.cli", "sim", "paper-experiment-star", "--duration", "20",
                           "--summary", str(summary), "--plot", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(summary.read_text())
    assert data["scenario"] == "paper-experiment-star" and data["converged_at"] is not None
    for name in ("trajectories.png", "final.png", "coordination_errors.png", "path_errors.png"):
        png = (out / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_cli_refuses_a_bad_scenario_with_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\ndimension = 4\n')
    proc = subprocess.run([sys.executable, "-m", "dgvf.cli", "sim", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert f"{bad}: dimension:" in proc.stderr
