"""The formation's heading (formctl.heading): held at rest, turned at a bounded rate.

Checked against the properties the leader relies on: the rate and angular
acceleration limits hold on any target sequence, a jump of the target is
reached by a smooth turn and not overshot, a target that turns within the
limits is followed without a steady lag, slow or unintended motion does not
turn the formation, and the predicted horizon is what the state then does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import TOL
from hypothesis import given
from hypothesis import strategies as st

from formctl.angles import wrap_angle as wrap
from formctl.exceptions import DimensionError, NonFiniteError
from formctl.heading import SPIN_UP_TIME, FormationHeading, HeadingTracker, heading

DT = 0.1
GEOM = TOL["geometry_abs"]


def velocities(angles: np.ndarray, speed: float = 4.0) -> np.ndarray:
    return speed * np.column_stack([np.cos(angles), np.sin(angles)])


def fly(h: FormationHeading, target, steps: int, horizon: int = 20) -> np.ndarray:
    """Step ``h`` ``steps`` times toward ``target(t)`` (rad) previewed over the horizon."""
    out = []
    for k in range(steps):
        t = (k + np.arange(horizon + 1)) * DT
        out.append(h.step(velocities(target(t)))[0])
    return np.unwrap(out)


def rates(psi: np.ndarray) -> np.ndarray:
    return np.diff(psi) / DT


# --- limits --------------------------------------------------------------------------


def test_limits_come_from_the_turn_acceleration_and_the_radius():
    h = FormationHeading(radius=8.0, dt=DT, turn_accel=2.0)
    assert h.max_rate == pytest.approx(0.5)  # sqrt(2 / 8)
    assert h.max_accel == pytest.approx(0.25)  # 2 / 8
    # The farthest slot's rotation and spin-up accelerations at the limits.
    assert h.max_rate**2 * 8.0 == pytest.approx(2.0)
    assert h.max_accel * 8.0 == pytest.approx(2.0)


@given(
    seed=st.integers(0, 2**32 - 1),
    radius=st.floats(2.0, 40.0),
    accel=st.floats(0.5, 5.0),
)
def test_property_rate_and_acceleration_bounds_hold_on_any_target(seed, radius, accel):
    rng = np.random.default_rng(seed)
    h = FormationHeading(radius=radius, dt=DT, turn_accel=accel)
    psi = [h.heading]
    for _ in range(60):
        # Anything: jumps, reversals, noise, slow points.
        v = rng.normal(scale=3.0, size=(21, 2))
        pred = np.unwrap(h.predict(v))
        step = np.unwrap(h.step(v))
        np.testing.assert_allclose(step, pred, atol=GEOM)  # predict == step, no side effects
        r = rates(pred)
        assert np.all(np.abs(r) <= h.max_rate * (1 + 1e-12) + 1e-12)
        assert np.all(np.abs(np.diff(r)) / DT <= h.max_accel * (1 + 1e-9) + 1e-9)
        psi.append(h.heading)
    realised = rates(np.unwrap(psi))
    assert np.all(np.abs(realised) <= h.max_rate * (1 + 1e-12) + 1e-12)
    accel = np.diff(realised) / DT
    assert np.all(np.abs(accel) <= h.max_accel * (1 + 1e-9) + 1e-9)
    # Jerk: bounded too, except where the rate limit itself cuts the acceleration.
    jerk = np.abs(np.diff(accel)) / DT
    at_cap = np.abs(realised) >= h.max_rate * (1 - 1e-9)
    capped = at_cap[:-2] | at_cap[1:-1] | at_cap[2:]
    assert np.all(jerk[~capped] <= h.max_jerk * (1 + 1e-9) + 1e-9)


def test_a_jump_is_reached_by_a_smooth_turn_without_overshoot():
    # A start facing north with a first leg to the west: a 90 deg jump of the target.
    h = FormationHeading(radius=7.0, dt=DT, turn_accel=2.0)
    psi = fly(h, lambda t: np.full_like(t, -math.pi / 2), 150)
    assert psi[-1] == pytest.approx(-math.pi / 2, abs=1e-3)
    assert psi.min() >= -math.pi / 2 - math.radians(1.0)  # no overshoot beyond 1 deg
    # The fastest such turn with no jerk limit: accelerate, cruise at the rate
    # limit, brake; the spin-up time of the acceleration adds to it.
    t_min = math.pi / 2 / h.max_rate + h.max_rate / h.max_accel
    reached = np.argmax(np.abs(psi + math.pi / 2) < math.radians(2.0)) * DT
    assert t_min <= reached <= t_min + 3.0 * SPIN_UP_TIME


def test_a_reversal_turns_the_formation_round_at_the_limits():
    h = FormationHeading(radius=5.0, dt=DT, turn_accel=2.0)
    psi = fly(h, lambda t: np.full_like(t, math.pi - 1e-9), 200)
    assert abs(wrap(psi[-1] - math.pi)) < 1e-3
    assert np.max(np.abs(rates(psi))) == pytest.approx(h.max_rate, rel=1e-9)


def test_a_turn_within_the_limits_is_followed_without_lag():
    # A 15 m arc at 4 m/s, previewed: 0.267 rad/s, below the 0.53 rad/s limit.
    h = FormationHeading(radius=7.07, dt=DT, turn_accel=2.0)
    rate = 4.0 / 15.0
    target = lambda t: rate * np.maximum(t - 1.0, 0.0)  # noqa: E731
    psi = fly(h, target, 150)
    t = np.arange(150) * DT
    # The target's rate steps at 1 s: the heading lags by what a rate ramped
    # at alpha_max after the spin-up time loses (rate^2 / (2 alpha_max) + rate
    # T_s), closes it within a few seconds, then follows without lag (the
    # feed-forward of the target's rate).
    spin_up = rate**2 / (2.0 * h.max_accel) + rate * SPIN_UP_TIME
    assert np.max(np.abs(psi - target(t))) <= spin_up
    late = t > 10.0
    np.testing.assert_allclose(psi[late], target(t[late]), atol=math.radians(0.01))


def test_slow_or_unintended_motion_does_not_turn_the_formation():
    h = FormationHeading(radius=5.0, dt=DT, initial=0.3)
    slow = np.tile([0.0, -0.4], (21, 1))  # below min_speed
    for _ in range(50):
        h.step(slow)
    assert h.heading == pytest.approx(0.3)
    # Drifting back at 1 m/s after braking on the last waypoint: the reference is at rest.
    back, rest = np.tile([-1.0, 0.0], (21, 1)), np.zeros((21, 2))
    for _ in range(50):
        h.step(back, rest)
    assert h.heading == pytest.approx(0.3)


def test_paper_mode_single_point_steps():
    h = FormationHeading(radius=5.0, dt=DT)
    first = h.step([[0.0, 4.0]])
    assert first.shape == (1,)
    assert first[0] == 0.0
    assert h.heading > 0.0  # the state advanced toward east


def test_validation():
    with pytest.raises(ValueError, match=r"radius must be > 0, got 0\.0"):
        FormationHeading(0.0, DT)
    with pytest.raises(ValueError, match=r"turn_accel must be > 0"):
        FormationHeading(5.0, DT, turn_accel=-1.0)
    h = FormationHeading(5.0, DT)
    with pytest.raises(DimensionError, match=r"velocities must have shape \(any, 2\)"):
        h.step([1.0, 2.0])
    with pytest.raises(DimensionError, match="at least one row"):
        h.step(np.zeros((0, 2)))
    with pytest.raises(DimensionError, match=r"intent must have shape \(2, 2\)"):
        h.step(np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(NonFiniteError, match="velocities must be finite"):
        h.step([[math.nan, 0.0]])


# --- HeadingTracker (eq. 33 held at rest) ----------------------------------------------


def test_tracker_holds_at_zero_speed():
    t = HeadingTracker(min_speed=0.1, initial=0.3)
    assert t.update([0.0, 0.0]) == 0.3
    assert t.update([-1.0, 0.0]) == pytest.approx(math.pi)
    assert t.update([0.05, 0.05]) == pytest.approx(math.pi)  # below min_speed
    assert t.update([0.0, 0.2]) == pytest.approx(math.pi / 2)


def test_tracker_predict_equals_repeated_updates(rng):
    v = rng.normal(scale=0.2, size=(40, 2))
    v[:5] = 0.0
    t = HeadingTracker(min_speed=0.15, initial=1.0)
    t.update([0.0, -1.0])
    predicted = t.predict(v)
    assert t.heading == pytest.approx(-math.pi / 2)  # predict leaves the state alone
    np.testing.assert_allclose(predicted, [t.update(row) for row in v], atol=GEOM)


def test_heading_signs():
    assert heading(0.0, -2.0) == pytest.approx(-math.pi / 2)
    assert wrap(3 * math.pi) == pytest.approx(math.pi)
    assert wrap(-math.pi) == pytest.approx(math.pi)
