"""RotorPy's vehicles: their parameter files as our :class:`~formctl.params.QuadrotorParams`.

RotorPy (PyPI ``rotorpy``, MIT) is an optional extra, ``pip install
"formctl[rotorpy]"``; this module is the one place that imports it and says
how to install it when it is missing (:func:`require_rotorpy`).

The controllers are designed from the flown vehicle's own numbers
(:func:`quadrotor_params`), read from RotorPy's parameter file:

================  =========================================  ============================
ours              RotorPy ``quad_params``                    note
================  =========================================  ============================
``m``             ``mass``                                   kg
``Ixx .. Izz``    ``Ixx``, ``Iyy``, ``Izz``                  products of inertia must be 0
``L``             ``|rotor_pos['r1']|``                      rotors at 45 deg (x config)
``k_tau``         ``k_m / k_eta``                            m: ``tau_i = k_tau T_i``
``g``             9.81                                       hard-coded in ``Multirotor``
rotor limits      ``k_eta * rotor_speed_{min,max}**2``       N per rotor
================  =========================================  ============================
"""

from __future__ import annotations

import copy
import importlib
import math
from typing import Any

import numpy as np

from formctl.params import QuadrotorParams
from solvers.exceptions import FormctlError

__all__ = [
    "INSTALL_HINT",
    "ROTORPY_GRAVITY",
    "VEHICLES",
    "PlantNotAvailableError",
    "quadrotor_params",
    "require_rotorpy",
    "rotor_thrust_limits",
    "vehicle_params",
]

#: Vehicles whose parameter files RotorPy ships, by our name -> RotorPy module.
VEHICLES = {
    "hummingbird": "rotorpy.vehicles.hummingbird_params",  # AscTec Hummingbird, 0.5 kg
    "crazyflie": "rotorpy.vehicles.crazyflie_params",  # Bitcraze Crazyflie 2.0, 30 g
}
#: Gravitational acceleration [m/s^2] of RotorPy's ``Multirotor`` (not a parameter there).
ROTORPY_GRAVITY = 9.81
#: What to run when RotorPy is missing.
INSTALL_HINT = 'pip install "formctl[rotorpy]"'


class PlantNotAvailableError(FormctlError, ImportError):
    """A plant model was asked for whose optional package is not installed."""


def require_rotorpy() -> None:
    """Import RotorPy's multirotor module, or say how to install it.

    Raises
    ------
    PlantNotAvailableError
        If ``rotorpy`` cannot be imported.
    """
    try:
        importlib.import_module("rotorpy.vehicles.multirotor")
    except ImportError as exc:
        raise PlantNotAvailableError(
            f"plant model 'rotorpy' needs the RotorPy package, which is not installed "
            f"({exc}); install it with: {INSTALL_HINT}"
        ) from exc


def vehicle_params(vehicle: str) -> dict[str, Any]:
    """A deep copy of RotorPy's ``quad_params`` of ``vehicle``.

    Parameters
    ----------
    vehicle : str
        One of :data:`VEHICLES` (``"hummingbird"``, ``"crazyflie"``).

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        If ``vehicle`` is not one of :data:`VEHICLES`.
    PlantNotAvailableError
        If RotorPy is not installed.
    """
    if vehicle not in VEHICLES:
        raise ValueError(f"vehicle must be one of {', '.join(VEHICLES)}, got {vehicle!r}")
    require_rotorpy()
    return copy.deepcopy(importlib.import_module(VEHICLES[vehicle]).quad_params)


def _arm_length(quad: dict[str, Any]) -> float:
    """The common arm length [m]; our mixer (eq. 12) needs four rotors at 45 deg in an X."""
    pos = np.array([quad["rotor_pos"][k] for k in ("r1", "r2", "r3", "r4")], dtype=float)
    arms = np.hypot(pos[:, 0], pos[:, 1])
    if quad.get("num_rotors") != 4 or not np.allclose(np.abs(pos[:, 0]), np.abs(pos[:, 1])):
        raise ValueError(
            "quad_params must describe 4 rotors at 45 deg to the body axes (an x configuration), "
            f"got rotor_pos {pos.tolist()}"
        )
    if not np.allclose(arms, arms[0]) or np.any(np.abs(pos[:, 2]) > 1e-12):
        raise ValueError(
            f"quad_params rotors must share one arm length in the body plane, got {pos}"
        )
    return float(arms[0])


def quadrotor_params(quad: dict[str, Any]) -> QuadrotorParams:
    """Our design parameters from a RotorPy ``quad_params`` dict (table in the module doc).

    Parameters
    ----------
    quad : dict
        RotorPy's ``quad_params`` (``mass`` [kg], ``Ixx`` ... [kg m^2],
        ``rotor_pos`` [m], ``k_eta``, ``k_m``).

    Returns
    -------
    QuadrotorParams

    Raises
    ------
    ValueError
        If the vehicle is not a symmetric X quadrotor (products of inertia,
        rotor positions), or a value is out of range.

    Examples
    --------
    >>> quad = {
    ...     "mass": 0.5,
    ...     "Ixx": 3.65e-3,
    ...     "Iyy": 3.68e-3,
    ...     "Izz": 7.03e-3,
    ...     "Ixy": 0.0,
    ...     "Ixz": 0.0,
    ...     "Iyz": 0.0,
    ...     "num_rotors": 4,
    ...     "rotor_pos": {
    ...         k: 0.17 * np.array([sx, sy, 0.0]) / math.sqrt(2)
    ...         for k, sx, sy in (("r1", 1, 1), ("r2", 1, -1), ("r3", -1, -1), ("r4", -1, 1))
    ...     },
    ...     "k_eta": 5.57e-06,
    ...     "k_m": 1.36e-07,
    ... }
    >>> p = quadrotor_params(quad)
    >>> round(p.L, 6), round(p.k_tau, 6), p.g
    (0.17, 0.024417, 9.81)
    """
    for name in ("Ixy", "Ixz", "Iyz"):
        if quad.get(name, 0.0) != 0.0:
            raise ValueError(
                f"quad_params {name} must be 0 (eq. 4: diagonal inertia), got {quad[name]}"
            )
    return QuadrotorParams(
        m=quad["mass"],
        g=ROTORPY_GRAVITY,
        L=_arm_length(quad),
        Ixx=quad["Ixx"],
        Iyy=quad["Iyy"],
        Izz=quad["Izz"],
        k_tau=quad["k_m"] / quad["k_eta"],
    )


def rotor_thrust_limits(quad: dict[str, Any]) -> tuple[float, float]:
    """Each rotor's thrust range, ``k_eta * omega**2`` at RotorPy's rotor speed limits.

    Parameters
    ----------
    quad : dict
        RotorPy's ``quad_params`` (``k_eta`` [N s^2/rad^2],
        ``rotor_speed_min``, ``rotor_speed_max`` [rad/s]).

    Returns
    -------
    (float, float)
        ``(t_min, t_max)`` [N].

    Examples
    --------
    >>> lo, hi = rotor_thrust_limits(
    ...     {"k_eta": 5.57e-6, "rotor_speed_min": 0, "rotor_speed_max": 1500}
    ... )
    >>> lo, round(hi, 4)
    (0.0, 12.5325)
    """
    k = quad["k_eta"]
    return (
        k * math.pow(quad["rotor_speed_min"], 2),
        k * math.pow(quad["rotor_speed_max"], 2),
    )
