"""Metrics of a run (sims.evaluation.metrics) on synthetic logs with known answers.

The synthetic flights are built from closed forms written here (slots rotated
by hand, body velocities rotated by elementary rotations), not with the code
under test.
"""

from __future__ import annotations

import json
import math
import statistics

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl.exceptions import DimensionError
from sims.evaluation.metrics import (
    ClimbRule,
    Phase,
    SegmentRule,
    climb_segments,
    compute_metrics,
    formation_errors,
    inertial_velocities,
    intervals,
    leader_headings,
    min_separation,
    phases,
    solver_summary,
)
from sims.evaluation.stats import TIE_ABS, TIE_REL, first_peak
from sims.log import ExitStatus, SimulationLog, SolverStats

DT = 0.1
T_SLACK = TOL["time_grid_abs"]
OFFSETS = np.array([[-5.0, 0.0], [-5.0, -5.0], [-5.0, 5.0]])  # the triangle


# --------------------------------------------------------------------------- builders
def vehicle(pos: np.ndarray, vel: np.ndarray, h: np.ndarray | float) -> np.ndarray:
    """(K, 12) states at zero attitude: body velocities equal NED velocities."""
    s = np.zeros((len(pos), 12))
    s[:, 0:2], s[:, 3:5] = pos, vel
    s[:, 2] = -np.broadcast_to(h, len(pos))
    return s


