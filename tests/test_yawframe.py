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
from formctl.measurement import controller_states
from formctl.models import derivatives, equilibrium, inertial_velocity
from formctl.params import QuadrotorParams
from formctl.strategy import ControllerSettings, solve_horizontal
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


def test_batched_measurement_equals_single_vehicle(rng):
    states = rng.normal(scale=0.3, size=(4, 12))
    xh, xv = controller_states(states)
    for k in range(4):
        a, b = controller_states(states[k])
        np.testing.assert_allclose(xh[k], a, atol=TOL["roundoff_abs"])
        np.testing.assert_allclose(xv[k], b, atol=TOL["roundoff_abs"])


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
def test_the_closed_form_turns_state_and_reference_in_one_product(yaw):
    """solve_horizontal's closed form (one turn of the stacked [x0; r], LinearPlanner.
    solve_stacked) plans what the MPC plans from the state and reference turned apart."""
    mpc = ControllerSettings.leader().build_mpc(QuadrotorParams())
    rng = np.random.default_rng(5)
    xh, ref = rng.normal(size=8), 10.0 * rng.normal(size=(mpc.horizon + 1, 8))
    hs = solve_horizontal(mpc, xh, ref, yaw, analytic=True)
    plan = mpc.solve(to_yaw_frame(xh, yaw), to_yaw_frame(ref, yaw))
    np.testing.assert_allclose(
        hs.plan.controls, plan.controls, rtol=TOL["roundoff_rel"], atol=TOL["roundoff_abs"]
    )
    np.testing.assert_allclose(
        hs.inertial_states(), to_inertial(plan.states, yaw), atol=TOL["roundoff_abs"]
    )
    np.testing.assert_array_equal(hs.analytic, hs.plan.first)
    with pytest.raises(NonFiniteError, match="x0 and reference must be finite"):
        solve_horizontal(mpc, np.full(8, np.nan), ref, yaw, analytic=False)
    with pytest.raises(DimensionError, match="xr must have shape"):
        mpc.solve_stacked(np.zeros(8))
