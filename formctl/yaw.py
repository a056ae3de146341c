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
from typing import Any

import numpy as np

from solvers.validation import as_array, as_positive_scalar

from . import paper

__all__ = ["YAW_MODES", "YawPI", "YawPISettings", "YawReference", "wrap_angle"]

#: What the yaw PI holds: the initial yaw (the paper's, Fig. 18) or the course.
YAW_MODES = ("hold", "course")
#: Largest rate [rad/s] of the course-following yaw reference (30 deg/s; not in
#: the paper): a fifth of the outer loop's 2.7 rad/s crossover, so the PI
#: follows it with a small lag.
DEFAULT_YAW_RATE = math.radians(30.0)
#: Speed over ground [m/s] below which the course (and the yaw reference) is held.
DEFAULT_COURSE_MIN_SPEED = 1.0


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped to ``(-pi, pi]``.

    Examples
    --------
    >>> round(wrap_angle(math.radians(358.0)), 6) == round(math.radians(-2.0), 6)
    True
    >>> wrap_angle(-math.pi) == math.pi
    True

    Raises
    ------
    TypeError, NonFiniteError
        If ``angle`` is not a finite real number.
    """
    return _wrap(float(as_array("angle", angle, shape=())))


def _wrap(angle: float) -> float:
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def _wrap_many(angles: np.ndarray) -> np.ndarray:
    """:func:`_wrap` element-wise (the same floor modulo)."""
    return np.pi - np.mod(np.pi - angles, 2.0 * np.pi)


@dataclass(frozen=True)
class YawPISettings:
    """Gains and limits of :class:`YawPI` (not in the paper; see the module notes).

    Attributes
    ----------
    kp_angle : float
        Outer proportional gain [1/s] (rad/s of rate command per rad).
    ki_angle : float
        Outer integral gain [1/s^2].
    kp_rate : float
        Inner proportional gain [N m s/rad].
    ki_rate : float
        Inner integral gain [N m/rad].
    dt : float
        Control period [s], Section 6.1: 0.1.
    rate_limit : float or None
        Largest ``|r_c|`` [rad/s]; ``None`` for none.
    moment_limit : float or None
        Largest ``|M_psi|`` [N m]; ``None`` for none.

    Anti-windup is by clamping (conditional integration, as in Simulink's PID
    block): while a loop's output is at its limit and its error would drive
    it further out, that loop's integrator is frozen.

    Raises
    ------
    ValueError, TypeError
        If a gain, ``dt`` or a given limit is not a finite positive number.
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

    Parameters
    ----------
    settings : YawPISettings, optional
        Gains, period and limits; the documented defaults if omitted.

    Raises
    ------
    TypeError
        If ``settings`` is not a :class:`YawPISettings`.

    Examples
    --------
    >>> pi = YawPI()
    >>> # r_c = 2.0 * 0.1 + 2.5 * 0.01 = 0.225; M = 0.013 * 0.225 + 0.025 * 0.0225
    >>> round(pi.step(psi=0.0, r=0.0, psi_ref=0.1), 6)  # N m
    0.003488
    """

    def __init__(self, settings: YawPISettings | None = None) -> None:
        if settings is None:
            settings = YawPISettings()
        if not isinstance(settings, YawPISettings):
            raise TypeError(f"settings must be a YawPISettings, got {type(settings).__name__}")
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Zero both integrators."""
        # Floats, or arrays (k,) for a stack of PIs (:meth:`step_many`).
        self._z_angle: Any = 0.0
        self._z_rate: Any = 0.0
        self._rate_command: Any = 0.0

    @property
    def rate_command(self) -> float:
        """The yaw-rate command ``r_c`` [rad/s] of the latest :meth:`step`."""
        return self._rate_command

    @property
    def integrators(self) -> tuple[float, float]:
        """``(z_psi [rad s], z_r [rad])``, the integrator states."""
        return self._z_angle, self._z_rate

    def step(self, psi: float, r: float, psi_ref: float = 0.0) -> float:
        """One control period: the yaw moment ``M_psi`` [N m] to hold until the next.

        Parameters
        ----------
        psi : float
            Yaw angle [rad] (any branch; the error is wrapped).
        r : float
            Body yaw rate [rad/s].
        psi_ref : float, default 0.0
            Desired yaw angle [rad]; the paper holds 0 (Fig. 18).

        Raises
        ------
        TypeError, NonFiniteError
            If an argument is not a finite real number.
        """
        psi, r, psi_ref = _scalar("psi", psi), _scalar("r", r), _scalar("psi_ref", psi_ref)
        s = self.settings
        e_angle = _wrap(psi_ref - psi)
        self._z_angle, r_c = _pi(
            e_angle, self._z_angle, s.kp_angle, s.ki_angle, s.dt, s.rate_limit
        )
        self._rate_command = r_c
        self._z_rate, moment = _pi(
            r_c - r, self._z_rate, s.kp_rate, s.ki_rate, s.dt, s.moment_limit
        )
        return moment

    def step_many(self, psi: np.ndarray, r: np.ndarray, psi_ref: np.ndarray) -> np.ndarray:
        """:meth:`step` of ``k`` vehicles with these settings at once, each its own PI.

        ``psi``, ``r`` and ``psi_ref`` are arrays (k,) of validated finite
        values (:mod:`formctl.fleet`); the integrators become arrays (k,).
        Returns the yaw moments (k,) [N m].
        """
        s = self.settings
        e_angle = _wrap_many(psi_ref - psi)
        self._z_angle, r_c = _pi_many(
            e_angle, self._z_angle, s.kp_angle, s.ki_angle, s.dt, s.rate_limit
        )
        self._rate_command = r_c
        self._z_rate, moment = _pi_many(
            r_c - r, self._z_rate, s.kp_rate, s.ki_rate, s.dt, s.moment_limit
        )
        return moment


