"""Discrete 1-cosine gusts, and the checks of a wind vector shared with the wind's settings.

A gust (:class:`Gust`) adds, for ``duration`` seconds from ``start``, a
velocity that rises smoothly from zero to ``amplitude`` at mid-gust and
back (NED, m/s): the design gust of a ``[[wind.gusts]]`` table.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.exceptions import DimensionError, NonFiniteError
from solvers.validation import as_positive_scalar

__all__ = ["Gust", "as_gusts", "as_vector3"]

_GUST_KEYS = ("start", "duration", "amplitude")


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x}")
    return x


def as_vector3(name: str, value: Any) -> tuple[float, float, float]:
    """``value`` as 3 finite floats ``(north, east, down)``.

    Parameters
    ----------
    name : str
        The argument's name (``"wind.mean"``), for the messages.
    value : sequence of 3 numbers
        The vector given.

    Returns
    -------
    (float, float, float)

    Raises
    ------
    TypeError, NonFiniteError
        If an entry is not a finite real number (or ``value`` not a sequence).
    DimensionError
        If ``value`` does not have 3 entries.

    Examples
    --------
    >>> as_vector3("wind.mean", [1, 2, 0])
    (1.0, 2.0, 0.0)
    """
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise TypeError(
            f"{name} must be 3 numbers (north, east, down) in m/s, got {type(value).__name__}"
        )
    items = list(value)
    if len(items) != 3:
        raise DimensionError(
            f"{name} must have 3 components (north, east, down), got {len(items)}"
        )
    x, y, z = (_real(f"{name}[{i}]", v) for i, v in enumerate(items))
    return (x, y, z)


def _gust_fields(
    name: str, start: Any, duration: Any, amplitude: Any
) -> tuple[float, float, tuple[float, float, float]]:
    return (
        as_positive_scalar(f"{name}.start", start, allow_zero=True),
        as_positive_scalar(f"{name}.duration", duration),
        as_vector3(f"{name}.amplitude", amplitude),
    )


@dataclass(frozen=True)
class Gust:
    """A discrete 1-cosine gust.

    .. math::

        \\mathbf g(t) = \\frac{\\mathbf a}{2}\\left(1 - \\cos\\frac{2\\pi (t - t_0)}{T}\\right)
        \\quad\\text{for } t_0 \\le t \\le t_0 + T, \\qquad 0 \\text{ otherwise.}

    It rises smoothly from zero to the peak :math:`\\mathbf a` at mid-gust and
    back to zero (the familiar "1-cosine" design gust; MIL-F-8785C 3.7.3 uses
    its rising half, then holds the peak).

    Parameters
    ----------
    start : float
        :math:`t_0` [s], when the gust begins, >= 0.
    duration : float
        :math:`T` [s], how long it lasts, > 0.
    amplitude : tuple of 3 float
        :math:`\\mathbf a` [m/s, NED], the peak velocity added to the wind.

    Raises
    ------
    TypeError, ValueError
        A field is not a finite number of the right sign or the amplitude does
        not have 3 components; the message names the field.

    Examples
    --------
    >>> g = Gust(start=1.0, duration=2.0, amplitude=(0.0, 4.0, 0.0))
    >>> g.velocity(np.array([0.0, 1.0, 2.0, 3.0])).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 0.0]]
    """

    start: float
    duration: float
    amplitude: tuple[float, float, float]

    def __post_init__(self) -> None:
        start, duration, amplitude = _gust_fields(
            "gust", self.start, self.duration, self.amplitude
        )
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "amplitude", amplitude)

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Gust velocity at given times.

        Parameters
        ----------
        t : numpy.ndarray, shape (n,)
            Times [s].

        Returns
        -------
        numpy.ndarray, shape (n, 3)
            Velocity [m/s, NED]; zero outside ``[start, start + duration]``.
            (Any shape of ``t`` works: the result has shape ``t.shape + (3,)``.)
        """
        t = np.asarray(t, dtype=float)
        phase = (t - self.start) / self.duration
        inside = (phase >= 0.0) & (phase <= 1.0)
        shape = np.where(inside, 0.5 * (1.0 - np.cos(2.0 * np.pi * phase)), 0.0)
        return shape[..., np.newaxis] * np.asarray(self.amplitude)


def as_gusts(name: str, value: Any) -> tuple[Gust, ...]:
    """``value``, a sequence of :class:`Gust` or of mappings ``{start, duration, amplitude}``.

    Parameters
    ----------
    name : str
        The argument's name (``"wind.gusts"``), for the messages.
    value : sequence of Gust or of mappings
        The gusts given.

    Returns
    -------
    tuple of Gust

    Raises
    ------
    TypeError, ValueError
        An item is neither, a mapping has other keys, or a field is bad; the
        message names ``name[i]``.
    """
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise TypeError(
            f"{name} must be a sequence of Gust or of mappings {{start, duration, amplitude}}, "
            f"got {type(value).__name__}"
        )
    gusts = []
    for i, item in enumerate(value):
        where = f"{name}[{i}]"
        if isinstance(item, Gust):
            gusts.append(item)
        elif isinstance(item, Mapping):
            missing = [k for k in _GUST_KEYS if k not in item]
            unknown = sorted(str(k) for k in item if k not in _GUST_KEYS)
            if missing or unknown:
                raise ValueError(
                    f"{where} must have exactly the keys {', '.join(_GUST_KEYS)}"
                    + (f"; missing {missing}" if missing else "")
                    + (f"; unknown {unknown}" if unknown else "")
                )
            gusts.append(Gust(*_gust_fields(where, *(item[k] for k in _GUST_KEYS))))
        else:
            raise TypeError(f"{where} must be a Gust or a mapping, got {type(item).__name__}")
    return tuple(gusts)
