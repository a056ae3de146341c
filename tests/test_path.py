"""The filleted route of the leader's carrot."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl.path import Route
from formctl.references import WaypointReference


def test_sharp_route_is_the_polyline():
    r = Route([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]])
    assert r.length == pytest.approx(15.0)
    np.testing.assert_allclose(r.vertex_s, [0.0, 10.0, 15.0])
    pos, tan = r.evaluate(np.array([5.0, 12.0, 99.0]))
    np.testing.assert_allclose(pos, [[5.0, 0.0], [10.0, 2.0], [10.0, 5.0]])
    np.testing.assert_allclose(tan, [[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_fillet_is_the_tangent_circle(sign):
    # A 90 deg turn (left for +1, right for -1) with radius 3: the arc has
    # length 3 pi / 2, its centre is 3 m inside the corner on both legs.
    R = 3.0
    r = Route([[0.0, 0.0], [10.0, 0.0], [10.0, sign * 10.0]], turn_radius=R)
    assert r.length == pytest.approx(2 * (10.0 - R) + R * np.pi / 2)
    centre = np.array([10.0 - R, sign * R])
    s = np.linspace(10.0 - R, 10.0 - R + R * np.pi / 2, 25)
    pos, tan = r.evaluate(s)
    np.testing.assert_allclose(np.linalg.norm(pos - centre, axis=1), R, rtol=TOL["roundoff_rel"])
    # Tangent perpendicular to the radius, unit length, continuous at the joints.
    roundoff = TOL["roundoff_abs"]
    np.testing.assert_allclose(np.einsum("ij,ij->i", pos - centre, tan), 0.0, atol=roundoff)
    np.testing.assert_allclose(np.linalg.norm(tan, axis=1), 1.0, rtol=TOL["roundoff_rel"])
    np.testing.assert_allclose(tan[0], [1.0, 0.0], atol=roundoff)
    np.testing.assert_allclose(tan[-1], [0.0, sign], atol=roundoff)
    # The waypoint is reached at the arc midpoint, the route's closest point to it.
    mid, _ = r.evaluate(np.array([r.vertex_s[1]]))
    assert np.linalg.norm(mid[0] - [10.0, 0.0]) == pytest.approx(R * (np.sqrt(2) - 1))


@given(
    st.lists(
        st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=2, max_size=6, unique=True
    ),
    st.floats(0.0, 20.0),
)
def test_route_is_continuous_with_unit_tangents(points, radius):
    pts = np.array(points)
    if np.any(np.linalg.norm(np.diff(pts, axis=0), axis=1) < 1e-3):
        return
    r = Route(pts, turn_radius=radius)
    s = np.linspace(0.0, r.length, 2001)
    pos, tan = r.evaluate(s)
    # Any route of up to 6 points 100 m across, fillets of any radius: round-off
    # of positions up to ~1e2 m along legs and arcs (measured 1.4e-14 at the end
    # points, 3e-16 on the tangents); 1e-9 for every draw hypothesis may find, and
    # a wrong fillet or leg is off by millimetres at least.
    np.testing.assert_allclose(np.linalg.norm(tan, axis=1), 1.0, rtol=1e-9)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    # Arc-length parameterisation: consecutive samples are ds apart (chords <= arcs).
    slack = TOL["limit_slack"]
    assert np.all(step <= np.diff(s) * (1 + slack) + slack)
    np.testing.assert_allclose(pos[0], pts[0], atol=1e-9)
    np.testing.assert_allclose(pos[-1], pts[-1], atol=1e-9)


def test_fillet_shrinks_to_fit_short_legs():
    r = Route([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]], turn_radius=10.0)
    # The tangent points stop half-way along each 2 m leg: radius 1.
    assert r.length == pytest.approx(1.0 + 1.0 + np.pi / 2)


def test_route_validation():
    with pytest.raises(ValueError, match="vertices 0 and 1 coincide"):
        Route([[0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r"turn_radius must be >= 0, got -1.0"):
        Route([[0.0, 0.0], [1.0, 0.0]], turn_radius=-1.0)


def test_carrot_on_a_filleted_route_turns_at_v_over_r():
    wp = WaypointReference(
        [[50.0, 0.0], [50.0, 50.0]],
        5.0,
        horizon=20,
        dt=0.1,
        turn_radius=10.0,
        max_lead=50.0,
        acceleration=None,
    )
    headings = []
    ref = wp.step([0.0, 0.0])
    while ref[0, 2:4].any():  # until the carrot stops at the last waypoint
        headings.append(np.arctan2(ref[0, 3], ref[0, 2]))
        ref = wp.step(wp.carrot)
    rate = np.abs(np.diff(np.unwrap(headings))) / 0.1
    # Turning at v / R on the arcs: measured 2e-15 off, where a wrong radius or
    # speed is off by percent.
    assert rate.max() == pytest.approx(5.0 / 10.0, rel=1e-6)
    speeds = np.hypot(*ref[:-1, 2:4].T)
    np.testing.assert_allclose(speeds[speeds > 0], 5.0)
    assert wp.passed[:1] == (0,)


@pytest.mark.parametrize("radius", [0.0, 3.0])
def test_at_is_evaluate_in_floats(radius):
    """Route.at (one point, floats) gives what Route.evaluate gives, ends and corners too."""
    r = Route([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 4.0], [5.0, -20.0]], radius)
    s = np.concatenate([[-1.0, 0.0, r.length, r.length + 1.0], r.vertex_s, r._start])
    s = np.concatenate([s, np.random.default_rng(0).uniform(0.0, r.length, 200)])
    pos, tangent = r.evaluate(s)
    got = np.array([r.at(float(v)) for v in s])
    np.testing.assert_allclose(got[:, :2], pos, rtol=0, atol=TOL["roundoff_abs"])
    np.testing.assert_allclose(got[:, 2:], tangent, rtol=0, atol=TOL["repeat_abs"])


@pytest.mark.parametrize("acceleration", [None, 1.0])
@pytest.mark.parametrize("radius", [0.0, 3.0])
def test_the_carrot_horizon_rolled_on_is_the_path_at_its_times(acceleration, radius):
    """The horizon the carrot reuses from the step before (and its newest point, in
    floats) is the schedule evaluated afresh at tau + k dt, to round-off, through
    starts, lead-limited waits, corners and the end of the route."""
    wp = WaypointReference(
        [[20.0, 0.0], [20.0, 20.0], [0.0, 5.0], [3.0, -2.0]],
        3.0,
        horizon=20,
        dt=0.1,
        turn_radius=radius,
        acceleration=acceleration,
    )
    p = np.zeros(2)
    rolled = 0
    for k in range(400):
        before = wp._last_path
        ref = wp.step(p)
        rolled += before is not None and wp._tau == before[0] + wp.dt
        pos, vel = wp._path(wp._tau + wp._t)
        # "To round-off": positions on a route 20 m across, at times tau + k dt
        # accumulated over 400 steps (measured 8.5e-14); a reuse shifted by one
        # step is off by v dt = 0.3 m.
        np.testing.assert_allclose(ref[:, :2], pos, rtol=0, atol=1e-11)
        np.testing.assert_allclose(ref[:, 2:4], vel, rtol=0, atol=1e-11)
        p = p + 0.1 * ref[0, 2:4] * (0.5 if k < 50 else 1.0)  # falls behind, then keeps up
    assert rolled > 200
