"""Shared test setup: an isolated expression cache, and one directory for the run's shared
simulations (tests/simcache.py), made by the controlling process so that pytest-xdist's
workers, which inherit its environment, share it."""

import os
import shutil
import tempfile

import pytest

# Keep the user's derivative cache out of the tests (and the tests out of it).
os.environ.setdefault("DGVF_CACHE_DIR", tempfile.mkdtemp(prefix="dgvf-test-cache-"))


def pytest_configure(config):
    if not hasattr(config, "workerinput") and "DGVF_TEST_SIM_CACHE" not in os.environ:
        config._dgvf_sim_cache = os.environ["DGVF_TEST_SIM_CACHE"] = tempfile.mkdtemp(prefix="dgvf-test-sims-")


def pytest_unconfigure(config):
    where = getattr(config, "_dgvf_sim_cache", None)
    if where is not None:
        shutil.rmtree(where, ignore_errors=True)
        os.environ.pop("DGVF_TEST_SIM_CACHE", None)


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(12345)
