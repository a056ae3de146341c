"""Wind: a mean wind, discrete 1-cosine gusts and Dryden turbulence.

The air velocity seen by the formation is

.. math::

    \\mathbf w(t) = \\bar{\\mathbf w} + \\sum_i \\mathbf g_i(t) + R\\,[u_g, v_g, w_g]^T(t),

a constant mean :math:`\\bar{\\mathbf w}`, any number of discrete
1-cosine gusts :math:`\\mathbf g_i` (:class:`Gust`) and the continuous random
turbulence of the Dryden model (MIL-F-8785C section 3.7.2, the same model in
MIL-HDBK-1797), low-altitude form.  Everything is in the NED frame (``x``
north, ``y`` east, ``z`` down), in m and s; a wind velocity is the velocity
of the air, the direction it blows *to*.

Turbulence axes: ``u`` along the horizontal mean wind (north when the mean is
calm), ``v`` horizontal and to its right, ``w`` down; :math:`R` rotates them
into NED.  The scale lengths and intensities follow from the altitude and the
severity (:func:`dryden_parameters`), the time scales from the airspeed ``V``
of the frozen-turbulence (Taylor) hypothesis: the turbulence is a spatial
field, frozen, that moves past the vehicle at ``V``, so a spatial frequency
:math:`\\Omega` is felt at :math:`\\omega = V\\Omega`.  For a hovering
quadrotor ``V`` is the wind speed itself; it is floored at 5 m/s because the
hypothesis (and the time scales ``L/V``) break down in still air.

One realisation is shared by all vehicles of a formation: their separations
(a few metres) are much shorter than the scale lengths (tens to hundreds of
metres), so the field is nearly the same at every vehicle.

Each Dryden component is white noise through its shaping filter, discretised
exactly (state transition :math:`e^{A\\,dt}`, process noise covariance by Van
Loan's method), started in its stationary distribution so that the series has
no spin-up transient: every sample has exactly the handbook's variance.

References
----------
.. [1] MIL-F-8785C, *Military Specification, Flying Qualities of Piloted
   Airplanes*, 5 Nov. 1980, section 3.7 (atmospheric disturbances): 3.7.2
   continuous random model, Dryden form, and 3.7.2.1 low-altitude scale
   lengths and intensities.
.. [2] MIL-HDBK-1797, *Flying Qualities of Piloted Aircraft*, 19 Dec. 1997,
   atmospheric disturbances (the same model; its lateral and vertical forms
   are written with :math:`2L_v = L_u`, :math:`2L_w = h`, which is the
   same filter as [1]'s with :math:`L_v = L_u`, :math:`L_w = h`).
.. [3] C. F. Van Loan, "Computing integrals involving the matrix
   exponential", *IEEE Trans. Automatic Control* 23(3), 1978.

Examples
--------
>>> import numpy as np
>>> wind = WindSettings(mean=(0.0, 3.0, 0.0), turbulence="light", altitude=20.0)
>>> w = wind.series(3000, 0.01, np.random.default_rng(0))
>>> w.shape
(3000, 3)
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.exceptions import DimensionError, NonFiniteError
from solvers.validation import as_positive_int, as_positive_scalar

if TYPE_CHECKING:
    from scipy import signal

__all__ = ["TURBULENCE_LEVELS", "WIND_SOURCES", "Gust", "WindSettings", "dryden_parameters"]

#: Whose models make the wind: ours or RotorPy's (:mod:`sims.plants.rotorpy.wind`).
WIND_SOURCES = ("formctl", "rotorpy")

#: Turbulence severities; ``"none"`` switches the turbulence off.
TURBULENCE_LEVELS = ("none", "light", "moderate", "severe")

#: Metres per foot and (m/s) per knot, both exact by definition.
FT = 0.3048
KT = 1852.0 / 3600.0

#: Wind speed at 20 ft, W20 [kt], per severity (MIL-F-8785C 3.7.2.1).
_W20_KT = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}

#: Altitudes [ft] where the low-altitude model is valid (MIL-F-8785C: h < 1000 ft).
_H_MIN_FT = 10.0
_H_MAX_FT = 1000.0

#: Floor of the default airspeed [m/s] of the frozen-turbulence hypothesis.
_MIN_AIRSPEED = 5.0

_GUST_KEYS = ("start", "duration", "amplitude")


# --- validation -----------------------------------------------------------------------


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x}")
    return x


def _vector3(name: str, value: Any) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise TypeError(
            f"{name} must be 3 numbers (north, east, down) in m/s, got {type(value).__name__}"
        )
    items = list(value)
    if len(items) != 3:
        raise DimensionError(
            f"{name} must have 3 components (north, east, down), got {len(items)}"
        )
    x, y, z = (_real(f"{name}[{i}]", v) for i, v in enumerate(items))
    return (x, y, z)


def _gust_fields(
    name: str, start: Any, duration: Any, amplitude: Any
) -> tuple[float, float, tuple[float, float, float]]:
    return (
        as_positive_scalar(f"{name}.start", start, allow_zero=True),
        as_positive_scalar(f"{name}.duration", duration),
        _vector3(f"{name}.amplitude", amplitude),
    )


def _level(name: str, value: Any) -> str:
    message = f"{name} must be one of {TURBULENCE_LEVELS}, got {value!r}"
    if not isinstance(value, str):
        raise TypeError(message)
    if value not in TURBULENCE_LEVELS:
        raise ValueError(message)
    return value


# --- gusts ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Gust:
    """A discrete 1-cosine gust.

    .. math::

        \\mathbf g(t) = \\frac{\\mathbf a}{2}\\left(1 - \\cos\\frac{2\\pi (t - t_0)}{T}\\right)
        \\quad\\text{for } t_0 \\le t \\le t_0 + T, \\qquad 0 \\text{ otherwise.}

    It rises smoothly from zero to the peak :math:`\\mathbf a` at mid-gust and
    back to zero (the familiar "1-cosine" design gust; MIL-F-8785C 3.7.3 uses
    its rising half, then holds the peak).

    Parameters
    ----------
    start : float
        :math:`t_0` [s], when the gust begins, >= 0.
    duration : float
        :math:`T` [s], how long it lasts, > 0.
    amplitude : tuple of 3 float
        :math:`\\mathbf a` [m/s, NED], the peak velocity added to the wind.

    Raises
    ------
    TypeError, ValueError
        A field is not a finite number of the right sign or the amplitude does
        not have 3 components; the message names the field.

    Examples
    --------
    >>> g = Gust(start=1.0, duration=2.0, amplitude=(0.0, 4.0, 0.0))
    >>> g.velocity(np.array([0.0, 1.0, 2.0, 3.0])).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 0.0]]
    """

    start: float
    duration: float
    amplitude: tuple[float, float, float]

    def __post_init__(self) -> None:
        start, duration, amplitude = _gust_fields(
            "gust", self.start, self.duration, self.amplitude
        )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "amplitude", amplitude)

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Gust velocity at given times.

        Parameters
        ----------
        t : numpy.ndarray, shape (n,)
            Times [s].

        Returns
        -------
        numpy.ndarray, shape (n, 3)
            Velocity [m/s, NED]; zero outside ``[start, start + duration]``.
            (Any shape of ``t`` works: the result has shape ``t.shape + (3,)``.)
        """
        t = np.asarray(t, dtype=float)
        phase = (t - self.start) / self.duration
        inside = (phase >= 0.0) & (phase <= 1.0)
        shape = np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * phase)), 0.0)
        return shape[..., np.newaxis] * np.asarray(self.amplitude)


