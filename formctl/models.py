"""Quadrotor models: the nonlinear 6DOF EOM and its linearisations.

State order of the full model (NED inertial position, body velocities,
Euler angles, body rates)::

    [x, y, z, u, v, w, phi, theta, psi, p, q, r]

Controls: ``[T_total, M_phi, M_theta, M_psi]`` [N, N m, N m, N m].

TODO(helper): derivatives, mixer, linearized (being written).
"""

from __future__ import annotations

import control as ct
import numpy as np

from .params import QuadrotorParams

__all__ = [
    "HORIZONTAL_STATES",
    "VERTICAL_STATES",
    "control_transform",
    "horizontal",
    "state_transform",
    "vertical",
]

#: Names of the normalised horizontal state of eq. (43), in order.
HORIZONTAL_STATES = ("x", "y", "u", "v", "theta~", "phi~", "q~", "p~")
#: Names of the vertical state of eq. (38), in order.
VERTICAL_STATES = ("h", "w")


def state_transform(params: QuadrotorParams | None = None) -> np.ndarray:
    """``T_s`` of eq. (43): physical ``x_h = T_s @ x~_h``.

    ``x_h = [x, y, u, v, theta, phi, q, p]`` and
    ``x~_h = [x, y, u, v, -g theta, g phi, -g q, g p]``.
    """
    p = params or QuadrotorParams()
    return np.diag([1.0, 1.0, 1.0, 1.0, -1.0 / p.g, 1.0 / p.g, -1.0 / p.g, 1.0 / p.g])


def control_transform(params: QuadrotorParams | None = None) -> np.ndarray:
    """``T_u`` of eq. (43): physical ``[M_theta, M_phi] = T_u @ [M~_theta, M~_phi]``."""
    p = params or QuadrotorParams()
    return np.diag([-p.Iyy / p.g, p.Ixx / p.g])


def _physical_horizontal(p: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (13), both axes interleaved in the order of eq. (43)."""
    A = np.zeros((8, 8))
    A[0, 2] = A[1, 3] = 1.0  # x' = u, y' = v
    A[2, 4] = -p.g  # u' = -g theta
    A[3, 5] = p.g  # v' = g phi
    A[4, 6] = A[5, 7] = 1.0  # theta' = q, phi' = p
    B = np.zeros((8, 2))
    B[6, 0] = 1.0 / p.Iyy  # q' = M_theta / Iyy
    B[7, 1] = 1.0 / p.Ixx  # p' = M_phi / Ixx
    return A, B


def horizontal(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """The normalised horizontal model of eqs. (43)-(44).

    The physical model of eq. (13) is transformed with ``T_s`` and ``T_u``:
    ``A~ = T_s^-1 A T_s``, ``B~ = T_s^-1 B T_u``, which gives the pure chain of
    integrators of eq. (44), independent of the parameters.

    Returns
    -------
    control.StateSpace
        Continuous-time, state ``[x, y, u, v, th~, ph~, q~, p~]``, inputs
        ``[M~_theta, M~_phi]`` [m/s^4], output ``C = I_8``.
    """
    p = params or QuadrotorParams()
    A, B = _physical_horizontal(p)
    Ts, Tu = state_transform(p), control_transform(p)
    Ts_inv = np.diag(1.0 / np.diag(Ts))
    At = Ts_inv @ A @ Ts
    Bt = Ts_inv @ B @ Tu
    return ct.ss(
        At,
        Bt,
        np.eye(8),
        np.zeros((8, 2)),
        states=list(HORIZONTAL_STATES),
        inputs=["M~theta", "M~phi"],
        name="horizontal",
    )


def vertical(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """The vertical model of eq. (38): state ``[h, w]``, input ``dT`` [N].

    ``h = -z`` is the altitude [m] (up positive) and ``w`` the body z-velocity
    [m/s] (down positive), so ``h' = -w`` and ``w' = -dT / m``.
    """
    p = params or QuadrotorParams()
    A = np.array([[0.0, -1.0], [0.0, 0.0]])
    B = np.array([[0.0], [-1.0 / p.m]])
    return ct.ss(
        A, B, np.eye(2), np.zeros((2, 1)), states=list(VERTICAL_STATES), inputs=["dT"],
        name="vertical",
    )
