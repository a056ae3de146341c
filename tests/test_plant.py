"""The plant (sims.plants.plant): RK4 on the 6DOF EOM against closed forms, the order
of the method, the two backends against each other, saturation, exit statuses.

References independent of the code under test: motions whose exact solution is
a polynomial of degree <= 2 in time (hover, free fall, a constant moment about
one body axis), which RK4 integrates exactly; Richardson-style convergence of
the error with the step; :func:`formctl.models.saturate_controls`.
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest
from tolerances import TOL

from formctl.exceptions import DimensionError, NonFiniteError
from formctl.models import STATES, saturate_controls, thrusts_from_controls
from formctl.params import QuadrotorParams
from sims.log import ExitStatus
from sims.plants.plant import Plant, RunawayLimits

P = QuadrotorParams()
IX = {name: i for i, name in enumerate(STATES)}
BACKENDS = ("casadi", "numpy")


def hover_controls(n: int) -> np.ndarray:
    return np.tile([P.hover_thrust, 0.0, 0.0, 0.0], (n, 1))


# --------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("backend", BACKENDS)
def test_hover_stays_exactly_put(backend):
    plant = Plant(n_vehicles=3, backend=backend)
    x0 = np.zeros((3, 12))
    x0[:, :3] = [[10.0, -5.0, -20.0], [0.0, 0.0, 0.0], [-3.5, 7.25, -1.0]]
    x0[:, 8] = [0.0, 0.3, -1.2]  # any heading is an equilibrium
    x = x0
    for _ in range(100):
        x = plant.step(x, hover_controls(3))
    # T = m g cancels gravity exactly in floating point (14.7105 / 1.5 == 9.807).
    np.testing.assert_array_equal(x, x0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_free_fall_is_exact(backend):
    # T = 0, level: w' = g, z' = w, so z = z0 + g t^2 / 2 -- a polynomial RK4 integrates exactly.
    plant = Plant(n_vehicles=2, backend=backend)
    x = np.zeros((2, 12))
    x[:, 2] = [-100.0, -250.0]
    z0 = x[:, 2].copy()
    for k in range(1, 31):
        x = plant.step(x, np.zeros((2, 4)))
        t = k * plant.control_period
        scale = np.abs(z0) + P.g * t**2
        np.testing.assert_allclose(
            x[:, 2], z0 + P.g * t**2 / 2, rtol=0, atol=TOL["rk4_exact_rel"] * scale.max()
        )
        np.testing.assert_allclose(x[:, 5], P.g * t, rtol=0, atol=TOL["rk4_exact_rel"] * P.g * t)
    others = [i for i in range(12) if i not in (IX["z"], IX["w"])]
    np.testing.assert_array_equal(x[:, others], 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    ("moment", "rate", "angle", "inertia"),
    [(1, "p", "phi", P.Ixx), (2, "q", "theta", P.Iyy), (3, "r", "psi", P.Izz)],
)
def test_constant_moment_spins_up_linearly(backend, moment, rate, angle, inertia):
    # Only one body rate nonzero: the gyroscopic terms vanish, the rate is M/I t
    # and the Euler-angle rate equals the body rate (eq. 9 with the other angles 0).
    m = 2e-4
    plant = Plant(n_vehicles=1, backend=backend)
    u = hover_controls(1)
    u[0, moment] = m
    x = np.zeros((1, 12))
    for k in range(1, 21):
        x = plant.step(x, u)
        t = k * plant.control_period
        want_rate, want_angle = m / inertia * t, m / inertia * t**2 / 2
        assert x[0, IX[rate]] == pytest.approx(want_rate, rel=TOL["rk4_exact_rel"])
        assert x[0, IX[angle]] == pytest.approx(want_angle, rel=TOL["rk4_exact_rel"])
    if rate == "r":  # a yaw spin leaves the vehicle hovering on the spot
        others = [i for i in range(12) if i not in (IX["r"], IX["psi"])]
        np.testing.assert_array_equal(x[:, others], 0.0)


# --------------------------------------------------------------------------- the method
def test_rk4_converges_with_order_four():
    # A tumbling, translating vehicle (every EOM term active) over one 1 s period.
    x0 = np.array([[1.0, 2.0, -3.0, 3.0, -2.0, 1.0, 0.2, -0.15, 0.3, 0.4, -0.3, 0.5]])
    u0 = np.array([[15.0, 0.004, -0.003, 0.0005]])

    def final_state(substeps: int) -> np.ndarray:
        plant = Plant(
            n_vehicles=1, backend="numpy", control_period=1.0, integration_step=1.0 / substeps
        )
        return plant.step(x0, u0)[0]

    reference = final_state(1280)
    errors = [np.linalg.norm(final_state(n) - reference) for n in (5, 10, 20, 40)]
    lo, hi = TOL["rk4_order4_ratio"]
    for coarse, fine in itertools.pairwise(errors):
        assert lo <= coarse / fine <= hi, errors


@pytest.mark.slow
def test_casadi_and_numpy_backends_agree_over_many_steps(rng):
    fast, reference = Plant(), Plant(backend="numpy")
    assert fast.substeps == reference.substeps == 10
    xa = np.zeros((4, 12))
    xa[:, :3] = rng.normal(scale=10.0, size=(4, 3))
    xa[:, 6:9] = rng.normal(scale=0.05, size=(4, 3))
    xb = xa.copy()
    amp = np.array([[1.0], [2.0], [-1.5], [0.5]]) * 3e-4
    for k in range(400):
        t = 0.1 * k
        u = np.hstack(
            [
                P.hover_thrust * (1.0 + 0.02 * np.cos(0.7 * t + 1e3 * amp)),
                amp * np.cos(t),
                -amp * np.cos(0.8 * t),
                0.05 * amp * np.cos(0.6 * t),
            ]
        )
        xa, xb = fast.step(xa, u), reference.step(xb, u)
        scale = max(1.0, float(np.abs(xb).max()))
        np.testing.assert_allclose(xa, xb, rtol=0, atol=TOL["backend_rel"] * scale)
    assert np.abs(xb[:, 6:8]).max() > 0.01  # the maneuver did tilt the vehicles


def test_step_returns_new_arrays_and_leaves_inputs_alone():
    plant = Plant(n_vehicles=2)
    x, u = np.zeros((2, 12)), np.zeros((2, 4))
    first = plant.step(x, u)
    second = plant.step(x, u)
    assert first is not second
    np.testing.assert_array_equal(first, second)
    np.testing.assert_array_equal(x, 0.0)
    first[:] = 1.0
    np.testing.assert_array_equal(second, plant.step(x, u))


# --------------------------------------------------------------------------- saturation
def test_rotor_saturation_clips_each_rotor():
    plant = Plant(n_vehicles=2, rotor_limits=(0.0, 5.0))
    u = np.array([[40.0, 0.0, 0.0, 0.0], [P.hover_thrust, 0.0, 0.0, 0.0]])
    plant.step(np.zeros((2, 12)), u)
    # Four rotors at 10 N clipped to 5 N; the hovering vehicle keeps its controls bit for bit.
    np.testing.assert_allclose(
        plant.applied_controls[0], [20.0, 0.0, 0.0, 0.0], atol=TOL["closed_form_rel"] * 20.0
    )
    np.testing.assert_array_equal(plant.applied_controls[1], u[1])


@pytest.mark.parametrize("backend", BACKENDS)
def test_saturation_matches_the_mixer_and_is_what_gets_integrated(rng, backend):
    limits = (0.5, 5.0)
    sat = Plant(n_vehicles=6, rotor_limits=limits, backend=backend)
    free = Plant(n_vehicles=6, backend=backend)
    u = np.column_stack(
        [
            rng.uniform(0.0, 30.0, 6),
            rng.uniform(-1.0, 1.0, 6),
            rng.uniform(-1.0, 1.0, 6),
            rng.uniform(-0.1, 0.1, 6),
        ]
    )
    u[0] = [P.hover_thrust, 0.0, 0.0, 0.0]  # inside the limits
    x0 = np.zeros((6, 12))
    x_sat = sat.step(x0, u)
    applied = sat.applied_controls
    want = saturate_controls(u, t_min=limits[0], t_max=limits[1])
    np.testing.assert_allclose(applied, want, rtol=0, atol=TOL["closed_form_rel"] * 30.0)
    thrusts = thrusts_from_controls(applied)
    assert thrusts.min() >= limits[0] - TOL["roundoff_abs"]
    assert thrusts.max() <= limits[1] + TOL["roundoff_abs"]
    np.testing.assert_array_equal(applied[0], u[0])
    # The integrated controls are the applied ones.
    np.testing.assert_array_equal(x_sat, free.step(x0, applied))
    np.testing.assert_array_equal(free.applied_controls, applied)


def test_applied_controls_before_and_without_saturation():
    plant = Plant(n_vehicles=2)
    assert np.isnan(plant.applied_controls).all()
    u = np.array([[100.0, 1.0, -1.0, 0.5], [0.0, 0.0, 0.0, 0.0]])
    plant.step(np.zeros((2, 12)), u)
    np.testing.assert_array_equal(plant.applied_controls, u)
    kept = plant.applied_controls
    plant.step(np.zeros((2, 12)), 2 * u)
    np.testing.assert_array_equal(kept, u)  # a new array per step


# --------------------------------------------------------------------------- exit statuses
def test_check_passes_inside_the_limits():
    plant = Plant(n_vehicles=2, backend="numpy")
    x = np.zeros((2, 12))
    # Every norm just under its limit, with components above the per-axis fast-path bounds.
    x[0, :3] = 9_999.0 / math.sqrt(2.0) * np.array([1.0, 1.0, 0.0])
    x[0, 3:6] = [49.9, 0.0, 0.0]
    x[1, 6:8] = np.radians([79.9, -79.9])
    x[1, 8] = 1e6  # yaw may wind up
    x[1, 9:12] = [9.99, 0.0, 0.0]
    assert plant.check(x, hover_controls(2)) == (None, "")


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("quantity", ["T_total", "M_phi", "M_theta", "M_psi"])
def test_nan_control_is_non_finite(quantity, backend):
    plant = Plant(n_vehicles=3, backend=backend)
    u = hover_controls(3)
    u[2, ["T_total", "M_phi", "M_theta", "M_psi"].index(quantity)] = np.nan
    x = plant.step(np.zeros((3, 12)), u)  # propagates, does not raise
    assert np.isnan(x[2]).any()
    assert np.isfinite(x[:2]).all()
    status, message = plant.check(x, plant.applied_controls)
    assert status is ExitStatus.NON_FINITE
    assert message == f"follower 2 controls not finite: {quantity} = nan"


def test_non_finite_state_names_vehicle_and_quantity():
    plant = Plant(n_vehicles=2, backend="numpy", vehicle_names=("L", "F1"))
    x = np.zeros((2, 12))
    x[1, IX["v"]] = np.inf
    x[1, IX["phi"]] = 1.5  # also tilted: the non-finite state is reported first
    status, message = plant.check(x, hover_controls(2))
    assert status is ExitStatus.NON_FINITE
    assert message == "F1 state not finite: v = inf"


@pytest.mark.parametrize(
    ("index", "value", "match"),
    [
        (IX["phi"], math.radians(81.0), r"^leader tilted past 80 deg: phi = 81 deg$"),
        (IX["theta"], math.radians(-85.0), r"^leader tilted past 80 deg: theta = -85 deg$"),
        (IX["u"], 50.5, r"^leader speed 50\.50 m/s exceeds max_speed = 50 m/s$"),
        (
            IX["z"],
            -10_001.0,
            r"^leader distance from the origin 10001\.00 m exceeds max_distance = 10000 m$",
        ),
        (IX["q"], -10.5, r"^leader body angular speed 10\.50 rad/s exceeds max_rate = 10 rad/s$"),
    ],
)
def test_every_runaway_limit(index, value, match):
    plant = Plant(n_vehicles=2, backend="numpy")
    x = np.zeros((2, 12))
    x[0, index] = value
    status, message = plant.check(x, hover_controls(2))
    assert status is ExitStatus.RUNAWAY
    assert re.search(match, message), message


def test_norm_limits_use_the_norm_not_the_components():
    plant = Plant(n_vehicles=1, backend="numpy")
    x = np.zeros((1, 12))
    x[0, :3] = [6000.0, 6000.0, -6000.0]  # each < 10 km, norm 10.4 km
    status, message = plant.check(x, hover_controls(1))
    assert status is ExitStatus.RUNAWAY
    assert message == "leader distance from the origin 10392.30 m exceeds max_distance = 10000 m"
    x = np.zeros((1, 12))
    x[0, 3:6] = 30.0  # 52 m/s
    assert plant.check(x, hover_controls(1))[1].startswith("leader speed 51.96 m/s exceeds")


def test_a_position_whose_square_overflows_is_a_runaway_with_its_size():
    """A start near 1e154 m (squares beyond float range): no overflow, the real norm."""
    plant = Plant(n_vehicles=2, backend="numpy")
    x = np.zeros((2, 12))
    x[1, :3] = [1.3407807929942597e154, 0.0, -1e154]
    status, message = plant.check(x, hover_controls(2))
    assert status is ExitStatus.RUNAWAY
    assert message == (
        "follower 1 distance from the origin 1.67e+154 m exceeds max_distance = 10000 m"
    )


def test_custom_limits_apply():
    limits = RunawayLimits(max_tilt_deg=30.0, max_speed=5.0, max_distance=100.0, max_rate=1.0)
    plant = Plant(n_vehicles=1, backend="numpy", limits=limits)
    x = np.zeros((1, 12))
    x[0, IX["phi"]] = math.radians(31.0)
    assert plant.check(x, hover_controls(1)) == (
        ExitStatus.RUNAWAY,
        "leader tilted past 30 deg: phi = 31 deg",
    )
    x[0, IX["phi"]] = math.radians(29.0)
    assert plant.check(x, hover_controls(1)) == (None, "")


def test_a_constant_roll_moment_is_caught_as_runaway():
    plant = Plant(n_vehicles=2)
    u = hover_controls(2)
    u[1, 1] = 0.01  # follower 1 rolls over
    x = np.zeros((2, 12))
    previous = x
    for _ in range(100):
        previous, x = x, plant.step(x, u)
        status, message = plant.check(x, plant.applied_controls)
        if status is not None:
            break
    assert status is ExitStatus.RUNAWAY
    assert message.startswith("follower 1 tilted past 80 deg: phi = ")
    assert abs(previous[1, IX["phi"]]) <= math.radians(80.0) < abs(x[1, IX["phi"]])
    np.testing.assert_array_equal(x[0], 0.0)


# --------------------------------------------------------------------------- properties
def test_properties_and_repr():
    plant = Plant(n_vehicles=3, integration_step=0.005, rotor_limits=(0.0, 6))
    assert plant.n_vehicles == 3
    assert plant.substeps == 20
    assert plant.integration_step == pytest.approx(0.005, rel=1e-15)  # 0.1 / 20, to an ulp
    assert plant.control_period == 0.1
    assert plant.backend == "casadi"
    assert plant.rotor_limits == (0.0, 6.0)
    assert plant.vehicle_names == ("leader", "follower 1", "follower 2")
    assert plant.limits == RunawayLimits()
    assert plant.params == P
    assert repr(plant).startswith("Plant(n_vehicles=3, integration_step=0.005")


def test_integration_step_equal_to_the_period():
    plant = Plant(n_vehicles=1, integration_step=0.1, backend="numpy")
    assert plant.substeps == 1


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"params": "table4"}, TypeError, r"params must be a QuadrotorParams or None, got str"),
        ({"n_vehicles": 0}, ValueError, r"n_vehicles must be >= 1, got 0"),
        ({"n_vehicles": 2.0}, TypeError, r"n_vehicles must be an integer, got float"),
        ({"integration_step": -0.01}, ValueError, r"integration_step must be > 0, got -0\.01"),
        ({"integration_step": np.nan}, NonFiniteError, r"integration_step must be finite"),
        ({"control_period": 0}, ValueError, r"control_period must be > 0, got 0"),
        (
            {"integration_step": 0.03},
            ValueError,
            r"integration_step must divide control_period \(0\.1 s\) into a whole number of "
            r"steps, got 0\.03 s \(3\.333 steps\)",
        ),
        (
            {"integration_step": 0.2},
            ValueError,
            r"integration_step must divide control_period.*got 0\.2 s \(0\.5 steps\)",
        ),
        ({"rotor_limits": 5.0}, ValueError, r"rotor_limits must be a pair \(t_min, t_max\)"),
        ({"rotor_limits": (1, 2, 3)}, ValueError, r"rotor_limits must be a pair"),
        ({"rotor_limits": (-1.0, 5.0)}, ValueError, r"rotor_limits t_min must be >= 0, got -1"),
        ({"rotor_limits": (5.0, 5.0)}, ValueError, r"t_max must be > t_min = 5 N, got 5 N"),
        ({"rotor_limits": (0.0, "5")}, TypeError, r"rotor_limits t_max must be a real number"),
        (
            {"rotor_limits": (0.0, 3.0)},
            ValueError,
            r"rotor_limits t_max = 3 N cannot hold hover: 4 t_max = 12 N < m g = 14\.7105 N",
        ),
        ({"backend": "scipy"}, ValueError, r"backend must be one of \('casadi', 'numpy'\), got"),
        ({"limits": {"max_tilt_deg": 80}}, TypeError, r"limits must be a RunawayLimits, got dict"),
        ({"vehicle_names": ("a", "b")}, ValueError, r"must name all 4 vehicles, got 2 names"),
        ({"vehicle_names": "abcd"}, TypeError, r"vehicle_names must be a sequence of str"),
        ({"vehicle_names": (1, 2, 3, 4)}, TypeError, r"vehicle_names must be a sequence of str"),
    ],
)
def test_constructor_validation(kwargs, error, match):
    with pytest.raises(error, match=match):
        Plant(**kwargs)


@pytest.mark.parametrize("method", ["step", "check"])
@pytest.mark.parametrize(
    ("states", "controls", "error", "match"),
    [
        (np.zeros(12), np.zeros((2, 4)), DimensionError, r"states must have shape \(2, 12\)"),
        (np.zeros((3, 12)), np.zeros((2, 4)), DimensionError, r"got shape \(3, 12\)"),
        (
            np.zeros((2, 12)),
            np.zeros((2, 3)),
            DimensionError,
            r"controls must have shape \(2, 4\)",
        ),
        ("zeros", np.zeros((2, 4)), TypeError, r"states must be a real numeric array, got str"),
        (np.zeros((2, 12)), [[object()] * 4] * 2, TypeError, r"controls must be a real numeric"),
        (
            np.zeros((2, 12)),
            np.zeros((2, 4), dtype=complex),
            TypeError,
            r"controls must be a real numeric array",
        ),
    ],
)
def test_step_and_check_validation(method, states, controls, error, match):
    plant = Plant(n_vehicles=2, backend="numpy")
    with pytest.raises(error, match=match):
        getattr(plant, method)(states, controls)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"max_tilt_deg": 90.0}, ValueError, r"max_tilt_deg must be < 90 .*got 90\.0"),
        ({"max_tilt_deg": 0.0}, ValueError, r"max_tilt_deg must be > 0, got 0\.0"),
        ({"max_speed": -1.0}, ValueError, r"max_speed must be > 0, got -1\.0"),
        ({"max_distance": np.inf}, NonFiniteError, r"max_distance must be finite, got inf"),
        ({"max_rate": "fast"}, TypeError, r"max_rate must be a real number, got str"),
    ],
)
def test_runaway_limits_validation(kwargs, error, match):
    with pytest.raises(error, match=match):
        RunawayLimits(**kwargs)


def test_runaway_limits_is_frozen():
    with pytest.raises(AttributeError):
        RunawayLimits().max_speed = 1.0  # type: ignore[misc]
