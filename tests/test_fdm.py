"""Finite differences of eq. (40): exactness, closed forms, convergence order."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.polynomial import polynomial as P
from tolerances import TOL

from formctl.discretization import discretize
from formctl.exceptions import DimensionError, NonFiniteError
from formctl.fdm import (
    BOUNDARIES,
    MIN_SAMPLES,
    DesiredStates,
    derivatives,
    differentiation_matrices,
    horizontal_desired_states,
    vertical_desired_states,
)
from formctl.models import horizontal


def poly_derivatives(coef: np.ndarray, t: np.ndarray) -> list[np.ndarray]:
    """Analytic f, f', f'', f''' of the polynomial with coefficients ``coef`` (low first)."""
    return [P.polyval(t, P.polyder(coef, m)) for m in range(4)]


def assert_exact(got: np.ndarray, expected: np.ndarray, f: np.ndarray, h: float, order: int):
    """Equal up to the round-off of a stencil: eps * |f| / h^order, or of the value itself."""
    scale = max(np.max(np.abs(f)) / h**order, np.max(np.abs(expected)), 1.0)
    err = np.max(np.abs(got - expected))
    assert err <= TOL["fdm_exact_rel"] * scale, (order, err, scale)


INTERIOR = slice(3, -3)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_exact_on_cubics_in_the_interior(boundary, rng):
    h = 0.1
    t = h * np.arange(15)
    coef = rng.normal(size=4) * [1.0, 3.0, 10.0, 30.0]
    exact = poly_derivatives(coef, t)
    got = derivatives(exact[0], h, boundary=boundary)
    for m in range(3):
        assert_exact(got[m][INTERIOR], exact[m + 1][INTERIOR], exact[0], h, m + 1)


@pytest.mark.parametrize("boundary", ["cubic", "one_sided"])
def test_exact_on_cubics_everywhere(boundary, rng):
    h = 0.1
    t = 5.0 + h * np.arange(12)
    coef = rng.normal(size=4)
    exact = poly_derivatives(coef, t)
    got = derivatives(exact[0], h, boundary=boundary)
    for m in range(3):
        assert_exact(got[m], exact[m + 1], exact[0], h, m + 1)


def test_one_sided_ends_exact_on_degree_six(rng):
    # Seven-point one-sided stencils are exact up to degree 6 on the three end points.
    h = 0.2
    t = h * np.arange(9)
    coef = rng.normal(size=7)
    exact = poly_derivatives(coef, t)
    got = derivatives(exact[0], h, boundary="one_sided")
    ends = np.r_[0:3, 6:9]
    for m in range(3):
        assert_exact(got[m][ends], exact[m + 1][ends], exact[0], h, m + 1)


def test_central_stencils_exact_to_their_degree(rng):
    # Eq. (40): d1 exact to degree 4, d2 to 5, d3 to 6 (Taylor series of the stencils).
    h = 0.1
    t = h * np.arange(13)
    for m, degree in ((1, 4), (2, 5), (3, 6)):
        coef = rng.normal(size=degree + 1)
        exact = poly_derivatives(coef, t)
        got = derivatives(exact[0], h, boundary="linear")[m - 1]
        assert_exact(got[INTERIOR], exact[m][INTERIOR], exact[0], h, m)


# Closed forms for f = a t^2 / 2 with the paper's linear extrapolation, derived by
# hand from the stencils (ghost points f_{-k} = -k a h^2 / 2).  Errors w.r.t. the
# exact derivative on the first three points (p = 0, 1, 2), in units of a h^(2-m).
LINEAR_START_ERRORS = {
    1: (Fraction(5, 12), Fraction(-1, 12), Fraction(0)),
    2: (Fraction(-13, 12), Fraction(1, 12), Fraction(0)),
    3: (Fraction(5, 8), Fraction(5, 8), Fraction(-1, 8)),
}


@pytest.mark.parametrize("h", [0.1, 0.05, 1.0])
def test_linear_boundary_closed_form_on_constant_acceleration(h):
    a = 1.7
    n = 12
    t = h * np.arange(n)
    d1, d2, d3 = derivatives(0.5 * a * t**2, h, boundary="linear")
    exact = {1: a * t, 2: np.full(n, a), 3: np.zeros(n)}
    got = {1: d1, 2: d2, 3: d3}
    for m, errors in LINEAR_START_ERRORS.items():
        unit = a * h ** (2 - m)
        for p, e in enumerate(errors):
            # Time reversal: start errors reappear at the end with the sign (-1)^m.
            want_start = exact[m][p] + float(e) * unit
            want_end = exact[m][n - 1 - p] + (-1) ** m * float(e) * unit
            scale = max(abs(want_start), abs(want_end), unit, 1.0)
            assert got[m][p] == pytest.approx(want_start, abs=TOL["fdm_exact_rel"] * scale)
            assert got[m][n - 1 - p] == pytest.approx(want_end, abs=TOL["fdm_exact_rel"] * scale)
        assert_exact(got[m][3:-3], exact[m][3:-3], 0.5 * a * t**2, h, m)
    # The headline number: the end-point acceleration is -a/12, not a.
    assert d2[0] == pytest.approx(-a / 12)
    assert d2[-1] == pytest.approx(-a / 12)


def sine_errors(h: float, boundary: str) -> tuple[np.ndarray, np.ndarray]:
    """Max interior error on [0.5, 1.5] and end-point error of (d1, d2, d3) for sin on [0, 2]."""
    t = h * np.arange(round(2.0 / h) + 1)
    got = derivatives(np.sin(t), h, boundary=boundary)
    exact = (np.cos(t), -np.sin(t), -np.cos(t))
    slack = TOL["time_grid_abs"]
    inner = (t > 0.5 - slack) & (t < 1.5 + slack)
    interior = np.array([np.max(np.abs(g - e)[inner]) for g, e in zip(got, exact, strict=True)])
    end = np.array([abs(g[-1] - e[-1]) for g, e in zip(got, exact, strict=True)])
    return interior, end


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_fourth_order_convergence_in_the_interior(boundary):
    coarse, _ = sine_errors(0.1, boundary)
    fine, _ = sine_errors(0.05, boundary)
    lo, hi = TOL["fdm_order4_ratio"]
    assert np.all((coarse / fine > lo) & (coarse / fine < hi)), coarse / fine


def test_end_point_orders():
    # Cubic extrapolation: O(h^3, h^2, h) at the end; the paper's linear one:
    # O(h, 1, 1/h), i.e. the end-point jerk gets worse as h shrinks.
    _, cubic_coarse = sine_errors(0.1, "cubic")
    _, cubic_fine = sine_errors(0.05, "cubic")
    ratio = TOL["fdm_boundary_ratio_rel"]
    np.testing.assert_allclose(cubic_coarse / cubic_fine, [8.0, 4.0, 2.0], rtol=ratio)
    _, lin_coarse = sine_errors(0.1, "linear")
    _, lin_fine = sine_errors(0.05, "linear")
    np.testing.assert_allclose(lin_coarse / lin_fine, [2.0, 1.0, 0.5], rtol=ratio)


@given(
    coef=st.lists(st.floats(-10, 10), min_size=4, max_size=4),
    h=st.floats(0.01, 1.0),
    n=st.integers(7, 30),
    boundary=st.sampled_from(BOUNDARIES),
)
def test_property_random_cubics(coef, h, n, boundary):
    t = h * np.arange(n)
    exact = poly_derivatives(np.array(coef), t)
    got = derivatives(exact[0], h, boundary=boundary)
    part = slice(None) if boundary != "linear" else INTERIOR
    for m in range(3):
        assert_exact(got[m][part], exact[m + 1][part], exact[0], h, m + 1)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_trailing_axes_are_independent_columns(boundary, rng):
    data = rng.normal(size=(10, 2, 3))
    got = derivatives(data, 0.1, boundary=boundary)
    for m in range(3):
        assert got[m].shape == data.shape
        for idx in np.ndindex(2, 3):
            col = derivatives(data[(slice(None), *idx)], 0.1, boundary=boundary)[m]
            # Same stencil, only the summation order may differ (tensordot vs 1-D).
            assert_exact(got[m][(slice(None), *idx)], col, data, 0.1, m + 1)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_minimum_sample_counts_work(boundary):
    n = MIN_SAMPLES[boundary]
    t = 0.1 * np.arange(n)
    d1, _, _ = derivatives(3.0 * t + 1.0, 0.1, boundary=boundary)
    np.testing.assert_allclose(d1, 3.0, rtol=TOL["roundoff_rel"])


def test_horizontal_desired_states_of_a_cubic(rng):
    h = 0.1
    t = h * np.arange(21)
    cx, cy = rng.normal(size=4), rng.normal(size=4)
    ex, ey = poly_derivatives(cx, t), poly_derivatives(cy, t)
    xd = horizontal_desired_states(np.column_stack((ex[0], ey[0])), h)
    assert xd.shape == (21, 8)
    want = np.column_stack([c for m in range(4) for c in (ex[m], ey[m])])
    np.testing.assert_allclose(xd, want, atol=TOL["fdm_exact_rel"] * 1e3)


def test_horizontal_desired_states_follow_the_normalised_model(rng):
    # Cubic positions have zero snap: the desired state is a zero-input trajectory
    # of the ZOH model of eq. (44), d(k+1) = A d(k), an independent check of the order.
    h = 0.1
    t = h * np.arange(16)
    pos = np.column_stack([P.polyval(t, rng.normal(size=4)) for _ in range(2)])
    xd = horizontal_desired_states(pos, h)
    A = discretize(horizontal(), h).A
    np.testing.assert_allclose(xd[1:], xd[:-1] @ A.T, atol=TOL["fdm_exact_rel"] * 1e3)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_vertical_desired_states(boundary):
    h = 0.1
    t = h * np.arange(12)
    alt = 20.0 + 4.0 * t - 0.3 * t**2
    hw = vertical_desired_states(alt, h, boundary=boundary)
    assert hw.shape == (12, 2)
    np.testing.assert_array_equal(hw[:, 0], alt)
    # eq. (38): h' = -w; exact in the interior for every boundary treatment.
    np.testing.assert_allclose(hw[3:-3, 1], -(4.0 - 0.6 * t[3:-3]), rtol=TOL["roundoff_rel"])
    # The cached operator of differentiation_matrices sums in another order:
    # equal to derivatives() up to round-off only.
    np.testing.assert_allclose(
        hw[:, 1],
        -derivatives(alt, h, boundary=boundary)[0],
        rtol=TOL["roundoff_rel"],
        atol=TOL["roundoff_abs"],
    )


# --- validation ---------------------------------------------------------------


def test_rejects_nonpositive_dt():
    with pytest.raises(ValueError, match=r"dt must be > 0, got 0\.0"):
        derivatives(np.arange(8.0), 0.0)
    with pytest.raises(ValueError, match=r"dt must be > 0, got -0\.1"):
        horizontal_desired_states(np.zeros((8, 2)), -0.1)
    with pytest.raises(NonFiniteError, match="dt must be finite"):
        vertical_desired_states(np.zeros(8), float("nan"))
    with pytest.raises(TypeError, match="dt must be a real number, got str"):
        derivatives(np.arange(8.0), "0.1")


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_rejects_too_few_samples(boundary):
    n = MIN_SAMPLES[boundary]
    with pytest.raises(
        DimensionError,
        match=rf"samples must hold at least {n} samples .*boundary='{boundary}', got {n - 1}",
    ):
        derivatives(np.zeros(n - 1), 0.1, boundary=boundary)
    with pytest.raises(DimensionError, match=rf"positions must hold at least {n} samples"):
        horizontal_desired_states(np.zeros((n - 1, 2)), 0.1, boundary=boundary)
    with pytest.raises(DimensionError, match=rf"altitudes must hold at least {n} samples"):
        vertical_desired_states(np.zeros(n - 1), 0.1, boundary=boundary)


def test_rejects_scalar_samples():
    with pytest.raises(
        DimensionError, match=r"samples must hold at least 4 samples .*got a scalar"
    ):
        derivatives(1.0, 0.1)


def test_rejects_nonfinite_samples():
    data = np.zeros(8)
    data[3] = np.inf
    with pytest.raises(NonFiniteError, match="samples must be finite"):
        derivatives(data, 0.1)
    pos = np.zeros((8, 2))
    pos[2, 1] = np.nan
    with pytest.raises(NonFiniteError, match="positions must be finite"):
        horizontal_desired_states(pos, 0.1)
    with pytest.raises(NonFiniteError, match="altitudes must be finite"):
        vertical_desired_states(data, 0.1)


def test_rejects_unknown_boundary():
    with pytest.raises(ValueError, match=r"boundary must be one of .*got 'quadratic'"):
        derivatives(np.zeros(8), 0.1, boundary="quadratic")


def test_rejects_wrong_shapes_and_types():
    with pytest.raises(DimensionError, match=r"positions must have shape \(any, 2\), got shape"):
        horizontal_desired_states(np.zeros((8, 3)), 0.1)
    with pytest.raises(
        DimensionError, match=r"altitudes must have shape \(N\+1,\) or \(m, N\+1\), got shape"
    ):
        vertical_desired_states(np.zeros((2, 8, 1)), 0.1)
    with pytest.raises(DimensionError, match=r"altitudes must hold at least 4 samples per"):
        vertical_desired_states(np.zeros((8, 1)), 0.1)
    with pytest.raises(TypeError, match="samples must be a real numeric array, got str"):
        derivatives("abcdefgh", 0.1)


@pytest.mark.parametrize("boundary", ["cubic", "linear", "one_sided"])
def test_differentiation_matrices_equal_derivatives(boundary, rng):
    f = rng.standard_normal((15, 3))
    D1, D2, D3 = differentiation_matrices(15, 0.1, boundary=boundary)
    for D, d in zip((D1, D2, D3), derivatives(f, 0.1, boundary=boundary), strict=True):
        # The same stencils, summed in another order; D3 carries 1/h^3 = 1e3, so the
        # round-off is ~1e3 eps |f| ~ 1e-13 where d is O(1), and more where the
        # stencil cancels (measured 1.5e-11 absolute, 1.5e-14 relative).
        np.testing.assert_allclose(D @ f, d, rtol=1e-10, atol=1e-9)
    with pytest.raises(ValueError, match="boundary must be one of"):
        differentiation_matrices(15, 0.1, boundary="quadratic")
    with pytest.raises(ValueError, match=r"n must be >= 4, got 3"):
        differentiation_matrices(3, 0.1, boundary="cubic")


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_batched_vertical_desired_states_equal_one_by_one(boundary, rng):
    profiles = rng.standard_normal((4, 21))
    together = vertical_desired_states(profiles, 0.1, boundary=boundary)
    assert together.shape == (4, 21, 2)
    for row, alt in zip(together, profiles, strict=True):
        # One product (gemm) against one matrix-vector product: round-off only.
        np.testing.assert_allclose(
            row,
            vertical_desired_states(alt, 0.1, boundary=boundary),
            rtol=TOL["roundoff_rel"],
            atol=TOL["roundoff_abs"],
        )


def test_batched_desired_states_equal_one_by_one(rng):
    batch = rng.standard_normal((3, 21, 2))
    together = horizontal_desired_states(batch, 0.1)
    for i in range(3):
        np.testing.assert_allclose(
            together[i],
            horizontal_desired_states(batch[i], 0.1),
            rtol=TOL["roundoff_rel"],
            atol=TOL["roundoff_abs"],
        )


@given(
    boundary=st.sampled_from(BOUNDARIES),
    extra=st.integers(0, 30),
    m=st.integers(1, 5),
    dt=st.floats(0.01, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_desired_states_are_eq_40_of_the_derivatives(boundary, extra, m, dt, seed):
    # The operators built once against the finite differences computed on each
    # trajectory (Fornberg's weights, `derivatives`), interleaved as eq. (43) orders
    # them and w = -h' (eq. 38); the functions of eq. (40) alike (they evaluate it).
    n = MIN_SAMPLES[boundary] + extra
    rng = np.random.default_rng(seed)
    positions, altitudes = (
        rng.standard_normal((m, n, 2)) * 50.0,
        rng.standard_normal((m, n)) * 20.0,
    )
    eq40 = DesiredStates(n, dt, boundary=boundary)
    horizontal_ = eq40.horizontal(positions)
    vertical_ = eq40.vertical(altitudes)
    assert horizontal_.shape == (m, n, 8)
    assert vertical_.shape == (m, n, 2)
    for i in range(m):
        d1, d2, d3 = derivatives(positions[i], dt, boundary=boundary)
        want_h = np.stack([positions[i], d1, d2, d3], axis=1).reshape(n, 8)
        want_v = np.column_stack(
            [altitudes[i], -derivatives(altitudes[i], dt, boundary=boundary)[0]]
        )
        # The same stencils summed in another order: round-off ~ eps |f| / dt^k in the
        # k-th derivative (more where the stencil cancels), so each column is held to
        # roundoff_rel of its order's scale.
        scale_h = np.abs(positions[i]).max() / dt ** np.repeat(np.arange(4), 2)
        scale_v = np.abs(altitudes[i]).max() / dt ** np.arange(2)
        for got, want, scale in (
            (horizontal_[i], want_h, scale_h),
            (vertical_[i], want_v, scale_v),
            (horizontal_desired_states(positions[i], dt, boundary=boundary), want_h, scale_h),
            (vertical_desired_states(altitudes[i], dt, boundary=boundary), want_v, scale_v),
        ):
            ratio = float((np.abs(got - want) / scale).max())
            assert ratio <= TOL["roundoff_rel"], f"differs by {ratio:.3g} of its order's scale"


def test_desired_states_refuse_what_the_functions_refuse():
    eq40 = DesiredStates(21, 0.1)
    with pytest.raises(
        DimensionError, match=r"positions must have shape \(any, 21, 2\), got shape \(2, 20, 2\)"
    ):
        eq40.horizontal(np.zeros((2, 20, 2)))
    with pytest.raises(
        DimensionError, match=r"altitudes must have shape \(any, 21\), got shape \(21,\)"
    ):
        eq40.vertical(np.zeros(21))
    bad = np.zeros((1, 21, 2))
    bad[0, 3, 1] = np.nan
    with pytest.raises(NonFiniteError, match="positions must be finite"):
        eq40.horizontal(bad)
    with pytest.raises(NonFiniteError, match="altitudes must be finite"):
        eq40.vertical(np.full((1, 21), np.inf))
    with pytest.raises(
        DimensionError, match=r"samples must be at least 4 for boundary=.cubic., got 3"
    ):
        DesiredStates(3, 0.1)
    with pytest.raises(ValueError, match="boundary must be one of"):
        DesiredStates(21, 0.1, boundary="quadratic")
    np.testing.assert_array_equal(
        eq40.horizontal([[[1.0, 2.0]] * 21])[0, :, :2], [[1.0, 2.0]] * 21
    )
