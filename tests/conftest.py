"""Shared fixtures and the one tolerance table of the test suite.

Each tolerance says why it has the value it has.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings

settings.register_profile("ci", max_examples=60, deadline=None)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile("ci")

#: Tolerances, name -> value.  Keep every tolerance of the suite here.
TOL = {
    # Eq. (48) is printed with 4 decimals; the code must match to half a unit
    # in the last printed place, well inside the 1e-3.
    "eq48_abs": 0.5e-4 + 1e-9,
    # Two exact algorithms on the same (well-conditioned) problem: LQT
    # recursion vs condensed QP.  Round-off at horizon <= 40 stays ~1e-12.
    "lqt_vs_qp_rel": 1e-9,
    # DARE-terminated finite-horizon MPC equals LQR: round-off only.
    "mpc_lqr_rel": 1e-9,
    # Finite differences on polynomials they are exact for: round-off only,
    # scaled by the data (values up to ~1e3, h = 0.1, third derivative /h^3).
    "fdm_exact_rel": 1e-8,
    # Jacobians from CasADi automatic differentiation: exact up to round-off.
    "jacobian_abs": 1e-12,
}


@pytest.fixture
def rng() -> np.random.Generator:
    """A reproducible generator; tests never use the global RNG."""
    return np.random.default_rng(20261212)
