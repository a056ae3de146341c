"""The leader's reference trajectories: altitude (Table 3, Eq. (39)) and waypoints (Section 6.2).

The altitude reference is here; the waypoint reference lives in
:mod:`formctl.waypoints` and is importable from here too.

Both generators have one step method that returns the reference over the MPC
horizon ``k = 0..N`` (``N + 1`` rows), computed from the current state.

* :class:`VerticalReference` feeds the leader's vertical LQT (Eq. (46)) with
  rows ``[h_ref, w_ref]`` of the state of Eq. (38): altitude ``h`` [m] up
  positive, body ``z``-velocity ``w`` [m/s] down positive, so a climb rate
  ``RC`` gives ``w_ref = -RC``.
* :class:`WaypointReference` feeds the leader's horizontal QP (Eq. (45),
  ``Q = I_8``) with rows of the normalised state of Eq. (43),
  ``[x, y, u, v, 0, 0, 0, 0]``; ``u, v`` are the north and east velocities
  [m/s], which equal the body velocities of Eq. (43) at the zero yaw the yaw
  controller holds (Fig. 18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from .waypoints import (
    DEFAULT_ACCELERATION,
    DEFAULT_ARRIVAL_RADIUS,
    DEFAULT_MAX_LEAD,
    DEFAULT_SWITCH_RADIUS,
    REFERENCE_MODES,
    WaypointReference,
)

__all__ = [
    "DEFAULT_ACCELERATION",
    "DEFAULT_ARRIVAL_RADIUS",
    "DEFAULT_CLIMB_RATE",
    "DEFAULT_MAX_LEAD",
    "DEFAULT_SWITCH_RADIUS",
    "REFERENCE_MODES",
    "AltitudeCommand",
    "VerticalReference",
    "WaypointReference",
]

#: ``RC_default`` of Eq. (39) [m/s].  The paper uses it but gives no value; 1 m/s
#: is a gentle climb, a quarter of the fastest rate of Section 7.2 (4 m/s).
DEFAULT_CLIMB_RATE = 1.0
#: Where :class:`VerticalReference` starts its ramps.
ANCHORS = ("latched", "measured")


def _real(name: str, value: object) -> float:
    if type(value) is float and math.isfinite(value):
        return value  # every control step: nothing to convert or check
    return float(as_array(name, value, shape=()))


@dataclass(frozen=True)
class AltitudeCommand:
    """What the leader is asked to do vertically: the four cases of Table 3.

    Parameters
    ----------
    target : float, optional
        Desired altitude [m], up positive (``h = -z``).  ``None``: not given.
    rate : float, optional
        Desired climb rate [m/s], up positive, nonzero.  ``None``: not given.

    Raises
    ------
    TypeError, NonFiniteError
        If a given value is not a finite real number.
    ValueError
        If ``rate`` is 0 (the case I hold is ``AltitudeCommand()``).

    Examples
    --------
    >>> AltitudeCommand().case, AltitudeCommand(target=20.0, rate=4.0).case
    ('I', 'IV')
    """

    target: float | None = None
    rate: float | None = None

    def __post_init__(self) -> None:
        if self.target is not None:
            object.__setattr__(self, "target", _real("target", self.target))
        if self.rate is not None:
            rate = _real("rate", self.rate)
            if rate == 0.0:
                raise ValueError(
                    "rate must be nonzero (use rate=None to hold or climb at the default "
                    "rate), got 0.0"
                )
            object.__setattr__(self, "rate", rate)

    @property
    def case(self) -> Literal["I", "II", "III", "IV"]:
        """The case of Table 3: I hold, II target, III rate, IV target and rate."""
        if self.target is None:
            return "I" if self.rate is None else "III"
        return "II" if self.rate is None else "IV"


class VerticalReference:
    """The leader's altitude reference for the vertical LQT (Section 5.1.2, Table 3).

    Each call returns rows ``[h_ref(k), w_ref(k)]``, ``k = 0..N``, for the
    current altitude ``h_now`` and an :class:`AltitudeCommand`:

    * Case I (hold): a constant altitude with ``w_ref = 0``.  The paper's
      "reference of ``Delta h`` equal to zero" is read as *hold the altitude
      at which the hold began*: the altitude is latched on the first case I
      call and kept until another case is commanded or :meth:`reset`.
      Re-reading ``h_now`` each step would give the LQT no restoring action, so
      the altitude would drift with every disturbance.
    * Cases II and IV (climb to ``target``): the ramp of Eq. (39),
      ``h_ref(k) = h_now + RC k dt``, ``w_ref = -RC``, with ``|RC|`` the default
      rate (II) or ``|rate|`` (IV).  Its sign always points toward the target:
      a case IV rate that points away from it is used with its magnitude only.
      Deceleration rule: once ``|target - h_now| < |RC| * decel_time`` the
      reference is the target itself with ``w_ref = 0``.  With
      ``clip_at_target`` (an improvement on the paper, which would ask for
      altitudes beyond the target late in the horizon) ramp points past the
      target are replaced by the target with ``w_ref = 0``.
    * Case III (climb at ``rate``): the ramp of Eq. (39), no deceleration.

    Where the ramp starts (``anchor``): Eq. (39) starts it at the leader's
    current altitude ``L_p`` every step (``anchor="measured"``, the paper's).
    The reference then moves with the vehicle: a leader that falls behind
    its ramp (a heavier vehicle, a downdraft) is never asked to catch up, and
    one that cannot climb at all is told, each step, to climb from wherever
    it has sunk to.  ``anchor="latched"`` (the default) latches the altitude
    where the command began and advances the ramp ``RC dt`` per call: a
    reference trajectory in time, like the carrot of :class:`WaypointReference`,
    that the LQT tracks with its preview; the deceleration rule is not
    needed (the clipped ramp's corner is in the preview).

    Parameters
    ----------
    horizon : int
        MPC horizon ``N`` (steps), >= 1.
    dt : float
        Step ``Delta h_s`` of Eq. (39) [s], > 0 (the paper: 0.1 s).
    default_rate : float, default :data:`DEFAULT_CLIMB_RATE`
        ``RC_default`` [m/s], > 0.
    clip_at_target : bool, default True
        Stop the ramp at the target inside the horizon.
    decel_time : float, default 1.0
        Window [s] of the deceleration rule; the paper's "within one second".
    anchor : {"latched", "measured"}, default "latched"
        Where each step's ramp starts (see above).

    Raises
    ------
    TypeError, ValueError
        If a parameter is of the wrong type or not positive.

    Examples
    --------
    >>> ref = VerticalReference(horizon=3, dt=0.1)
    >>> ref.reference(10.0, AltitudeCommand(target=20.0, rate=4.0)).round(6).tolist()
    [[10.0, -4.0], [10.4, -4.0], [10.8, -4.0], [11.2, -4.0]]
    """

    def __init__(
        self,
        horizon: int,
        dt: float,
        default_rate: float = DEFAULT_CLIMB_RATE,
        *,
        clip_at_target: bool = True,
        decel_time: float = 1.0,
        anchor: str = "latched",
    ) -> None:
        self.horizon = as_positive_int("horizon", horizon)
        self.dt = as_positive_scalar("dt", dt)
        self.default_rate = as_positive_scalar("default_rate", default_rate)
        if not isinstance(clip_at_target, bool):
            raise TypeError(f"clip_at_target must be a bool, got {type(clip_at_target).__name__}")
        self.clip_at_target = clip_at_target
        self.decel_time = as_positive_scalar("decel_time", decel_time)
        if anchor not in ANCHORS:
            raise ValueError(f"anchor must be one of {ANCHORS}, got {anchor!r}")
        self.anchor = anchor
        self._t = np.arange(self.horizon + 1) * self.dt
        self._hold: float | None = None
        # anchor="latched": the command the ramp belongs to, its start altitude, steps since.
        self._ramp_of: AltitudeCommand | None = None
        self._start = 0.0
        self._steps = 0

    @property
    def latched(self) -> float | None:
        """The altitude [m] held in case I, or ``None`` when not holding."""
        return self._hold

    def reset(self) -> None:
        """Forget the latched hold altitude and ramp."""
        self._hold = None
        self._ramp_of = None

    def reference(self, h_now: float, command: AltitudeCommand) -> NDArray[np.float64]:
        """Reference rows ``[h_ref, w_ref]`` for ``k = 0..N``, shape (N+1, 2).

        Parameters
        ----------
        h_now : float
            The leader's current altitude ``L_p`` of Eq. (39) [m], up positive.
        command : AltitudeCommand
            Desired altitude and/or climb rate.

        Returns
        -------
        numpy.ndarray, shape (N+1, 2)
            ``[h_ref, w_ref]`` [m, m/s] of eq. (38)'s state for ``k = 0..N``
            (``w`` down positive, so a climb has ``w_ref < 0``).

        Raises
        ------
        TypeError
            If ``command`` is not an :class:`AltitudeCommand` or ``h_now`` not
            a real number.
        NonFiniteError
            If ``h_now`` is NaN or inf.
        """
        h = _real("h_now", h_now)
        if not isinstance(command, AltitudeCommand):
            raise TypeError(f"command must be an AltitudeCommand, got {type(command).__name__}")
        case = command.case
        if case == "I":
            self._ramp_of = None
            if self._hold is None:
                self._hold = h
            return self._constant(self._hold)
        self._hold = None
        if self.anchor == "latched":
            return self._latched(h, command)
        rate, target = command.rate, command.target
        if target is None:  # case III: a rate and no target
            assert rate is not None  # AltitudeCommand refuses neither
            return self._ramp(h, rate)
        speed = self.default_rate if rate is None else abs(rate)
        gap = target - h
        if abs(gap) < speed * self.decel_time:
            return self._constant(target)
        rc = math.copysign(speed, gap)
        ref = self._ramp(h, rc)
        if self.clip_at_target:
            beyond = (ref[:, 0] - target) * rc >= 0.0
            ref[beyond] = (target, 0.0)
        return ref

    def _latched(self, h: float, command: AltitudeCommand) -> NDArray[np.float64]:
        """Cases II-IV on a ramp latched where ``command`` began (``anchor="latched"``)."""
        if self._ramp_of is None or command != self._ramp_of:
            self._ramp_of, self._start, self._steps = command, h, 0
        start, n = self._start, self._steps
        self._steps += 1
        rate, target = command.rate, command.target
        if target is None:  # case III
            assert rate is not None
            return self._ramp(start + rate * n * self.dt, rate)
        speed = self.default_rate if rate is None else abs(rate)
        if target == start:
            return self._constant(target)
        rc = math.copysign(speed, target - start)
        h0 = start + rc * n * self.dt  # row 0 of the ramp (t_0 = 0)
        if (h0 - target) * rc >= 0.0:
            # The ramp reached the target before this step, so every row of it is
            # past (it is monotone): all of them clipped, as below.
            return self._constant(target)
        ref = self._ramp(h0, rc)
        beyond = (ref[:, 0] - target) * rc >= 0.0
        ref[beyond] = (target, 0.0)
        return ref

    def _constant(self, h: float) -> NDArray[np.float64]:
        ref = np.zeros((self.horizon + 1, 2))
        ref[:, 0] = h
        return ref

    def _ramp(self, h: float, rc: float) -> NDArray[np.float64]:
        """Eq. (39): ``h + RC k dt`` with ``w = -RC`` (w is down positive)."""
        ref = np.empty((self.horizon + 1, 2))
        ref[:, 0] = h + rc * self._t
        ref[:, 1] = -rc
        return ref


# --- horizontal: waypoints, Section 6.2 -----------------------------------------------