def _as_gusts(name: str, value: Any) -> tuple[Gust, ...]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise TypeError(
            f"{name} must be a sequence of Gust or of mappings {{start, duration, amplitude}}, "
            f"got {type(value).__name__}"
        )
    gusts = []
    for i, item in enumerate(value):
        where = f"{name}[{i}]"
        if isinstance(item, Gust):
            gusts.append(item)
        elif isinstance(item, Mapping):
            missing = [k for k in _GUST_KEYS if k not in item]
            unknown = sorted(str(k) for k in item if k not in _GUST_KEYS)
            if missing or unknown:
                raise ValueError(
                    f"{where} must have exactly the keys {', '.join(_GUST_KEYS)}"
                    + (f"; missing {missing}" if missing else "")
                    + (f"; unknown {unknown}" if unknown else "")
                )
            gusts.append(Gust(*_gust_fields(where, *(item[k] for k in _GUST_KEYS))))
        else:
            raise TypeError(f"{where} must be a Gust or a mapping, got {type(item).__name__}")
    return tuple(gusts)


# --- Dryden turbulence ----------------------------------------------------------------


def dryden_parameters(
    level: str, altitude: float
) -> tuple[float, float, float, float, float, float]:
    """Dryden intensities and scale lengths at low altitude (MIL-F-8785C 3.7.2.1).

    With :math:`h` the altitude in ft, clamped to the model's validity
    :math:`10 \\le h \\le 1000` ft, and :math:`W_{20}` the wind speed at 20 ft
    (15 kt light, 30 kt moderate, 45 kt severe):

    .. math::

        L_w = h, \\qquad L_u = L_v = \\frac{h}{(0.177 + 0.000823\\,h)^{1.2}}
        \\quad [\\text{ft}],

        \\sigma_w = 0.1\\,W_{20}, \\qquad
        \\sigma_u = \\sigma_v = \\frac{\\sigma_w}{(0.177 + 0.000823\\,h)^{0.4}}.

    Parameters
    ----------
    level : str
        One of :data:`TURBULENCE_LEVELS`; ``"none"`` gives zero intensities.
    altitude : float
        Height above ground [m], > 0; evaluated at the nearest altitude of
        3.048 m (10 ft) .. 304.8 m (1000 ft).

    Returns
    -------
    sigma_u, sigma_v, sigma_w : float
        Turbulence intensities (standard deviations) [m/s].
    L_u, L_v, L_w : float
        Scale lengths [m].

    Raises
    ------
    TypeError, ValueError
        ``level`` is not a turbulence level, or ``altitude`` is not a finite
        positive number.

    Examples
    --------
    >>> s_u, s_v, s_w, L_u, L_v, L_w = dryden_parameters("moderate", 304.8)
    >>> round(s_w, 4), round(L_w, 1)  # 0.1 * 30 kt, 1000 ft
    (1.5433, 304.8)
    """
    _level("level", level)
    h_ft = min(max(as_positive_scalar("altitude", altitude) / FT, _H_MIN_FT), _H_MAX_FT)
    base = 0.177 + 0.000823 * h_ft
    L_u = h_ft / base**1.2 * FT
    sigma_w = 0.1 * _W20_KT[level] * KT
    sigma_u = sigma_w / base**0.4
    return sigma_u, sigma_u, sigma_w, L_u, L_u, h_ft * FT


