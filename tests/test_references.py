"""Leader references: Table 3 / Eq. (39) altitude cases and the waypoint rules of Section 6.2."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import paper
from formctl.discretization import discretize
from formctl.exceptions import DimensionError, NonFiniteError
from formctl.models import horizontal
from formctl.references import (
    DEFAULT_CLIMB_RATE,
    AltitudeCommand,
    VerticalReference,
    WaypointReference,
)

GEOM = TOL["geometry_abs"]
DT = paper.SAMPLE_TIME


# --- Table 3 -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("target", "rate", "case"),
    [(None, None, "I"), (20.0, None, "II"), (None, 0.45, "III"), (20.0, 4.0, "IV")],
)
def test_table3_cases(target, rate, case):
    assert AltitudeCommand(target, rate).case == case


def test_case_i_latches_the_altitude_where_the_hold_began():
    ref = VerticalReference(horizon=5, dt=DT)
    hold = AltitudeCommand()
    r = ref.reference(12.0, hold)
    np.testing.assert_array_equal(r, np.column_stack([np.full(6, 12.0), np.zeros(6)]))
    # The vehicle drifts; the reference stays, so the LQT pulls it back.
    np.testing.assert_array_equal(ref.reference(11.3, hold)[:, 0], 12.0)
    assert ref.latched == 12.0
    ref.reference(11.3, AltitudeCommand(rate=1.0))  # another case ends the hold
    assert ref.latched is None
    np.testing.assert_array_equal(ref.reference(14.0, hold)[:, 0], 14.0)
    ref.reset()
    np.testing.assert_array_equal(ref.reference(15.0, hold)[:, 0], 15.0)


def test_case_ii_ramps_at_the_default_rate():
    ref = VerticalReference(horizon=20, dt=DT)
    r = ref.reference(10.0, AltitudeCommand(target=20.0))
    k = np.arange(21)
    np.testing.assert_allclose(r[:, 0], 10.0 + DEFAULT_CLIMB_RATE * k * DT, atol=GEOM)
    np.testing.assert_array_equal(r[:, 1], -DEFAULT_CLIMB_RATE)  # w is down positive
    np.testing.assert_allclose(np.diff(r[:, 0]) / DT, DEFAULT_CLIMB_RATE, atol=GEOM / DT)


def test_case_ii_descends_toward_a_lower_target():
    r = VerticalReference(horizon=4, dt=DT, default_rate=2.0).reference(
        10.0, AltitudeCommand(target=0.0)
    )
    np.testing.assert_allclose(r[:, 0], 10.0 - 2.0 * np.arange(5) * DT, atol=GEOM)
    np.testing.assert_array_equal(r[:, 1], 2.0)


@pytest.mark.parametrize(
    ("h_now", "command", "ramps"),
    [
        (19.5, AltitudeCommand(target=20.0), False),  # 0.5 m < 1 m/s * 1 s
        (18.9, AltitudeCommand(target=20.0), True),  # 1.1 m
        (16.1, AltitudeCommand(target=20.0, rate=4.0), False),  # 3.9 m < 4 m/s * 1 s
        (15.9, AltitudeCommand(target=20.0, rate=4.0), True),
        (3.0, AltitudeCommand(target=0.0, rate=-4.0), False),
        (20.0, AltitudeCommand(target=20.0, rate=4.0), False),
    ],
)
def test_deceleration_rule(h_now, command, ramps):
    r = VerticalReference(horizon=5, dt=DT, clip_at_target=False, anchor="measured").reference(
        h_now, command
    )
    if ramps:
        assert r[0, 0] == h_now
        assert r[0, 1] != 0.0
    else:
        np.testing.assert_array_equal(
            r, np.column_stack([np.full(6, command.target), np.zeros(6)])
        )


def test_case_iii_ramps_without_deceleration():
    r = VerticalReference(horizon=30, dt=DT).reference(59.9, AltitudeCommand(rate=0.45))
    np.testing.assert_allclose(r[:, 0], 59.9 + 0.45 * np.arange(31) * DT, atol=GEOM)
    np.testing.assert_array_equal(r[:, 1], -0.45)


def test_clip_at_target_inside_the_horizon():
    # 15 m -> 20 m at 4 m/s: the ramp reaches the target at k = 12.5.
    cmd = AltitudeCommand(target=20.0, rate=4.0)
    clipped = VerticalReference(horizon=20, dt=DT).reference(15.0, cmd)
    k = np.arange(21)
    ramp = 15.0 + 4.0 * k * DT
    np.testing.assert_allclose(clipped[:13, 0], ramp[:13], atol=GEOM)
    np.testing.assert_array_equal(clipped[:13, 1], -4.0)
    np.testing.assert_array_equal(clipped[13:], [[20.0, 0.0]] * 8)
    literal = VerticalReference(
        horizon=20, dt=DT, clip_at_target=False, anchor="measured"
    ).reference(15.0, cmd)
    np.testing.assert_allclose(literal[:, 0], ramp, atol=GEOM)  # Eq. (39) as printed: 23 m
    np.testing.assert_array_equal(literal[:, 1], -4.0)


def test_case_iv_rate_pointing_away_is_turned_toward_the_target():
    r = VerticalReference(horizon=3, dt=DT).reference(10.0, AltitudeCommand(0.0, rate=4.0))
    np.testing.assert_allclose(r[:, 0], 10.0 - 4.0 * np.arange(4) * DT, atol=GEOM)
    np.testing.assert_array_equal(r[:, 1], 4.0)


@given(
    h=st.floats(-100, 100),
    target=st.floats(-100, 100),
    rate=st.one_of(st.none(), st.floats(0.1, 10.0), st.floats(-10.0, -0.1)),
)
def test_clipped_reference_never_passes_the_target(h, target, rate):
    ref = VerticalReference(horizon=40, dt=DT, anchor="measured")
    r = ref.reference(h, AltitudeCommand(target, rate))
    lo, hi = min(h, target), max(h, target)
    assert np.all((r[:, 0] >= lo - GEOM) & (r[:, 0] <= hi + GEOM))
    step = np.diff(r[:, 0]) * math.copysign(1.0, target - h)
    assert np.all(step >= -GEOM)  # monotone toward the target
    moving = r[:-1, 1] != 0.0
    # Where the reference climbs at RC, its slope equals -w_ref (Eq. (38): h' = -w).
    full = moving & np.r_[moving[1:], False]
    np.testing.assert_allclose(np.diff(r[:, 0])[full] / DT, -r[:-1, 1][full], atol=GEOM / DT)
    speed = DEFAULT_CLIMB_RATE if rate is None else abs(rate)
    if abs(target - h) < speed:
        np.testing.assert_array_equal(r[:, 0], target)


def test_latched_ramp_advances_in_time_whatever_the_vehicle_does():
    # The paper's anchor restarts the ramp at the measured altitude; the latched
    # one is a trajectory: 1 m/s from where the climb began, whatever h_now says.
    cmd = AltitudeCommand(target=20.0)
    ref = VerticalReference(horizon=5, dt=DT)
    rows = [ref.reference(h_now, cmd) for h_now in (10.0, 9.0, 8.0, 7.0)]
    np.testing.assert_allclose(
        [r[0, 0] for r in rows], 10.0 + np.arange(4) * DT * DEFAULT_CLIMB_RATE, atol=GEOM
    )
    measured = VerticalReference(horizon=5, dt=DT, anchor="measured")
    assert measured.reference(7.0, cmd)[0, 0] == 7.0  # eq. (39): it follows the sinking vehicle


@given(
    h=st.floats(-100, 100),
    target=st.floats(-100, 100),
    rate=st.one_of(st.none(), st.floats(0.1, 10.0), st.floats(-10.0, -0.1)),
    steps=st.integers(0, 400),
)
def test_latched_ramp_reaches_the_target_and_stays(h, target, rate, steps):
    ref = VerticalReference(horizon=20, dt=DT)
    cmd = AltitudeCommand(target, rate)
    for _ in range(steps):
        ref.reference(h, cmd)
    r = ref.reference(h, cmd)
    speed = DEFAULT_CLIMB_RATE if rate is None else abs(rate)
    lo, hi = min(h, target), max(h, target)
    assert np.all((r[:, 0] >= lo - GEOM) & (r[:, 0] <= hi + GEOM))
    expected = h + math.copysign(min(speed * steps * DT, abs(target - h)), target - h)
    # Up to 400 latched steps of rate * dt summed: round-off scaled by the altitudes
    # (measured 9e-16); one step too many or too few is rate * dt >= 0.01 m.
    assert r[0, 0] == pytest.approx(expected, abs=1e-9 * (1 + abs(h) + abs(target)))
    if abs(target - h) <= speed * steps * DT:
        np.testing.assert_array_equal(r[:, 0], target)  # arrived: the target, w = 0
        np.testing.assert_array_equal(r[:, 1], 0.0)


@pytest.mark.parametrize(("target", "rate"), [(3.0, None), (-2.0, 1.5), (0.7, -4.0)])
def test_latched_ramp_rows_are_the_ramp_clipped_at_the_target(target, rate):
    """Every step of a climb or descent to the target and after it, row for row: eq. (39)'s
    ramp from where the command began, rows at or past the target set to (target, 0)."""
    ref = VerticalReference(horizon=20, dt=DT)
    cmd = AltitudeCommand(target, rate)
    start = 1.0
    rc = math.copysign(DEFAULT_CLIMB_RATE if rate is None else abs(rate), target - start)
    t = np.arange(21) * DT
    for n in range(120):
        expected = np.empty((21, 2))
        expected[:, 0] = start + rc * n * DT + rc * t
        expected[:, 1] = -rc
        expected[(expected[:, 0] - target) * rc >= 0.0] = (target, 0.0)
        np.testing.assert_array_equal(ref.reference(start, cmd), expected)


def test_a_new_command_relatches_the_ramp():
    ref = VerticalReference(horizon=3, dt=DT)
    for _ in range(10):
        ref.reference(0.0, AltitudeCommand(target=20.0))
    r = ref.reference(5.0, AltitudeCommand(target=0.0, rate=-2.0))
    np.testing.assert_allclose(r[:, 0], 5.0 - 2.0 * np.arange(4) * DT, atol=GEOM)


def test_anchor_is_checked():
    with pytest.raises(ValueError, match="anchor must be one of"):
        VerticalReference(5, DT, anchor="start")


# --- waypoints -----------------------------------------------------------------------

SQUARE = np.array([[20.0, 0.0], [20.0, 20.0], [0.0, 20.0], [0.0, 0.0]])


def fly_perfectly(wp: WaypointReference, start, steps: int):
    """A vehicle that is always where the previous reference put it (k = 1)."""
    p = np.asarray(start, dtype=float)
    log = []
    for n in range(steps):
        ref = wp.step(p)
        log.append((n, wp.active, wp.newly_passed, wp.done, ref))
        p = ref[1, :2]
    return log


def test_square_path_switching_sequence():
    wp = WaypointReference(SQUARE, 2.0, horizon=10, dt=DT, acceleration=None)
    log = fly_perfectly(wp, [0.0, 0.0], 420)
    events = [(n, i) for n, _, new, _, _ in log for i in new]
    assert [i for _, i in events] == [0, 1, 2, 3]
    # Legs are 20 m at 2 m/s: the carrot reaches the corners at 10, 20, 30 s (+-1 step
    # of accumulated round-off); the perfectly tracking vehicle arrives at 40 s.
    for (n, _), t in zip(events, (10.0, 20.0, 30.0, 40.0), strict=True):
        assert abs(n * DT - t) <= DT + GEOM
    assert wp.passed == (0, 1, 2, 3)
    assert wp.active == 3
    assert wp.done
    actives = [a for _, a, _, _, _ in log]
    assert actives == sorted(actives)


def test_carrot_moves_at_cruise_speed_per_leg():
    wp = WaypointReference(
        SQUARE, [2.0, 3.0, 1.0, 2.0], horizon=5, dt=DT, max_lead=100.0, acceleration=None
    )
    carrots = []
    for _ in range(150):
        wp.step([0.0, 0.0] if not carrots else carrots[-1])
        carrots.append(wp.carrot.copy())
    c = np.array(carrots)
    step = np.linalg.norm(np.diff(c, axis=0), axis=1)
    np.testing.assert_allclose(step[:95], 2.0 * DT, atol=GEOM)  # leg 0 (10 s)
    np.testing.assert_allclose(step[101:140], 3.0 * DT, atol=GEOM)  # leg 1
    np.testing.assert_allclose(c[:95, 1], 0.0, atol=GEOM)
    np.testing.assert_allclose(c[101:140, 0], 20.0, atol=GEOM)


def test_horizon_reference_turns_the_corner():
    # Start 0.5 m before the corner at 2 m/s: the corner is reached at t = 0.25 s.
    wp = WaypointReference([[10.0, 0.0], [10.0, 10.0]], 2.0, horizon=10, dt=DT, acceleration=None)
    ref = wp.step([9.5, 0.0])
    t = np.arange(11) * DT
    before = t < 0.25
    np.testing.assert_allclose(ref[before, 0], 9.5 + 2.0 * t[before], atol=GEOM)
    np.testing.assert_allclose(ref[before, 1], 0.0, atol=GEOM)
    np.testing.assert_allclose(ref[before, 2:4], [[2.0, 0.0]] * before.sum(), atol=GEOM)
    np.testing.assert_allclose(ref[~before, 0], 10.0, atol=GEOM)
    np.testing.assert_allclose(ref[~before, 1], 2.0 * (t[~before] - 0.25), atol=GEOM)
    np.testing.assert_allclose(ref[~before, 2:4], [[0.0, 2.0]] * (~before).sum(), atol=GEOM)
    np.testing.assert_array_equal(ref[:, 4:], 0.0)


def test_horizon_stops_and_holds_at_the_last_waypoint():
    wp = WaypointReference(
        [[1.0, 0.0]], 2.0, horizon=10, dt=DT, arrival_radius=0.3, acceleration=None
    )
    ref = wp.step([0.0, 0.0])  # 1 m to go: arrives at t = 0.5 s
    t = np.arange(11) * DT
    np.testing.assert_allclose(ref[:, 0], np.minimum(2.0 * t, 1.0), atol=GEOM)
    np.testing.assert_allclose(ref[t >= 0.5, 2:4], 0.0, atol=GEOM)
    np.testing.assert_allclose(ref[t < 0.5, 2], 2.0, atol=GEOM)
    log = fly_perfectly(wp, ref[1, :2], 30)
    final = log[-1][4]
    np.testing.assert_allclose(final[:, :2], [[1.0, 0.0]] * 11, atol=GEOM)
    np.testing.assert_array_equal(final[:, 2:], 0.0)
    assert wp.done
    assert wp.passed == (0,)  # the last waypoint is counted once, at arrival
    assert sum(len(new) for _, _, new, _, _ in log) == 1


def test_done_needs_the_vehicle_within_d1():
    wp = WaypointReference(
        [[1.0, 0.0]], 2.0, horizon=2, dt=DT, arrival_radius=0.5, acceleration=None
    )
    wp.step([0.0, 0.0])
    for _ in range(20):
        wp.step([0.0, 0.0])  # the carrot arrived, the vehicle did not
    assert wp.active == 0
    assert not wp.done
    wp.step([0.4, 0.0])  # 0.6 m away
    assert not wp.done
    wp.step([0.7, 0.1])
    assert wp.done
    wp.step([5.0, 5.0])
    assert wp.done  # latched


def test_carrot_waits_at_max_lead():
    wp = WaypointReference([[50.0, 0.0]], 2.0, horizon=3, dt=DT, max_lead=3.0, acceleration=None)
    wp.step([0.0, 0.0])
    for _ in range(40):
        wp.step([0.0, 0.0])  # a vehicle that does not move
    np.testing.assert_allclose(wp.carrot, [3.0, 0.0], atol=GEOM)
    wp.step([-10.0, 0.0])  # pushed back, out of reach: the carrot waits
    np.testing.assert_allclose(wp.carrot, [3.0, 0.0], atol=GEOM)
    wp.step([1.0, 0.0])
    np.testing.assert_allclose(wp.carrot, [3.2, 0.0], atol=GEOM)


def test_carrot_never_stalls_behind_a_vehicle_that_is_ahead():
    # A vehicle that overshot is farther than max_lead from the carrot, but ahead of it:
    # advancing brings the carrot closer, so it must advance (a plain distance test
    # would freeze both for good when an MPC holds the vehicle there).
    wp = WaypointReference([[50.0, 0.0]], 2.0, horizon=3, dt=DT, max_lead=3.0, acceleration=None)
    wp.step([0.0, 0.0])
    for n in range(1, 11):
        wp.step([10.0, 0.0])
        np.testing.assert_allclose(wp.carrot, [0.2 * n, 0.0], atol=GEOM)


def test_carrot_beyond_max_lead_may_only_get_closer():
    # Vehicle parked at (5, -4), carrot starting at (0, 0) heading east: 6.4 m > 3 m.
    # The carrot advances while that brings it closer, then waits at the point of the
    # path nearest the vehicle, (5, 0), 4 m away.
    wp = WaypointReference([[50.0, 0.0]], 2.0, horizon=3, dt=DT, max_lead=3.0, acceleration=None)
    wp.step([0.0, 0.0])
    distances = []
    for _ in range(60):
        wp.step([5.0, -4.0])
        distances.append(np.linalg.norm(wp.carrot - [5.0, -4.0]))
    assert np.all(np.diff(distances) <= GEOM)
    # It may step past the nearest point to the mirror point at the same distance.
    assert abs(wp.carrot[0] - 5.0) <= 2.0 * DT + GEOM
    assert abs(wp.carrot[1]) <= GEOM


def test_carrot_lead_limit_around_a_corner():
    # Vehicle parked at (9, 0.5): the max_lead circle (3 m) is left on the second leg
    # at y = 0.5 + sqrt(3**2 - 1**2).
    wp = WaypointReference(
        [[10.0, 0.0], [10.0, 10.0]], 2.0, horizon=3, dt=DT, max_lead=3.0, acceleration=None
    )
    wp.step([8.0, 0.0])
    for _ in range(60):
        wp.step([9.0, 0.5])
    np.testing.assert_allclose(wp.carrot, [10.0, 0.5 + math.sqrt(8.0)], atol=GEOM)
    assert wp.passed == (0,)
    assert wp.active == 1


def test_start_on_the_first_waypoint_passes_it_at_once():
    wp = WaypointReference(SQUARE, 2.0, horizon=3, dt=DT, acceleration=None)
    ref = wp.step([20.0, 0.0])
    assert wp.newly_passed == (0,)
    assert wp.active == 1
    np.testing.assert_allclose(ref[:, 2:4], [[0.0, 2.0]] * 4, atol=GEOM)


def test_setpoint_mode_is_the_paper_rule():
    wp = WaypointReference(SQUARE, 2.0, horizon=4, dt=DT, mode="setpoint", switch_radius=2.0)
    ref = wp.step([0.0, 0.0])
    np.testing.assert_array_equal(ref, np.tile([20.0, 0, 0, 0, 0, 0, 0, 0], (5, 1)))
    wp.step([17.5, 0.0])
    assert wp.active == 0  # 2.5 m away: not yet
    ref = wp.step([19.0, 0.5])
    assert wp.newly_passed == (0,)
    np.testing.assert_array_equal(ref[:, :2], [[20.0, 20.0]] * 5)
    np.testing.assert_array_equal(ref[:, 2:], 0.0)
    wp.step([19.5, 19.5])
    wp.step([0.5, 19.5])
    assert wp.passed == (0, 1, 2)
    wp.step([0.0, 1.0])  # inside d2 of the last, outside d1: hold, not done
    assert (wp.active, wp.done) == (3, False)
    wp.step([0.0, 0.2])
    assert wp.done
    assert wp.passed == (0, 1, 2, 3)


def test_setpoint_mode_switches_several_close_waypoints_at_once():
    wps = [[10.0, 0.0], [10.5, 0.0], [11.0, 0.0], [30.0, 0.0]]
    wp = WaypointReference(wps, 2.0, horizon=2, dt=DT, mode="setpoint", switch_radius=2.0)
    wp.step([10.4, 0.0])
    assert wp.newly_passed == (0, 1, 2)
    assert wp.active == 3


def test_setpoint_mode_on_a_long_leg_demands_more_than_25_degrees():
    # The documented limitation, checked with the LQR limit of the eq. (45) MPC.
    sys = discretize(horizontal(), DT)
    Q, R = paper.leader_horizontal_weights()
    K, _, _ = ct.dlqr(sys.A, sys.B, Q, R)
    x, worst = np.zeros(8), 0.0
    x[0] = -30.0  # a 30 m leg: waypoint 30 m north
    for _ in range(300):
        x = sys.A @ x - sys.B @ (K @ x)
        worst = max(worst, abs(x[4]) / paper.GRAVITY)  # theta~ = -g theta (eq. 43)
    assert math.degrees(worst) > paper.TILT_LIMIT_DEG


def test_reset_restarts_the_route():
    wp = WaypointReference(SQUARE, 2.0, horizon=3, dt=DT, acceleration=None)
    fly_perfectly(wp, [0.0, 0.0], 120)
    assert wp.passed == (0,)
    wp.reset()
    assert (wp.active, wp.passed, wp.done) == (0, (), False)
    ref = wp.step([5.0, 5.0])
    np.testing.assert_allclose(ref[0, :2], [5.0, 5.0], atol=GEOM)  # new start


# --- validation ----------------------------------------------------------------------


def test_altitude_command_validation():
    with pytest.raises(ValueError, match="rate must be nonzero"):
        AltitudeCommand(rate=0.0)
    with pytest.raises(NonFiniteError, match="target must be finite"):
        AltitudeCommand(target=math.nan)
    with pytest.raises(TypeError, match="rate must be a real numeric array, got str"):
        AltitudeCommand(rate="fast")
    with pytest.raises(DimensionError, match=r"target must have shape \(\)"):
        AltitudeCommand(target=[1.0, 2.0])


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"horizon": 0, "dt": DT}, ValueError, "horizon must be >= 1, got 0"),
        ({"horizon": 5, "dt": 0.0}, ValueError, "dt must be > 0, got 0.0"),
        ({"horizon": 5, "dt": DT, "default_rate": -1.0}, ValueError, "default_rate must be > 0"),
        ({"horizon": 5, "dt": DT, "decel_time": 0}, ValueError, "decel_time must be > 0"),
        (
            {"horizon": 5, "dt": DT, "clip_at_target": 1},
            TypeError,
            "clip_at_target must be a bool",
        ),
        ({"horizon": 2.0, "dt": DT}, TypeError, "horizon must be an integer, got float"),
    ],
)
def test_vertical_reference_validation(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        VerticalReference(**kwargs)


def test_vertical_reference_call_validation():
    ref = VerticalReference(5, DT)
    with pytest.raises(TypeError, match="command must be an AltitudeCommand, got float"):
        ref.reference(1.0, 20.0)
    with pytest.raises(NonFiniteError, match="h_now must be finite"):
        ref.reference(math.inf, AltitudeCommand())


@pytest.mark.parametrize(
    ("args", "kwargs", "exc", "match"),
    [
        (([1.0, 2.0], 2.0, 5, DT), {}, DimensionError, r"waypoints must have shape \(any, 2\)"),
        ((np.zeros((0, 2)), 2.0, 5, DT), {}, DimensionError, "at least one row"),
        (([[0, 0], [1, 1], [1, 1]], 2.0, 5, DT), {}, ValueError, "waypoints 1 and 2 are 0 m"),
        (([[np.nan, 0.0]], 2.0, 5, DT), {}, NonFiniteError, "waypoints must be finite"),
        (([[1, 0], [2, 0]], [1.0, 2.0, 3.0], 5, DT), {}, DimensionError, r"shape \(2,\)"),
        (([[1, 0], [2, 0]], [1.0, -2.0], 5, DT), {}, ValueError, "got -2.0 on leg 1"),
        (([[1, 0], [2, 0]], 0.0, 5, DT), {}, ValueError, "cruise_speed must be > 0"),
        (([[1, 0]], 2.0, 0, DT), {}, ValueError, "horizon must be >= 1"),
        (([[1, 0]], 2.0, 5, -DT), {}, ValueError, "dt must be > 0"),
        (([[1, 0]], 2.0, 5, DT), {"switch_radius": 0.0}, ValueError, "switch_radius must be > 0"),
        (([[1, 0]], 2.0, 5, DT), {"arrival_radius": -1}, ValueError, "arrival_radius must be > 0"),
        (
            ([[1, 0]], 2.0, 5, DT),
            {"max_lead": math.inf},
            NonFiniteError,
            "max_lead must be finite",
        ),
        (([[1, 0]], 2.0, 5, DT), {"mode": "direct"}, ValueError, "mode must be 'carrot' or"),
    ],
)
def test_waypoint_reference_validation(args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        WaypointReference(*args, **kwargs)


def test_waypoint_step_validation():
    wp = WaypointReference([[1.0, 0.0]], 2.0, 5, DT, acceleration=None)
    with pytest.raises(RuntimeError, match="after the first step"):
        wp.carrot
    with pytest.raises(DimensionError, match=r"position must have shape \(2,\), got shape \(3,\)"):
        wp.step([0.0, 0.0, 0.0])
    with pytest.raises(NonFiniteError, match="position must be finite"):
        wp.step([0.0, math.nan])
    setpoint = WaypointReference([[1.0, 0.0]], 2.0, 5, DT, mode="setpoint")
    setpoint.step([0.0, 0.0])
    with pytest.raises(RuntimeError, match="carrot exists in carrot mode"):
        setpoint.carrot


# --- the acceleration-limited carrot ---------------------------------------------------


def carrot_run(wp: WaypointReference, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Carrot positions and velocities over ``steps`` steps, the vehicle on the carrot."""
    pos, vel = [], []
    ref = wp.step([0.0, 0.0])
    for _ in range(steps):
        pos.append(ref[0, :2])
        vel.append(ref[0, 2:4])
        ref = wp.step(wp.carrot)
    return np.array(pos), np.array(vel)


