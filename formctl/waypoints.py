"""The leader's horizontal reference: its route through the waypoints (Section 6.2).

:class:`WaypointReference` feeds the leader's horizontal QP (Eq. (45),
``Q = I_8``) with rows of the normalised state of Eq. (43),
``[x, y, u, v, 0, 0, 0, 0]`` over the MPC horizon ``k = 0..N``; ``u, v`` are
the north and east velocities [m/s] (the models of eqs. 13 and 44 hold in the
yaw frame, :mod:`formctl.yawframe`).  The route itself, straight legs with an
arc at each corner, is :class:`formctl.path.Route`.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from .exceptions import DimensionError
from .path import Route

__all__ = [
    "DEFAULT_ACCELERATION",
    "DEFAULT_ARRIVAL_RADIUS",
    "DEFAULT_MAX_LEAD",
    "DEFAULT_SWITCH_RADIUS",
    "REFERENCE_MODES",
    "WaypointReference",
]

#: ``d_2`` [m]: the active waypoint advances when the vehicle is closer (Section
#: 6.2; no value given).  Four times the 0.5 m a vehicle covers per 0.1 s step
#: at 5 m/s, so a pass cannot be missed between samples, and well below the
#: spacing of the waypoints of Fig. 12.
DEFAULT_SWITCH_RADIUS = 2.0
#: ``d_1`` [m]: arrival radius at the last waypoint (Section 6.2; no value
#: given).  A hover-hold accuracy a position MPC reaches easily.
DEFAULT_ARRIVAL_RADIUS = 0.5
#: How far [m] the carrot may run ahead of the vehicle before it waits.
#: About 1 s of flight at 5 m/s.  A carrot that carries its own velocity is
#: tracked in straight flight with no steady lag, so the limit acts only in
#: transients: the start from rest, turns, gusts.
DEFAULT_MAX_LEAD = 5.0

#: Acceleration [m/s^2] of the carrot along the route (not in the paper): it
#: starts from rest, changes speed between legs, stops at the last waypoint and
#: at sharp reversals at this rate.  About 6 deg of tilt, so a leader asked for
#: it keeps most of its tilt for the route's corners; 4 m/s is reached in 4 s
#: over 8 m.
DEFAULT_ACCELERATION = 1.0
#: Sharp (arc-less) corners turning by more than this [rad] are a reversal: the
#: carrot stops there and sets off again, instead of reversing at full speed.
_REVERSAL_TURN = math.pi / 2
#: Arc-length step [m] of the carrot's speed profile.
_PROFILE_STEP = 0.05

#: Reference laws of :class:`WaypointReference`.
REFERENCE_MODES = ("carrot", "setpoint")

#: Consecutive waypoints closer than this [m] would make a leg of no direction.
_COINCIDENT = 1e-6


def _position(value: ArrayLike) -> NDArray[np.float64]:
    """A finite ``[x, y]`` (2,); the leader's own float array (every step) as it is."""
    if (
        type(value) is np.ndarray
        and value.shape == (2,)
        and value.dtype == np.float64
        and math.isfinite(float(value[0]) + float(value[1]))
    ):
        return value
    return as_array("position", value, shape=(2,))


# --- vertical: Table 3 and Eq. (39) ---------------------------------------------------