#: Intensity of the white noise driving the shaping filters:
#: :math:`E[\\eta(t)\\eta(t+\\tau)] = \\pi\\,\\delta(\\tau)`.  The handbook's spectra are
#: one-sided in rad/s (:math:`\\sigma^2 = \\int_0^\\infty \\Phi\\,d\\omega`) and
#: :math:`\\Phi = |H(j\\omega)|^2` for unit one-sided white noise, whose two-sided
#: intensity is :math:`\\pi`.
_NOISE_INTENSITY = math.pi


def _dryden_filter(
    sigma: float, length: float, airspeed: float, second_order: bool
) -> signal.StateSpace:
    """The continuous Dryden shaping filter, a lower-triangular realisation.

    First order (longitudinal, MIL-F-8785C 3.7.2):

    .. math:: H_u(s) = \\sigma_u \\sqrt{\\frac{2L_u}{\\pi V}}\\,\\frac{1}{1 + \\frac{L_u}{V}s}

    second order (lateral and vertical, with :math:`L_w, \\sigma_w` for ``w``):

    .. math::

        H_v(s) = \\sigma_v \\sqrt{\\frac{L_v}{\\pi V}}\\,
        \\frac{1 + \\sqrt 3\\,\\frac{L_v}{V}s}{\\left(1 + \\frac{L_v}{V}s\\right)^2}
        = \\sigma_v \\sqrt{\\frac{L_v}{\\pi V}}\\left[\\frac{\\sqrt 3}{1 + \\tau s}
        + \\frac{1 - \\sqrt 3}{(1 + \\tau s)^2}\\right], \\quad \\tau = \\frac{L_v}{V}.

    The second form is a cascade of two first-order lags (states
    :math:`x_1 = \\eta/(1+\\tau s)`, :math:`x_2 = x_1/(1+\\tau s)`), so the
    state matrix is lower triangular and the discrete recursion is a pair of
    well-conditioned first-order filters, even when ``dt << tau``.
    """
    from scipy import signal  # lazy: loading a scenario stays free of scipy.signal

    tau = length / airspeed
    if second_order:
        gain = sigma * math.sqrt(length / (math.pi * airspeed))
        A = np.array([[-1.0, 0.0], [1.0, -1.0]]) / tau
        B = np.array([[1.0], [0.0]]) / tau
        C = gain * np.array([[math.sqrt(3.0), 1.0 - math.sqrt(3.0)]])
    else:
        A = np.array([[-1.0 / tau]])
        B = np.array([[1.0 / tau]])
        C = np.array([[sigma * math.sqrt(2.0 * length / (math.pi * airspeed))]])
    return signal.StateSpace(A, B, C, np.zeros((1, 1)))