def slot(leader_xy: np.ndarray, heading: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Eq. (35) by hand: rho_par along the heading, rho_perp to its right."""
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    return leader_xy + rho[0] * np.hstack([c, s]) + rho[1] * np.hstack([-s, c])


def make_log(
    states: np.ndarray,
    offsets: np.ndarray = OFFSETS,
    *,
    status: ExitStatus = ExitStatus.COMPLETED,
    stats: SolverStats | None = None,
    names: tuple[str, ...] | None = None,
) -> SimulationLog:
    k, v = states.shape[:2]
    return SimulationLog(
        t=np.arange(k) * DT,
        states=states,
        controls=np.zeros((k, v, 4)),
        desired=np.zeros((k, v - 1, 3)),
        offsets=offsets,
        waypoints=np.zeros((2, 2)),
        active_waypoint=np.zeros(k, dtype=int),
        vehicle_names=names or ("leader", *[f"follower_{i}" for i in range(1, v)]),
        exit_status=status,
        exit_message=status.value,
        solver="analytic",
        solver_stats=stats or SolverStats("analytic"),
        scenario="synthetic",
        control_period=DT,
        wall_time_s=1.0,
    )


def formation_flight(
    leader_xy: np.ndarray,
    vel: np.ndarray,
    heading: np.ndarray,
    h: float = 10.0,
    displace: dict[int, np.ndarray] | None = None,
) -> np.ndarray:
    """Leader plus the three followers on their slots (optionally displaced)."""
    vehicles = [vehicle(leader_xy, vel, h)]
    for i, rho in enumerate(OFFSETS, start=1):
        xy = slot(leader_xy, heading, rho) + (displace or {}).get(i, 0.0)
        vehicles.append(vehicle(xy, vel, h))
    return np.stack(vehicles, axis=1)


def north_flight(k: int = 300, speed: float = 2.0, **kw) -> np.ndarray:
    t = np.arange(k) * DT
    xy = np.column_stack([speed * t, np.zeros(k)])
    vel = np.tile([speed, 0.0], (k, 1))
    return formation_flight(xy, vel, np.zeros(k), **kw)


def turn_flight(k: int = 500, turn_s: float = 20.0, speed: float = 2.0, **kw) -> np.ndarray:
    """North until ``turn_s``, then east (a 90 deg turn at the sample t = turn_s)."""
    t = np.arange(k) * DT
    east = t >= turn_s - T_SLACK
    xy = np.column_stack([speed * np.minimum(t, turn_s), speed * np.maximum(t - turn_s, 0.0)])
    vel = np.where(east[:, None], [0.0, speed], [speed, 0.0])
    return formation_flight(xy, vel, np.where(east, math.pi / 2, 0.0), **kw)


# --------------------------------------------------------------------------- formation error
def test_followers_on_their_slots_have_zero_error():
    m = compute_metrics(make_log(north_flight()))
    for name in ("follower_1", "follower_2", "follower_3"):
        f = m["vehicles"][name]["formation_error_m"]
        assert f["max"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
        assert f["rms_straight"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
        assert m["vehicles"][name]["altitude_error_m"] == {"rms": 0.0, "max": 0.0}


def test_displaced_follower_has_exactly_the_displacement_as_error():
    d = np.array([0.3, -0.4])  # |d| = 0.5 m
    states = north_flight(displace={2: d})
    states[:, 2, 2] -= 2.0  # 2 m above the leader: altitude, not formation, error
    m = compute_metrics(make_log(states))
    f2 = m["vehicles"]["follower_2"]
    for key in ("rms", "max", "rms_straight", "max_straight"):
        assert f2["formation_error_m"][key] == pytest.approx(0.5, abs=TOL["geometry_abs"])
    assert f2["altitude_error_m"]["rms"] == pytest.approx(2.0, abs=TOL["geometry_abs"])
    assert f2["altitude_error_m"]["max"] == pytest.approx(2.0, abs=TOL["geometry_abs"])
    assert m["vehicles"]["follower_1"]["formation_error_m"]["max"] == pytest.approx(
        0.0, abs=TOL["geometry_abs"]
    )


def test_altitude_error_sign_is_follower_minus_leader():
    states = north_flight()
    states[:, 3, 2] += 0.5  # z down: 0.5 m below the leader
    err = compute_metrics(make_log(states))["vehicles"]["follower_3"]["altitude_error_m"]
    assert err["max"] == pytest.approx(0.5, abs=TOL["geometry_abs"])  # max of |h_i - h_L|


def test_turn_slots_rotate_with_the_leader_and_keep_zero_error():
    m = compute_metrics(make_log(turn_flight()))
    for name in ("follower_1", "follower_2", "follower_3"):
        f = m["vehicles"][name]["formation_error_m"]
        assert f["max"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
        assert f["max_turn"] == pytest.approx(0.0, abs=TOL["geometry_abs"])


def test_error_during_the_turn_only_counts_as_turn_error():
    states = turn_flight()
    t = np.arange(len(states)) * DT
    states[(t >= 19.0) & (t < 22.0), 1, 0] += 3.0  # follower 1 3 m north of its slot
    f = compute_metrics(make_log(states))["vehicles"]["follower_1"]["formation_error_m"]
    assert f["max_turn"] == pytest.approx(3.0, abs=TOL["geometry_abs"])
    assert f["max"] == pytest.approx(3.0, abs=TOL["geometry_abs"])
    assert f["max_straight"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
    assert f["t_max_s"] == pytest.approx(19.0, abs=TOL["geometry_abs"])


def test_heading_is_held_below_the_hold_speed():
    # East at 2 m/s, then 0.3 m/s north (< 0.5 m/s): the slots stay laid out east.
    k = 300
    t = np.arange(k) * DT
    slow = t >= 15.0 - T_SLACK
    vel = np.where(slow[:, None], [0.3, 0.0], [0.0, 2.0])
    xy = np.cumsum(np.vstack([[0.0, 0.0], vel[:-1] * DT]), axis=0)
    states = formation_flight(xy, vel, np.full(k, math.pi / 2))
    err = formation_errors(states, OFFSETS)
    np.testing.assert_allclose(err, 0.0, atol=TOL["geometry_abs"])
    np.testing.assert_allclose(leader_headings(states[:, 0]), math.pi / 2, atol=TOL["ulp_abs"])
    # A hold speed below 0.3 m/s turns the slots north and shows the error.
    assert formation_errors(states, OFFSETS, min_speed=0.2).max() > 1.0


def test_hovering_leader_uses_the_initial_heading():
    k = 50
    xy = np.zeros((k, 2))
    states = formation_flight(xy, np.zeros((k, 2)), np.full(k, -math.pi / 2))  # laid out west
    err = formation_errors(states, OFFSETS, initial_heading=-math.pi / 2)
    np.testing.assert_allclose(err, 0.0, atol=TOL["geometry_abs"])
    # Default initial heading: north.  Follower 1 (5 m behind) is then 5*sqrt(2) off.
    np.testing.assert_allclose(
        formation_errors(states, OFFSETS)[:, 0], 5.0 * math.sqrt(2.0), atol=TOL["geometry_abs"]
    )


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@given(
    heading=angles,
    speed=st.floats(0.6, 10.0),
    attitude=st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4), angles),
    climb=st.floats(-4.0, 4.0),
)
def test_eq8_velocity_heading_from_body_velocities(heading, speed, attitude, climb):
    """Slots follow the inertial velocity of Eq. (8), whatever the attitude."""
    phi, theta, psi = attitude
    v_ned = np.array([speed * math.cos(heading), speed * math.sin(heading), -climb])
    r_b2i = _rot(2, psi) @ _rot(1, theta) @ _rot(0, phi)  # ZYX: R_B2I = Rz Ry Rx
    v_body = r_b2i.T @ v_ned
    k = 5
    xy = np.outer(np.arange(k) * DT, v_ned[:2])
    states = formation_flight(xy, np.zeros((k, 2)), np.full(k, heading))
    states[:, :, 3:6] = v_body
    states[:, :, 6:9] = attitude
    np.testing.assert_allclose(
        inertial_velocities(states[:, 0]), np.tile(v_ned, (k, 1)), atol=TOL["roundoff_abs"]
    )
    np.testing.assert_allclose(formation_errors(states, OFFSETS), 0.0, atol=TOL["geometry_abs"])


# --------------------------------------------------------------------------- straight / turn
def test_step_turn_is_turn_from_before_s_before_to_after_s_after():
    t = np.arange(500) * DT
    heading = np.where(t >= 20.0 - T_SLACK, math.pi / 2, 0.0)
    labels = phases(t, heading, SegmentRule(before_s=3.0, after_s=8.0, transient_s=10.0))
    turn = (t >= 17.0 - T_SLACK) & (t < 28.0 - T_SLACK)
    np.testing.assert_array_equal(labels == Phase.TURN, turn)
    np.testing.assert_array_equal(labels == Phase.TRANSIENT, t < 10.0 - T_SLACK)
    np.testing.assert_array_equal(labels == Phase.STRAIGHT, ~turn & (t >= 10.0 - T_SLACK))


def test_ramp_turn_is_turn_where_the_window_holds_more_than_the_threshold():
    # 90 deg at 9 deg/s over [20, 30] s; the window [t - 8, t + 3] holds more than
    # 15 deg when it overlaps the ramp by more than 15/9 s: 18.67 < t < 36.33.
    t = np.arange(600) * DT
    heading = np.radians(9.0 * np.clip(t - 20.0, 0.0, 10.0))
    labels = phases(t, heading, SegmentRule())
    turn_t = t[labels == Phase.TURN]
    assert turn_t.min() == pytest.approx(18.7)
    assert turn_t.max() == pytest.approx(36.3)
    assert np.all(np.diff(turn_t) < DT + T_SLACK)  # one interval


def test_heading_wrap_is_not_a_turn():
    # Flying due south: the heading flips between +pi and -pi with noise.
    t = np.arange(300) * DT
    heading = np.where(np.arange(300) % 2 == 0, math.pi, -math.pi + 1e-3)
    assert not np.any(phases(t, heading) == Phase.TURN)


def test_turn_metrics_report_the_turn_interval():
    m = compute_metrics(make_log(turn_flight()))
    assert m["segments"]["turns"] == [[pytest.approx(17.0), pytest.approx(27.9)]]
    assert m["segments"]["turn_s"] == pytest.approx(11.0)
    assert m["segments"]["transient_s"] == pytest.approx(10.0)
    assert m["segments"]["straight_s"] == pytest.approx(50.0 - 21.0)


def test_intervals_of_a_mask():
    assert intervals([0.0, 1.0, 2.0, 3.0, 4.0], [False, True, True, False, True]) == [
        (1.0, 2.0),
        (4.0, 4.0),
    ]
    assert intervals([0.0, 1.0], [False, False]) == []


# --------------------------------------------------------------------------- separation, attitude
def test_min_separation_at_a_known_closest_approach():
    # A flies north through the origin at t = 5 s, B east through (0, 0) 3 m higher.
    k = 101
    t = np.arange(k) * DT
    a = vehicle(np.column_stack([t - 5.0, np.zeros(k)]), np.tile([1.0, 0.0], (k, 1)), 10.0)
    b = vehicle(np.column_stack([np.zeros(k), t - 5.0]), np.tile([0.0, 1.0], (k, 1)), 13.0)
    d, step, i, j = min_separation(np.stack([a, b], axis=1))
    assert d == pytest.approx(3.0, abs=TOL["geometry_abs"])
    assert (step, i, j) == (50, 0, 1)
    m = compute_metrics(make_log(np.stack([a, b], axis=1), OFFSETS[:1]))
    assert m["min_separation_m"] == pytest.approx(3.0, abs=TOL["geometry_abs"])
    assert m["min_separation_at"]["t_s"] == pytest.approx(5.0)
    assert m["min_separation_at"]["vehicles"] == ["leader", "follower_1"]


def test_min_separation_of_a_held_distance_is_where_it_was_first_reached():
    # Two vehicles hover 5 m apart; round-off of 1e-12 m makes a later step the argmin of
    # the distances, but the separation is the same from the first step: reported there.
    k = 50
    rng = np.random.default_rng(3)
    a = vehicle(np.zeros((k, 2)), np.zeros((k, 2)), 10.0)
    b = vehicle(
        np.tile([5.0, 0.0], (k, 1)) + 1e-12 * rng.standard_normal((k, 2)), np.zeros((k, 2)), 10.0
    )
    b[30, 0] -= 1e-11  # the round-off minimum, far below the 1e-9 relative tie
    d, step, i, j = min_separation(np.stack([a, b], axis=1))
    closest = np.linalg.norm(b[:, :3] - a[:, :3], axis=1).min()  # at step 30
    assert d == pytest.approx(closest, rel=TOL["roundoff_rel"])
    assert (step, i, j) == (0, 0, 1)
    # A real closer approach is not a tie: 1 mm closer at step 40 is reported there.
    b[40, 0] -= 1e-3
    assert min_separation(np.stack([a, b], axis=1))[1] == 40


def test_min_separation_of_the_triangle_is_the_closest_pair():
    # Triangle with 5 m spacing: leader to follower 1 is 5 m, followers 1-2 are 5 m,
    # leader to follower 2 is 5 sqrt(2).  Followers 2 and 3 are 10 m apart.
    m = compute_metrics(make_log(north_flight()))
    assert m["min_separation_m"] == pytest.approx(5.0, abs=TOL["geometry_abs"])


def test_attitude_maxima_in_degrees():
    states = north_flight()
    k = len(states)
    states[:, 0, 6] = 0.2 * np.sin(np.arange(k) * 0.05)  # roll
    states[100, 0, 6] = -0.3
    states[:, 1, 7] = 0.1  # pitch
    states[:, 2, 8] = 2.0 * math.pi - 0.01  # yaw of 359.4 deg is -0.57 deg off north
    m = compute_metrics(make_log(states))["vehicles"]
    rel = TOL["summary_stat_rel"]
    assert m["leader"]["max_abs_roll_deg"] == pytest.approx(math.degrees(0.3), rel=rel)
    assert m["follower_1"]["max_abs_pitch_deg"] == pytest.approx(math.degrees(0.1), rel=rel)
    assert m["follower_2"]["max_abs_yaw_deg"] == pytest.approx(math.degrees(0.01), rel=rel)
    assert m["follower_3"]["max_abs_roll_deg"] == 0.0
    assert m["leader"]["within_tilt_limit"] is True


def test_tilt_limit_flag():
    states = north_flight()
    states[10, 3, 7] = math.radians(25.5)
    assert (
        compute_metrics(make_log(states))["vehicles"]["follower_3"]["within_tilt_limit"] is False
    )


# --------------------------------------------------------------------------- climbs
def test_climb_and_descent_segments():
    # 4 m/s from 10 s to 15 s (0 -> 20 m), hold, -4 m/s from 25 s to 30 s.
    k = 400
    t = np.arange(k) * DT
    rate = np.where((t >= 10 - T_SLACK) & (t < 15 - T_SLACK), 4.0, 0.0)
    rate -= np.where((t >= 25 - T_SLACK) & (t < 30 - T_SLACK), 4.0, 0.0)
    h = np.concatenate([[0.0], np.cumsum(rate[:-1] * DT)])  # exact Euler integral
    s = vehicle(np.zeros((k, 2)), np.zeros((k, 2)), h)
    s[:, 5] = -rate  # w down positive
    segs = climb_segments(t, s, ClimbRule(smooth_s=1.0, settle_s=5.0))
    assert [c["direction"] for c in segs] == ["climb", "descent"]
    up, down = segs
    assert up["cruise_rate"] == pytest.approx(4.0, abs=TOL["geometry_abs"])
    assert down["cruise_rate"] == pytest.approx(-4.0, abs=TOL["geometry_abs"])
    assert up["peak_rate"] == pytest.approx(4.0, abs=TOL["geometry_abs"])
    # The smoothed rate crosses 0.2 m/s less than half the 1 s window outside [10, 15].
    assert 9.5 <= up["start_s"] <= 10.0
    assert 14.9 <= up["end_s"] <= 15.5
    assert up["start_alt"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
    assert up["final_alt"] == pytest.approx(20.0, abs=TOL["geometry_abs"])
    assert up["settled_alt"] == pytest.approx(20.0, abs=TOL["geometry_abs"])
    assert down["settled_alt"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
    expected = (up["final_alt"] - up["start_alt"]) / (up["end_s"] - up["start_s"])
    assert up["mean_rate"] == pytest.approx(expected, rel=TOL["summary_stat_rel"])


def test_a_dip_in_a_slow_climb_does_not_split_it():
    # 0.45 m/s from 10 s to 40 s (Section 7.2's circle climb) with a 1 s dip to 0.
    k = 500
    t = np.arange(k) * DT
    rate = np.where((t >= 10 - T_SLACK) & (t < 40 - T_SLACK), 0.45, 0.0)
    rate[(t >= 20 - T_SLACK) & (t < 21 - T_SLACK)] = 0.0
    h = np.concatenate([[0.0], np.cumsum(rate[:-1] * DT)])
    s = vehicle(np.zeros((k, 2)), np.zeros((k, 2)), h)
    s[:, 5] = -rate
    (seg,) = climb_segments(t, s, ClimbRule(smooth_s=0.0, merge_gap_s=3.0))
    assert seg["start_s"] == pytest.approx(10.0)
    assert seg["end_s"] == pytest.approx(39.9)
    assert seg["cruise_rate"] == pytest.approx(0.45, abs=TOL["geometry_abs"])
    assert seg["final_alt"] == pytest.approx(h[399], abs=TOL["geometry_abs"])
    assert len(climb_segments(t, s, ClimbRule(smooth_s=0.0, merge_gap_s=0.5))) == 2


def test_short_or_small_climbs_are_not_segments():
    k = 200
    t = np.arange(k) * DT
    rate = 0.5 * np.sin(2 * math.pi * t / 1.5)  # oscillation, never 2 s of one sign
    s = vehicle(np.zeros((k, 2)), np.zeros((k, 2)), 0.0)
    s[:, 5] = -rate
    assert climb_segments(t, s, ClimbRule(smooth_s=0.0)) == []


# --------------------------------------------------------------------------- solver stats
def test_solver_stats_percentiles_on_a_known_list():
    times_us = [7.0, 1.0, 3.0, 10.0, 2.0, 5.0, 4.0, 9.0, 6.0, 8.0]
    stats = SolverStats("osqp")
    for n, us in enumerate(times_us):
        fallback = "previous" if n in (2, 5) else ("analytic" if n == 7 else None)
        status = "optimal" if fallback is None else "max_iterations"
        stats.record(us * 1e-6, status, fallback, n)
    s = solver_summary(stats)
    rel = TOL["summary_stat_rel"]
    # statistics.quantiles 'inclusive' is the linear interpolation (type 7) of NumPy.
    deciles = statistics.quantiles(times_us, n=10, method="inclusive")
    assert s["median_us"] == pytest.approx(statistics.median(times_us), rel=rel)
    assert s["p90_us"] == pytest.approx(deciles[8], rel=rel)
    assert s["p90_us"] == pytest.approx(9.1, rel=rel)
    assert s["max_us"] == pytest.approx(10.0, rel=rel)
    assert s["status_counts"] == {"max_iterations": 3, "optimal": 7}
    assert s["fallbacks"] == {"count": 3, "by_kind": {"analytic": 1, "previous": 2}}
    assert s["iterations"] == {"median": 4.5, "max": 9}
    assert s["n_solves"] == 10
    assert s["backend"] == "osqp"


def test_solver_stats_without_solves_are_null():
    s = solver_summary(SolverStats("analytic"))
    assert s["median_us"] is None
    assert s["p90_us"] is None
    assert s["max_us"] is None
    assert s["fallbacks"] == {"count": 0, "by_kind": {}}


# --------------------------------------------------------------------------- early exit, JSON
def _plain(value) -> bool:
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return value is None or type(value) in (str, int, float, bool)


def test_metrics_are_plain_json():
    stats = SolverStats("analytic", [1e-6, 2e-6], ["optimal"] * 2, [None] * 2, [0, 0])
    log = make_log(turn_flight(), stats=stats)
    log.meta = {"seed": np.int64(3), "weights": np.eye(2), "mode": "paper", "dt": np.float64(0.1)}
    m = compute_metrics(log)
    assert _plain(m)
    assert json.loads(json.dumps(m, allow_nan=False)) == m
    assert m["meta"] == {
        "seed": 3,
        "weights": [[1.0, 0.0], [0.0, 1.0]],
        "mode": "paper",
        "dt": 0.1,
    }
    for key in ("scenario", "solver", "sim_time_s", "wall_time_s", "exit_status"):
        assert key in m
    assert m["exit_status"] == "completed"
    assert m["sim_time_s"] == pytest.approx(49.9)


def test_early_exit_log_uses_the_finite_rows():
    states = turn_flight()
    states[-1, 2, 6:9] = np.nan  # the step that ended the run
    m = compute_metrics(make_log(states, status=ExitStatus.NON_FINITE))
    ref = compute_metrics(make_log(states[:-1]))
    assert m["exit_status"] == "non_finite"
    assert m["n_steps"] == len(states)
    assert m["n_valid_steps"] == len(states) - 1
    assert m["vehicles"] == ref["vehicles"]
    assert m["min_separation_m"] == ref["min_separation_m"]
    json.dumps(m, allow_nan=False)


def test_log_shorter_than_the_transient_has_null_straight_statistics():
    m = compute_metrics(make_log(north_flight(k=50)))  # 5 s < transient_s = 10 s
    f = m["vehicles"]["follower_1"]["formation_error_m"]
    assert f["rms_straight"] is None
    assert f["max_straight"] is None
    assert f["max_turn"] is None
    assert f["max"] == pytest.approx(0.0, abs=TOL["geometry_abs"])
    json.dumps(m, allow_nan=False)


def test_all_nan_log_yields_null_metrics():
    states = north_flight(k=3)
    states[:] = np.nan
    m = compute_metrics(make_log(states, status=ExitStatus.NON_FINITE))
    assert m["n_valid_steps"] == 0
    assert m["min_separation_m"] is None
    assert m["vehicles"]["follower_1"]["formation_error_m"]["rms"] is None
    json.dumps(m, allow_nan=False)


# --------------------------------------------------------------------------- validation
def test_compute_metrics_rejects_a_non_log():
    with pytest.raises(TypeError, match="log must be a SimulationLog, got dict"):
        compute_metrics({})


def test_compute_metrics_rejects_inconsistent_shapes():
    log = make_log(north_flight(k=20))
    log.controls = np.zeros((20, 4, 3))
    with pytest.raises(DimensionError, match=r"log.controls must have shape \(20, 4, 4\)"):
        compute_metrics(log)
    log = make_log(north_flight(k=20))
    log.states = log.states[..., :11]
    with pytest.raises(DimensionError, match=r"log.states must have shape \(any, any, 12\)"):
        compute_metrics(log)
    log = make_log(north_flight(k=20), names=("a", "b"))
    with pytest.raises(DimensionError, match=r"log.vehicle_names must name the 4 vehicles"):
        compute_metrics(log)


def test_compute_metrics_rejects_bad_options():
    log = make_log(north_flight(k=20))
    with pytest.raises(TypeError, match="straight_rule must be a SegmentRule or None, got dict"):
        compute_metrics(log, straight_rule={})
    with pytest.raises(TypeError, match="climb_rule must be a ClimbRule or None, got int"):
        compute_metrics(log, climb_rule=1)
    with pytest.raises(ValueError, match=r"heading_min_speed must be > 0, got 0.0"):
        compute_metrics(log, heading_min_speed=0.0)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"turn_threshold_deg": 0.0}, ValueError, "turn_threshold_deg must be > 0, got 0.0"),
        ({"turn_threshold_deg": 400.0}, ValueError, "turn_threshold_deg must be <= 360, got 400"),
        ({"before_s": -1.0}, ValueError, "before_s must be >= 0, got -1.0"),
        ({"after_s": "8"}, TypeError, "after_s must be a real number, got str"),
        ({"transient_s": math.inf}, ValueError, "transient_s must be finite, got inf"),
    ],
)
def test_segment_rule_validation(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        SegmentRule(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate_threshold": 0.0}, "rate_threshold must be > 0, got 0.0"),
        ({"min_duration_s": -2.0}, "min_duration_s must be > 0, got -2.0"),
        ({"smooth_s": -1.0}, "smooth_s must be >= 0, got -1.0"),
        ({"settle_s": -1.0}, "settle_s must be >= 0, got -1.0"),
        ({"min_change_m": -1.0}, "min_change_m must be >= 0, got -1.0"),
        ({"merge_gap_s": -1.0}, "merge_gap_s must be >= 0, got -1.0"),
    ],
)
def test_climb_rule_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ClimbRule(**kwargs)


def test_array_helpers_validate_their_inputs():
    with pytest.raises(DimensionError, match=r"states must have shape \(\.\.\., 12\)"):
        inertial_velocities(np.zeros((3, 11)))
    with pytest.raises(DimensionError, match="offsets must have one row per follower"):
        formation_errors(north_flight(k=5), OFFSETS[:2])
    with pytest.raises(DimensionError, match="at least one step of two vehicles"):
        min_separation(north_flight(k=5)[:, :1])
    with pytest.raises(DimensionError, match=r"mask must have shape \(2,\) to match t"):
        intervals([0.0, 1.0], [True])
    with pytest.raises(DimensionError, match=r"headings must have shape \(3,\)"):
        phases([0.0, 1.0, 2.0], [0.0, 0.0])
    with pytest.raises(TypeError, match="rule must be a SegmentRule or None, got str"):
        phases([0.0], [0.0], "straight")
    with pytest.raises(TypeError, match="stats must be a SolverStats, got list"):
        solver_summary([])


@given(
    values=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=40),
    noise=st.lists(st.floats(-1.0, 1.0), min_size=40, max_size=40),
)
def test_first_peak_is_the_first_sample_tied_with_the_largest(values, noise):
    # A series with round-off on its samples: the peak reported is the first sample
    # within TIE_REL of the largest, whatever the round-off ranks last.
    v = np.array(values)
    v = v + 1e-3 * TIE_REL * np.abs(v) * np.array(noise[: len(v)])
    k = first_peak(v)
    top = v.max()
    tied = v >= top - max(TIE_REL * abs(top), TIE_ABS)
    assert tied[k]
    assert not tied[:k].any()
    assert first_peak(np.array([2.0, 7.0, 7.0 + 1e-12, 7.0])) == 1
    assert first_peak(np.array([1.0, np.nan, 3.0])) == 1  # as numpy.argmax: NaN first
    assert first_peak(np.array([4e-13, 1e-12, 0.0])) == 0  # round-off alone: the first
