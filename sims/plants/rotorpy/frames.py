r"""Our frames and controls to RotorPy's and back: the one place they are converted.

Ours (:mod:`formctl.dynamics`): the inertial frame ``I`` is NED (``x``
north, ``y`` east, ``z`` down), the body frame ``B`` is FRD (forward, right,
down), the attitude is the ZYX Euler angles of eq. (5),
``R_B2I = Rz(psi) Ry(theta) Rx(phi)``, the velocity ``(u, v, w)`` and the
rates ``(p, q, r)`` are body components, and the thrust pushes along ``-b3``.

RotorPy (``rotorpy.vehicles.multirotor.Multirotor``): the world frame has
``z`` up (gravity ``-g e3``), the body frame is FLU (forward, left, up, rotor
thrust along ``+b3``), the attitude is a unit quaternion ``[i, j, k, w]``
(scalar last, SciPy's convention) rotating body to world, the velocity ``v``
is the *world* velocity and ``w`` the body rates.  RotorPy's world has no
geographic meaning; we take it as ENU (east, north, up), the ROS convention
(REP 103), so that

.. math::

    \mathbf p_{ENU} = Q\,\mathbf p_{NED},\qquad
    R_{FLU\to ENU} = Q\,R_{B2I}\,P,\qquad
    Q = \begin{bmatrix}0&1&0\\1&0&0\\0&0&-1\end{bmatrix},\quad
    P = \operatorname{diag}(1, -1, -1),

with ``Q = Q^T = Q^{-1}`` and ``P = P^T = P^{-1}``.  A body vector changes
as ``b_FLU = P b_FRD``: the rates are ``(p, -q, -r)`` and the moments
``(M_phi, -M_theta, -M_psi)``; the collective thrust is the same number
(ours along ``-b3`` FRD is RotorPy's ``+b3`` FLU).  Altitude is ``-z`` NED
and ``+z`` ENU.  The yaw of RotorPy's body ``x`` axis from ENU's ``x`` (east),
counter-clockwise, is ``pi/2 - psi``.

References
----------
Hsu, Chen et al., "Quadrotor Formation Strategies Based on Distributed
Consensus and Model Predictive Controls", eqs. (5)-(11).
S. Folk et al., RotorPy, ``rotorpy/vehicles/multirotor.py`` (state and
``cmd_ctbm`` conventions).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from formctl.dynamics import rotation_i2b
from formctl.exceptions import DimensionError

__all__ = [
    "P_FRD_FLU",
    "Q_NED_ENU",
    "controls_from_ctbm",
    "ctbm_from_controls",
    "euler_from_quaternion",
    "quaternion_from_euler",
    "rotorpy_state",
    "state_from_rotorpy",
    "vector_to_enu",
    "vector_to_ned",
]

#: NED <-> ENU (symmetric, its own inverse).
Q_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
Q_NED_ENU.setflags(write=False)
#: FRD <-> FLU (symmetric, its own inverse).
P_FRD_FLU = np.diag([1.0, -1.0, -1.0])
P_FRD_FLU.setflags(write=False)
_FLIP = np.array([1.0, -1.0, -1.0])  # P as a vector: b_FLU = _FLIP * b_FRD


def _vector(name: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise DimensionError(f"{name} must have shape ({n},), got shape {arr.shape}")
    return arr


def vector_to_enu(ned: Any) -> np.ndarray:
    """A world vector (position, velocity, wind) from NED to RotorPy's ENU world.

    Parameters
    ----------
    ned : array_like, shape (3,)
        North, east, down components.

    Returns
    -------
    numpy.ndarray, shape (3,)
        East, north, up components, in the same unit.

    Examples
    --------
    >>> vector_to_enu([1.0, 2.0, -3.0]).tolist()  # 1 m north, 2 m east, 3 m up
    [2.0, 1.0, 3.0]
    """
    return Q_NED_ENU @ _vector("ned", ned, 3)


def vector_to_ned(enu: Any) -> np.ndarray:
    """A world vector from RotorPy's ENU world to NED (the inverse of :func:`vector_to_enu`).

    Parameters
    ----------
    enu : array_like, shape (3,)
        East, north, up components.

    Returns
    -------
    numpy.ndarray, shape (3,)
        North, east, down components, in the same unit.
    """
    return Q_NED_ENU @ _vector("enu", enu, 3)


def quaternion_from_euler(angles: Any) -> np.ndarray:
    """RotorPy's attitude ``[i, j, k, w]`` (FLU body to ENU world) from eq. (5)'s angles.

    Parameters
    ----------
    angles : array_like, shape (3,)
        ``[phi, theta, psi]`` [rad].

    Returns
    -------
    numpy.ndarray, shape (4,)
        Unit quaternion, scalar last, with ``w >= 0``.

    Examples
    --------
    >>> import numpy as np
    >>> q = quaternion_from_euler([0.0, 0.0, 0.0])  # facing north = ENU yaw of 90 deg
    >>> np.round(q, 6).tolist()
    [0.0, 0.0, 0.707107, 0.707107]
    """
    r_b2i = rotation_i2b(_vector("angles", angles, 3)).T
    q = Rotation.from_matrix(Q_NED_ENU @ r_b2i @ P_FRD_FLU).as_quat()
    return -q if q[3] < 0.0 else q


def euler_from_quaternion(quaternion: Any, psi_near: float = 0.0) -> np.ndarray:
    """Eq. (5)'s ``[phi, theta, psi]`` [rad] from RotorPy's attitude quaternion.

    Parameters
    ----------
    quaternion : array_like, shape (4,)
        ``[i, j, k, w]``, FLU body to ENU world; normalised here.
    psi_near : float, default 0
        ``psi`` is returned within ``pi`` of this value [rad], so that a
        heading that winds up (our state's ``psi`` is not wrapped) stays
        continuous from one step to the next.

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``phi`` in ``(-pi, pi]``, ``theta`` in ``[-pi/2, pi/2]``, ``psi`` near ``psi_near``.

    Examples
    --------
    >>> import numpy as np
    >>> a = [0.1, -0.2, 3.0]
    >>> bool(np.allclose(euler_from_quaternion(quaternion_from_euler(a), 3.0), a))
    True
    """
    q = _vector("quaternion", quaternion, 4)
    r = Q_NED_ENU @ Rotation.from_quat(q).as_matrix() @ P_FRD_FLU  # R_B2I
    theta = -math.asin(min(1.0, max(-1.0, r[2, 0])))
    phi = math.atan2(r[2, 1], r[2, 2])
    psi = math.atan2(r[1, 0], r[0, 0])
    psi += 2.0 * math.pi * round((psi_near - psi) / (2.0 * math.pi))
    return np.array([phi, theta, psi])


def rotorpy_state(
    state: Any, rotor_speeds: Any, wind_ned: Any = (0.0, 0.0, 0.0)
) -> dict[str, np.ndarray]:
    """RotorPy's state dict from our 12-state (:data:`formctl.dynamics.STATES`).

    Parameters
    ----------
    state : array_like, shape (12,)
        ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]``, NED / FRD.
    rotor_speeds : array_like, shape (4,)
        RotorPy's rotor speeds [rad/s] (not part of our state).
    wind_ned : array_like, shape (3,), default calm
        Wind velocity [m/s, NED].

    Returns
    -------
    dict
        Keys ``x``, ``v``, ``q``, ``w``, ``wind``, ``rotor_speeds``: ENU
        position and world velocity, FLU-to-ENU quaternion, FLU body rates,
        ENU wind.
    """
    s = _vector("state", state, 12)
    r_b2i = rotation_i2b(s[6:9]).T
    return {
        "x": Q_NED_ENU @ s[0:3],
        "v": Q_NED_ENU @ (r_b2i @ s[3:6]),
        "q": quaternion_from_euler(s[6:9]),
        "w": _FLIP * s[9:12],
        "wind": vector_to_enu(wind_ned),
        "rotor_speeds": _vector("rotor_speeds", rotor_speeds, 4).copy(),
    }


def state_from_rotorpy(rotorpy: dict[str, Any], psi_near: float = 0.0) -> np.ndarray:
    """Our 12-state from RotorPy's state dict (the inverse of :func:`rotorpy_state`).

    Parameters
    ----------
    rotorpy : dict
        RotorPy's state: ``x``, ``v`` (ENU world [m, m/s]), ``q`` (attitude
        quaternion), ``w`` (FLU body rates [rad/s]).
    psi_near : float, default 0.0
        The yaw [rad] returned is within ``pi`` of this
        (:func:`euler_from_quaternion`).

    Returns
    -------
    numpy.ndarray, shape (12,)
        ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` (NED / FRD).
    """
    angles = euler_from_quaternion(rotorpy["q"], psi_near)
    r_i2b = rotation_i2b(angles)
    out = np.empty(12)
    out[0:3] = Q_NED_ENU @ _vector("x", rotorpy["x"], 3)
    out[3:6] = r_i2b @ (Q_NED_ENU @ _vector("v", rotorpy["v"], 3))
    out[6:9] = angles
    out[9:12] = _FLIP * _vector("w", rotorpy["w"], 3)
    return out


def ctbm_from_controls(controls: Any) -> dict[str, Any]:
    """RotorPy's ``cmd_ctbm`` control dict from our ``[T_total, M_phi, M_theta, M_psi]``.

    The collective thrust [N] is the same number; the moments [N m] are FRD
    body components, RotorPy's FLU ones are ``(M_phi, -M_theta, -M_psi)``.

    Parameters
    ----------
    controls : array_like, shape (4,)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m].

    Returns
    -------
    dict
        ``cmd_thrust`` (float [N]) and ``cmd_moment`` (array (3,) [N m], FLU).

    Examples
    --------
    >>> c = ctbm_from_controls([5.0, 0.1, 0.2, 0.3])
    >>> c["cmd_thrust"], c["cmd_moment"].tolist()
    (5.0, [0.1, -0.2, -0.3])
    """
    u = _vector("controls", controls, 4)
    return {"cmd_thrust": float(u[0]), "cmd_moment": _FLIP * u[1:4]}


def controls_from_ctbm(thrust: float, moment_flu: Any) -> np.ndarray:
    """Our controls from a collective thrust and FLU moments.

    Parameters
    ----------
    thrust : float
        Collective thrust [N].
    moment_flu : array_like, shape (3,)
        Body moments [N m] in RotorPy's FLU axes.

    Returns
    -------
    numpy.ndarray, shape (4,)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m], FRD.
    """
    return np.concatenate(([float(thrust)], _FLIP * _vector("moment_flu", moment_flu, 3)))
