"""Wind (sims.environment): gusts in closed form, Dryden parameters and filters vs the handbook."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given
from hypothesis import strategies as st
from scipy import signal
from tolerances import TOL

from sims.environment.dryden import dryden_filter, dryden_parameters, shaping_filter
from sims.environment.wind import TURBULENCE_LEVELS, Gust, WindSettings

KT_FPS = 6076.115485564304 / 3600.0  # ft/s per knot (1 nmi = 1852 m = 6076.115... ft)
FT = 0.3048


def _acf(x: np.ndarray, lag: int) -> float:
    x = x - x.mean()
    return float(np.mean(x[:-lag] * x[lag:]) / np.mean(x * x))


# --- calm, mean, gusts -----------------------------------------------------------------


def test_calm_is_zero_and_leaves_rng_untouched() -> None:
    wind = WindSettings()
    assert wind.is_calm
    rng = np.random.default_rng(1)
    before = rng.bit_generator.state
    w = wind.series(100, 0.01, rng)
    assert w.shape == (100, 3)
    assert not w.any()
    assert rng.bit_generator.state == before


def test_no_turbulence_does_not_draw() -> None:
    wind = WindSettings(mean=(1.0, 2.0, 0.5), gusts=(Gust(0.1, 0.3, (1.0, 0.0, 0.0)),))
    rng = np.random.default_rng(2)
    before = rng.bit_generator.state
    wind.series(50, 0.01, rng)
    assert rng.bit_generator.state == before


def test_is_calm() -> None:
    assert WindSettings(gusts=(Gust(1.0, 1.0, (0.0, 0.0, 0.0)),)).is_calm
    assert not WindSettings(mean=(0.0, 0.0, 0.1)).is_calm
    assert not WindSettings(gusts=(Gust(1.0, 1.0, (0.0, 1.0, 0.0)),)).is_calm
    assert not WindSettings(turbulence="light").is_calm


def test_mean_is_constant() -> None:
    mean = (3.0, -4.0, 0.5)
    w = WindSettings(mean=mean).series(37, 0.05, np.random.default_rng(0))
    np.testing.assert_array_equal(w, np.tile(mean, (37, 1)))


def test_empty_series() -> None:
    w = WindSettings(turbulence="severe").series(0, 0.1, np.random.default_rng(0))
    assert w.shape == (0, 3)


def test_gust_closed_form() -> None:
    a = np.array([1.0, -2.0, 0.5])
    g = Gust(start=2.0, duration=4.0, amplitude=tuple(a))
    t = np.array([0.0, 1.999, 2.0, 3.0, 4.0, 6.0, 6.001, 100.0])
    v = g.velocity(t)
    assert v.shape == (8, 3)
    expected = np.array([0.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0])[:, None] * a
    # t = 3: a/2 (1 - cos(pi/2)) = a/2.
    np.testing.assert_allclose(v, expected, rtol=0, atol=TOL["ulp_abs"])
    np.testing.assert_array_equal(g.velocity(np.array([4.0])), [a])  # mid-gust: the peak


def test_series_adds_gusts_to_mean() -> None:
    g1 = Gust(0.0, 1.0, (0.0, 2.0, 0.0))
    g2 = Gust(0.5, 1.0, (1.0, 0.0, -1.0))
    wind = WindSettings(mean=(1.0, 0.0, 0.0), gusts=(g1, g2))
    t = 0.1 * np.arange(30)
    w = wind.series(30, 0.1, np.random.default_rng(0))
    np.testing.assert_allclose(
        w, np.array([1.0, 0.0, 0.0]) + g1.velocity(t) + g2.velocity(t), rtol=0, atol=TOL["ulp_abs"]
    )


@given(
    start=st.floats(0.0, 100.0),
    duration=st.floats(1e-3, 100.0),
    amp=st.tuples(*[st.floats(-50.0, 50.0)] * 3),
    frac=st.floats(0.0, 1.0),
)
def test_gust_symmetric_and_bounded(
    start: float, duration: float, amp: tuple[float, float, float], frac: float
) -> None:
    g = Gust(start, duration, amp)
    a = np.abs(amp)
    v = g.velocity(np.array([start + frac * duration]))[0]
    assert np.all(np.abs(v) <= a * (1 + 1e-15))  # |a| (1 - cos) / 2 <= |a|, to an ulp of |a|
    np.testing.assert_array_equal(np.sign(v) * np.sign(amp) >= 0, True)
    # Symmetric about mid-gust (1 - cos is even about pi).
    w = g.velocity(np.array([start + (1.0 - frac) * duration]))[0]
    # 1 - cos at t and at the mirrored time: cos is evaluated at two arguments
    # whose round-off (start + frac * duration, up to 200 s) is ~3e-14 s, which
    # 1 - cos near its minimum turns into a relative error up to ~1e-9 (measured
    # 2.4e-9 relative where v ~ 0, so the bound is the absolute 1e-9 |a|).
    np.testing.assert_allclose(v, w, rtol=1e-9, atol=1e-9 * max(a.max(), 1.0))


def test_gusts_from_mappings() -> None:
    # As read from a scenario file: a list of tables.
    gusts = [{"start": 1, "duration": 2, "amplitude": [0, 1, 0]}]
    wind = WindSettings(gusts=gusts)  # type: ignore[arg-type]
    assert wind.gusts == (Gust(1.0, 2.0, (0.0, 1.0, 0.0)),)
    assert isinstance(wind.gusts, tuple)


# --- Dryden parameters and filters -----------------------------------------------------


def test_dryden_parameters_moderate_100ft() -> None:
    # MIL-F-8785C 3.7.2.1 in feet: h = 100 ft, W20 = 30 kt.
    h = 100.0
    sigma_w = 0.1 * 30.0 * KT_FPS  # ft/s
    sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    L_u = h / (0.177 + 0.000823 * h) ** 1.2  # ft
    # Hand values: 0.2593**0.4 = 0.58282, 0.2593**1.2 = 0.19795.  Each within a unit
    # (sigma_w) or a few units (sigma_u, L_u: the 5-digit powers alone move them by
    # 3e-4 and 8e-3) of its last printed place.
    assert sigma_w == pytest.approx(5.0634, abs=1e-4)
    assert sigma_u == pytest.approx(8.6881, abs=1e-3)
    assert L_u == pytest.approx(505.17, abs=1e-2)
    got = dryden_parameters("moderate", h * FT)
    expected = (sigma_u, sigma_u, sigma_w, L_u, L_u, h)
    np.testing.assert_allclose(
        np.array(got) / FT, expected, rtol=TOL["dryden_closed_form_rel"]
    )  # every value is a speed in ft/s or a length in ft times 0.3048


def test_dryden_parameters_levels_and_clamp() -> None:
    light, moderate, severe = (dryden_parameters(lv, 50.0) for lv in TURBULENCE_LEVELS[1:])
    np.testing.assert_allclose(np.array(moderate[:3]), 2 * np.array(light[:3]))
    np.testing.assert_allclose(np.array(severe[:3]), 3 * np.array(light[:3]))
    assert dryden_parameters("none", 50.0)[:3] == (0.0, 0.0, 0.0)
    assert dryden_parameters("light", 0.5) == dryden_parameters("light", 10 * FT)
    assert dryden_parameters("light", 5000.0) == dryden_parameters("light", 1000 * FT)
    # At 1000 ft the boundary layer meets the isotropic model: L_u = L_w = 1000 ft.
    s_u, _, s_w, L_u, _, L_w = dryden_parameters("light", 1000 * FT)
    assert L_u == pytest.approx(1000 * FT)
    assert L_w == pytest.approx(1000 * FT)
    assert s_u == pytest.approx(s_w)


def _tf(second_order: bool, sigma: float, L: float, V: float) -> tuple[np.ndarray, np.ndarray]:
    """The cited Dryden transfer function, numerator and denominator in powers of s."""
    T = L / V
    if second_order:  # sigma sqrt(L/(pi V)) (1 + sqrt3 T s) / (1 + T s)^2
        k = sigma * math.sqrt(L / (math.pi * V))
        return k * np.array([0.0, math.sqrt(3.0) * T, 1.0]), np.array([T * T, 2.0 * T, 1.0])
    # sigma sqrt(2L/(pi V)) / (1 + T s)
    return sigma * math.sqrt(2.0 * L / (math.pi * V)) * np.array([0.0, 1.0]), np.array([T, 1.0])


@pytest.mark.parametrize("second_order", [False, True])
def test_filter_is_the_handbook_transfer_function(second_order: bool) -> None:
    sigma, L, V = 1.7, 120.0, 8.0
    ss = dryden_filter(sigma, L, V, second_order)
    num, den = signal.ss2tf(ss.A, ss.B, ss.C, ss.D)
    ref_num, ref_den = _tf(second_order, sigma, L, V)
    # ss2tf normalises the denominator to a leading 1.
    np.testing.assert_allclose(
        num[0] * ref_den[0], ref_num, rtol=TOL["roundoff_rel"], atol=TOL["ulp_abs"]
    )
    np.testing.assert_allclose(den * ref_den[0], ref_den, rtol=TOL["roundoff_rel"])


@pytest.mark.parametrize("second_order", [False, True])
def test_filter_spectrum_is_the_handbook_spectrum(second_order: bool) -> None:
    # MIL-F-8785C 3.7.2's one-sided spectra, sigma^2 = int_0^inf Phi d omega, are
    # |H(j omega)|^2: the filters are driven by unit one-sided white noise.
    sigma, L, V = 1.3, 60.0, 6.0
    T = L / V

    def phi(w: np.ndarray) -> np.ndarray:
        if second_order:
            return sigma**2 * L / (math.pi * V) * (1 + 3 * (T * w) ** 2) / (1 + (T * w) ** 2) ** 2
        return sigma**2 * 2 * L / (math.pi * V) / (1 + (T * w) ** 2)

    ss = dryden_filter(sigma, L, V, second_order)
    w = np.logspace(-4, 3, 200) / T
    n = ss.A.shape[0]
    h = np.array([(ss.C @ np.linalg.solve(1j * x * np.eye(n) - ss.A, ss.B))[0, 0] for x in w])
    np.testing.assert_allclose(np.abs(h) ** 2, phi(w), rtol=TOL["roundoff_rel"])
    total, _ = scipy.integrate.quad(lambda x: float(phi(np.array(x))), 0.0, np.inf)
    # quad aims at its default epsrel, 1.49e-8, and does far better here (measured
    # 1.3e-16); a spectrum off by a factor misses by that factor.
    assert total == pytest.approx(sigma**2, rel=1e-8)


@pytest.mark.parametrize("second_order", [False, True])
@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.1, 1.0, 10.0])
def test_discrete_stationary_variance_is_sigma_squared(second_order: bool, dt: float) -> None:
    sigma, L, V = 2.1, 35.0, 5.0
    f = shaping_filter(sigma, L, V, dt, second_order)
    P = scipy.linalg.solve_discrete_lyapunov(f.A, f.Q)
    variance = f.C @ P @ f.C
    assert variance == pytest.approx(sigma**2, rel=TOL["dryden_stationary_rel"])
    # The first state is drawn from the stationary covariance of the chain.
    np.testing.assert_allclose(
        f.P, P, rtol=TOL["dryden_stationary_rel"], atol=TOL["roundoff_rel"] * np.abs(P).max()
    )
    np.testing.assert_allclose(
        f.Q_factor @ f.Q_factor.T, f.Q, atol=TOL["repeat_rel"] * np.abs(f.Q).max()
    )
    np.testing.assert_allclose(f.P_factor @ f.P_factor.T, f.P, rtol=TOL["roundoff_rel"])


@pytest.mark.parametrize("second_order", [False, True])
def test_simulate_is_the_state_recursion(second_order: bool) -> None:
    f = shaping_filter(1.0, 40.0, 7.0, 0.05, second_order)
    z = np.random.default_rng(3).standard_normal((500, f.order))
    x = f.P_factor @ z[0]
    expected = [f.C @ x]
    for k in range(1, 500):
        x = f.A @ x + f.Q_factor @ z[k]
        expected.append(f.C @ x)
    # The same recursion, vectorised: 500 steps of x+ = A x + G z whose round-off
    # accumulates, at most ~500 ulp (measured 3e-13 relative, 1.2e-15 absolute).
    np.testing.assert_allclose(f.simulate(z), expected, rtol=1e-10, atol=TOL["roundoff_abs"])


# --- statistics of the series ----------------------------------------------------------


@pytest.fixture(scope="module")
def long_sample() -> tuple[np.ndarray, float, tuple[float, ...]]:
    wind = WindSettings(turbulence="moderate", altitude=30.0, airspeed=10.0)
    params = dryden_parameters("moderate", 30.0)
    dt = params[3] / 10.0 / 16  # 16 steps per correlation time of u
    return wind.series(200_000, dt, np.random.default_rng(12345)), dt, params


def test_long_sample_standard_deviation(
    long_sample: tuple[np.ndarray, float, tuple[float, ...]],
) -> None:
    w, _, params = long_sample
    # Calm mean: u on north, v on east, w down.
    np.testing.assert_allclose(w.std(axis=0), params[:3], rtol=TOL["dryden_sample_std_rel"])
    np.testing.assert_allclose(
        w.mean(axis=0), 0.0, atol=TOL["dryden_sample_mean_sigma"] * params[0]
    )


def test_long_sample_autocorrelation(
    long_sample: tuple[np.ndarray, float, tuple[float, ...]],
) -> None:
    # MIL-F-8785C's Dryden correlation functions: R_u = exp(-V tau / L_u),
    # R_v = (1 - V tau / (2 L_v)) exp(-V tau / L_v), R_w likewise.
    w, dt, (*_, L_w) = long_sample
    V = 10.0
    assert _acf(w[:, 0], 16) == pytest.approx(math.exp(-1.0), abs=TOL["dryden_autocorr_abs"])
    assert _acf(w[:, 1], 16) == pytest.approx(0.5 * math.exp(-1.0), abs=TOL["dryden_autocorr_abs"])
    k = round(L_w / V / dt)
    r = V * k * dt / L_w
    assert _acf(w[:, 2], k) == pytest.approx(
        (1 - r / 2) * math.exp(-r), abs=TOL["dryden_autocorr_abs"]
    )


def test_reproducible_from_seed() -> None:
    wind = WindSettings(mean=(1.0, 1.0, 0.0), turbulence="light")
    a = wind.series(300, 0.02, np.random.default_rng(7))
    b = wind.series(300, 0.02, np.random.default_rng(7))
    c = wind.series(300, 0.02, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    # A shorter series is a prefix of a longer one.
    np.testing.assert_array_equal(wind.series(100, 0.02, np.random.default_rng(7)), a[:100])


def test_turbulence_axes_follow_the_mean_wind() -> None:
    north = WindSettings(mean=(6.0, 0.0, 0.0), turbulence="moderate")
    east = WindSettings(mean=(0.0, 6.0, 0.0), turbulence="moderate")
    tn = north.series(400, 0.05, np.random.default_rng(5)) - north.mean
    te = east.series(400, 0.05, np.random.default_rng(5)) - east.mean
    # Same draws, turbulence axes turned by 90 degrees: u (along the wind) on y,
    # v (to its right) on -x (south), w down.
    same = {"rtol": TOL["roundoff_rel"], "atol": TOL["repeat_abs"]}
    np.testing.assert_allclose(te[:, 1], tn[:, 0], **same)
    np.testing.assert_allclose(te[:, 0], -tn[:, 1], **same)
    np.testing.assert_allclose(te[:, 2], tn[:, 2], **same)


def test_u_axis_statistics_on_east_for_an_east_wind() -> None:
    # u (first order) and v (second order) have the same variance at low
    # altitude; their correlation at one time scale tells them apart.
    V = 10.0
    wind = WindSettings(mean=(0.0, V, 0.0), turbulence="light", altitude=30.0)
    L_u = dryden_parameters("light", 30.0)[3]
    dt = L_u / V / 16
    w = wind.series(100_000, dt, np.random.default_rng(99))
    assert _acf(w[:, 1], 16) == pytest.approx(math.exp(-1.0), abs=TOL["dryden_autocorr_abs"])
    assert _acf(w[:, 0], 16) == pytest.approx(0.5 * math.exp(-1.0), abs=TOL["dryden_autocorr_abs"])


def test_default_airspeed() -> None:
    def turb(**kw: object) -> np.ndarray:
        wind = WindSettings(turbulence="light", **kw)  # type: ignore[arg-type]
        return wind.series(200, 0.1, np.random.default_rng(0)) - wind.mean

    # The horizontal mean speed, the vertical component left out ...
    np.testing.assert_array_equal(
        turb(mean=(0.0, 12.0, 3.0)), turb(mean=(0.0, 12.0, 3.0), airspeed=12.0)
    )
    # ... floored at 5 m/s.
    np.testing.assert_array_equal(turb(), turb(airspeed=5.0))
    assert not np.allclose(turb(), turb(airspeed=6.0))


# --- validation ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        (
            {"turbulence": "strong"},
            ValueError,
            "wind.turbulence must be one of ('none', 'light', 'moderate', 'severe'), got 'strong'",
        ),
        ({"turbulence": 3}, TypeError, "wind.turbulence"),
        ({"mean": (1.0, 2.0)}, ValueError, "wind.mean must have 3 components"),
        ({"mean": (1.0, float("nan"), 0.0)}, ValueError, "wind.mean[1] must be finite"),
        ({"mean": "abc"}, TypeError, "wind.mean"),
        ({"mean": (1.0, "x", 0.0)}, TypeError, "wind.mean[1]"),
        ({"altitude": 0.0}, ValueError, "wind.altitude must be > 0"),
        ({"altitude": float("inf")}, ValueError, "wind.altitude must be finite"),
        ({"airspeed": -1.0}, ValueError, "wind.airspeed must be > 0"),
        ({"airspeed": True}, TypeError, "wind.airspeed"),
        ({"gusts": "gust"}, TypeError, "wind.gusts must be a sequence"),
        ({"gusts": [3]}, TypeError, "wind.gusts[0] must be a Gust or a mapping"),
        (
            {"gusts": [{"start": 0.0, "amplitude": (0, 0, 1)}]},
            ValueError,
            "wind.gusts[0] must have exactly the keys start, duration, amplitude; "
            "missing ['duration']",
        ),
        (
            {"gusts": [{"start": 0, "duration": 1, "amplitude": (0, 0, 1), "peak": 2}]},
            ValueError,
            "unknown ['peak']",
        ),
        (
            {
                "gusts": [
                    Gust(0, 1, (0, 0, 1)),
                    {"start": 0, "duration": 0, "amplitude": (0, 0, 1)},
                ]
            },
            ValueError,
            "wind.gusts[1].duration must be > 0, got 0.0",
        ),
        (
            {"gusts": [{"start": -1, "duration": 1, "amplitude": (0, 0, 1)}]},
            ValueError,
            "wind.gusts[0].start must be >= 0",
        ),
        (
            {"gusts": [{"start": 0, "duration": 1, "amplitude": (0, 1)}]},
            ValueError,
            "wind.gusts[0].amplitude must have 3 components",
        ),
    ],
)
def test_settings_validation_names_the_field(
    kwargs: dict[str, object], error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=re.escape(message)):
        WindSettings(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("args", "error", "message"),
    [
        ((0.0, 0.0, (0, 0, 1)), ValueError, "gust.duration must be > 0"),
        ((-0.5, 1.0, (0, 0, 1)), ValueError, "gust.start must be >= 0"),
        ((0.0, float("nan"), (0, 0, 1)), ValueError, "gust.duration must be finite"),
        ((0.0, 1.0, (0, 0, 1, 2)), ValueError, "gust.amplitude must have 3 components"),
        ((True, 1.0, (0, 0, 1)), TypeError, "gust.start must be a real number"),
    ],
)
def test_gust_validation_names_the_field(
    args: tuple[object, object, object], error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=re.escape(message)):
        Gust(*args)  # type: ignore[arg-type]


def test_series_and_parameters_validation() -> None:
    wind = WindSettings(turbulence="light")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n_steps must be >= 0"):
        wind.series(-1, 0.1, rng)
    with pytest.raises(TypeError, match="n_steps must be an integer"):
        wind.series(10.0, 0.1, rng)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt must be > 0"):
        wind.series(10, 0.0, rng)
    with pytest.raises(TypeError, match=re.escape("rng must be a numpy.random.Generator")):
        wind.series(10, 0.1, 0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=re.escape("level must be one of")):
        dryden_parameters("strong", 10.0)
    with pytest.raises(ValueError, match="altitude must be > 0"):
        dryden_parameters("light", -3.0)
