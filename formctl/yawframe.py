r"""The yaw frame: where the linear horizontal models of eqs. (13), (44) hold.

Eq. (13) was linearised at hover with ``psi = 0``: pitch accelerates the
vehicle north, roll east.  At any other yaw pitch accelerates it along its
nose and roll to its right, so the models hold in the *yaw frame*, the
inertial frame turned by ``psi`` about the vertical:

.. math::

    \begin{bmatrix} f \\ r \end{bmatrix} = R(\psi)^T \begin{bmatrix} n \\ e
    \end{bmatrix}, \qquad R(\psi) = \begin{bmatrix} \cos\psi & -\sin\psi \\
    \sin\psi & \cos\psi \end{bmatrix},

``f`` forward, ``r`` to the right.  Every block of the normalised horizontal
state of eq. (43) is such a planar vector: ``[x, y]``, ``[u, v]``,
``[th~, ph~]`` (the tilt's acceleration, ``-g theta`` forward and ``g phi``
right) and ``[q~, p~]`` (its rate).

The controllers keep everything in the inertial frame (the leader's route, the
formation of eqs. 30-36, the consensus of eq. 15 between vehicles that face
different ways) and cross into the yaw frame at two boundaries, both here:

* **measurement** (:func:`formctl.measurement.controller_states`): the body
  tilt blocks ``[th~, ph~]``, ``[q~, p~]`` (and body velocities with
  ``velocity="body"``) are turned into the inertial frame by ``R(psi)``;
* **MPC** (:func:`formctl.horizontal_mpc.solve_horizontal` in the strategies): the
  state and reference are turned into the yaw frame by ``R(psi)^T``, the plan
  back by ``R(psi)``; the plan's inputs ``[M~theta, M~phi]`` are body moments
  already, so the command needs no rotation, and the MPC's tilt box bounds the
  body pitch and roll exactly at every yaw.

At ``psi = 0`` both are the identity, which is the paper's case (Fig. 18).
The yaw rate is neglected over a horizon (the frame is frozen at the
current yaw), as eq. (13) neglects it.
"""

from __future__ import annotations

import math
from typing import SupportsFloat, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["to_inertial", "to_yaw_frame"]


def _rotate(x: NDArray[np.float64], psi: ArrayLike, sign: float) -> NDArray[np.float64]:
    """Each planar pair of the last axis of ``x`` turned by ``sign * psi``."""
    if isinstance(psi, float) or np.ndim(psi) == 0:
        # One yaw (every control step, every vehicle): one (k, 2) @ (2, 2) product.
        angle = cast(SupportsFloat, psi)  # a float, a NumPy scalar or a 0-d array
        c, s = math.cos(angle), sign * math.sin(angle)
        if x.shape == (2,):  # one pair (a vehicle's moments): the product in floats
            a, b = x.tolist()
            return np.array([a * c - b * s, a * s + b * c])
        turn = np.array([[c, s], [-s, c]])
        return (x.reshape(-1, 2) @ turn).reshape(x.shape)
    if type(psi) is np.ndarray and psi.shape == (1,) and len(x) == 1:
        return _rotate(x, float(psi[0]), sign)  # one vehicle's rows (the leader's): one yaw
    if (
        x.ndim == 2
        and x.shape[1] == 2
        and len(x) <= _ONE_BY_ONE
        and type(psi) is np.ndarray
        and psi.shape == (len(x),)
    ):
        return _rotate_one_by_one(x, psi, sign)  # a fleet's moments, every control step
    return _rotate_broadcast(x, np.asarray(psi, dtype=float), sign)


#: Up to this many pairs, each with its own yaw, are turned in Python floats:
#: a formation's few followers cost less so than in the ~10 array operations
#: of :func:`_rotate_broadcast`.
_ONE_BY_ONE = 8


def _rotate_one_by_one(
    x: NDArray[np.float64], psi: NDArray[np.float64], sign: float
) -> NDArray[np.float64]:
    """Pairs ``x`` (k, 2), row ``i`` turned by ``sign * psi[i]``: :func:`_rotate_broadcast`
    written out in floats (the same products in the same order)."""
    rows = []
    for (a, b), angle in zip(x.tolist(), psi.tolist(), strict=True):
        c, s = math.cos(angle), sign * math.sin(angle)
        rows.append((c * a - s * b, s * a + c * b))
    return np.array(rows)


def _rotate_broadcast(
    x: NDArray[np.float64], psi: NDArray[np.float64], sign: float
) -> NDArray[np.float64]:
    """Each planar pair of ``x`` turned by ``sign * psi`` (broadcast on its leading axes)."""
    c = np.cos(psi)[..., None]
    s = sign * np.sin(psi)[..., None]
    even, odd = x[..., 0::2], x[..., 1::2]
    first = c * even - s * odd  # already of the broadcast shape
    out = np.empty((*first.shape[:-1], x.shape[-1]))
    out[..., 0::2] = first
    out[..., 1::2] = s * even + c * odd
    return out


def to_yaw_frame(x: ArrayLike, psi: ArrayLike) -> NDArray[np.float64]:
    """Planar pairs ``[north, east]`` of the last axis of ``x`` into the yaw frame ``[f, r]``.

    Parameters
    ----------
    x : array_like, shape (..., 2k)
        Consecutive pairs of inertial components, e.g. a normalised horizontal
        state (8,) or a reference (N+1, 8).
    psi : float or array_like
        Yaw [rad]; an array broadcasts against the leading axes of ``x``.

    Returns
    -------
    numpy.ndarray
        A new array, ``R(psi)^T`` applied to every pair.

    Examples
    --------
    >>> import math
    >>> to_yaw_frame([0.0, 2.0], math.pi / 2).round(12).tolist()  # east is ahead when facing east
    [2.0, 0.0]
    """
    return _rotate(np.asarray(x, dtype=float), psi, -1.0)


def to_inertial(x: ArrayLike, psi: ArrayLike) -> NDArray[np.float64]:
    """The inverse of :func:`to_yaw_frame`: pairs ``[f, r]`` to ``[north, east]``.

    Parameters
    ----------
    x : array_like, shape (..., 2k)
        Consecutive pairs of yaw-frame components (forward, right), e.g. a
        plan's predicted states (N+1, 8) or its first controls
        ``[M~theta, M~phi]`` (2,).
    psi : float or array_like
        Yaw [rad]; an array broadcasts against the leading axes of ``x``.

    Returns
    -------
    numpy.ndarray
        A new array, ``R(psi)`` applied to every pair.

    Examples
    --------
    >>> import math
    >>> to_inertial([2.0, 0.0], math.pi / 2).round(12).tolist()  # ahead, facing east: east
    [0.0, 2.0]
    """
    return _rotate(np.asarray(x, dtype=float), psi, 1.0)
