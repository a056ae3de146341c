"""What the controllers see of a 6DOF state: the linear models' states.

The horizontal model of eq. (44) and the vertical model of eq. (38) were
obtained at hover, where the body velocities ``(u, v, w)`` equal the inertial
ones ``(x', y', z')`` (at zero yaw).  Away from hover they differ: flying level
at 5 m/s pitched 20 deg, the body ``w`` reads 1.7 m/s of vertical speed that is
not there, and the LQT of eq. (19) fights it.  The models' velocity states are the
velocities that integrate into their positions (``x' = u``, ``h' = -w``), so
``velocity="inertial"`` (the default) feeds them ``x', y'`` and ``w = z'``
from eqs. (7)-(8); ``velocity="body"`` is the literal reading of eq. (13),
kept for comparison.  Measured on a 90 deg turn at 5 m/s (docs/paper-notes.md):
the followers' worst formation error drops from 8.5 m to 1.9 m and the altitude
error from 2.3 m to 0.8 m.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from solvers.validation import as_array

from .dynamics import _inertial_velocity_one, inertial_velocity
from .exceptions import DimensionError
from .models import _horizontal_unchecked
from .params import QuadrotorParams
from .yawframe import to_inertial

_DEFAULT = QuadrotorParams()

__all__ = ["VELOCITY_FRAMES", "controller_states"]

VELOCITY_FRAMES = ("inertial", "body")


def controller_states(
    state12: Any, params: QuadrotorParams | None = None, velocity: str = "inertial"
) -> tuple[np.ndarray, np.ndarray]:
    """Normalised horizontal state (eq. 43) and vertical state ``[h, w]`` (eq. 38).

    Parameters
    ----------
    state12 : array_like, shape (12,) or (n, 12)
        Full 6DOF states ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]``.
    params : QuadrotorParams, optional
        Supplies ``g`` for the normalisation.
    velocity : {"inertial", "body"}, default "inertial"
        Which velocities fill the models' velocity states (see the module
        docstring).

    Returns
    -------
    xh : numpy.ndarray, shape (8,) or (n, 8)
        ``[x, y, u, v, -g theta, g phi, -g q, g p]`` with every planar pair in
        the inertial frame: the body tilt blocks (and, with ``velocity="body"``,
        the body velocities) are turned by the yaw ``psi``
        (:mod:`formctl.yawframe`); at ``psi = 0`` this is eq. (43) exactly.
    xv : numpy.ndarray, shape (2,) or (n, 2)
        ``[h, w]`` with ``h = -z``.

    Examples
    --------
    >>> s = np.zeros(12)
    >>> s[3], s[7] = 5.0, np.radians(20)  # 5 m/s along the body x axis, pitched 20 deg
    >>> xh, xv = controller_states(s)
    >>> round(float(xv[1]), 3)  # inertial: the vehicle climbs (z' < 0)
    -1.71
    >>> round(float(controller_states(s, velocity="body")[1][1]), 3)
    0.0
    """
    if velocity not in VELOCITY_FRAMES:
        raise ValueError(f"velocity must be one of {VELOCITY_FRAMES}, got {velocity!r}")
    x = as_array("state12", state12)
    if x.shape[-1:] != (12,) or x.ndim > 2:
        raise DimensionError(f"state12 must have shape (12,) or (n, 12), got shape {x.shape}")
    xh = _horizontal_unchecked(x, params or _DEFAULT)  # T_s^-1 of eq. (43)
    xv = np.empty((*x.shape[:-1], 2))
    xv[..., 0] = -x[..., 2]
    psi = x[..., 8]
    if velocity == "inertial":
        # x is validated above; a single state goes straight to the scalar kernel
        # (every vehicle, every control step) instead of being validated again.
        v = _inertial_velocity_one(x) if x.ndim == 1 else inertial_velocity(x)
        xh[..., 2:4] = v[..., :2]
        xv[..., 1] = v[..., 2]
        xh[..., 4:8] = to_inertial(xh[..., 4:8], psi)
    else:
        xv[..., 1] = x[..., 5]
        xh[..., 2:8] = to_inertial(xh[..., 2:8], psi)
    return xh, xv
