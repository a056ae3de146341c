"""A planar route through waypoints, with optional circular fillets at the corners.

The leader's carrot (:class:`formctl.references.WaypointReference`) moves
along this route.  With ``turn_radius = 0`` the route is the polyline of the
paper (Section 6.2); with ``turn_radius = R > 0`` every corner is replaced by
the circular arc of radius ``R`` tangent to both legs, so the route's heading
turns at ``v / R`` instead of instantly.  A formation turns rigidly with its
leader (eqs. 30-36), so the heading rate is what sets the followers' extra
acceleration in a turn: a slot at distance ``rho`` from the arc's centre needs
``(v/R)^2 rho``.  An arc that would not fit between two corners is shrunk to
fit (its tangent points at most half-way along each leg).

The route is parameterised by arc length ``s`` [m]; waypoint ``i`` is
*reached* at the arc's midpoint, the route's closest point to it.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_scalar

__all__ = ["Route"]

_STRAIGHT = 1e-9  # turn angle [rad] below which a corner needs no arc
_MIN_RADIUS = 1e-6  # fillet radius [m] below which a corner stays sharp


class Route:
    """Polyline ``vertices[0] -> vertices[1] -> ...`` with fillets of radius ``turn_radius``.

    Parameters
    ----------
    vertices : array_like, shape (K, 2)
        Route start followed by the waypoints [m]; consecutive vertices
        must differ.  A single vertex is a route of length 0.
    turn_radius : float, default 0
        Fillet radius [m] at every interior vertex (0: sharp corners).

    Attributes
    ----------
    length : float
        Total arc length [m].
    vertex_s : numpy.ndarray, shape (K,)
        Arc length at which each vertex is reached (0 for the start, the
        arc midpoint for a filleted corner, the end for the last vertex).
    corner_turn : numpy.ndarray, shape (K,)
        Signed turn of the route at each vertex [rad] (0 at both ends;
        positive to the right, as a heading measured from north to east).
    corner_arc : numpy.ndarray of bool, shape (K,)
        Whether an arc rounds the vertex (a sharp corner otherwise).

    Examples
    --------
    >>> r = Route([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]], turn_radius=2.0)
    >>> round(r.length, 6)  # two 8 m legs and a quarter circle of radius 2
    19.141593
    >>> pos, tangent = r.evaluate(np.array([r.vertex_s[1]]))
    >>> np.round(pos, 6).tolist(), np.round(tangent, 6).tolist()
    ([[9.414214, 0.585786]], [[0.707107, 0.707107]])
    """

    def __init__(self, vertices: ArrayLike, turn_radius: float = 0.0) -> None:
        v = as_array("vertices", vertices, shape=(None, 2))
        if v.shape[0] < 1:
            raise ValueError("vertices must hold at least one point, got none")
        R = as_positive_scalar("turn_radius", turn_radius, allow_zero=True)
        delta = np.diff(v, axis=0)
        legs = np.linalg.norm(delta, axis=1)
        if np.any(legs <= 0):
            i = int(np.argmax(legs <= 0))
            raise ValueError(f"vertices {i} and {i + 1} coincide")
        unit = delta / legs[:, None]
        k = v.shape[0]
        # Tangent distance of each interior corner, shrunk to half the shorter leg.
        trim = np.zeros(k)
        for i in range(1, k - 1):
            a, b = unit[i - 1], unit[i]
            turn = float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))  # signed angle a -> b
            if R == 0 or abs(turn) < _STRAIGHT:
                continue
            d = min(R * np.tan(abs(turn) / 2), 0.5 * legs[i - 1], 0.5 * legs[i])
            # A (near) U-turn or a (near) zero radius leaves no room for an arc.
            if d / np.tan(abs(turn) / 2) > _MIN_RADIUS:
                trim[i] = d
        # Segments: line, then arc, alternating; kinds 0 = line, 1 = arc.
        seg_kind: list[int] = []
        seg_len: list[float] = []
        seg_data: list[tuple[Any, ...]] = []
        vertex_s = np.zeros(k)
        s = 0.0
        for i in range(k - 1):
            start = v[i] + unit[i] * trim[i]
            line = legs[i] - trim[i] - trim[i + 1]
            seg_kind.append(0)
            seg_len.append(line)
            seg_data.append((start, unit[i]))
            s += line
            if i + 1 < k - 1 and trim[i + 1] > 0:
                a, b = unit[i], unit[i + 1]
                turn = float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))
                radius = trim[i + 1] / np.tan(abs(turn) / 2)
                sign = np.sign(turn)
                t_in = v[i + 1] - a * trim[i + 1]
                centre = t_in + sign * radius * np.array([-a[1], a[0]])
                arc = radius * abs(turn)
                seg_kind.append(1)
                seg_len.append(arc)
                seg_data.append((centre, t_in - centre, sign / radius, a))
                vertex_s[i + 1] = s + arc / 2
                s += arc
            else:
                vertex_s[i + 1] = s
        self.vertices = v
        self.turn_radius = R
        self.length = float(s)
        self.vertex_s = vertex_s
        # Signed turn at each vertex (0 at the ends) and whether an arc rounds it.
        turns = np.zeros(k)
        for i in range(1, k - 1):
            a, b = unit[i - 1], unit[i]
            turns[i] = float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))
        self.corner_turn = turns
        self.corner_arc = trim > 0
        if not seg_kind:  # one vertex: a zero-length line that stays there
            seg_kind, seg_len, seg_data = [0], [0.0], [(v[0], np.zeros(2))]
        # Per-segment parameters as arrays, so evaluate() needs no loop:
        # lines use (origin, direction); arcs (centre, start radius, curvature,
        # start tangent).
        n_seg = len(seg_kind)
        self._is_arc = np.array(seg_kind, dtype=bool)
        self._start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
        self._len = np.array(seg_len)
        self._origin = np.zeros((n_seg, 2))
        self._dir = np.zeros((n_seg, 2))
        self._r0 = np.zeros((n_seg, 2))
        self._curv = np.zeros(n_seg)
        for j, data in enumerate(seg_data):
            if seg_kind[j]:
                self._origin[j], self._r0[j], self._curv[j], self._dir[j] = data
            else:
                self._origin[j], self._dir[j] = data
        # evaluate() runs every control step on a handful of points, where each
        # NumPy call costs more than its arithmetic: one gather from this table
        # replaces eight, and the quarter-turned vectors are stored, not rebuilt.
        self._table = np.column_stack(
            (
                self._start,
                self._len,
                self._curv,
                self._is_arc,
                self._origin,
                self._dir,
                -self._dir[:, 1],
                self._dir[:, 0],
                self._r0,
                -self._r0[:, 1],
                self._r0[:, 0],
            )
        )
        self._last_segment = n_seg - 1
        # The same table as Python floats, for at().
        self._start_list = self._start.tolist()
        self._rows = self._table.tolist()

    def evaluate(self, s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Positions and unit tangents of the route at some arc lengths.

        Parameters
        ----------
        s : array_like, shape (M,)
            Arc lengths [m], clipped to ``[0, length]``.

        Returns
        -------
        positions : numpy.ndarray, shape (M, 2)
            Points of the route [m].
        tangents : numpy.ndarray, shape (M, 2)
            Unit tangents (direction of travel) there.
        """
        # np.minimum/np.maximum rather than np.clip: the same values, without
        # np.clip's per-call Python overhead (it dominates on 21 points).
        s = np.minimum(np.maximum(np.asarray(s, dtype=float), 0.0), self.length)
        j = np.searchsorted(self._start, s, side="right") - 1
        j = np.minimum(np.maximum(j, 0), self._last_segment)
        seg = self._table[j]
        local = np.minimum(s - seg[:, 0], seg[:, 1])
        ang = seg[:, 2] * local  # signed rotation from an arc's start (0 on lines)
        c, sn = np.cos(ang)[:, None], np.sin(ang)[:, None]
        origin, d = seg[:, 4:6], seg[:, 6:8]
        tan = c * d + sn * seg[:, 8:10]
        arc = origin + c * seg[:, 10:12] + sn * seg[:, 12:14]
        line = origin + d * local[:, None]
        pos = np.where(seg[:, 3:4] != 0.0, arc, line)
        return pos, tan

    def at(self, s: float) -> tuple[float, float, float, float]:
        """:meth:`evaluate` at one arc length, in floats.

        The same operations in floats, for the one point per control step the
        leader's carrot needs (``tests/test_path.py`` checks the two agree).

        Parameters
        ----------
        s : float
            Arc length [m], clipped to ``[0, length]``.

        Returns
        -------
        (x, y, t_x, t_y) : tuple of float
            The point [m] and the unit tangent there.
        """
        s = min(max(s, 0.0), self.length)
        j = min(max(bisect.bisect_right(self._start_list, s) - 1, 0), self._last_segment)
        start, size, curv, is_arc, ox, oy, dx, dy, nx, ny, rx, ry, qx, qy = self._rows[j]
        local = min(s - start, size)
        ang = curv * local
        c, sn = math.cos(ang), math.sin(ang)
        if is_arc:
            x, y = ox + c * rx + sn * qx, oy + c * ry + sn * qy
        else:
            x, y = ox + dx * local, oy + dy * local
        return x, y, c * dx + sn * nx, c * dy + sn * ny
