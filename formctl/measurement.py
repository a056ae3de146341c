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

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array

from .dynamics import body_to_inertial, inertial_velocity
from .exceptions import DimensionError
from .models import HORIZONTAL_INDEX, horizontal_scale
from .params import QuadrotorParams
from .yawframe import to_inertial

_DEFAULT = QuadrotorParams()

__all__ = ["VELOCITY_FRAMES", "controller_states"]

VELOCITY_FRAMES = ("inertial", "body")


def controller_states(
    state12: ArrayLike, params: QuadrotorParams | None = None, velocity: str = "inertial"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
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
    p = params or _DEFAULT
    if velocity == "inertial" and type(state12) is np.ndarray and state12.shape == (12,):
        return _inertial_one(state12, p)  # one vehicle, every control step
    x = as_array("state12", state12)
    if x.shape[-1:] != (12,) or x.ndim > 2:
        raise DimensionError(f"state12 must have shape (12,) or (n, 12), got shape {x.shape}")
    if velocity == "inertial" and x.ndim == 2:
        return _inertial_many(x, p)
    xh = x[..., HORIZONTAL_INDEX] * horizontal_scale(p)  # T_s^-1 of eq. (43)
    xv = np.empty((*x.shape[:-1], 2))
    xv[..., 0] = -x[..., 2]
    psi = x[..., 8]
    if velocity == "inertial":
        v = inertial_velocity(x)
        xh[..., 2:4] = v[..., :2]
        xv[..., 1] = v[..., 2]
        xh[..., 4:8] = to_inertial(xh[..., 4:8], psi)
    else:
        xv[..., 1] = x[..., 5]
        xh[..., 2:8] = to_inertial(xh[..., 2:8], psi)
    return xh, xv


#: Up to this many stacked states are measured one by one: a formation's few
#: followers cost less in floats than in the ~30 array operations of the
#: vectorised kernel (which wins from about eight).
_ROW_BY_ROW = 8


# The two kernels below are the ``velocity="inertial"`` branch written out for
# the control loop (a few dozen small NumPy calls cost more than their
# arithmetic): eq. (43)'s scaling, eqs. (7)-(8) and the yaw-frame turn of
# :mod:`formctl.yawframe`, the same operations in the same order.
@functools.lru_cache(maxsize=64)
def _scale_floats(p: QuadrotorParams) -> tuple[float, ...]:
    """:func:`formctl.models.horizontal_scale` as Python floats (the one-vehicle kernel's)."""
    return tuple(horizontal_scale(p).tolist())


def _inertial_one(
    x: NDArray[np.float64], p: QuadrotorParams
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One 12-state (12,) in Python floats."""
    xh, xv = _inertial_floats(x.tolist(), p)
    return np.array(xh), np.array(xv)


def _inertial_floats(values: list, p: QuadrotorParams) -> tuple[list, list]:
    """:func:`_inertial_one` on the 12 floats of one state: the rows ``xh``, ``xv`` as lists."""
    if not math.isfinite(sum(values)):  # NaN or inf, or a sum that overflowed
        as_array("state12", values)  # raises NonFiniteError on the former
    n, e, d, u, v, w, phi, theta, psi, p_rate, q_rate, _ = values
    k0, k1, _, _, k4, k5, k6, k7 = _scale_floats(p)
    c_psi, s_psi = math.cos(psi), math.sin(psi)
    vn, ve, vd = body_to_inertial(
        u, v, w, math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), s_psi, c_psi
    )
    th, ph, q, pr = theta * k4, phi * k5, q_rate * k6, p_rate * k7
    xh = [
        n * k0,
        e * k1,
        vn,
        ve,
        th * c_psi - ph * s_psi,
        th * s_psi + ph * c_psi,
        q * c_psi - pr * s_psi,
        q * s_psi + pr * c_psi,
    ]
    return xh, [-d, vd]


def _inertial_many(
    x: NDArray[np.float64], p: QuadrotorParams
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Stacked 12-states (k, 12), validated."""
    k = len(x)
    if k <= _ROW_BY_ROW:
        rows = [_inertial_floats(row, p) for row in x.tolist()]
        return np.array([xh for xh, _ in rows]), np.array([xv for _, xv in rows])
    xh = x[:, HORIZONTAL_INDEX] * horizontal_scale(p)
    s, c = np.sin(x[:, 6:9]), np.cos(x[:, 6:9])
    s_psi, c_psi = s[:, 2:3], c[:, 2:3]
    vn, ve, vd = body_to_inertial(
        x[:, 3], x[:, 4], x[:, 5], s[:, 0], c[:, 0], s[:, 1], c[:, 1], s_psi[:, 0], c_psi[:, 0]
    )
    xh[:, 2] = vn
    xh[:, 3] = ve
    even, odd = xh[:, 4::2].copy(), xh[:, 5::2].copy()
    xh[:, 4::2] = c_psi * even - s_psi * odd
    xh[:, 5::2] = s_psi * even + c_psi * odd
    xv = np.empty((k, 2))
    xv[:, 0] = -x[:, 2]
    xv[:, 1] = vd
    return xh, xv
