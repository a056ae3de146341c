"""Controller states from 6DOF states, and the inertial velocity of eq. (8)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from tolerances import TOL

from formctl.measurement import controller_states
from formctl.models import horizontal_state, inertial_velocity, rotation_i2b, vertical_state

states = arrays(float, 12, elements=st.floats(-3.0, 3.0))


@given(states)
def test_inertial_velocity_is_the_transposed_rotation_of_eq_5(x):
    # Source: eqs. (6)-(7), V_I = R_I2B^T V_B with R_I2B as printed in eq. (5).
    expected = rotation_i2b(x[6:9]).T @ x[3:6]
    np.testing.assert_allclose(
        inertial_velocity(x), expected, rtol=TOL["roundoff_rel"], atol=TOL["roundoff_abs"]
    )


def test_inertial_velocity_batches_like_single_calls(rng):
    X = rng.normal(size=(6, 12))
    batch = inertial_velocity(X)
    for i in range(6):
        # The same products, batched: measured identical; 1e-13 is a few hundred ulp.
        np.testing.assert_allclose(batch[i], inertial_velocity(X[i]), rtol=1e-13, atol=1e-13)


def test_level_flight_pitched_has_no_vertical_speed():
    # Flying level north at 5 m/s while pitched 20 deg nose down: the body
    # w is 5 sin(theta) (not zero), the inertial z' is zero.
    theta = np.radians(-20.0)
    s = np.zeros(12)
    s[7] = theta
    s[3:6] = rotation_i2b(s[6:9]) @ np.array([5.0, 0.0, 0.0])  # body velocity of V_I
    xh, xv = controller_states(s)
    np.testing.assert_allclose(xh[2:4], [5.0, 0.0], atol=TOL["roundoff_abs"])
    assert xv[1] == pytest.approx(0.0, abs=TOL["roundoff_abs"])
    _, xv_body = controller_states(s, velocity="body")
    assert xv_body[1] == pytest.approx(5.0 * np.sin(theta))


def test_body_frame_is_the_papers_literal_reading(rng):
    X = rng.normal(size=(3, 12))
    X[:, 8] = 0.0  # eq. (13) holds at psi = 0, where it is the plain T_s^-1 of eq. (43)
    xh, xv = controller_states(X, velocity="body")
    np.testing.assert_array_equal(xh, horizontal_state(X))
    np.testing.assert_array_equal(xv, vertical_state(X))
    # At another yaw the body pairs are turned into the inertial frame by psi.
    X[:, 8] = 0.7
    xh, _ = controller_states(X, velocity="body")
    c, s = np.cos(0.7), np.sin(0.7)
    raw = horizontal_state(X)
    np.testing.assert_allclose(xh[:, 2], c * raw[:, 2] - s * raw[:, 3], atol=TOL["roundoff_abs"])
    np.testing.assert_allclose(xh[:, 5], s * raw[:, 4] + c * raw[:, 5], atol=TOL["roundoff_abs"])
    with pytest.raises(ValueError, match="velocity must be one of"):
        controller_states(X, velocity="wind")
