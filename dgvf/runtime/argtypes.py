"""argparse types shared by the subcommands: a bad value exits 2 with the option and the reason."""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def positive(text: str) -> float:
    """An argparse type: a finite number above zero (bad ones exit 2 like every other bad argument)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number above zero, not {text}")
    return v


def finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, not {text}")
    return v


#: simulated seconds per wall second: above this the agents would tick faster than any machine
#: runs them (30 Hz x 100 = 3000 ticks a second each), and a run would end before it started
MAX_TIME_SCALE = 100.0


def time_scale(text: str) -> float:
    v = positive(text)
    if v > MAX_TIME_SCALE:
        raise argparse.ArgumentTypeError(f"at most {MAX_TIME_SCALE:g} simulated seconds per wall second, not {text}")
    return v


def existing_file(text: str) -> str:
    p = Path(text)
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"{text}: {'is a directory' if p.is_dir() else 'no such file'}")
    return text


def existing_dir(text: str) -> str:
    p = Path(text)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {'not a directory' if p.exists() else 'no such directory'}")
    return text


def out_dir(text: str) -> str:
    """A directory to write into: made if missing, but not a file that is already there."""
    if Path(text).exists() and not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file; give a directory")
    return text


def recording_file(text: str) -> str:
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory; give a file, e.g. {p / 'recording.rrd'}")
    return text


#: robots in a fleet of processes: each is a process in `dgvf run` and a container in `dgvf up`
#: (`dgvf sim` and `dgvf check` take up to dgvf.core.scenario.schema.MAX_ROBOTS per group)
MAX_PROCESSES = 1000


def fleet_of_processes(s) -> None:
    """Refuse, before anything starts, a scenario with more robots than processes we start."""
    if s.count > MAX_PROCESSES:
        import sys

        print(f"error: {s.name}: {s.count} robots (groups[*].count); a fleet of processes is at "
              f"most {MAX_PROCESSES} robots, one process each (`dgvf sim` runs larger ones)",
              file=sys.stderr)
        raise SystemExit(2)


def physics_installed(s) -> None:
    """Refuse, before anything starts, a physics plant on a machine without MuJoCo and numba."""
    import importlib.util

    if s.spec.plant.kind == "external" and s.spec.plant.engine == "mujoco":
        missing = [m for m in ("mujoco", "numba") if importlib.util.find_spec(m) is None]
        if missing:
            import sys

            print(f"error: {s.name}: plant.engine = \"mujoco\" needs {' and '.join(missing)}, not installed "
                  "here: install the physics extra, pip install -e '.[physics]'", file=sys.stderr)
            raise SystemExit(2)


def plant_overrides(plant: str | None) -> list[str]:
    """`--plant internal|external|mujoco` (dgvf run, dgvf up) as scenario overrides."""
    if plant == "mujoco":
        return ["plant.kind=external", "plant.engine=mujoco"]
    return [] if plant is None else [f"plant.kind={plant}"]
