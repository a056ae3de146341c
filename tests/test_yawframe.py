"""The yaw frame (formctl.yawframe) and the measurement's inertial-frame states.

Eq. (13) holds at psi = 0: pitch accelerates the vehicle north.  At any other
yaw it accelerates it along its nose; the measurement turns the body tilt
blocks into the inertial frame and the MPC works in the yaw frame.  Checked
at psi = 0, +-90 deg and 180 deg against hand-computed directions, and as an
exact round trip at any yaw.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl.exceptions import DimensionError, NonFiniteError
from formctl.horizontal_mpc import solve_horizontal
from formctl.measurement import controller_states
from formctl.models import derivatives, equilibrium, inertial_velocity
from formctl.params import QuadrotorParams
from formctl.strategy import ControllerSettings
from formctl.yawframe import to_inertial, to_yaw_frame

GEOM = TOL["geometry_abs"]
YAWS = {"0": 0.0, "+90": math.pi / 2, "-90": -math.pi / 2, "180": math.pi}


@pytest.mark.parametrize(
    ("yaw", "ahead"),
    [("0", [1.0, 0.0]), ("+90", [0.0, 1.0]), ("-90", [0.0, -1.0]), ("180", [-1.0, 0.0])],
)
def test_nose_down_accelerates_along_the_nose_in_the_inertial_state(yaw, ahead):
    psi = YAWS[yaw]
    s = np.zeros(12)
    s[7], s[8] = -0.1, psi  # pitched nose down by 0.1 rad, facing psi
    xh, _ = controller_states(s)
    # th~ = -g theta is the forward acceleration; the measurement puts it north/east.
    g_theta = 9.807 * 0.1
    np.testing.assert_allclose(xh[4:6], g_theta * np.array(ahead), atol=GEOM)
    # The plant agrees: the horizontal acceleration of the true EOM points the same way.
    x0, u0 = equilibrium()
    x0 = s.copy()
    u = u0 / math.cos(0.1)  # enough thrust to hold altitude
    d = derivatives(x0, u)
    acc_body = d[3:5]
    R = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    acc_inertial = R @ acc_body
    assert np.dot(acc_inertial, ahead) > 0.9 * np.linalg.norm(acc_inertial)


@pytest.mark.parametrize("yaw", list(YAWS))
def test_yaw_frame_round_trip_and_direction(yaw):
    psi = YAWS[yaw]
    x = np.arange(8.0) - 3.0
    np.testing.assert_allclose(to_inertial(to_yaw_frame(x, psi), psi), x, atol=GEOM)
    # East is dead ahead when facing east; north is on the left.
    f = to_yaw_frame([0.0, 1.0], math.pi / 2)
    np.testing.assert_allclose(f, [1.0, 0.0], atol=GEOM)
    np.testing.assert_allclose(to_yaw_frame([1.0, 0.0], math.pi / 2), [0.0, -1.0], atol=GEOM)


@given(psi=st.floats(-10.0, 10.0), seed=st.integers(0, 2**32 - 1))
def test_property_rotation_is_orthogonal_per_pair(psi, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(5, 8))
    y = to_yaw_frame(x, psi)
    np.testing.assert_allclose(
        np.hypot(y[:, 0::2], y[:, 1::2]),
        np.hypot(x[:, 0::2], x[:, 1::2]),
        atol=TOL["roundoff_abs"],
    )
    np.testing.assert_allclose(to_inertial(y, psi), x, atol=TOL["roundoff_abs"])


def test_per_vehicle_yaws_broadcast():
    x = np.tile([1.0, 0.0] * 4, (3, 1))
    psi = np.array([0.0, math.pi / 2, math.pi])
    out = to_inertial(x, psi)
    np.testing.assert_allclose(out[:, :2], [[1, 0], [0, 1], [-1, 0]], atol=GEOM)


@pytest.mark.parametrize("k", [1, 3, 8])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_few_pairs_turned_in_floats_equal_the_broadcast_turn(rng, k, sign):
    from formctl.yawframe import _rotate_broadcast, _rotate_one_by_one

    x = rng.normal(size=(k, 2))
    psi = rng.uniform(-4.0, 4.0, size=k)
    np.testing.assert_allclose(
        _rotate_one_by_one(x, psi, sign),
        _rotate_broadcast(x, psi, sign),
        rtol=0,
        atol=TOL["ulp_abs"],
    )
    np.testing.assert_allclose(
        to_inertial(x, psi), _rotate_broadcast(x, psi, 1.0), atol=TOL["ulp_abs"]
    )


@pytest.mark.parametrize("k", [1, 4, 8, 9, 40])
def test_every_measurement_kernel_is_eq_43_turned_into_the_inertial_frame(rng, k):
    """A few rows are measured one by one in floats, nine and more by the vectorised
    kernel (the one every formation of 9+ followers flies); both, and one vehicle's
    own, are eq. (43) (models.horizontal_state), eqs. (7)-(8) (inertial_velocity) and
    the yaw-frame turn, composed here from those public pieces."""
    from formctl.measurement import _ROW_BY_ROW
    from formctl.models import horizontal_state

    states = rng.normal(scale=0.6, size=(k, 12))
    states[:, :3] *= 100.0
    states[:, 8] = rng.uniform(-4.0, 4.0, k)  # any yaw
    xh, xv = controller_states(states)
    assert xh.shape == (k, 8)
    assert xv.shape == (k, 2)
    kernel = "floats" if k <= _ROW_BY_ROW else "vectorised"
    assert kernel == ("vectorised" if k > 8 else "floats")
    for i, s in enumerate(states):
        normalised = horizontal_state(s)
        expected = np.empty(8)
        expected[:2] = normalised[:2]
        expected[2:4] = inertial_velocity(s)[:2]
        expected[4:8] = to_inertial(normalised[4:8], s[8])
        scale = np.max(np.abs(expected))
        np.testing.assert_allclose(xh[i], expected, rtol=0, atol=TOL["backend_rel"] * scale)
        # Relative to the altitudes' scale (positions were drawn at 100 times 0.6 m).
        np.testing.assert_allclose(
            xv[i], [-s[2], inertial_velocity(s)[2]], rtol=0, atol=TOL["backend_rel"] * 100.0
        )
        one = controller_states(s)
        np.testing.assert_allclose(xh[i], one[0], rtol=0, atol=TOL["backend_rel"] * scale)


@pytest.mark.parametrize("yaw", list(YAWS))
def test_body_velocity_reading_is_turned_too(yaw):
    psi = YAWS[yaw]
    s = np.zeros(12)
    s[3], s[8] = 2.0, psi  # 2 m/s along the nose
    xh_body, _ = controller_states(s, velocity="body")
    xh_inertial, _ = controller_states(s)
    np.testing.assert_allclose(xh_body[2:4], inertial_velocity(s)[:2], atol=GEOM)
    np.testing.assert_allclose(xh_inertial[2:4], inertial_velocity(s)[:2], atol=GEOM)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.9])
def test_the_horizontal_solve_turns_state_and_reference_in_one_product(yaw):
    """solve_horizontal (one turn of the stacked [x0; r] of every vehicle) plans what the
    MPC plans from each vehicle's state and reference turned apart, one vehicle or many."""
    mpc = ControllerSettings.leader().build_mpc(QuadrotorParams())
    rng = np.random.default_rng(5)
    k = 5
    xh, ref = rng.normal(size=(k, 8)), 10.0 * rng.normal(size=(k, mpc.horizon + 1, 8))
    psi = yaw + rng.uniform(-1.0, 1.0, k)
    psi[0] = yaw
    many = solve_horizontal(mpc, xh, ref, psi, analytic=True, plans=True)
    one = solve_horizontal(mpc, xh[:1], ref[:1], psi[:1], plans=True)
    for i in range(k):
        plan = mpc.solve(to_yaw_frame(xh[i], psi[i]), to_yaw_frame(ref[i], psi[i]))
        scale = np.max(np.abs(plan.controls))
        np.testing.assert_allclose(
            many.plans[i].controls, plan.controls, rtol=0, atol=TOL["roundoff_rel"] * scale
        )
        np.testing.assert_allclose(
            many.inertial_states(i), to_inertial(plan.states, psi[i]), atol=TOL["roundoff_abs"]
        )
    np.testing.assert_array_equal(many.analytic, many.first)
    np.testing.assert_allclose(one.first[0], many.first[0], rtol=0, atol=TOL["roundoff_abs"])
    fast = solve_horizontal(mpc, xh, ref, psi)  # first controls only, one product
    assert fast.plans is None
    np.testing.assert_allclose(
        fast.first, many.first, rtol=0, atol=TOL["roundoff_rel"] * np.max(np.abs(many.first))
    )
    with pytest.raises(NonFiniteError, match="x0 and reference must be finite"):
        solve_horizontal(mpc, np.full((1, 8), np.nan), ref[:1], psi[:1])
    with pytest.raises(DimensionError, match="xr must have shape"):
        mpc.solve_stacked(np.zeros(8))
    with pytest.raises(DimensionError, match=r"xr must be a float array of shape \(k, 176\)"):
        mpc.first_controls(np.zeros((2, 8)))