def test_carrot_starts_from_rest_and_stops_at_the_last_waypoint_at_its_acceleration():
    a, v = 1.0, 4.0
    wp = WaypointReference([[100.0, 0.0]], v, horizon=5, dt=DT, acceleration=a, max_lead=100.0)
    pos, vel = carrot_run(wp, 400)
    t = np.arange(400) * DT
    speed = np.hypot(*vel.T)
    # Accelerating: v = a t, s = a t^2 / 2 (exact: constant acceleration on the grid).
    ramp = t <= v / a - DT
    # Exact up to round-off (measured 5e-15 m/s, 2e-14 m); a ramp one step late is
    # off by a dt = 0.1 m/s and a t dt, up to 0.4 m.
    np.testing.assert_allclose(speed[ramp], a * t[ramp], atol=1e-6)
    np.testing.assert_allclose(pos[ramp, 0], 0.5 * a * t[ramp] ** 2, atol=1e-3)
    assert speed.max() == pytest.approx(v)
    # Stopping: at rest exactly on the waypoint, never past it.
    assert pos[:, 0].max() <= 100.0 + TOL["limit_slack"]
    stop = np.argmax(speed[50:] == 0.0) + 50
    assert pos[stop, 0] == pytest.approx(100.0, abs=TOL["limit_slack"])
    # 100 m: 4 s up (8 m), 4 s down (8 m), 84 m at 4 m/s in 21 s: 29 s, to a sample.
    assert t[stop] == pytest.approx(29.0, abs=DT + TOL["time_grid_abs"])
    # The acceleration limit, as a difference quotient of speeds: round-off / dt,
    # ~1e-14 m/s^2, far inside 1e-6.
    assert np.max(np.abs(np.diff(speed))) / DT <= a + 1e-6


