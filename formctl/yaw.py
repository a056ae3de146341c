r"""Dual-loop PI yaw control (Section 6.2, Fig. 8).

The yaw axis of Eq. (13) is a double integrator, ``psi' = r``,
``r' = M_psi / I_zz``.  An outer PI loop turns the yaw-angle error into a
yaw-rate command and an inner PI loop turns the yaw-rate error into the yaw
moment ``M_psi``, both sampled at the control period with the moment held
(zero-order hold) between updates:

.. math::

    e_\psi(k) &= \mathrm{wrap}(\psi_{ref} - \psi(k)), &
    r_c(k) &= K_{p\psi} e_\psi(k) + K_{i\psi} z_\psi(k), &
    z_\psi(k) &= z_\psi(k-1) + \Delta t\, e_\psi(k), \\
    e_r(k) &= r_c(k) - r(k), &
    M_\psi(k) &= K_{pr} e_r(k) + K_{ir} z_r(k), &
    z_r(k) &= z_r(k-1) + \Delta t\, e_r(k).

The paper gives no gains.  The defaults of :class:`YawPISettings` come from
pole placement on the exact discrete closed loop (ZOH plant at 0.1 s, Table 4's
``I_zz = 0.0018 kg m^2``, integrators as above): inner pair at
``omega_n = 5 rad/s``, ``zeta = 0.8``; outer pair at ``omega_n = 1.5 rad/s``,
``zeta = 0.8``, then rounded to two digits.  The rounded gains put the
discrete poles at ``|z| = 0.668`` (5.0 rad/s, zeta 0.81) and ``|z| = 0.886``
(1.5 rad/s, zeta 0.79).  Loop broken at ``M_psi``: phase margin 41 deg at
8.3 rad/s, stable for loop-gain factors 0.28 to 2.5 (gain margins -11 dB /
+8.0 dB).  Outer loop broken at the rate command (inner loop closed): phase
margin 52 deg at 2.7 rad/s, gain margin 16 dB.  A 10 deg step overshoots by
about 26 % (the outer PI zero at ``K_ipsi / K_ppsi = 1.25 rad/s``) and is
within 0.3 % after 5 s; a constant 0.005 N m disturbance moment peaks at
4.6 deg and is integrated out.  The rate gains scale with ``I_zz``: for another
vehicle multiply ``kp_rate`` and ``ki_rate`` by ``I_zz / 0.0018``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from . import paper
from .angles import wrap_angle

__all__ = ["YAW_MODES", "YawPI", "YawPISettings", "YawReference", "wrap_angle"]

#: What the yaw PI holds: the initial yaw (the paper's, Fig. 18) or the course.
YAW_MODES = ("hold", "course")
#: Largest rate [rad/s] of the course-following yaw reference (30 deg/s; not in
#: the paper): a fifth of the outer loop's 2.7 rad/s crossover, so the PI
#: follows it with a small lag.
DEFAULT_YAW_RATE = math.radians(30.0)
#: Speed over ground [m/s] below which the course (and the yaw reference) is held.
DEFAULT_COURSE_MIN_SPEED = 1.0

#: What the PI law runs on: one vehicle's floats, or every vehicle's arrays (count,).
_F = TypeVar("_F", float, NDArray[np.float64])


@dataclass(frozen=True)
class YawPISettings:
    """Gains and limits of :class:`YawPI` (not in the paper; see the module notes).

    The defaults are the pole-placement design of the module docstring for
    Table 4's ``I_zz = 0.0018 kg m^2``; :meth:`for_inertia` moves them to
    another vehicle.

    Parameters
    ----------
    kp_angle : float, default 2.0
        Outer proportional gain ``K_ppsi`` [1/s] (rad/s of rate command per rad).
    ki_angle : float, default 2.5
        Outer integral gain ``K_ipsi`` [1/s^2].
    kp_rate : float, default 0.013
        Inner proportional gain ``K_pr`` [N m s/rad].
    ki_rate : float, default 0.025
        Inner integral gain ``K_ir`` [N m/rad].
    dt : float, default 0.1
        Control period ``Delta t`` [s] of both loops (Section 6.1: 0.1).
    rate_limit : float, optional
        Largest ``|r_c|`` [rad/s]; ``None`` (default) for none.
    moment_limit : float, optional
        Largest ``|M_psi|`` [N m]; ``None`` (default) for none.

    Raises
    ------
    ValueError, TypeError
        If a gain, ``dt`` or a given limit is not a finite positive number.

    Notes
    -----
    Anti-windup is by clamping (conditional integration, as in Simulink's PID
    block): while a loop's output is at its limit and its error would drive
    it further out, that loop's integrator is frozen.
    """

    kp_angle: float = 2.0
    ki_angle: float = 2.5
    kp_rate: float = 0.013
    ki_rate: float = 0.025
    dt: float = paper.SAMPLE_TIME
    rate_limit: float | None = None
    moment_limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("kp_angle", "ki_angle", "kp_rate", "ki_rate", "dt"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))
        for name in ("rate_limit", "moment_limit"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))

    def for_inertia(self, Izz: float) -> YawPISettings:
        """These gains moved from Table 4's ``I_zz`` to a vehicle with ``Izz`` [kg m^2].

        The inner loop's plant is ``r' = M_psi / I_zz``: scaling ``kp_rate``
        and ``ki_rate`` (and ``moment_limit``) by ``Izz / 0.0018`` keeps every
        closed-loop pole, margin and step response of the module docstring.
        Without it a vehicle with 3.9 times the inertia (RotorPy's
        Hummingbird, 7.03e-3) runs the loop at gain factor 0.26, outside the
        stable 0.28 .. 2.5, and one with 1/62 of it (Crazyflie) at 62.

        Parameters
        ----------
        Izz : float
            The vehicle's yaw moment of inertia ``I_zz`` [kg m^2], > 0.

        Returns
        -------
        YawPISettings
            These settings with ``kp_rate``, ``ki_rate`` and ``moment_limit``
            scaled by ``Izz / 0.0018``; ``self`` itself when the factor is 1.

        Raises
        ------
        ValueError, TypeError
            If ``Izz`` is not a finite positive number.

        Examples
        --------
        >>> YawPISettings().for_inertia(0.0036).kp_rate
        0.026
        >>> YawPISettings().for_inertia(0.0018) == YawPISettings()
        True
        """
        f = as_positive_scalar("Izz", Izz) / paper.IZZ
        if f == 1.0:
            return self
        limit = None if self.moment_limit is None else self.moment_limit * f
        return replace(
            self, kp_rate=self.kp_rate * f, ki_rate=self.ki_rate * f, moment_limit=limit
        )


class YawPI:
    """The dual-loop PI yaw controller of Fig. 8: yaw angle -> yaw rate -> ``M_psi``.

    One PI per vehicle of a group of ``count`` vehicles with the same
    settings: the integrators are arrays ``(count,)`` from the start, stepped
    together by :meth:`step_many`; :meth:`step` is the one-vehicle boundary
    (``count = 1``) and takes and returns numbers.

    Parameters
    ----------
    settings : YawPISettings, optional
        Gains, period and limits; the documented defaults if omitted.
    count : int, default 1
        How many vehicles' PIs this holds.

    Raises
    ------
    TypeError
        If ``settings`` is not a :class:`YawPISettings`.
    ValueError
        If ``count`` is not an integer >= 1.

    Examples
    --------
    >>> pi = YawPI()
    >>> # r_c = 2.0 * 0.1 + 2.5 * 0.01 = 0.225; M = 0.013 * 0.225 + 0.025 * 0.0225
    >>> round(pi.step(psi=0.0, r=0.0, psi_ref=0.1), 6)  # N m
    0.003488
    >>> YawPI(count=2).step_many(np.zeros(2), np.zeros(2), np.array([0.1, -0.1])).round(6)
    array([ 0.003488, -0.003488])
    """

    def __init__(self, settings: YawPISettings | None = None, *, count: int = 1) -> None:
        if settings is None:
            settings = YawPISettings()
        if not isinstance(settings, YawPISettings):
            raise TypeError(f"settings must be a YawPISettings, got {type(settings).__name__}")
        self.settings = settings
        self.count = as_positive_int("count", count)
        self.reset()

    def reset(self) -> None:
        """Zero both integrators (and the latest rate command) of every vehicle."""
        self._z_angle = np.zeros(self.count)
        self._z_rate = np.zeros(self.count)
        self._rate_command = np.zeros(self.count)

    @property
    def rate_command(self) -> float | NDArray[np.float64]:
        """The yaw-rate command ``r_c`` [rad/s] of the latest step: a float for one
        vehicle, else a copy ``(count,)``."""
        return _out(self._rate_command)

    @property
    def integrators(self) -> tuple[float | NDArray[np.float64], float | NDArray[np.float64]]:
        """``(z_psi [rad s], z_r [rad])``, the integrator states: floats for one
        vehicle, else copies ``(count,)``."""
        return _out(self._z_angle), _out(self._z_rate)

    def step(self, psi: float, r: float, psi_ref: float = 0.0) -> float:
        """One control period of the one vehicle: the yaw moment ``M_psi`` [N m].

        Parameters
        ----------
        psi : float
            Yaw angle [rad] (any branch; the error is wrapped).
        r : float
            Body yaw rate [rad/s].
        psi_ref : float, default 0.0
            Desired yaw angle [rad]; the paper holds 0 (Fig. 18).

        Returns
        -------
        float
            The moment to hold until the next step [N m].

        Raises
        ------
        TypeError, NonFiniteError
            If an argument is not a finite real number.
        ValueError
            If this PI holds more than one vehicle (use :meth:`step_many`).
        """
        if self.count != 1:
            raise ValueError(
                f"step is for one vehicle and this YawPI holds {self.count}; use step_many"
            )
        # The one vehicle's law in floats (the same operations as step_many's arrays).
        z_angle, r_c, z_rate, moment = self._law(
            _scalar("psi", psi),
            _scalar("r", r),
            _scalar("psi_ref", psi_ref),
            float(self._z_angle[0]),
            float(self._z_rate[0]),
        )
        self._z_angle[0], self._rate_command[0], self._z_rate[0] = z_angle, r_c, z_rate
        return float(moment)

    def step_many(
        self, psi: NDArray[np.float64], r: NDArray[np.float64], psi_ref: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """One control period of every vehicle: the yaw moments ``(count,)`` [N m].

        Parameters
        ----------
        psi, r, psi_ref : numpy.ndarray, shape (count,)
            Yaw [rad], body yaw rate [rad/s] and desired yaw [rad] of each
            vehicle; finite floats, as the controllers' measurements are
            (they are not checked again here).

        Returns
        -------
        numpy.ndarray, shape (count,)
            A new array.

        Raises
        ------
        ValueError
            If an argument does not have shape ``(count,)``.
        """
        if psi.shape != self._z_angle.shape or r.shape != psi.shape or psi_ref.shape != psi.shape:
            raise ValueError(
                f"psi, r and psi_ref must have shape ({self.count},), got {np.shape(psi)}, "
                f"{np.shape(r)} and {np.shape(psi_ref)}"
            )
        self._z_angle, self._rate_command, self._z_rate, moment = self._law(
            psi, r, psi_ref, self._z_angle, self._z_rate
        )
        return moment

    def _law(self, psi: _F, r: _F, psi_ref: _F, z_angle: _F, z_rate: _F) -> tuple[_F, _F, _F, _F]:
        """The dual loop of Section 6.2 on floats or on arrays ``(count,)`` alike: the new
        integrators, the rate command and the moment (new values)."""
        s = self.settings
        z_angle, r_c = _pi(
            wrap_angle(psi_ref - psi), z_angle, s.kp_angle, s.ki_angle, s.dt, s.rate_limit
        )
        z_rate, moment = _pi(r_c - r, z_rate, s.kp_rate, s.ki_rate, s.dt, s.moment_limit)
        return z_angle, r_c, z_rate, moment


def _out(values: NDArray[np.float64]) -> float | NDArray[np.float64]:
    """A per-vehicle array at the public boundary: a float for one vehicle, else a copy."""
    return float(values[0]) if values.shape == (1,) else values.copy()


def _scalar(name: str, value: ArrayLike) -> float:
    """A finite real number; Python and NumPy floats take the cheap path (every step)."""
    if type(value) is float or isinstance(value, np.floating):
        x = float(value)
        if math.isfinite(x):
            return x
    return float(as_array(name, value, shape=()))


def _pi(error: _F, z: _F, kp: float, ki: float, dt: float, limit: float | None) -> tuple[_F, _F]:
    """A PI step with clamping anti-windup, element-wise on floats or arrays: the new
    integrators and the limited outputs (new values)."""
    z_new = z + dt * error
    out = kp * error + ki * z_new
    if limit is None:
        return z_new, out
    over = abs(out) > limit
    if not np.count_nonzero(over):  # the usual step: nothing frozen, nothing to clip
        return z_new, out
    # Saturated and the error pushes further out: do not integrate (NumPy's where and
    # clip give 0-d arrays for floats; the caller's float() takes them).
    frozen = over & (error * out > 0.0)
    held = np.where(frozen, z, z_new)
    clipped = np.clip(np.where(frozen, kp * error + ki * held, out), -limit, limit)
    return cast(_F, held), cast(_F, clipped)


class YawReference:
    """The yaw the PI is asked to hold, one value per control period and vehicle.

    ``mode="hold"``
        The yaw of the start, held for the whole flight (the paper's, at 0:
        Fig. 18 shows the yaw "controlled close to zero").
    ``mode="course"``
        The vehicle's course over ground ``atan2(v_east, v_north)``, followed
        at no more than ``max_rate``; below ``min_speed`` the course is
        undefined and the reference holds.

    The linear horizontal models are used in the yaw frame
    (:mod:`formctl.yawframe`), so any yaw the PI holds is flown alike.  As
    :class:`YawPI`, it holds ``count`` vehicles' references, stepped together
    by :meth:`step_many`; :meth:`step` is the one-vehicle boundary.

    Parameters
    ----------
    mode : {"hold", "course"}, default "hold"
    initial : float, optional
        The reference at the start [rad], the same for every vehicle; default:
        each vehicle's yaw measured at the first step.
    dt : float, default 0.1
        Control period [s], > 0.
    max_rate : float, default 30 deg/s
        Largest change of the course reference [rad/s], > 0.
    min_speed : float, default 1.0
        Speed over ground [m/s] below which the course is held, > 0.
    count : int, default 1
        How many vehicles' references this holds.

    Raises
    ------
    ValueError, TypeError
        If an argument is out of range or of the wrong type.

    Examples
    --------
    >>> ref = YawReference("course", initial=0.0, dt=0.1, max_rate=0.5)
    >>> round(ref.step(0.0, [0.0, 3.0]), 6)  # flying east: the reference turns toward +90 deg
    0.05
    >>> YawReference("hold").step(0.3, [0.0, 3.0])  # holds the first measured yaw
    0.3
    """

    def __init__(
        self,
        mode: str = "hold",
        initial: float | None = None,
        *,
        dt: float = paper.SAMPLE_TIME,
        max_rate: float = DEFAULT_YAW_RATE,
        min_speed: float = DEFAULT_COURSE_MIN_SPEED,
        count: int = 1,
    ) -> None:
        if mode not in YAW_MODES:
            raise ValueError(f"mode must be one of {YAW_MODES}, got {mode!r}")
        self.mode = mode
        self.dt = as_positive_scalar("dt", dt)
        self.max_rate = as_positive_scalar("max_rate", max_rate)
        self.min_speed = as_positive_scalar("min_speed", min_speed)
        self.count = as_positive_int("count", count)
        start = math.nan if initial is None else _scalar("initial", initial)
        #: NaN until the first step latches the measured yaw (no ``initial``).
        self._ref = np.full(self.count, start)

    @property
    def reference(self) -> float | NDArray[np.float64] | None:
        """The latest reference [rad]: a float for one vehicle (``None`` before the
        first step without ``initial``), else a copy ``(count,)`` (NaN before it)."""
        if self.count == 1 and math.isnan(self._ref[0]):
            return None
        return _out(self._ref)

    def step(self, psi: float, velocity: ArrayLike) -> float:
        """The one vehicle's reference [rad] for this period.

        Parameters
        ----------
        psi : float
            The measured yaw [rad] (latched as the reference at the first step
            when no ``initial`` was given).
        velocity : array_like, shape (2,)
            The inertial horizontal velocity ``[v_north, v_east]`` [m/s].

        Returns
        -------
        float

        Raises
        ------
        ValueError
            If this reference holds more than one vehicle (use :meth:`step_many`).
        """
        if self.count != 1:
            raise ValueError(
                f"step is for one vehicle and this YawReference holds {self.count}; use step_many"
            )
        psi = _scalar("psi", psi)
        v = velocity
        if type(v) is not np.ndarray or v.shape != (2,):
            v = np.asarray(velocity, dtype=float).reshape(2)  # raises on a wrong size
        ref = self._law(psi, float(v[0]), float(v[1]), float(self._ref[0]))
        self._ref[0] = ref
        return float(ref)

    def step_many(
        self, psi: NDArray[np.float64], velocity: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Every vehicle's reference [rad] for this period, ``(count,)``, a new array.

        Parameters
        ----------
        psi : numpy.ndarray, shape (count,)
            Measured yaws [rad].
        velocity : numpy.ndarray, shape (count, 2)
            Inertial horizontal velocities ``[v_north, v_east]`` [m/s].

        Returns
        -------
        numpy.ndarray, shape (count,)
            The references [rad]: with ``mode="hold"`` the start's
            (``initial``, or the yaw measured at the first step); with
            ``"course"`` the previous reference turned toward
            ``atan2(v_east, v_north)`` by at most ``max_rate * dt``, wrapped
            (held below ``min_speed``).  A new array.

        Raises
        ------
        ValueError
            If an argument has the wrong shape.
        """
        if psi.shape != self._ref.shape or velocity.shape != (self.count, 2):
            raise ValueError(
                f"psi must have shape ({self.count},) and velocity ({self.count}, 2), got "
                f"{np.shape(psi)} and {np.shape(velocity)}"
            )
        self._ref = self._law(psi, velocity[:, 0], velocity[:, 1], self._ref)
        return self._ref.copy()

    def _law(self, psi: _F, v_north: _F, v_east: _F, ref: _F) -> _F:
        """The reference of floats or of arrays ``(count,)`` alike: the latch of the first
        step, then (``"course"``) the bounded turn toward the course (new values)."""
        unset = ref != ref  # NaN: not latched yet
        if np.count_nonzero(unset):
            ref = cast(_F, np.where(unset, psi, ref))
        if self.mode == "course":
            moving = np.hypot(v_north, v_east) >= self.min_speed
            step = self.max_rate * self.dt
            turn = wrap_angle(np.arctan2(v_east, v_north) - ref)
            ref = cast(_F, np.where(moving, wrap_angle(ref + np.clip(turn, -step, step)), ref))
        return ref
