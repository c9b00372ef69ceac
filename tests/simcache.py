"""`dgvf sim` runs shared by the whole test run: each (scenario, overrides) is simulated once.

A run is kept for the scenario's whole duration; a test that needs only its first seconds takes
``until(result, t)``, which is bit for bit the run that would end at t (the record times are step
boundaries and no step looks past its record time: checked by
tests/test_sim.py::test_a_shorter_run_is_the_prefix_of_a_longer_one).

Results live in memory and, for the other pytest-xdist workers of the same run, on disk in
$DGVF_TEST_SIM_CACHE (set by tests/conftest.py for the run): a worker that needs a result another is
computing waits for it (a lock per run) instead of computing it again. The scenario itself is
not stored; it is loaded again, which is cheap and deterministic. Runs use the engine `dgvf sim`
uses (compiled where numba applies), which tests/test_kernel.py holds to the numpy reference.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np

from dgvf.core.scenario import load
from dgvf.core.sim import SimResult, simulate

#: what `dgvf sim` runs (tests/test_kernel.py holds it to the numpy reference)
ENGINE = "auto"

_memory: dict[tuple, SimResult] = {}


def simulated(name: str, overrides: tuple[str, ...] = ()) -> SimResult:
    """The whole run of ``name`` with ``overrides`` (``dgvf sim NAME --set ...``); never mutate it."""
    key = (name, tuple(overrides))
    if key in _memory:
        return _memory[key]
    where = os.environ.get("DGVF_TEST_SIM_CACHE")
    if where is None:
        result = simulate(load(name, list(overrides)), engine=ENGINE)
    else:
        digest = hashlib.sha256(repr(key).encode()).hexdigest()[:20]
        path = Path(where) / f"{digest}.pickle"
        with open(Path(where) / f"{digest}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)    # one worker computes, the others wait and read
            if path.exists():
                result = replace(pickle.loads(path.read_bytes()), scenario=load(name, list(overrides)))
            else:
                result = simulate(load(name, list(overrides)), engine=ENGINE)
                tmp = path.with_suffix(".tmp")
                tmp.write_bytes(pickle.dumps(replace(result, scenario=None)))
                tmp.replace(path)
    _memory[key] = result
    return result


def until(r: SimResult, t: float) -> SimResult:
    """The first ``t`` seconds of a run, as a run that ended there (final_state excepted: it is
    not recorded at every sample, so it is left out)."""
    j = int(np.searchsorted(r.times, t + 1e-9))

    def head(a):
        return None if a is None else a[:j]

    return replace(r, times=r.times[:j], path_error=r.path_error[:j], coord_error=r.coord_error[:j],
                   speed_error=r.speed_error[:j], positions=head(r.positions), target=head(r.target),
                   leader_error=head(r.leader_error), target_distance=head(r.target_distance),
                   coordinates=head(r.coordinates), final_state=())