def test_carrot_velocity_is_the_rate_of_its_position():
    wp = WaypointReference(
        [[40.0, 0.0], [40.0, 40.0], [0.0, 40.0]], [3.0, 5.0, 2.0], 20, DT, turn_radius=8.0
    )
    ref = wp.step([0.0, 0.0])
    for _ in range(60):
        ref = wp.step(wp.carrot)
    mid = 0.5 * (ref[1:, 2:4] + ref[:-1, 2:4])
    # The trapezoidal rate of the positions is the mean velocity over each step:
    # round-off on legs and arcs at constant speed (measured 3e-14 m/s); a velocity
    # a step ahead or behind a 2 -> 5 m/s ramp would be off by 0.1 m/s.
    np.testing.assert_allclose(np.diff(ref[:, :2], axis=0) / DT, mid, atol=0.02)


def test_carrot_ramps_between_leg_speeds_and_stops_at_a_reversal():
    # Out 50 m north at 5 m/s, back south at 2 m/s: a sharp reversal at the first waypoint.
    wp = WaypointReference(
        [[50.0, 0.0], [0.0, 0.0]], [5.0, 2.0], 3, DT, turn_radius=10.0, max_lead=100.0
    )
    pos, vel = carrot_run(wp, 600)
    speed = np.hypot(*vel.T)
    assert np.max(np.abs(np.diff(speed))) / DT <= 1.0 + 1e-6  # the 1 m/s^2 limit, as above
    turn = np.argmax(pos[:, 0])
    assert pos[turn, 0] == pytest.approx(50.0, abs=1e-6)  # it went to the waypoint
    assert speed[turn] == pytest.approx(0.0, abs=0.11)  # and stopped there, to a 0.1 m/s step
    back = speed[turn + 30 : turn + 100]
    assert back.max() == pytest.approx(2.0)  # then the second leg's speed
    assert np.all(vel[turn + 5 : turn + 100, 0] < 0.0)  # heading south


def test_acceleration_validation():
    with pytest.raises(ValueError, match=r"acceleration must be > 0, got 0\.0"):
        WaypointReference([[1.0, 0.0]], 2.0, 5, DT, acceleration=0.0)


def test_a_cruise_speed_the_route_is_too_short_for_keeps_the_profile_small():
    # 15 km/s at 1 m/s^2 would ramp over 1.1e8 m: the grid is bounded by the route instead
    # (a fuzzed scenario once asked for 2e9 grid points and ran out of memory).
    wp = WaypointReference([[60.0, 0.0], [60.0, 40.0]], 15121.0, 20, DT, acceleration=1.0)
    wp.step([0.0, 0.0])  # the route starts at the vehicle: the profile is built here
    s, v, _ = wp._profile
    assert s.size < 20_000
    # It never gets past half-way speed.
    assert v.max() <= math.sqrt(2 * 1.0 * 50.0) + TOL["limit_slack"]
