r"""The formation's heading: eqs. (33)-(34), held at rest and turned at a bounded rate.

Eqs. (30)-(36) orient the followers' slots with the heading ``theta_VL`` of the
leader's horizontal velocity.  Taken literally that heading jumps: at rest it
is undefined, a leader starting toward a first leg that does not point where
the formation faces turns every slot at once, and a leader reversing onto a
leg swings the slots round through the followers' paths.  A slot at distance
``rho`` from the leader then moves several metres within one horizon, which the
finite differences of eq. (40) turn into accelerations no quadrotor can fly.

:class:`FormationHeading` makes the heading a state ``psi_F`` that *follows*
``theta_VL`` (the target) like a vehicle turns: its rate is at most
``omega_max``, its angular acceleration at most ``alpha_max``, reached over
:data:`SPIN_UP_TIME`, so a slot at ``rho`` from the leader never needs more
than ``omega_max^2 rho`` (rotation) plus ``alpha_max rho`` (spin-up) on top of
the leader's own acceleration, and its jerk stays bounded.  The rate and
acceleration limits come from one number, the *turn acceleration* ``a_turn``
that the farthest slot ``rho_max`` may be asked for:

.. math::

    \omega_{max} = \sqrt{a_{turn} / \rho_{max}}, \qquad
    \alpha_{max} = a_{turn} / \rho_{max}.

The target is used only while the leader moves with intent (its speed and its
reference speed both at least ``min_speed``); otherwise the last target is
held, so a hovering leader, or one drifting back after braking onto its last
waypoint, does not turn the formation.  Every step is deterministic and
depends only on the targets, so the headings predicted over a horizon are the
ones the formation will take (:meth:`FormationHeading.predict`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_scalar

from .angles import wrap_angle
from .exceptions import DimensionError

__all__ = [
    "DEFAULT_TURN_ACCEL",
    "FormationHeading",
    "HeadingTracker",
    "heading",
    "headings",
]

#: Acceleration [m/s^2] the formation's rotation may ask of its farthest slot
#: (not in the paper).  About 12 deg of tilt: the 5 m triangle then turns at up
#: to 0.53 rad/s, above the 0.27 rad/s of a 15 m arc at 4 m/s, so the paper's
#: maneuver is flown without the limit acting; an eight-follower V (28 m
#: across) turns at up to 0.27 rad/s.
DEFAULT_TURN_ACCEL = 2.0
#: Leader speed [m/s] below which the heading's target is held.
DEFAULT_MIN_SPEED = 0.5
#: Time constant [s] with which the heading closes a small offset from its
#: target.  The leader replans every period, so the target it predicted for the
#: next period moves by a fraction of a degree; closing that at once would put
#: a kink into the predicted slots, which eq. (40)'s finite differences
#: amplify (measured on the comprehensive maneuver: 1 s keeps the straight-leg
#: error at the unlimited heading's, 0.1 s adds 10 %).
CATCH_UP_TIME = 1.0
#: Time [s] over which the heading's angular acceleration ramps up to its limit
#: (a jerk limit).  The followers' desired states are the third derivatives of
#: their slots (eq. 40); a step in angular acceleration would be an impulse in
#: the slots' jerk, which the consensus and the MPC would chase.
SPIN_UP_TIME = 1.0


def heading(vx: float, vy: float) -> float:
    """Heading ``theta_VL`` of a horizontal velocity, Eqs. (33)-(34) with the sign kept.

    Parameters
    ----------
    vx, vy : float
        North and east components of the leader's inertial velocity [m/s]
        (``x_dot``, ``y_dot`` of Eq. (8)).

    Returns
    -------
    float
        ``atan2(vy, vx)`` [rad] in ``(-pi, pi]``, measured from north toward
        east.  At zero speed the heading is undefined and 0 is returned; use
        :class:`HeadingTracker` to hold the last valid heading instead.

    Raises
    ------
    TypeError, NonFiniteError
        If ``vx`` or ``vy`` is not a finite real number.

    Examples
    --------
    >>> import math
    >>> round(math.degrees(heading(0.0, -2.0)), 6)  # flying west
    -90.0
    """
    x = float(as_array("vx", vx, shape=()))
    y = float(as_array("vy", vy, shape=()))
    return math.atan2(y, x)


def headings(velocities: ArrayLike) -> NDArray[np.float64]:
    """Vectorised :func:`heading` over an array of velocities ``(..., 2)``.

    Parameters
    ----------
    velocities : array_like, shape (..., 2)
        ``[v_north, v_east]`` rows [m/s].

    Returns
    -------
    numpy.ndarray, shape (...)
        Headings [rad] in ``(-pi, pi]`` (0 where the speed is exactly 0).

    Raises
    ------
    DimensionError
        If the last axis does not have length 2.
    NonFiniteError
        If an entry is NaN or inf.
    """
    v = as_array("velocities", velocities)
    if v.ndim < 1 or v.shape[-1] != 2:
        raise DimensionError(f"velocities must have shape (..., 2), got shape {v.shape}")
    return np.arctan2(v[..., 1], v[..., 0])


class HeadingTracker:
    """The velocity heading ``theta_VL``, held while the speed is below ``min_speed``.

    ``theta_VL`` of Eq. (33) is undefined at zero speed and noisy near it, so
    below ``min_speed`` the last valid heading is kept.  This is the plain
    heading of eq. (33) (no rate limit); the formation is oriented by
    :class:`FormationHeading`, which follows it at a bounded rate.

    Parameters
    ----------
    min_speed : float, default 0.1
        Horizontal speed [m/s] below which the heading is held, > 0.
    initial : float, default 0.0
        Heading [rad] reported until the speed first reaches ``min_speed``.

    Raises
    ------
    ValueError, TypeError
        If ``min_speed`` is not a finite positive number or ``initial`` is not
        a finite real number.

    Examples
    --------
    >>> t = HeadingTracker()
    >>> round(t.update([0.0, 1.0]), 4)  # flying east
    1.5708
    >>> round(t.update([0.0, 0.0]), 4)  # stopped: heading held
    1.5708
    """

    def __init__(self, min_speed: float = 0.1, initial: float = 0.0) -> None:
        self.min_speed = as_positive_scalar("min_speed", min_speed)
        self._initial = float(as_array("initial", initial, shape=()))
        self._heading = self._initial

    @property
    def heading(self) -> float:
        """The current heading [rad]."""
        return self._heading

    def update(self, velocity: ArrayLike) -> float:
        """Advance to the current velocity and return the heading.

        Parameters
        ----------
        velocity : array_like, shape (2,)
            The current velocity ``[v_north, v_east]`` [m/s].

        Returns
        -------
        float
            Its heading [rad], or the one held while the speed is below ``min_speed``.

        Raises
        ------
        DimensionError, NonFiniteError
            If ``velocity`` is not a finite array of shape (2,).
        """
        v = as_array("velocity", velocity, shape=(2,))
        if math.hypot(v[0], v[1]) >= self.min_speed:
            self._heading = math.atan2(v[1], v[0])
        return self._heading

    def predict(self, velocities: ArrayLike) -> NDArray[np.float64]:
        """Headings along a velocity sequence, without changing the state.

        Each slow point (speed below ``min_speed``) takes the heading of the
        last fast point before it, or the current heading if there is none,
        exactly as repeated :meth:`update` calls would.

        Parameters
        ----------
        velocities : array_like, shape (M, 2)
            ``[v_north, v_east]`` [m/s].

        Returns
        -------
        numpy.ndarray, shape (M,)
            Heading [rad] at each point.

        Raises
        ------
        DimensionError, NonFiniteError
            If ``velocities`` is not a finite (M, 2) array.
        """
        v = as_array("velocities", velocities, shape=(None, 2))
        return _forward_fill(v, v, self.min_speed, self._heading)

    def reset(self, heading: float | None = None) -> None:
        """Forget the history and restart.

        Parameters
        ----------
        heading : float, optional
            Heading [rad] to restart from; the initial heading by default.
        """
        if heading is None:
            self._heading = self._initial
        else:
            self._heading = float(as_array("heading", heading, shape=()))


def is_loop_track(points: object, values: object, tail: tuple[int, ...]) -> bool:
    """Whether ``points`` is a float ndarray (M, 2), M >= 1, and ``values`` one of shape
    ``(M, *tail)``: the leader's own arrays, passed every control step, which need no
    conversion (only a check that they are finite)."""
    return (
        type(points) is np.ndarray
        and type(values) is np.ndarray
        and points.dtype == values.dtype == np.float64
        and points.ndim == 2
        and points.shape[0] >= 1
        and points.shape[1] == 2
        and values.shape == (points.shape[0], *tail)
    )


def _checked(
    velocities: ArrayLike, intent: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(velocities, intent)`` as finite (M, 2) arrays, M >= 1 (``intent`` default: the first)."""
    # Any: is_loop_track checks the types, which mypy does not see through.
    v: Any = velocities
    w: Any = velocities if intent is None else intent
    if is_loop_track(v, w, (2,)) and math.isfinite(float(v.sum()) + float(w.sum())):
        return v, w  # the leader's arrays, every control step
    v = as_array("velocities", velocities, shape=(None, 2))
    if v.shape[0] < 1:
        raise DimensionError("velocities must have at least one row, got shape (0, 2)")
    return v, v if intent is None else as_array("intent", intent, shape=v.shape)


