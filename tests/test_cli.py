"""Bad input on the command line gets a clear error naming what is at fault, exit status 2,
before anything starts."""

import subprocess
import sys

import pytest

DGVF = [sys.executable, "-m", "dgvf.cli"]


@pytest.mark.parametrize("args, text", [
    (["check", "paper-experiment-circle", "--set", "speeds.w2=nan"], "speeds.w2: must be a finite number, not nan"),
    (["check", "paper-experiment-circle", "--set", "gains.k=inf"], "gains.k: must be a finite number, not inf"),
    (["check", "paper-experiment-circle", "--set", "initial.position={box=[[nan,0],[1,1]]}"],
     "initial.position.box[0][0]: must be a finite number"),
    (["check", "paper-experiment-circle", "--set", "robot.model=unicyle"],
     "robot.model: Invalid enum value 'unicyle'; expected one of: single_integrator, unicycle"),
    (["sim", "paper-experiment-circle", "--duration", "0"], "--duration: must be a finite number above zero"),
    (["sim", "paper-experiment-circle", "--duration", "-5"], "--duration: must be a finite number above zero"),
    (["run", "paper-experiment-circle", "--time-scale", "0"], "--time-scale: must be a finite number above zero"),
    (["agent", "--scenario", "paper-experiment-circle", "--id", "0", "--time-scale", "nan"], "--time-scale"),
    (["monitor", "--scenario", "paper-experiment-circle", "--record", "."], "is a directory; give a file"),
    # finite but absurd: once refused only by a warning, and limits of inf and nan turned the
    # receivers' reachability check off
    (["check", "paper-experiment-circle", "--set", "gains.k=1e308"], "gains.k: Expected `float` <= 1000000.0"),
    (["run", "paper-experiment-circle", "--set", "gains.kc2=1e9"], "gains.kc2: Expected `float` <= 1000000.0"),
    (["check", "paper-experiment-circle", "--set", "speeds.w2=-1e300"], "speeds.w2: Expected `float` >= -1000000.0"),
    (["check", "paper-experiment-circle", "--set", "groups[0].count=100001"],
     "groups[0].count: Expected `int` <= 100000"),  # the simulator's scale
    (["run", "paper-experiment-circle", "--set", "groups[0].count=1001"],
     "1001 robots (groups[*].count); a fleet of processes is at most 1000"),
    (["run", "paper-experiment-circle", "--time-scale", "1e9"], "--time-scale: at most 100 simulated seconds"),
    (["run", "paper-experiment-circle", "--out", __file__], f"--out: {__file__} is a file; give a directory"),
    (["sim", "paper-experiment-circle", "--plot", __file__], f"--plot: {__file__} is a file"),
    (["run", "paper-experiment-circle", "--zenoh-config", "/no/such.json5"],
     "--zenoh-config: /no/such.json5: no such file"),
    (["run", "paper-experiment-circle", "--credentials", "/no/such"], "--credentials: /no/such: no such directory"),
    (["target", "--scenario", "paper-experiment-circle", "--credentials", __file__], f"{__file__}: not a directory"),
    (["router", "--config", "/no/router.json5"], "--config: /no/router.json5: no such file"),
    (["run", "/"], "error: /: is a directory; give a scenario file (.toml) or a built-in name"),
])
def test_bad_arguments_and_values_exit_2_with_the_key(args, text):
    proc = subprocess.run([*DGVF, *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert text in proc.stderr


def test_check_flags_a_graph_cut_by_static_faults():
    cut = "faults.links=[{to=[1], from=[0], loss={percent=100}}, {to=[0], from=[1], loss={percent=100}}, " \
          "{to=[2, 3], from=[3, 2], loss={percent=100}}]"
    proc = subprocess.run([*DGVF, "check", "paper-experiment-circle", "--set", cut], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0
    assert "warning: static faults lose every message on 4 links" in proc.stdout
    assert "no spanning tree" in proc.stdout
