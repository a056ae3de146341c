"""Shared fixtures and settings of the test suite.

The suite's tolerances are in ``tests/tolerances.py`` (``from tolerances import TOL``),
not here: a conftest is pytest's to import, not the tests'.
"""

from __future__ import annotations

import os

# The suite's matrices are small: BLAS threads only contend for the 2 cores
# (building one MPC took 4-9 ms single-threaded, 0.1-0.2 s threaded).  Must be
# set before numpy is imported; an explicit setting by the caller wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest
from hypothesis import settings

# CI (CI=true) replays the same examples every run, so a submission never fails
# on a draw that no one can reproduce; locally every run explores new ones.
settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=60, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture
def rng() -> np.random.Generator:
    """A reproducible generator; tests never use the global RNG."""
    return np.random.default_rng(20261212)
