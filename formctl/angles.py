"""Angles: the one wrap to ``(-pi, pi]`` that the yaw loop and the formation heading share."""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array

from .exceptions import NonFiniteError

__all__ = ["wrap_angle"]


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: NDArray[np.float64]) -> NDArray[np.float64]: ...


def wrap_angle(angle: ArrayLike) -> float | NDArray[np.float64]:
    """``angle`` [rad] wrapped to ``(-pi, pi]``, a number or element-wise on an array.

    One formula, ``pi - (pi - a) mod 2 pi`` (a floor modulo): a number takes
    :mod:`math`'s (a few hundred nanoseconds, every control step of every
    vehicle), an array NumPy's.

    Parameters
    ----------
    angle : float or array_like
        Angle(s) [rad], any branch.  A number must be finite; a NumPy array is
        taken as it is (a NaN entry stays NaN).

    Returns
    -------
    float or numpy.ndarray
        The wrapped angle(s) [rad]: a float for a number, else a new array.

    Raises
    ------
    NonFiniteError
        If a number is NaN or infinite.
    TypeError
        If ``angle`` is not real numeric data.

    Examples
    --------
    >>> round(wrap_angle(math.radians(358.0)), 6) == round(math.radians(-2.0), 6)
    True
    >>> wrap_angle(-math.pi) == math.pi
    True
    >>> wrap_angle(np.array([3 * math.pi, 0.5])).round(6).tolist()
    [3.141593, 0.5]
    """
    if isinstance(angle, np.ndarray) and angle.ndim:
        return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)
    if type(angle) is not float:
        angle = float(as_array("angle", angle, shape=(), finite=False))
    if not math.isfinite(angle):
        raise NonFiniteError(f"angle must be finite, got {angle}")
    return math.pi - (math.pi - angle) % (2.0 * math.pi)