def _forward_fill(
    velocity: NDArray[np.float64], intent: NDArray[np.float64], min_speed: float, held: float
) -> NDArray[np.float64]:
    """Headings of ``velocity`` where it and ``intent`` are fast, else the last such one."""
    return np.array(_filled(velocity, intent, min_speed, held))


def _filled(
    velocity: NDArray[np.float64], intent: NDArray[np.float64], min_speed: float, held: float
) -> list[float]:
    """:func:`_forward_fill` as a list of floats (every control step: a loop over the
    horizon's points costs less than the five array operations of a vectorised fill)."""
    raw = np.arctan2(velocity[:, 1], velocity[:, 0]).tolist()
    fast = (np.hypot(velocity[:, 0], velocity[:, 1]) >= min_speed) & (
        np.hypot(intent[:, 0], intent[:, 1]) >= min_speed
    )
    out = []
    for theta, moving in zip(raw, fast.tolist(), strict=True):
        if moving:
            held = theta
        out.append(held)
    return out


class FormationHeading:
    r"""The formation's heading ``psi_F``: follows ``theta_VL`` at a bounded rate (module notes).

    Parameters
    ----------
    radius : float
        ``rho_max`` [m]: distance of the farthest slot from the leader
        (:attr:`formctl.FormationPattern.radius`), > 0.
    dt : float
        Control period [s], > 0.
    initial : float, default 0.0
        Heading [rad] at the start (``leader.psi`` of a scenario).
    turn_accel : float, default :data:`DEFAULT_TURN_ACCEL`
        ``a_turn`` [m/s^2], > 0: sets ``omega_max`` and ``alpha_max``.
    min_speed : float, default :data:`DEFAULT_MIN_SPEED`
        Speed [m/s] below which the target is held, > 0.

    Attributes
    ----------
    max_rate : float
        ``omega_max = sqrt(a_turn / rho_max)`` [rad/s].
    max_accel : float
        ``alpha_max = a_turn / rho_max`` [rad/s^2].
    max_jerk : float
        ``alpha_max / T_s`` [rad/s^3], ``T_s`` = :data:`SPIN_UP_TIME`.

    Notes
    -----
    One step from ``(psi, omega, alpha)`` toward a target ``theta`` whose own
    rate is ``omega_t``, with ``e = wrap_angle(theta - psi)``:

    .. math::

        \omega_d &= \mathrm{clip}\left(\omega_t + \mathrm{sign}(e)
            \min\left(\omega_s(|e|), |e| / \tau\right), \pm\omega_{max}\right),
        \qquad \frac{\omega_s^2}{2 \alpha_{max}} + \omega_s T_s = |e|, \\
        j &= \mathrm{clip}\left(\omega_n^2 (\omega_d - \omega) - 2 \omega_n \alpha,
            \pm j_{max}\right), \qquad \omega_n = 4 / T_s, \\
        \alpha^+ &= \mathrm{clip}(\alpha + j \Delta t, \pm\alpha_{max}), \quad
        \omega^+ = \mathrm{clip}(\omega + \alpha^+ \Delta t, \pm\omega_{max}), \quad
        \psi^+ = \psi + \omega^+ \Delta t.

    ``omega_s`` is the fastest rate from which the heading can still stop at
    the target (braking at ``alpha_max`` after ``T_s`` to turn the acceleration
    round), ``|e| / tau`` (``tau`` = :data:`CATCH_UP_TIME`) closes small
    offsets smoothly, and the feed-forward ``omega_t`` lets it follow a turning
    target without a steady lag.  The rate follows ``omega_d`` as a critically
    damped second-order system whose acceleration and jerk are clipped, so the
    slots' accelerations are continuous and their jerks (the third
    derivatives eq. (40) estimates) bounded.  A target that turns within the
    limits is followed once caught; one that jumps (a start facing away from
    the first leg, a reversal) is reached by a smooth turn, a 90 deg jump with
    less than 1 deg of overshoot.

    Examples
    --------
    >>> h = FormationHeading(radius=5.0, dt=0.1, turn_accel=2.0)
    >>> round(h.max_rate, 4), round(h.max_accel, 4)
    (0.6325, 0.4)
    >>> west = np.tile([0.0, -4.0], (3, 1))  # the leader flies west from a north start
    >>> [round(float(a), 5) for a in h.predict(west)]
    [0.0, -0.0004, -0.0016]
    """

    def __init__(
        self,
        radius: float,
        dt: float,
        *,
        initial: float = 0.0,
        turn_accel: float = DEFAULT_TURN_ACCEL,
        min_speed: float = DEFAULT_MIN_SPEED,
    ) -> None:
        rho = as_positive_scalar("radius", radius)
        self.dt = as_positive_scalar("dt", dt)
        self.turn_accel = as_positive_scalar("turn_accel", turn_accel)
        self.min_speed = as_positive_scalar("min_speed", min_speed)
        self.max_rate = math.sqrt(self.turn_accel / rho)
        self.max_accel = self.turn_accel / rho
        self.max_jerk = self.max_accel / SPIN_UP_TIME
        self._initial = float(as_array("initial", initial, shape=()))
        self.reset()

    def reset(self, heading: float | None = None) -> None:
        """Restart at rest (zero rate and angular acceleration).

        Parameters
        ----------
        heading : float, optional
            Heading [rad] to restart from; the initial heading by default.
        """
        start = self._initial if heading is None else float(as_array("heading", heading, shape=()))
        self._psi = start
        self._rate = 0.0
        self._accel = 0.0
        self._target = start

    @property
    def heading(self) -> float:
        """The current heading ``psi_F`` [rad], wrapped to ``(-pi, pi]``."""
        return wrap_angle(self._psi)

    @property
    def rate(self) -> float:
        """The current turn rate ``omega`` [rad/s]."""
        return self._rate

    def predict(
        self, velocities: ArrayLike, intent: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Headings over a horizon from the current state, without changing it.

        Parameters
        ----------
        velocities : array_like, shape (M, 2)
            The leader's velocity ``[v_north, v_east]`` [m/s] at each point
            (its current one first, then its MPC's predicted ones); the
            target at point ``j`` is its heading.
        intent : array_like, shape (M, 2), optional
            The velocity the leader is *asked* for at each point (its
            reference); the target is held where either speed is below
            ``min_speed``.  Default: ``velocities``.

        Returns
        -------
        numpy.ndarray, shape (M,)
            ``psi_F`` at each point [rad], wrapped; entry 0 is :attr:`heading`.

        Raises
        ------
        DimensionError, NonFiniteError
            If an argument is not a finite (M, 2) array with M >= 1.
        """
        return self._run(velocities, intent, advance=False)

    def step(self, velocities: ArrayLike, intent: ArrayLike | None = None) -> NDArray[np.float64]:
        """:meth:`predict`, then advance the state one period (to the prediction's entry 1).

        Parameters
        ----------
        velocities : array_like, shape (M, 2)
            As in :meth:`predict`.
        intent : array_like, shape (M, 2), optional
            As in :meth:`predict`.

        Returns
        -------
        numpy.ndarray, shape (M,)
            The prediction made before advancing, as :meth:`predict` returns it.

        Raises
        ------
        DimensionError, NonFiniteError
            If an argument is not a finite (M, 2) array with M >= 1.
        """
        return self._run(velocities, intent, advance=True)

    def _run(
        self, velocities: ArrayLike, intent: ArrayLike | None, *, advance: bool
    ) -> NDArray[np.float64]:
        v, w = _checked(velocities, intent)
        theta = _filled(v, w, self.min_speed, self._target)
        n = len(theta)
        dt, w_max, a_max, j_max = self.dt, self.max_rate, self.max_accel, self.max_jerk
        # Braking from rate w at alpha_max takes w^2 / (2 alpha_max) of
        # heading, plus w T while the acceleration turns round (T, the spin-up
        # time, covers the jerk ramp and the lag of the rate loop below): the
        # fastest rate that can still stop within |e| solves that for w.
        lead = SPIN_UP_TIME
        w_n = 4.0 / SPIN_UP_TIME
        psi, rate, accel = self._psi, self._rate, self._accel
        out = [0.0] * n
        # The loop runs every control step over the horizon: the wrap of
        # formctl.angles.wrap_angle is written out, its names locals; the same arithmetic.
        pi, tau, sqrt, copysign = math.pi, 2.0 * math.pi, math.sqrt, math.copysign
        w_dt, lead2, w_n2, w_n_2 = w_max * dt, lead * lead, w_n * w_n, 2.0 * w_n
        catch_up = CATCH_UP_TIME
        # Each point's target and the next one's (the last its own: no feed-forward,
        # the wrap of 0.0 is exactly 0.0).
        for j, (goal, after) in enumerate(zip(theta, theta[1:] + theta[-1:], strict=True)):
            out[j] = pi - (pi - psi) % tau
            if j == 1 and advance:
                self._psi, self._rate, self._accel, self._target = psi, rate, accel, theta[0]
            # The target's own rate (feed-forward); a target that moves faster
            # than the limit has jumped (the leader started, or reversed): that
            # is reached by feedback, not followed.
            ahead = pi - (pi - (after - goal)) % tau
            feed = ahead / dt if abs(ahead) <= w_dt else 0.0
            err = pi - (pi - (goal - psi)) % tau
            size = abs(err)
            stop = a_max * (sqrt(lead2 + 2.0 * size / a_max) - lead)
            catch = size / catch_up
            push = copysign(stop if stop < catch else catch, err)
            # The clips below are max(-c, min(c, x)) written as comparisons (the
            # same values for finite x, without two builtin calls each).
            want = feed + push
            want = -w_max if want < -w_max else (w_max if want > w_max else want)
            # The rate follows the wanted one as a critically damped second-order
            # system (natural frequency 4 / SPIN_UP_TIME: a 90 deg jump is
            # overshot by < 1 deg), its acceleration and jerk clipped to the limits.
            jerk = w_n2 * (want - rate) - w_n_2 * accel
            jerk = -j_max if jerk < -j_max else (j_max if jerk > j_max else jerk)
            accel += jerk * dt
            accel = -a_max if accel < -a_max else (a_max if accel > a_max else accel)
            rate += accel * dt
            rate = -w_max if rate < -w_max else (w_max if rate > w_max else rate)
            psi += rate * dt
        if advance and n == 1:
            self._psi, self._rate, self._accel, self._target = psi, rate, accel, theta[0]
        return np.array(out)
