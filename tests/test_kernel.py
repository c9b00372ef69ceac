"""The compiled simulator (dgvf.core.kernel) against the numpy one, its reference.

The kernel is traced from the same field and models and steps the same Dormand-Prince loop, so
the two agree to rounding: the same accepted and rejected steps, and states within 1e-9 (libm's
and numpy's sin, cos and atan2 may differ in the last bit, and the differences grow slowly along
a run; measured: at most 2.4e-11 m over paper-enclosing's 60 s). The first test of each scenario
compiles its kernel (3-8 s; cached on disk for the next runs), so the runs are short.
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_sim import LEADER_FOLLOWER

from dgvf.core import kernel
from dgvf.core.scenario import builtin_names, load, parse
from dgvf.core.sim import EngineError, Simulation, simulate

STATE_TOL = 1e-9


def assert_same_run(compiled, reference):
    assert compiled.engine == "compiled" and reference.engine == "numpy"
    assert (compiled.steps, compiled.rejected) == (reference.steps, reference.rejected)
    np.testing.assert_array_equal(compiled.times, reference.times)
    for a, b in zip(compiled.final_state, reference.final_state, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=STATE_TOL)
    for what in ("path_error", "coord_error", "speed_error", "positions", "leader_error",
                 "target_distance"):
        a, b = getattr(compiled, what), getattr(reference, what)
        assert (a is None) == (b is None), what
        if a is not None:
            np.testing.assert_allclose(a, b, rtol=0, atol=STATE_TOL, err_msg=what)
    sa, sb = compiled.summary(), reference.summary()
    assert sa["converged_at"] == sb["converged_at"]


def test_the_kernel_is_there():
    """numba is part of the test install: without it every test below would test numpy twice."""
    assert kernel.available()


@pytest.mark.parametrize("name", builtin_names())
def test_every_built_in_scenario_runs_as_in_numpy(name):
    s = load(name)
    T = min(s.spec.duration, 2.0)
    assert_same_run(simulate(s, T, engine="compiled"), simulate(s, T, engine="numpy"))


# what the built-in scenarios do not cover: limits, the paper's heading law, directed graphs,
# a leader heard by one robot, m = 3 with unicycles, the target without feed-forward
VARIANTS = {
    "unicycle limits, proportional heading": (
        "paper-experiment-circle", ["robot.v_max=0.4", "robot.omega_max=2.0",
                                    "robot.heading_law=proportional"]),
    "single integrators with a speed limit": ("table1-case2", ["robot.v_max=3.0"]),
    "held target, no feed-forward": ("paper-experiment-circle",
                                     ["interception.target.feed_forward=false"]),
    "unicycles in 3D with a climb limit, m = 3": (
        "enclosing-wave", ["robot.model=unicycle", "robot.climb_max=1.0", "duration=3"]),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_variants_run_as_in_numpy(variant):
    name, overrides = VARIANTS[variant]
    s = load(name, overrides)
    assert_same_run(simulate(s, 3.0, engine="compiled"), simulate(s, 3.0, engine="numpy"))


def test_a_directed_chain_led_by_a_pinned_target_runs_as_in_numpy():
    text = LEADER_FOLLOWER + """
[graph]
type = "path"
directed = true
[target]
motion = { type = "path", curve = { type = "line", direction = [1.0, 0.0] }, rate = 0.5, start = 1.5 }
leader = { robots = [0], kc = 4.0 }
"""
    s = parse(text)
    assert s.graph.directed and s.leader is not None
    assert_same_run(simulate(s, 5.0, engine="compiled"), simulate(s, 5.0, engine="numpy"))


STRUCTURES = ["paper-circumnavigation", "enclosing-wave", "paper-formation"]


@pytest.mark.parametrize("name", STRUCTURES)
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_the_right_hand_side_at_random_states(name, data):
    """Far from any path, any heading, any w: the kernel's derivative is numpy's to rounding."""
    s = load(name)
    sim = Simulation(s)
    sim.measure_target(0.0)
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    scale = data.draw(st.sampled_from([0.1, 10.0, 1000.0]))
    y = tuple(rng.normal(scale=scale, size=s.count) for _ in sim.y)
    F, _ = sim.rates(0.3, y)
    ours = kernel.CompiledStepper(sim, h=1e-3, h_max=0.05).rates(0.3, y)
    for j, (a, b) in enumerate(zip(ours, F, strict=True)):
        np.testing.assert_allclose(a, np.broadcast_to(b, a.shape), rtol=1e-12, atol=1e-12,
                                   err_msg=f"component {j}")


def test_a_scenario_that_steps_split_ros2_is_numpy_and_compiled_says_why():
    s = load("table1-case1", ["integration.accuracy=final"])
    assert simulate(s, 0.5, engine="auto").engine == "numpy"
    with pytest.raises(EngineError, match="final"):
        simulate(s, 0.5, engine="compiled")


def test_sim_runs_without_numba(tmp_path):
    """numba is an extra: with it missing, `dgvf sim` runs numpy and --engine compiled says why."""
    block = ("import sys; sys.modules['numba'] = None\n"
             "from dgvf.cli import main\nraise SystemExit(main(sys.argv[1:]))\n")
    summary = tmp_path / "s.json"
    args = [sys.executable, "-c", block, "sim", "paper-experiment-circle", "--duration", "1",
            "--summary", str(summary)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(summary.read_text())["integration"]["engine"] == "numpy"
    done = subprocess.run([*args, "--engine", "compiled"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode != 0 and "numba is not installed" in done.stderr, done.stderr


def test_the_kernel_source_is_cached_by_its_hash(tmp_path, monkeypatch):
    """One file per scenario structure, numba's machine code next to it for the next process;
    path gains and curves are literals of the source (another k: another kernel), coordination
    gains, offsets, the graph and the tolerances are inputs (the same kernel)."""
    monkeypatch.setenv("DGVF_KERNEL_CACHE", str(tmp_path))
    s = load("paper-experiment-circle", ["gains.k=1.25"])  # a kernel no other test loads
    cold = simulate(s, 0.5, engine="compiled")
    assert [p.name.startswith("dgvf_kernel_") for p in tmp_path.glob("*.py")] == [True]
    assert cold.summary()["integration"]["engine"] == "compiled"
    assert cold.summary()["integration"]["compile_s"] > 0
    assert any(tmp_path.glob("**/*.nbi")), sorted(str(p) for p in tmp_path.rglob("*"))

    def source(overrides):
        sim = Simulation(load("paper-experiment-circle", overrides))
        return kernel.generate(sim.s)[0]

    assert source(["gains.k=1.25"]) != source(["gains.k=1.5"])
    assert source(["gains.k=1.25"]) == source(["gains.k=1.25", "gains.kc2=3.0", "graph.type=ring",
                                               "integration.trajectory_atol=1e-4"])