def _psd_factor(M: np.ndarray) -> np.ndarray:
    """``F`` with ``F @ F.T == M`` for a symmetric PSD ``M``.

    Eigen-decomposition rather than Cholesky: the per-step noise covariance
    of the second-order filter is nearly singular when ``dt << tau``
    (eigenvalues ~dt and ~dt^3).
    """
    lam, U = np.linalg.eigh(0.5 * (M + M.T))
    return U * np.sqrt(np.clip(lam, 0.0, None))


@dataclass(frozen=True)
class _ShapingFilter:
    """One Dryden axis sampled exactly at a step ``dt``.

    ``x[k+1] = A x[k] + q[k]``, ``q[k] ~ N(0, Q)``, ``y[k] = C x[k]``;
    ``P`` is the stationary covariance (``P = A P A^T + Q``), from which the
    first state is drawn.
    """

    A: np.ndarray  # (n, n), lower triangular, e^{A_c dt}
    Q: np.ndarray  # (n, n), process noise covariance per step
    C: np.ndarray  # (n,), output row [m/s per state]
    P: np.ndarray  # (n, n), stationary state covariance
    Q_factor: np.ndarray
    P_factor: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def simulate(self, z: np.ndarray) -> np.ndarray:
        """Outputs ``y[0..n-1]`` [m/s] from standard normals ``z`` of shape ``(n, order)``.

        Row 0 of ``z`` draws the initial state from ``P``, row ``k >= 1`` the
        noise ``q[k-1]``.  The triangular recursion runs as first-order
        :func:`scipy.signal.lfilter` passes, one per state.
        """
        from scipy import signal

        drive = np.empty_like(z)
        drive[0] = self.P_factor @ z[0]
        drive[1:] = z[1:] @ self.Q_factor.T
        x = np.empty_like(z)
        for i in range(self.order):
            d = drive[:, i]  # a view: drive is scratch, updated in place
            for j in range(i):
                d[1:] += self.A[i, j] * x[:-1, j]
            x[:, i] = signal.lfilter([1.0], [1.0, -self.A[i, i]], d)
        return x @ self.C


