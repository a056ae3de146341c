r"""What the rotors can give: a thrust and moment budget derived from per-rotor limits.

The QPs of the horizontal MPC bound the normalised moments ``[M~theta,
M~phi]`` (eq. 43) and the vertical LQT's command is clipped to a thrust range;
:func:`rotor_budget` chooses those bounds so that any combination of them
maps, through the inverse of eq. (12), to rotor thrusts inside ``[t_min,
t_max]``.  With the hover thrust per rotor ``t_0 = m g / 4`` and the headroom
``h = min(t_max - t_0, t_0 - t_min)``, the headroom is shared out:

.. math::
    T \in [4 (t_0 - s_T (t_0 - t_{min})),\; 4 (t_0 + s_T (t_{max} - t_0))], \quad
    |M_\phi|, |M_\theta| \le s_M h \cdot 4 a, \quad |M_\psi| \le s_\psi h \cdot 4 k_\tau,

``a = L \sqrt 2 / 2``, with shares ``s_T + 2 s_M + s_psi = 1``: every rotor's
thrust ``T/4 +- M_phi/(4a) +- M_theta/(4a) +- M_psi/(4 k_tau)`` stays inside
its limits.  The budget uses the design (nominal) parameters: a vehicle
heavier than designed, or with weaker rotors, has less than this.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import NDArray

from solvers.validation import as_positive_scalar

from .params import QuadrotorParams

__all__ = ["DEFAULT_SHARES", "RotorBudget", "rotor_budget", "rotor_pair"]

#: Shares of the rotor headroom: thrust, each of roll and pitch, yaw.
DEFAULT_SHARES = (0.5, 0.2, 0.1)


@dataclass(frozen=True)
class RotorBudget:
    """Bounds of the commands that keep every rotor inside its limits.

    Built by :func:`rotor_budget`; the fields are stored as given.

    Parameters
    ----------
    thrust : (float, float)
        ``T_total`` range [N].
    moment : float
        ``|M~theta|, |M~phi| <=`` this [m/s^4] (the normalised moments of eq. 43).
    yaw_moment : float
        ``|M_psi| <=`` this [N m].
    rotor_limits : (float, float)
        The per-rotor thrust range [N] it was derived from.

    See Also
    --------
    rotor_budget : The budget of a vehicle and its per-rotor limits.
    """

    thrust: tuple[float, float]
    moment: float
    yaw_moment: float
    rotor_limits: tuple[float, float]

    @overload
    def clip_thrust(self, thrust: float) -> float: ...
    @overload
    def clip_thrust(self, thrust: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def clip_thrust(self, thrust: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """Clip a total thrust to the budget's range.

        Parameters
        ----------
        thrust : float or numpy.ndarray
            Total thrust ``T_total`` [N] of one vehicle, or an array of them.

        Returns
        -------
        float or numpy.ndarray
            ``thrust`` clipped to :attr:`thrust`, of the same kind as the input.
        """
        lo, hi = self.thrust
        if isinstance(thrust, np.ndarray):
            return np.minimum(np.maximum(thrust, lo), hi)
        return min(max(thrust, lo), hi)

    @overload
    def clip_yaw(self, m_psi: float) -> float: ...
    @overload
    def clip_yaw(self, m_psi: NDArray[np.float64]) -> NDArray[np.float64]: ...

    def clip_yaw(self, m_psi: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
        """Clip a yaw moment to ``+-`` :attr:`yaw_moment`.

        Parameters
        ----------
        m_psi : float or numpy.ndarray
            Yaw moment ``M_psi`` [N m] of one vehicle, or an array of them.

        Returns
        -------
        float or numpy.ndarray
            ``m_psi`` clipped to ``[-yaw_moment, yaw_moment]``, of the same kind as the input.
        """
        y = self.yaw_moment
        if isinstance(m_psi, np.ndarray):
            return np.minimum(np.maximum(m_psi, -y), y)
        return min(max(m_psi, -y), y)


def rotor_pair(rotor_limits: Sequence[float]) -> tuple[float, float]:
    """Check a per-rotor thrust range.

    Parameters
    ----------
    rotor_limits : (t_min, t_max)
        Per-rotor thrust range [N], ``0 <= t_min < t_max``; any pair of real numbers.

    Returns
    -------
    (float, float)
        ``(t_min, t_max)`` as floats.

    Raises
    ------
    ValueError
        If ``rotor_limits`` is not a pair, or its values are not finite with
        ``0 <= t_min < t_max``.

    Examples
    --------
    >>> rotor_pair([0, 7])
    (0.0, 7.0)
    """
    if isinstance(rotor_limits, (str, bytes)):
        raise ValueError(f"rotor_limits must be a pair (t_min, t_max) in N, got {rotor_limits!r}")
    try:
        t_min, t_max = rotor_limits
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"rotor_limits must be a pair (t_min, t_max) in N, got {rotor_limits!r}"
        ) from exc
    t_min = as_positive_scalar("rotor_limits t_min", t_min, allow_zero=True)
    t_max = as_positive_scalar("rotor_limits t_max", t_max)
    if t_max <= t_min:
        raise ValueError(f"rotor_limits t_max must be > t_min = {t_min:g} N, got {t_max:g} N")
    return t_min, t_max


def rotor_budget(
    params: QuadrotorParams,
    rotor_limits: Sequence[float],
    shares: tuple[float, float, float] = DEFAULT_SHARES,
) -> RotorBudget:
    """The :class:`RotorBudget` of ``rotor_limits`` for a vehicle of ``params``.

    Parameters
    ----------
    params : QuadrotorParams
        Design parameters (mass, arm, inertia, ``k_tau``).
    rotor_limits : (t_min, t_max)
        Per-rotor thrust range [N], ``0 <= t_min < m g / 4 < t_max``.
    shares : (s_T, s_M, s_psi), default (0.5, 0.2, 0.1)
        Shares of the headroom for thrust, each of roll and pitch, and yaw;
        positive, ``s_T + 2 s_M + s_psi <= 1``.

    Returns
    -------
    RotorBudget
        The thrust range and the moment bounds of the module's formula.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`~formctl.params.QuadrotorParams`.
    ValueError
        If the limits cannot hold hover with headroom, or the shares are not
        as above.

    Examples
    --------
    >>> b = rotor_budget(QuadrotorParams(), (0.0, 7.0))
    >>> [round(v, 2) for v in b.thrust], round(b.moment, 1)
    ([7.36, 21.36], 188.5)
    """
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
    t_min, t_max = rotor_pair(rotor_limits)
    t0 = params.hover_thrust / 4
    if not t_min < t0 < t_max:
        raise ValueError(
            f"rotor_limits must bracket the hover thrust per rotor m g / 4 = {t0:.4g} N with "
            f"headroom on both sides, got ({t_min:g}, {t_max:g}) N"
        )
    s_t, s_m, s_psi = (as_positive_scalar(f"shares[{i}]", v) for i, v in enumerate(shares))
    if s_t + 2 * s_m + s_psi > 1.0 + 1e-12:
        raise ValueError(
            f"shares must satisfy s_T + 2 s_M + s_psi <= 1, got {s_t + 2 * s_m + s_psi:.4g}"
        )
    head = min(t_max - t0, t0 - t_min)
    a = math.sqrt(2.0) / 2.0 * params.L
    moment = s_m * head * 4 * a  # [N m]
    return RotorBudget(
        thrust=(4 * (t0 - s_t * (t0 - t_min)), 4 * (t0 + s_t * (t_max - t0))),
        moment=moment * params.g / max(params.Ixx, params.Iyy),
        yaw_moment=s_psi * head * 4 * params.k_tau,
        rotor_limits=(t_min, t_max),
    )
