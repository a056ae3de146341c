"""Statistics as plain JSON numbers: ``None`` where a value is undefined, never NaN.

``json.dumps(metrics, allow_nan=False)`` must always work (the module
docstring of :mod:`sims.evaluation.metrics`): every number of the metrics
goes through :func:`finite_or_none` or :func:`jsonable`.

Examples
--------
>>> import numpy as np
>>> finite_or_none(np.float64(2.5)), finite_or_none(float("nan")), rms_or_none(np.empty(0))
(2.5, None, None)
"""

from __future__ import annotations

import enum
import math
from typing import Any

import numpy as np

__all__ = [
    "TIE_ABS",
    "TIE_REL",
    "deg_max_abs",
    "finite_or_none",
    "first_peak",
    "jsonable",
    "max_or_none",
    "rms_or_none",
]

#: Samples within this relative tolerance of a series' largest value, or within
#: :data:`TIE_ABS` of it, are ties: the round-off of a held value (a hover, a rigid
#: formation) must not decide *when* a metric's extreme is reported (:func:`first_peak`).
TIE_REL = 1e-9
#: ... and this absolute one, in the series' unit (m, deg, s): a series of round-off
#: alone (the tilt of a hover, 1e-12 deg) has no peak to time, its first sample is
#: reported.
TIE_ABS = 1e-9


def finite_or_none(x: Any) -> float | None:
    """A plain float, or ``None`` for NaN/inf (strict JSON has no NaN).

    Parameters
    ----------
    x : float or numpy scalar
        The number.

    Returns
    -------
    float or None
    """
    x = float(x)
    return x if math.isfinite(x) else None


def rms_or_none(a: np.ndarray) -> float | None:
    """Root mean square of ``a``, ``None`` when empty (or not finite).

    Parameters
    ----------
    a : numpy.ndarray
        The samples, any shape.

    Returns
    -------
    float or None
        In the unit of ``a``.
    """
    return finite_or_none(np.sqrt(np.mean(np.square(a)))) if a.size else None


def max_or_none(a: np.ndarray) -> float | None:
    """Largest entry of ``a``, ``None`` when empty (or not finite).

    Parameters
    ----------
    a : numpy.ndarray
        The samples, any shape.

    Returns
    -------
    float or None
        In the unit of ``a``.
    """
    return finite_or_none(np.max(a)) if a.size else None


def deg_max_abs(a: np.ndarray) -> float | None:
    """Largest ``|a|`` of angles in degrees, ``None`` when empty (or not finite).

    Parameters
    ----------
    a : numpy.ndarray
        Angles [rad], any shape.

    Returns
    -------
    float or None
        [deg].
    """
    return finite_or_none(np.degrees(np.max(np.abs(a)))) if a.size else None


def jsonable(value: Any) -> Any:
    """Free-form metadata as JSON types.

    Parameters
    ----------
    value : object
        Nested dicts, lists, tuples, numpy arrays and scalars, enums, strings.

    Returns
    -------
    object
        The same with dicts keyed by strings, lists for sequences and arrays,
        plain numbers (``None`` for NaN/inf), enums by value, anything else
        as its ``str``.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return finite_or_none(value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, enum.Enum):
        return jsonable(value.value)
    return str(value)


def first_peak(values: np.ndarray) -> int:
    """Index of the first sample tied with the largest (:data:`TIE_REL`, :data:`TIE_ABS`).

    ``numpy.argmax`` reports the sample whose round-off happens to be the
    largest; a value held for a while (the separation of a hover, the tilt
    of a steady climb) is reported here where it was first reached.

    Parameters
    ----------
    values : numpy.ndarray, shape (n,), n >= 1
        The series.

    Returns
    -------
    int
        ``numpy.argmax(values)`` when the largest value is not finite.

    Examples
    --------
    >>> first_peak(np.array([1.0, 5.0, 5.0 + 1e-12, 3.0]))
    1
    >>> first_peak(np.array([3e-13, 1e-12, 2e-13]))  # round-off alone: no peak
    0
    """
    peak = float(np.max(values))
    if not math.isfinite(peak):
        return int(np.argmax(values))
    return int(np.argmax(values >= peak - max(TIE_REL * abs(peak), TIE_ABS)))