@functools.lru_cache(maxsize=64)
def _shaping_filter(
    sigma: float, length: float, airspeed: float, dt: float, second_order: bool
) -> _ShapingFilter:
    """The exact discretisation of :func:`_dryden_filter` at step ``dt`` [s]."""
    import scipy.linalg
    from scipy import signal

    cont = _dryden_filter(sigma, length, airspeed, second_order)
    A_c, B_c, C_c = cont.A, cont.B, cont.C
    n = A_c.shape[0]
    A = signal.cont2discrete((A_c, B_c, C_c, cont.D), dt, method="zoh")[0]
    # Exact in theory; drop the round-off above the diagonal so the recursion
    # can stay a cascade of first-order filters.
    A = np.tril(A)
    # Van Loan [3]: Q = int_0^dt e^{A s} W e^{A^T s} ds, W = pi B B^T.
    W = _NOISE_INTENSITY * (B_c @ B_c.T)
    M = np.block([[-A_c, W], [np.zeros((n, n)), A_c.T]]) * dt
    E = scipy.linalg.expm(M)
    Q = E[n:, n:].T @ E[:n, n:]
    Q = 0.5 * (Q + Q.T)
    P = scipy.linalg.solve_continuous_lyapunov(A_c, -W)
    P = 0.5 * (P + P.T)
    arrays = (A, Q, C_c[0].copy(), P, _psd_factor(Q), _psd_factor(P))
    for a in arrays:
        a.setflags(write=False)  # shared through the cache
    return _ShapingFilter(*arrays)


# --- settings -------------------------------------------------------------------------


