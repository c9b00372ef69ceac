"""Shared test setup: an isolated expression cache per test session."""

import os
import tempfile

import pytest

# Keep the user's derivative cache out of the tests (and the tests out of it).
os.environ.setdefault("DGVF_CACHE_DIR", tempfile.mkdtemp(prefix="dgvf-test-cache-"))


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(12345)
