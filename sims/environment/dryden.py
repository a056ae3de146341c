"""Dryden turbulence, low-altitude form (MIL-F-8785C 3.7.2): parameters and shaping filters.

The continuous random turbulence of the Dryden model (MIL-F-8785C section
3.7.2 [1]_, the same model in MIL-HDBK-1797 [2]_): its intensities and scale
lengths from the severity and the altitude (:func:`dryden_parameters`), the
continuous shaping filter of each axis (:func:`dryden_filter`) and its exact
discretisation at a sample period (:func:`shaping_filter`, a
:class:`ShapingFilter`).  :class:`sims.environment.wind.WindSettings` draws
a run's turbulence through them.

Each Dryden component is white noise through its shaping filter, discretised
exactly (state transition :math:`e^{A\\,dt}`, process noise covariance by Van
Loan's method [3]_), started in its stationary distribution so that the series
has no spin-up transient: every sample has exactly the handbook's variance.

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
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from solvers.validation import as_positive_scalar

if TYPE_CHECKING:
    from scipy import signal

__all__ = [
    "FT",
    "KT",
    "TURBULENCE_LEVELS",
    "ShapingFilter",
    "as_turbulence_level",
    "dryden_filter",
    "dryden_parameters",
    "shaping_filter",
]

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


def as_turbulence_level(name: str, value: Any) -> str:
    """``value``, one of :data:`TURBULENCE_LEVELS`.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : object
        The level given.

    Returns
    -------
    str

    Raises
    ------
    TypeError
        If ``value`` is not a string.
    ValueError
        If it is not one of :data:`TURBULENCE_LEVELS`.
    """
    message = f"{name} must be one of {TURBULENCE_LEVELS}, got {value!r}"
    if not isinstance(value, str):
        raise TypeError(message)
    if value not in TURBULENCE_LEVELS:
        raise ValueError(message)
    return value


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
    as_turbulence_level("level", level)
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


def dryden_filter(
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

    Parameters
    ----------
    sigma : float
        Turbulence intensity of the axis [m/s].
    length : float
        Scale length ``L`` of the axis [m].
    airspeed : float
        ``V`` [m/s], > 0.
    second_order : bool
        The lateral / vertical form (else the longitudinal one).

    Returns
    -------
    scipy.signal.StateSpace
        Input: unit white noise; output: the gust velocity [m/s].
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
class ShapingFilter:
    """One Dryden axis sampled exactly at a step ``dt``.

    ``x[k+1] = A x[k] + q[k]``, ``q[k] ~ N(0, Q)``, ``y[k] = C x[k]``;
    ``P`` is the stationary covariance (``P = A P A^T + Q``), from which the
    first state is drawn.  Built by :func:`shaping_filter`.

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        Lower-triangular state transition over one step, ``e^{A_c dt}``.
    Q : numpy.ndarray, shape (n, n)
        Process noise covariance per step.
    C : numpy.ndarray, shape (n,)
        Output row [m/s per state].
    P : numpy.ndarray, shape (n, n)
        Stationary state covariance.
    Q_factor : numpy.ndarray, shape (n, n)
        ``F`` with ``F F^T = Q``.
    P_factor : numpy.ndarray, shape (n, n)
        ``F`` with ``F F^T = P``.
    """

    A: np.ndarray  # (n, n), lower triangular, e^{A_c dt}
    Q: np.ndarray  # (n, n), process noise covariance per step
    C: np.ndarray  # (n,), output row [m/s per state]
    P: np.ndarray  # (n, n), stationary state covariance
    Q_factor: np.ndarray
    P_factor: np.ndarray

    @property
    def order(self) -> int:
        """Number of states ``n`` (1 for the longitudinal axis, 2 for the others)."""
        return self.A.shape[0]

    def simulate(self, z: np.ndarray) -> np.ndarray:
        """The filter's outputs driven by standard normal draws.

        Row 0 of ``z`` draws the initial state from ``P``, row ``k >= 1`` the
        noise ``q[k-1]``.  The triangular recursion runs as first-order
        :func:`scipy.signal.lfilter` passes, one per state.

        Parameters
        ----------
        z : numpy.ndarray, shape (K, order)
            Standard normal draws, one row per sample.

        Returns
        -------
        numpy.ndarray, shape (K,)
            The gust velocity ``y[0..K-1]`` [m/s] of this axis.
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
def shaping_filter(
    sigma: float, length: float, airspeed: float, dt: float, second_order: bool
) -> ShapingFilter:
    """The exact discretisation of :func:`dryden_filter` at step ``dt``.

    Cached, its arrays read-only.

    Parameters
    ----------
    sigma : float
        Turbulence intensity of the axis [m/s].
    length : float
        Scale length ``L`` of the axis [m].
    airspeed : float
        ``V`` [m/s], > 0.
    dt : float
        Sample step [s].
    second_order : bool
        The lateral / vertical form (else the longitudinal one).

    Returns
    -------
    ShapingFilter
    """
    import scipy.linalg
    from scipy import signal

    cont = dryden_filter(sigma, length, airspeed, second_order)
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
    return ShapingFilter(*arrays)