@dataclass(frozen=True)
class WindSettings:
    """The wind of a scenario: mean, gusts and Dryden turbulence.

    Parameters
    ----------
    mean : tuple of 3 float, default (0, 0, 0)
        Mean wind [m/s, NED], the velocity of the air (the direction it blows
        *to*).
    gusts : sequence of Gust or of mappings, default ()
        Discrete gusts; a mapping has exactly the keys ``start``,
        ``duration``, ``amplitude`` (as in a scenario file).  Stored as a
        tuple of :class:`Gust`.
    turbulence : str, default "none"
        Severity, one of :data:`TURBULENCE_LEVELS`.
    altitude : float, default 50.0
        Height above ground [m] at which the Dryden scale lengths and
        intensities are evaluated, > 0.  Clamped to the low-altitude model's
        validity, 10 ft (3.048 m) .. 1000 ft (304.8 m).
    airspeed : float or None, default None
        Speed ``V`` [m/s] at which the frozen turbulence field passes the
        vehicles (Taylor's hypothesis), > 0; sets the time scales ``L/V``.
        ``None``: the horizontal mean wind speed, at least 5 m/s.
    source : {"formctl", "rotorpy"}, default "formctl"
        Whose models make the mean and the turbulence: ours (this module) or
        RotorPy's ``ConstantWind`` and Dryden model (:mod:`sims.plants.rotorpy.wind`,
        the optional extra ``formctl[rotorpy]``; ``airspeed`` is then not
        used).  Gusts are ours either way.

    Raises
    ------
    TypeError, ValueError
        A field is malformed; the message names it, e.g. ``"wind.turbulence
        must be one of ('none', 'light', 'moderate', 'severe'), got
        'strong'"``.

    Examples
    --------
    >>> wind = WindSettings(
    ...     mean=(2.0, 0.0, 0.0),
    ...     gusts=[{"start": 1.0, "duration": 2.0, "amplitude": (0.0, 3.0, 0.0)}],
    ... )
    >>> wind.series(4, 1.0, np.random.default_rng(0)).tolist()
    [[2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 3.0, 0.0], [2.0, 0.0, 0.0]]
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gusts: tuple[Gust, ...] = ()
    turbulence: str = "none"
    altitude: float = 50.0
    airspeed: float | None = None
    source: str = "formctl"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _vector3("wind.mean", self.mean))
        object.__setattr__(self, "gusts", _as_gusts("wind.gusts", self.gusts))
        object.__setattr__(self, "turbulence", _level("wind.turbulence", self.turbulence))
        object.__setattr__(self, "altitude", as_positive_scalar("wind.altitude", self.altitude))
        if self.airspeed is not None:
            object.__setattr__(
                self, "airspeed", as_positive_scalar("wind.airspeed", self.airspeed)
            )
        if not isinstance(self.source, str) or self.source not in WIND_SOURCES:
            raise ValueError(
                f"wind.source must be one of {', '.join(WIND_SOURCES)}, got {self.source!r}"
            )
        if self.source == "rotorpy" and self.airspeed is not None:
            raise ValueError(
                "wind.airspeed is not used by RotorPy's Dryden model (wind.source = 'rotorpy'); "
                "remove it"
            )

    @property
    def is_calm(self) -> bool:
        """True when the wind is identically zero: no mean, no (non-zero) gust, no turbulence."""
        return (
            not any(self.mean)
            and not any(any(g.amplitude) for g in self.gusts)
            and self.turbulence == "none"
        )

    def _airspeed(self) -> float:
        """``V`` [m/s] of the frozen-turbulence hypothesis."""
        if self.airspeed is not None:
            return self.airspeed
        return max(math.hypot(self.mean[0], self.mean[1]), _MIN_AIRSPEED)

    def _axes(self) -> np.ndarray:
        """``R`` (3, 3): columns are the turbulence axes u, v, w in NED."""
        north, east = self.mean[0], self.mean[1]
        speed = math.hypot(north, east)
        c, s = (north / speed, east / speed) if speed > 0.0 else (1.0, 0.0)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def _filters(self, dt: float) -> tuple[_ShapingFilter, _ShapingFilter, _ShapingFilter]:
        s_u, s_v, s_w, L_u, L_v, L_w = dryden_parameters(self.turbulence, self.altitude)
        V = self._airspeed()
        return (
            _shaping_filter(s_u, L_u, V, dt, False),
            _shaping_filter(s_v, L_v, V, dt, True),
            _shaping_filter(s_w, L_w, V, dt, True),
        )

    def series(self, n_steps: int, dt: float, rng: np.random.Generator) -> np.ndarray:
        """Wind velocity [m/s, NED] at ``t_k = k dt``, ``k = 0 .. n_steps - 1``.

        Parameters
        ----------
        n_steps : int
            Number of samples, >= 0.
        dt : float
            Sample period [s], > 0.
        rng : numpy.random.Generator
            Source of the turbulence; not drawn from when ``turbulence ==
            "none"``.  The same generator state gives the same series, and a
            shorter series is a prefix of a longer one.

        Returns
        -------
        numpy.ndarray, shape (n_steps, 3)
            Mean + gusts + turbulence.

        Raises
        ------
        TypeError, ValueError
            ``n_steps``, ``dt`` or ``rng`` is malformed.
        """
        n = as_positive_int("n_steps", n_steps, minimum=0)
        dt = as_positive_scalar("dt", dt)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        t = dt * np.arange(n)
        if self.source == "rotorpy":
            from sims.plants.rotorpy.wind import rotorpy_wind_series

            out = rotorpy_wind_series(self, n, dt, rng)
            for gust in self.gusts:
                out += gust.velocity(t)
            return out
        out = np.tile(np.asarray(self.mean), (n, 1))
        for gust in self.gusts:
            out += gust.velocity(t)
        if self.turbulence != "none" and n > 0:
            f_u, f_v, f_w = self._filters(dt)
            z = rng.standard_normal((n, f_u.order + f_v.order + f_w.order))
            k_v = f_u.order + f_v.order
            uvw = np.column_stack(
                [
                    f_u.simulate(z[:, : f_u.order]),
                    f_v.simulate(z[:, f_u.order : k_v]),
                    f_w.simulate(z[:, k_v:]),
                ]
            )
            out += uvw @ self._axes().T
        return out
