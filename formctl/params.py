"""Physical parameters of one quadrotor."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from solvers.validation import as_positive_scalar

from . import paper

__all__ = ["QuadrotorParams", "as_params"]


@dataclass(frozen=True)
class QuadrotorParams:
    """Rigid-body and rotor parameters of a quadrotor in the ``x`` configuration.

    Defaults are the lab quadrotor of Table 4 of the paper; the rotor torque
    coefficient is not in the paper (see ``k_tau``).

    Parameters
    ----------
    m : float, default 1.5
        Mass [kg].  Table 4: 1.5.
    g : float, default 9.807
        Gravitational acceleration [m/s^2].  Table 4: 9.807.
    L : float, default 0.225
        Arm length, centre of gravity to rotor axis [m].  Table 4: 0.225.
    Ixx, Iyy, Izz : float, default 0.022, 0.022, 0.0018
        Principal moments of inertia [kg m^2].  Table 4: 0.022, 0.022, 0.0018.
    k_tau : float, default 0.016
        Rotor drag-torque coefficient [m]: rotor ``i`` produces a reaction
        torque ``tau_i = k_tau * T_i`` (eq. 2).  The paper gives no value; the
        default 0.016 m is a typical ratio for 8-10 inch propellers and only
        matters when rotor thrusts are mapped to and from the yaw moment of
        eq. (12).

    Raises
    ------
    ValueError
        If any parameter is not a finite positive number.

    Examples
    --------
    >>> from formctl import QuadrotorParams
    >>> QuadrotorParams().hover_thrust  # m g [N]
    14.7105
    """

    m: float = paper.MASS
    g: float = paper.GRAVITY
    L: float = paper.ARM_LENGTH
    Ixx: float = paper.IXX
    Iyy: float = paper.IYY
    Izz: float = paper.IZZ
    k_tau: float = 0.016

    def __post_init__(self) -> None:
        for name in ("m", "g", "L", "Ixx", "Iyy", "Izz", "k_tau"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))

    @cached_property  # every control step, for every vehicle; the fields are frozen
    def hover_thrust(self) -> float:
        """Total thrust at hover, ``T_total,0 = m g`` [N] (Table 2)."""
        return self.m * self.g


def as_params(params: QuadrotorParams | None) -> QuadrotorParams:
    """``params``, or Table 4's vehicle for ``None``.

    Parameters
    ----------
    params : QuadrotorParams or None
        A vehicle's parameters.

    Returns
    -------
    QuadrotorParams

    Raises
    ------
    TypeError
        If ``params`` is neither.
    """
    if params is None:
        return _TABLE_4
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams or None, got {type(params).__name__}")
    return params


_TABLE_4 = QuadrotorParams()