def _scalar(name: str, value: Any) -> float:
    """A finite real number; Python and NumPy floats take the cheap path (every step)."""
    if type(value) is float or isinstance(value, np.floating):
        x = float(value)
        if math.isfinite(x):
            return x
    return float(as_array(name, value, shape=()))


def _pi(
    error: float, z: float, kp: float, ki: float, dt: float, limit: float | None
) -> tuple[float, float]:
    """A PI step with clamping anti-windup: the new integrator and the limited output."""
    z_new = z + dt * error
    out = kp * error + ki * z_new
    if limit is None or abs(out) <= limit:
        return z_new, out
    if error * out > 0.0:
        # Saturated and the error pushes further out: do not integrate.
        z_new = z
        out = kp * error + ki * z_new
    return z_new, max(-limit, min(limit, out))


def _pi_many(
    error: np.ndarray, z: Any, kp: float, ki: float, dt: float, limit: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_pi` element-wise (clamping anti-windup)."""
    z_new = z + dt * error
    out = kp * error + ki * z_new
    if limit is None:
        return z_new, out
    over = np.abs(out) > limit
    if not over.any():  # the usual step: nothing frozen, nothing to clip
        return z_new, out
    frozen = over & (error * out > 0.0)
    z_new = np.where(frozen, z, z_new)
    out = np.where(frozen, kp * error + ki * z_new, out)
    return z_new, np.clip(out, -limit, limit)


class YawReference:
    """The yaw the PI is asked to hold, one value per control period.

    ``mode="hold"``
        The yaw of the start, held for the whole flight (the paper's, at 0:
        Fig. 18 shows the yaw "controlled close to zero").
    ``mode="course"``
        The vehicle's course over ground ``atan2(v_east, v_north)``, followed
        at no more than ``max_rate``; below ``min_speed`` the course is
        undefined and the reference holds.

    The linear horizontal models are used in the yaw frame
    (:mod:`formctl.yawframe`), so any yaw the PI holds is flown alike.

    Parameters
    ----------
    mode : {"hold", "course"}, default "hold"
    initial : float, optional
        The reference at the start [rad]; default: the yaw measured at the
        first :meth:`step`.
    dt : float, default 0.1
        Control period [s], > 0.
    max_rate : float, default 30 deg/s
        Largest change of the course reference [rad/s], > 0.
    min_speed : float, default 1.0
        Speed over ground [m/s] below which the course is held, > 0.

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
    ) -> None:
        if mode not in YAW_MODES:
            raise ValueError(f"mode must be one of {YAW_MODES}, got {mode!r}")
        self.mode = mode
        self.dt = as_positive_scalar("dt", dt)
        self.max_rate = as_positive_scalar("max_rate", max_rate)
        self.min_speed = as_positive_scalar("min_speed", min_speed)
        self._initial = None if initial is None else _scalar("initial", initial)
        self._ref = self._initial

    @property
    def reference(self) -> float | None:
        """The latest reference [rad], or None before the first step without ``initial``."""
        return self._ref

    def step(self, psi: float, velocity: Any) -> float:
        """The reference [rad] for this period.

        Parameters
        ----------
        psi : float
            The measured yaw [rad] (latched as the reference at the first step
            when no ``initial`` was given).
        velocity : array_like, shape (2,)
            The inertial horizontal velocity ``[v_north, v_east]`` [m/s].
        """
        if self._ref is None:
            self._ref = _scalar("psi", psi)
        if self.mode == "hold":
            return self._ref
        vn, ve = float(velocity[0]), float(velocity[1])
        if math.hypot(vn, ve) >= self.min_speed:
            step = self.max_rate * self.dt
            turn = _wrap(math.atan2(ve, vn) - self._ref)
            self._ref = _wrap(self._ref + max(-step, min(step, turn)))
        return self._ref

    def step_many(self, psi: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """:meth:`step` of ``k`` vehicles at once: ``psi`` (k,), ``velocity`` (k, 2).

        Each vehicle its own reference (an array (k,) from the first call on);
        the arrays are validated by the caller (:mod:`formctl.fleet`).
        """
        held = self._ref
        if held is None:
            ref: np.ndarray = psi.copy()
        elif isinstance(held, np.ndarray) and held.shape == psi.shape:
            ref = held.copy()  # every step after the first: already one per vehicle
        else:
            ref = np.broadcast_to(held, psi.shape).copy()
        if self.mode == "course":
            moving = np.hypot(velocity[:, 0], velocity[:, 1]) >= self.min_speed
            step = self.max_rate * self.dt
            turn = _wrap_many(np.arctan2(velocity[:, 1], velocity[:, 0]) - ref)
            ref = np.where(moving, _wrap_many(ref + np.clip(turn, -step, step)), ref)
        self._ref = ref  # type: ignore[assignment]  # a stack of references from now on
        return ref