class WaypointReference:
    """The leader's horizontal reference from a list of waypoints (Section 6.2, Fig. 10).

    Two modes:

    ``"carrot"`` (default)
        A reference point (the carrot) travels along the polyline *start ->
        waypoint 0 -> waypoint 1 -> ...* at the cruise speed of each leg, one
        control step per call; the start is the vehicle's position at the
        first :meth:`step`.  The horizon rows are the carrot advanced
        ``k dt`` further at cruise speed, turning the corner into the next leg
        when it gets there and stopping at the last waypoint.  Velocity rows
        are the cruise speed along the leg the point is on (zero at the last
        waypoint).  The carrot does not run more than ``max_lead`` ahead of
        the vehicle: once farther away it waits, moving on only where that does
        not take it farther (so a vehicle that overshot it never stalls it).
        A waypoint counts as passed when the *carrot* reaches it: the carrot
        lies on the path by construction, whereas the vehicle cuts corners and
        may never come within ``d2`` of a waypoint.
    ``"setpoint"``
        The paper-literal rule: the reference is the active waypoint itself
        with zero velocity at every horizon step; the active waypoint advances
        when the vehicle is within ``switch_radius`` (``d2``) of it.  With the
        weights of Eq. (45) the first move demands a tilt of about 1.2 deg per
        metre of distance (the LQR limit of the MPC), so legs longer than ~20 m
        exceed the 25 deg of Section 8 (a 40 m leg asks for ~48 deg).

    In both modes the reference holds at the last waypoint and :attr:`done`
    becomes (and stays) true when the vehicle is within ``arrival_radius``
    (``d1``) of it.  The printed text uses ``d2`` for both rules; the second
    is read as ``d1``, the parameter the text introduces next for holding at
    the last waypoint.  The last waypoint is counted as passed at arrival.

    Parameters
    ----------
    waypoints : array_like, shape (K, 2)
        ``[x, y]`` [m] in frame I (NED: north, east); waypoint ``i`` is the
        paper's ``#(i + 1)``.  Consecutive waypoints must differ.
    cruise_speed : float or array_like, shape (K,)
        Speed [m/s] > 0, for all legs or per leg; leg ``i`` ends at waypoint
        ``i``.
    horizon : int
        MPC horizon ``N`` (steps), >= 1.
    dt : float
        Control step [s], > 0.
    switch_radius : float, default :data:`DEFAULT_SWITCH_RADIUS`
        ``d2`` [m], setpoint mode only.
    arrival_radius : float, default :data:`DEFAULT_ARRIVAL_RADIUS`
        ``d1`` [m].
    mode : {"carrot", "setpoint"}, default "carrot"
        Reference law, see above.
    max_lead : float, default :data:`DEFAULT_MAX_LEAD`
        Largest carrot-to-vehicle distance [m] (carrot mode).
    turn_radius : float, default 0
        Carrot mode: replace every corner of the route by a circular arc of
        this radius [m] (:class:`formctl.path.Route`), so the heading turns at
        ``cruise_speed / turn_radius`` instead of at once; waypoint ``i`` then
        counts as passed at the arc's midpoint.  0 keeps the paper's polyline.
    acceleration : float or None, default :data:`DEFAULT_ACCELERATION`
        Carrot mode: the carrot's speed changes at this rate [m/s^2] along the
        route: it starts from rest, ramps between the legs' speeds, stops at
        the last waypoint and at sharp corners of more than 90 deg (which the
        route cannot round), and sets off again.  ``None``: the legs' speeds
        at once, from the first step to the last waypoint (a leader starting
        from rest then overshoots the cruise speed to catch up, and overshoots
        its last waypoint).

    Raises
    ------
    DimensionError, NonFiniteError, TypeError, ValueError
        If an argument has the wrong shape, type or value.

    Examples
    --------
    >>> wp = WaypointReference(
    ...     [[10.0, 0.0], [10.0, 10.0]], 2.0, horizon=2, dt=0.5, acceleration=None
    ... )
    >>> wp.step([0.0, 0.0])[:, :4].tolist()  # at the cruise speed at once
    [[0.0, 0.0, 2.0, 0.0], [1.0, 0.0, 2.0, 0.0], [2.0, 0.0, 2.0, 0.0]]
    >>> ramp = WaypointReference([[10.0, 0.0], [10.0, 10.0]], 2.0, horizon=2, dt=0.5)
    >>> ramp.step([0.0, 0.0])[:, 2].round(3).tolist()  # from rest at 1 m/s^2
    [0.0, 0.5, 1.0]
    """

    def __init__(
        self,
        waypoints: ArrayLike,
        cruise_speed: ArrayLike,
        horizon: int,
        dt: float,
        *,
        switch_radius: float = DEFAULT_SWITCH_RADIUS,
        arrival_radius: float = DEFAULT_ARRIVAL_RADIUS,
        mode: str = "carrot",
        max_lead: float = DEFAULT_MAX_LEAD,
        turn_radius: float = 0.0,
        acceleration: float | None = DEFAULT_ACCELERATION,
    ) -> None:
        wp = as_array("waypoints", waypoints, shape=(None, 2)).copy()
        if wp.shape[0] < 1:
            raise DimensionError("waypoints must hold at least one row, got shape (0, 2)")
        legs = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        if np.any(legs < _COINCIDENT):
            i = int(np.argmax(legs < _COINCIDENT))
            raise ValueError(
                f"waypoints must differ from their successor; waypoints {i} and {i + 1} "
                f"are {legs[i]:.3g} m apart"
            )
        wp.setflags(write=False)
        self.waypoints = wp
        self.speeds = self._speeds(cruise_speed, wp.shape[0])
        self.horizon = as_positive_int("horizon", horizon)
        self.dt = as_positive_scalar("dt", dt)
        self.switch_radius = as_positive_scalar("switch_radius", switch_radius)
        self.arrival_radius = as_positive_scalar("arrival_radius", arrival_radius)
        self.max_lead = as_positive_scalar("max_lead", max_lead)
        self.turn_radius = as_positive_scalar("turn_radius", turn_radius, allow_zero=True)
        self.acceleration = (
            None if acceleration is None else as_positive_scalar("acceleration", acceleration)
        )
        if mode not in REFERENCE_MODES:
            raise ValueError(f"mode must be 'carrot' or 'setpoint', got {mode!r}")
        self.mode = mode
        self._t = np.arange(self.horizon + 1) * self.dt
        self.reset()

    @staticmethod
    def _speeds(cruise_speed: ArrayLike, k: int) -> NDArray[np.float64]:
        v = as_array("cruise_speed", cruise_speed)
        if v.ndim == 0:
            v = np.full(k, float(v))
        elif v.shape != (k,):
            raise DimensionError(
                f"cruise_speed must be a scalar or have shape ({k},) (one per leg), "
                f"got shape {v.shape}"
            )
        if np.any(v <= 0.0):
            i = int(np.argmax(v <= 0.0))
            raise ValueError(f"cruise_speed must be > 0 on every leg, got {v[i]} on leg {i}")
        v = v.copy()
        v.setflags(write=False)
        return v

    def reset(self) -> None:
        """Start the route again; the next :meth:`step` position becomes its start."""
        self._started = False
        self._active = 0
        self._done = False
        self._passed: list[int] = []
        self._newly: tuple[int, ...] = ()
        self._tau = 0.0
        # The latest horizon: its path time, positions and velocities (:meth:`_horizon`).
        self._last_path: tuple[float, NDArray[np.float64], NDArray[np.float64]] | None = None

    # --- state -----------------------------------------------------------------------

    @property
    def active(self) -> int:
        """Index of the waypoint the reference is heading to (the last one at the end)."""
        return self._active

    @property
    def done(self) -> bool:
        """True once the vehicle has come within ``arrival_radius`` of the last waypoint."""
        return self._done

    @property
    def passed(self) -> tuple[int, ...]:
        """Indices of all waypoints passed so far, in order."""
        return tuple(self._passed)

    @property
    def newly_passed(self) -> tuple[int, ...]:
        """Indices passed during the latest :meth:`step` (to trigger scenario events)."""
        return self._newly

    @property
    def carrot(self) -> NDArray[np.float64]:
        """Current carrot position [m] (carrot mode, after the first step)."""
        if self.mode != "carrot" or not self._started:
            raise RuntimeError("carrot exists in carrot mode after the first step() call")
        return self._at(self._tau)

    # --- step ------------------------------------------------------------------------

    def step(self, position: ArrayLike) -> NDArray[np.float64]:
        """Advance one control step and return the horizon reference, shape (N+1, 8).

        Parameters
        ----------
        position : array_like, shape (2,)
            The vehicle's current ``[x, y]`` [m] (NED).

        Returns
        -------
        numpy.ndarray, shape (N+1, 8)
            Rows ``[x, y, u, v, 0, 0, 0, 0]`` of the normalised state of
            Eq. (43) for ``k = 0..N``.

        Raises
        ------
        DimensionError, NonFiniteError
            If ``position`` is not a finite array of shape (2,).
        """
        p = _position(position)
        before = len(self._passed)
        if not self._started:
            self._start(p)
        elif self.mode == "carrot":
            self._advance(p)
        if self.mode == "carrot":
            self._sync_carrot_passes()
            pos, vel = self._horizon()
            self._last_path = (self._tau, pos, vel)
        else:
            self._switch(p)
            pos = np.broadcast_to(self.waypoints[self._active], (self.horizon + 1, 2))
            vel = np.zeros((self.horizon + 1, 2))
        self._check_arrival(p)
        self._newly = tuple(self._passed[before:])
        ref = np.zeros((self.horizon + 1, 8))
        ref[:, 0:2] = pos
        ref[:, 2:4] = vel
        return ref

    def _start(self, p: NDArray[np.float64]) -> None:
        """Build the route's constant data once: the route and each leg's time span."""
        self._started = True
        self._tau = 0.0
        # A start on waypoint 0 makes leg 0 empty: the route starts there.
        on_first = np.linalg.norm(self.waypoints[0] - p) < _COINCIDENT
        verts = self.waypoints if on_first else np.vstack([p, self.waypoints])
        self._route = Route(verts, self.turn_radius)
        # Leg i ends where waypoint i is reached; its span of arc length and time.
        reach = self._route.vertex_s[-len(self.waypoints) :]
        s_start = np.concatenate([[0.0], reach[:-1]])
        self._s0, self._s1 = s_start, reach
        self._dur = (reach - s_start) / self.speeds
        self._times = np.concatenate([[0.0], np.cumsum(self._dur)])
        self._profile = None
        if self.acceleration is not None and self._route.length > 0:
            self._profile = self._speed_profile(reach)
            s_grid, v_grid, t_grid = self._profile
            self._cells = np.column_stack((t_grid, s_grid, v_grid, self._cell_accel))
            self._t_grid, self._cell_rows = t_grid.tolist(), self._cells.tolist()
            self._s_end = float(s_grid[-1])
            # The time at which the carrot reaches each waypoint (and the end).
            self._times = np.concatenate(
                [[0.0], np.interp(reach, self._profile[0], self._profile[2])]
            )
        self._times_list = self._times.tolist()

    def _speed_profile(
        self, reach: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Arc length, speed and time of the acceleration-limited carrot, on a grid.

        The speed is the legs' speed, capped by ``sqrt(v_stop^2 + 2 a d)`` at
        a distance ``d`` from every point where it must be lower (the start,
        the end, a reversal, a slower leg): a forward and a backward pass,
        each a cumulative minimum of ``v^2 -/+ 2 a s`` (exact on any grid).
        The grid is fine (:data:`_PROFILE_STEP`) within the longest
        acceleration distance ``v_max^2 / (2 a)`` of every such point, where
        the ramps are, and has no point in between, where the speed is the
        leg's: its size depends on the number of waypoints, not on the
        route's length.  Between grid points the acceleration is constant,
        so the time of a step of length ``ds`` is exactly
        ``2 ds / (v_k + v_k+1)``.
        """
        route, a = self._route, self.acceleration
        assert a is not None  # only called with an acceleration
        length = route.length
        sharp = ~route.corner_arc & (np.abs(route.corner_turn) > _REVERSAL_TURN)
        stops = route.vertex_s[sharp]
        marks = np.unique(np.concatenate([[0.0, length], reach, stops]))
        # No ramp is longer than the route (a cruise speed the route is too short to reach).
        ramp = min(float(np.max(self.speeds)) ** 2 / (2.0 * a), length) + _PROFILE_STEP
        fine = np.arange(-ramp, ramp + _PROFILE_STEP / 2, _PROFILE_STEP)
        s = np.unique(np.clip((marks[:, None] + fine[None, :]).ravel(), 0.0, length))
        s = np.unique(np.concatenate([s, marks]))
        cap = self.speeds[np.minimum(np.searchsorted(reach, s, side="left"), len(reach) - 1)]
        cap[0] = cap[-1] = 0.0
        cap[np.searchsorted(s, stops)] = 0.0
        # v_k^2 = min(cap_k^2, v_(k-1)^2 + 2 a (s_k - s_(k-1))) unrolled: a running minimum.
        v2 = cap**2
        v2 = np.minimum.accumulate(v2 - 2.0 * a * s) + 2.0 * a * s
        v2 = (np.minimum.accumulate((v2 + 2.0 * a * s)[::-1]) - 2.0 * a * s[::-1])[::-1]
        v = np.sqrt(np.maximum(v2, 0.0))
        ds = np.diff(s)
        mean = np.maximum(v[:-1] + v[1:], 1e-12)
        t = np.concatenate([[0.0], np.cumsum(2.0 * ds / mean)])
        # Each cell's constant acceleration, for an exact evaluation inside it.
        self._cell_accel = np.append((v[1:] ** 2 - v[:-1] ** 2) / (2.0 * ds), 0.0)
        return s, v, t

    def _leg(self, tau: NDArray[np.float64]) -> NDArray[np.intp]:
        """Index of the leg the path time ``tau`` [s] is on (exact corners: the next leg)."""
        idx = np.searchsorted(self._times, tau, side="right") - 1
        # np.minimum/np.maximum: np.clip's per-call overhead, every control step, for nothing.
        return np.minimum(np.maximum(idx, 0), len(self._dur) - 1)

    def _path(self, tau: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position and velocity of the carrot schedule at path times ``tau``."""
        if self._profile is not None:
            s_grid, _, t_grid = self._profile
            k = np.minimum(np.searchsorted(t_grid, tau, side="right") - 1, len(t_grid) - 1)
            k = np.maximum(k, 0)
            # One gather of each point's cell (every control step) instead of six.
            t_k, s_k, v_k, acc = self._cells[k].T
            dt = np.minimum(tau - t_k, t_grid[-1] - t_k)
            speed = np.maximum(v_k + acc * dt, 0.0)
            s = np.minimum(s_k + v_k * dt + 0.5 * acc * dt * dt, s_grid[-1])
            pos, tangent = self._route.evaluate(s)
            return pos, tangent * speed[:, None]
        i = self._leg(tau)
        s = np.minimum(self._s0[i] + self.speeds[i] * (tau - self._times[i]), self._s1[i])
        pos, tangent = self._route.evaluate(s)
        moving = (tau < self._times[-1])[:, None]
        return pos, np.where(moving, tangent * self.speeds[i][:, None], 0.0)

    def _horizon(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`_path` at the horizon's path times ``tau + k dt``, ``k = 0..N``.

        In most steps the carrot has moved exactly ``dt``: the previous
        horizon's rows ``1..N`` are then this one's rows ``0..N-1`` (at times
        that differ from ``tau + k dt`` only by the round-off of the sums) and
        only the newest point is evaluated (:meth:`_point`).  A carrot that
        waited is at the previous horizon's times exactly.
        """
        last, tau = self._last_path, self._tau
        if last is not None and tau == last[0]:
            return last[1], last[2]
        if last is None or tau != last[0] + self.dt or len(last[1]) < 2:
            return self._path(tau + self._t)
        pos, vel = np.empty_like(last[1]), np.empty_like(last[2])
        pos[:-1], vel[:-1] = last[1][1:], last[2][1:]
        x, y, vx, vy = self._point(tau + float(self._t[-1]))
        pos[-1] = x, y
        vel[-1] = vx, vy
        return pos, vel

    def _point(self, tau: float) -> tuple[float, float, float, float]:
        """:meth:`_path` at one path time, in floats: ``(x, y, v_x, v_y)``."""
        if self._profile is not None:
            t_grid = self._t_grid
            k = max(min(bisect.bisect_right(t_grid, tau) - 1, len(t_grid) - 1), 0)
            t_k, s_k, v_k, acc = self._cell_rows[k]
            dt = min(tau - t_k, t_grid[-1] - t_k)
            speed = max(v_k + acc * dt, 0.0)
            s = min(s_k + v_k * dt + 0.5 * acc * dt * dt, self._s_end)
        else:
            times = self._times_list
            i = min(max(bisect.bisect_right(times, tau) - 1, 0), len(times) - 2)
            s = min(self._s0[i] + self.speeds[i] * (tau - times[i]), self._s1[i])
            speed = float(self.speeds[i]) if tau < times[-1] else 0.0
        x, y, tx, ty = self._route.at(float(s))
        return x, y, tx * speed, ty * speed

    def _at(self, tau: float) -> NDArray[np.float64]:
        return self._path(np.array([tau]))[0][0]

    def _advance(self, p: NDArray[np.float64]) -> None:
        """Move the carrot ``dt`` along the path, but not away from ``p`` beyond ``max_lead``.

        The allowed region is the disc of radius ``max(max_lead, |carrot - p|)``
        about the vehicle: a carrot within ``max_lead`` may go up to it, one
        already farther (the vehicle fell behind, or overshot a corner) may
        not get farther.  A vehicle *ahead* of the carrot therefore never
        stalls it, which a plain ``|carrot - p| <= max_lead`` test would do: an
        MPC asked for the carrot's position *and* the cruise velocity settles
        a fixed distance ahead of a waiting carrot, and with that distance
        above ``max_lead`` both would wait for ever.  Where the full step
        would leave the disc, the carrot stops where it crosses it (bisection;
        the route may be curved).
        """
        t0, t1 = self._tau, min(self._tau + self.dt, float(self._times[-1]))
        last = self._last_path
        if last is not None and last[0] == t0 and t1 == t0 + self.dt and len(last[1]) > 1:
            # The previous step's horizon already holds both ends (rows 0 and 1).
            ends = last[1][:2] - p
        else:
            ends = self._path(np.array([t0, t1]))[0] - p
        d0, d1 = math.hypot(*ends[0]), math.hypot(*ends[1])
        lead = max(self.max_lead, d0)
        if t1 <= t0 or d1 <= lead:
            self._tau = t1
            return
        lo, hi = t0, t1
        for _ in range(30):  # dt / 2^30: far below any length scale that matters
            mid = 0.5 * (lo + hi)
            if np.linalg.norm(self._at(mid) - p) <= lead:
                lo = mid
            else:
                hi = mid
        self._tau = lo

    def _sync_carrot_passes(self) -> None:
        """Record the waypoints (all but the last) the carrot has reached."""
        k = len(self.waypoints)
        reached = int(np.searchsorted(self._times[1:k], self._tau, side="right"))
        self._passed.extend(range(self._active, reached))
        self._active = min(reached, k - 1)

    def _switch(self, p: NDArray[np.float64]) -> None:
        """Setpoint mode: advance while the vehicle is within ``d2`` of the active waypoint."""
        last = len(self.waypoints) - 1
        while (
            self._active < last
            and np.linalg.norm(p - self.waypoints[self._active]) < self.switch_radius
        ):
            self._passed.append(self._active)
            self._active += 1

    def _check_arrival(self, p: NDArray[np.float64]) -> None:
        last = len(self.waypoints) - 1
        on_last = self._active == last if self.mode == "setpoint" else self._tau >= self._times[-1]
        gap = p - self.waypoints[last]
        near = math.hypot(gap[0], gap[1]) < self.arrival_radius
        if not self._done and on_last and near:
            self._done = True
            self._passed.append(last)
