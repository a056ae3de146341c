"""Formation geometry, Eqs. (30)-(36), against hand computations and the printed formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl.exceptions import DimensionError, NonFiniteError
from formctl.formation import (
    FormationPattern,
    desired_positions,
    formation_offsets,
    heading,
    headings,
)

GEOM = TOL["geometry_abs"]
RIGHT = FormationPattern.custom([[0.0, 5.0]], "right")  # one slot 5 m to the right
BEHIND_RIGHT = FormationPattern.custom([[-5.0, 5.0]], "behind-right")


def eq35_literal(rho: np.ndarray, theta: float) -> np.ndarray:
    """Eq. (35) as printed: row vector [rho_par, rho_perp] times R_V2I of Eq. (32)."""
    R_V2I = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]])
    return rho @ R_V2I


def eq33_arccos(vx: float, vy: float) -> float:
    """Eq. (33) exactly as printed."""
    return math.acos(vx / math.hypot(vx, vy))


# --- heading -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("v", "deg"),
    [((1, 0), 0.0), ((0, 1), 90.0), ((-1, 0), 180.0), ((0, -1), -90.0), ((-1, -1), -135.0)],
)
def test_heading_is_angle_from_north_toward_east(v, deg):
    assert heading(*v) == pytest.approx(math.radians(deg), abs=GEOM)


def test_headings_vectorised_equals_scalar(rng):
    v = rng.normal(size=(4, 5, 2))
    expected = np.array([[heading(*row) for row in block] for block in v])
    np.testing.assert_allclose(headings(v), expected, atol=GEOM)


def test_north_flying_right_slot_is_east():
    off = formation_offsets(RIGHT, heading(3.0, 0.0))
    np.testing.assert_allclose(off, [[0.0, 5.0]], atol=GEOM)


def test_west_flying_right_follower_is_north():
    off = formation_offsets(RIGHT, heading(0.0, -3.0))
    np.testing.assert_allclose(off, [[5.0, 0.0]], atol=GEOM)


def test_south_west_flying_by_hand():
    # Facing south-west, "behind" is north-east and "right" is north-west; 5 m of each
    # adds to 5*sqrt(2) m due north.
    off = formation_offsets(BEHIND_RIGHT, heading(-2.0, -2.0))
    np.testing.assert_allclose(off, [[5.0 * math.sqrt(2.0), 0.0]], atol=GEOM)


def test_printed_arccos_would_mirror_the_formation():
    vx, vy = 0.0, -3.0  # flying west
    assert eq33_arccos(vx, vy) == pytest.approx(math.pi / 2)  # arccos says: east
    wrong = formation_offsets(RIGHT, eq33_arccos(vx, vy))
    right = formation_offsets(RIGHT, heading(vx, vy))
    np.testing.assert_allclose(wrong, [[-5.0, 0.0]], atol=GEOM)  # the left-hand side
    np.testing.assert_allclose(right, [[5.0, 0.0]], atol=GEOM)
    # The printed formula is right only while v_y >= 0 (no westward component).
    assert eq33_arccos(1.0, 2.0) == pytest.approx(heading(1.0, 2.0))


@given(
    theta=st.floats(-4 * math.pi, 4 * math.pi),
    rho=st.lists(st.floats(-100, 100), min_size=2, max_size=2),
)
def test_offsets_match_printed_eq35(theta, rho):
    rho = np.array(rho)
    if np.hypot(*rho) < 1e-3:
        rho = rho + 1.0
    pattern = FormationPattern.custom([rho])
    np.testing.assert_allclose(
        formation_offsets(pattern, theta)[0], eq35_literal(rho, theta), atol=GEOM
    )


@given(theta=st.floats(-math.pi, math.pi), spacing=st.floats(0.5, 50.0))
def test_rotation_preserves_all_distances(theta, spacing):
    pattern = FormationPattern.diamond(spacing)
    off = formation_offsets(pattern, theta)
    np.testing.assert_allclose(
        np.hypot(off[:, 0], off[:, 1]), np.hypot(*pattern.offsets.T), atol=GEOM
    )
    gaps = np.linalg.norm(off[:, None] - off[None], axis=-1)
    gaps0 = np.linalg.norm(pattern.offsets[:, None] - pattern.offsets[None], axis=-1)
    np.testing.assert_allclose(gaps, gaps0, atol=GEOM)


@given(vx=st.floats(-20, 20), vy=st.floats(-20, 20))
def test_offsets_project_back_onto_velocity_frame(vx, vy):
    if math.hypot(vx, vy) < 1e-3:
        vx = 1.0
    pattern = FormationPattern.triangle(4.0)
    off = formation_offsets(pattern, heading(vx, vy))
    along = np.array([vx, vy]) / math.hypot(vx, vy)
    right = np.array([-along[1], along[0]])  # rotate +90 deg toward east: NED right-hand
    np.testing.assert_allclose(off @ along, pattern.offsets[:, 0], atol=GEOM)
    np.testing.assert_allclose(off @ right, pattern.offsets[:, 1], atol=GEOM)


def test_offsets_vectorised_over_headings(rng):
    theta = rng.uniform(-math.pi, math.pi, size=(3, 4))
    pattern = FormationPattern.triangle()
    off = formation_offsets(pattern, theta)
    assert off.shape == (3, 3, 4, 2)
    for idx in np.ndindex(theta.shape):
        for f in range(3):
            np.testing.assert_allclose(
                off[(f, *idx)], eq35_literal(pattern.offsets[f], theta[idx]), atol=GEOM
            )


def test_desired_positions_eq36_at_every_point(rng):
    leader = rng.normal(scale=30.0, size=(11, 2))
    theta = rng.uniform(-math.pi, math.pi, size=11)
    pattern = FormationPattern.triangle(5.0)
    r = desired_positions(leader, theta, pattern)
    assert r.shape == (3, 11, 2)
    for k in range(11):
        for f in range(3):
            expected = leader[k] + eq35_literal(pattern.offsets[f], theta[k])
            np.testing.assert_allclose(r[f, k], expected, atol=GEOM)


def test_desired_positions_scalar_heading_broadcasts():
    leader = np.array([[0.0, 0.0], [0.0, -1.0], [0.0, -2.0]])  # flying west
    r = desired_positions(leader, heading(0.0, -10.0), FormationPattern.triangle(5.0))
    # Follower 1 (behind) is east of the leader; follower 3 (right) north-east.
    np.testing.assert_allclose(r[0], leader + np.array([0.0, 5.0]), atol=GEOM)
    np.testing.assert_allclose(r[2], leader + np.array([5.0, 5.0]), atol=GEOM)
    np.testing.assert_allclose(r[1], leader + np.array([-5.0, 5.0]), atol=GEOM)


# --- patterns ------------------------------------------------------------------------


def test_triangle_geometry():
    p = FormationPattern.triangle(4.0)
    assert p.name == "triangle"
    assert p.n_followers == 3
    np.testing.assert_array_equal(p.offsets[:, 0], [-4.0, -4.0, -4.0])  # one base line behind
    assert p.offsets[0, 1] == 0.0  # follower 1 in the middle
    assert p.offsets[1, 1] < 0.0 < p.offsets[2, 1]  # follower 2 left, 3 right
    assert p.min_separation == pytest.approx(4.0)
    # Flying north, the right-hand follower (3) is east of the middle one.
    off = formation_offsets(p, 0.0)
    assert off[2, 1] > off[0, 1] > off[1, 1]


def test_line_trail_and_abreast():
    trail = FormationPattern.line(3, 2.0)
    np.testing.assert_array_equal(trail.offsets, [[-2, 0], [-4, 0], [-6, 0]])
    abreast = FormationPattern.line(4, 2.0, abreast=True)
    np.testing.assert_array_equal(abreast.offsets, [[0, -2], [0, 2], [0, -4], [0, 4]])
    assert trail.min_separation == abreast.min_separation == pytest.approx(2.0)


def test_v_shape_arms_at_45_degrees():
    v = FormationPattern.v_shape(4, 3.0)
    np.testing.assert_array_equal(v.offsets, [[-3, -3], [-3, 3], [-6, -6], [-6, 6]])
    np.testing.assert_allclose(np.abs(v.offsets[:, 1]), -v.offsets[:, 0])
    assert v.min_separation == pytest.approx(3.0 * math.sqrt(2.0))


def test_diamond_geometry():
    d = FormationPattern.diamond(2.0)
    np.testing.assert_array_equal(d.offsets, [[-2, -2], [-2, 2], [-4, 0]])
    assert d.min_separation == pytest.approx(2.0 * math.sqrt(2.0))


def test_pattern_is_frozen_and_comparable():
    p = FormationPattern.triangle()
    with pytest.raises(ValueError, match="read-only"):
        p.offsets[0, 0] = 1.0
    assert p == FormationPattern.triangle()
    assert hash(p) == hash(FormationPattern.triangle())
    assert p != FormationPattern.triangle(6.0)
    source = np.array([[-1.0, 0.0]])
    q = FormationPattern.custom(source)
    source[0, 0] = 7.0
    assert q.offsets[0, 0] == -1.0  # a copy, not a view


# --- validation ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("offsets", "exc", "match"),
    [
        ([1.0, 2.0], DimensionError, r"offsets must have shape \(any, 2\)"),
        ([[1.0, 2.0, 3.0]], DimensionError, r"offsets must have shape \(any, 2\)"),
        (np.zeros((0, 2)), DimensionError, "at least one follower"),
        ([[np.nan, 1.0]], NonFiniteError, "offsets must be finite"),
        ([[-1.0, 0.0], [0.0, 0.0]], ValueError, r"off the leader; follower 2 is at \[0.0, 0.0\]"),
        ([[-1.0, 0.0], [-1.0, 1.0], [-1.0, 0.0]], ValueError, "followers 1 and 3 are 0 m apart"),
        ("abc", TypeError, "offsets must be a real numeric array"),
    ],
)
def test_pattern_validation(offsets, exc, match):
    with pytest.raises(exc, match=match):
        FormationPattern.custom(offsets)


def test_pattern_name_validation():
    with pytest.raises(TypeError, match="name must be a string, got int"):
        FormationPattern.custom([[-1.0, 0.0]], 3)
    with pytest.raises(ValueError, match="name must be a non-empty string"):
        FormationPattern.custom([[-1.0, 0.0]], "")


@pytest.mark.parametrize(
    ("build", "exc", "match"),
    [
        (lambda: FormationPattern.triangle(0.0), ValueError, "spacing must be > 0, got 0.0"),
        (lambda: FormationPattern.triangle(-1), ValueError, "spacing must be > 0, got -1.0"),
        (lambda: FormationPattern.diamond(math.inf), NonFiniteError, "spacing must be finite"),
        (lambda: FormationPattern.line(0, 1.0), ValueError, "n must be >= 1, got 0"),
        (lambda: FormationPattern.line(2.5, 1.0), TypeError, "n must be an integer, got float"),
        (lambda: FormationPattern.v_shape(True, 1.0), TypeError, "n must be an integer, got bool"),
        (lambda: FormationPattern.v_shape(2, "1"), TypeError, "spacing must be a real number"),
    ],
)
def test_constructor_validation(build, exc, match):
    with pytest.raises(exc, match=match):
        build()


def test_function_validation():
    p = FormationPattern.triangle()
    with pytest.raises(TypeError, match="pattern must be a FormationPattern, got list"):
        formation_offsets([[-1.0, 0.0]], 0.0)
    with pytest.raises(NonFiniteError, match="heading must be finite"):
        formation_offsets(p, [0.0, np.nan])
    with pytest.raises(DimensionError, match=r"leader_positions must have shape \(any, 2\)"):
        desired_positions(np.zeros((3, 3)), 0.0, p)
    with pytest.raises(DimensionError, match=r"headings must be a scalar or have shape \(3,\)"):
        desired_positions(np.zeros((3, 2)), np.zeros(4), p)
    with pytest.raises(TypeError, match="pattern must be a FormationPattern, got NoneType"):
        desired_positions(np.zeros((3, 2)), 0.0, None)
    with pytest.raises(DimensionError, match=r"velocities must have shape \(\.\.\., 2\)"):
        headings(np.zeros((4, 3)))
    with pytest.raises(DimensionError, match=r"velocities must have shape \(\.\.\., 2\)"):
        headings(1.0)
    with pytest.raises(DimensionError, match=r"vx must have shape \(\)"):
        heading([1.0, 2.0], 0.0)
    with pytest.raises(NonFiniteError, match="vy must be finite"):
        heading(1.0, math.nan)
    with pytest.raises(TypeError, match="vx must be a real numeric array, got str"):
        heading("north", 0.0)


@pytest.mark.parametrize("bad", ["positions", "headings"])
def test_desired_positions_of_the_loop_are_eq_36_and_refuse_nan(bad):
    """The leader's arrays (float, one heading per point) take the complex-number kernel:
    the leader plus formation_offsets, and a NaN in either input is still refused."""
    rng = np.random.default_rng(2)
    p = FormationPattern.triangle(5.0)
    r, th = 100.0 * rng.normal(size=(21, 2)), rng.uniform(-4.0, 4.0, 21)
    out = desired_positions(r[:, :2], th, p)
    expected = r[None] + formation_offsets(p, th)
    np.testing.assert_allclose(out, expected, rtol=0, atol=TOL["roundoff_abs"])
    if bad == "positions":
        r[3, 1] = np.nan
    else:
        th[5] = np.nan
    with pytest.raises(
        NonFiniteError,
        match=f"{'leader_positions' if bad == 'positions' else 'headings'} must be finite",
    ):
        desired_positions(r, th, p)
