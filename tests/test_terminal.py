"""Terminal weight from the DARE: eq. (48), closed forms, Riccati residuals."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import paper
from formctl.discretization import discretize
from formctl.exceptions import (
    DefinitenessError,
    DimensionError,
    NonFiniteError,
    SolverError,
)
from formctl.models import horizontal, vertical
from formctl.terminal import terminal_weight

#: Eq. (48)'s typo, 0-based: entries (5,3) and (6,4) of the paper.
TYPO = ((4, 2), (5, 3))


@pytest.fixture(scope="module")
def follower_P() -> np.ndarray:
    Q, R = paper.follower_horizontal_weights()
    return terminal_weight(discretize(horizontal(), paper.SAMPLE_TIME), Q, R)


def printed_P() -> np.ndarray:
    return np.array(paper.FOLLOWER_H_P_PRINTED, dtype=float)


def test_printed_eq48_is_asymmetric_exactly_at_the_typo() -> None:
    Pp = printed_P()
    asym = {tuple(int(i) for i in ij) for ij in np.argwhere(Pp != Pp.T)}
    assert asym == set(TYPO) | {(j, i) for i, j in TYPO}
    for i, j in TYPO:
        assert Pp[i, j] == 57.3114
        assert Pp[j, i] == 57.3341


def test_reproduces_eq48(follower_P: np.ndarray) -> None:
    Pp = printed_P()
    # The symmetric reading of the printed matrix: the typo entries take the
    # value of their transposes.
    Ps = Pp.copy()
    for i, j in TYPO:
        Ps[i, j] = Pp[j, i]
    np.testing.assert_allclose(follower_P, Ps, rtol=0, atol=1e-3)  # the 1e-3 asked for
    np.testing.assert_allclose(follower_P, Ps, rtol=0, atol=TOL["eq48_abs"])
    # The ten distinct printed values, one by one.
    distinct = sorted({v for v in Ps.ravel() if v != 0})
    assert len(distinct) == 10
    for v in distinct:
        assert np.min(np.abs(follower_P - v)) <= TOL["eq48_abs"]
    for i, j in TYPO:
        assert abs(follower_P[i, j] - 57.3341) <= TOL["eq48_abs"]
        # The printed 57.3114 is wrong: off by more than the 1e-3 asked for.
        assert abs(follower_P[i, j] - Pp[i, j]) > 1e-3
    np.testing.assert_array_equal(follower_P, follower_P.T)


def scalar_dare(a: float, b: float, q: float, r: float) -> float:
    """Positive root of b^2 P^2 + (r (1 - a^2) - q b^2) P - q r = 0."""
    c1 = r * (1 - a * a) - q * b * b
    return (-c1 + np.sqrt(c1 * c1 + 4 * b * b * q * r)) / (2 * b * b)


@pytest.mark.parametrize(
    ("a", "b", "q", "r"),
    [(1.0, 1.0, 1.0, 1.0), (0.5, 2.0, 3.0, 0.1), (1.7, 0.3, 0.0, 2.0), (-1.2, 1.0, 0.5, 0.5)],
)
def test_scalar_closed_form(a: float, b: float, q: float, r: float) -> None:
    P = terminal_weight(ct.ss(a, b, 1, 0, dt=1), q, r)
    assert P.shape == (1, 1)
    assert P[0, 0] == pytest.approx(scalar_dare(a, b, q, r), rel=TOL["dare_closed_form_rel"])


def test_psd_but_detectable_state_weight() -> None:
    # Weighting positions only leaves (Q, A) detectable for the integrator chain.
    sysd = discretize(vertical(), paper.SAMPLE_TIME)
    P = terminal_weight(sysd, np.diag([1.0, 0.0]), 0.5)
    K = np.linalg.solve(sysd.B.T @ P @ sysd.B + 0.5, sysd.B.T @ P @ sysd.A)
    assert np.max(np.abs(np.linalg.eigvals(sysd.A - sysd.B @ K))) < 1


def riccati_residual(A, B, Q, R, P) -> tuple[float, float]:
    APB = A.T @ P @ B
    middle = APB @ np.linalg.solve(B.T @ P @ B + R, APB.T)
    res = A.T @ P @ A - P - middle + Q
    scale = sum(np.linalg.norm(M, 2) for M in (A.T @ P @ A, P, middle, Q))
    return float(np.linalg.norm(res, 2)), scale


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 6),
    m=st.integers(1, 3),
    rank=st.integers(1, 6),
)
def test_riccati_residual_random(seed: int, n: int, m: int, rank: int) -> None:
    rng = np.random.default_rng(seed)
    # Generic random (A, B) are controllable; a full-rank-ish Q keeps (Q, A)
    # without unobservable unit-circle modes, so a stabilising P exists.
    A = rng.standard_normal((n, n)) * rng.uniform(0.2, 1.5) / np.sqrt(n)
    B = rng.standard_normal((n, m))
    L = rng.standard_normal((n, min(rank, n)))
    Q = L @ L.T + 1e-3 * np.eye(n)
    Lr = rng.standard_normal((m, m))
    R = Lr @ Lr.T + 0.1 * np.eye(m)
    P = terminal_weight(ct.ss(A, B, np.eye(n), np.zeros((n, m)), dt=0.1), Q, R)
    res, scale = riccati_residual(A, B, Q, R, P)
    assert res <= TOL["dare_residual_rel"] * scale
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P)[0] >= -TOL["dare_residual_rel"] * np.linalg.norm(P, 2)
    K = np.linalg.solve(B.T @ P @ B + R, B.T @ P @ A)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1


# --- errors ---------------------------------------------------------------


def test_unstabilisable_pair_raises() -> None:
    # The unstable mode 2 is not reached by the input.
    sysd = ct.ss(np.diag([2.0, 0.5]), [[0.0], [1.0]], np.eye(2), np.zeros((2, 1)), dt=1)
    with pytest.raises(SolverError, match="no stabilising solution"):
        terminal_weight(sysd, np.eye(2), 1.0)


def test_unit_circle_unobservable_mode_raises() -> None:
    # Q = 0 on an integrator: P = 0 solves the DARE but leaves the pole at 1.
    with pytest.raises(SolverError, match="not stabilising"):
        terminal_weight(ct.ss(1, 1, 1, 0, dt=1), 0.0, 1.0)


def test_continuous_system_raises() -> None:
    with pytest.raises(ValueError, match="sysd must be discrete-time"):
        terminal_weight(horizontal(), np.eye(8), np.eye(2))


def test_not_a_state_space_raises() -> None:
    with pytest.raises(TypeError, match=r"sysd must be a control\.StateSpace"):
        terminal_weight(np.eye(2), np.eye(2), 1.0)


@pytest.mark.parametrize(
    ("Q", "R", "exc", "match"),
    [
        (np.eye(3), 0.5, DimensionError, r"Q must have shape \(2, 2\)"),
        (np.eye(2), np.eye(2), DimensionError, r"R must have shape \(1, 1\)"),
        ([[1.0, 1e-6], [0.0, 1.0]], 0.5, DefinitenessError, "Q must be symmetric"),
        (np.diag([1.0, -1.0]), 0.5, DefinitenessError, "Q must be symmetric positive semi"),
        (np.eye(2), 0.0, DefinitenessError, "R must be symmetric positive definite"),
        (np.eye(2), -1.0, DefinitenessError, "R must be symmetric positive definite"),
        (np.diag([1.0, np.nan]), 0.5, NonFiniteError, "Q must be finite"),
        ("abc", 0.5, TypeError, "Q must be a real numeric array"),
    ],
)
def test_invalid_weights_raise(Q, R, exc, match) -> None:
    sysd = discretize(vertical(), paper.SAMPLE_TIME)
    with pytest.raises(exc, match=match):
        terminal_weight(sysd, Q, R)


def test_symmetry_is_judged_relative_to_the_norm() -> None:
    sysd = discretize(vertical(), paper.SAMPLE_TIME)
    Q = np.array([[3e6, 1e-6], [0.0, 1e7]])  # asymmetry 1e-13 of the norm: round-off
    P = terminal_weight(sysd, Q, 0.5)
    np.testing.assert_array_equal(P, P.T)
