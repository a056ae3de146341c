"""One validator for every matrix and scalar a user passes in.

The checks are shared by :mod:`solvers` and :mod:`formctl` so that every
message has the same form: it names the argument, says what was expected and
what was received, e.g. ``"R must be symmetric positive definite (smallest
eigenvalue -0.2)"``.  Symmetry is judged relative to the matrix norm, as in
:func:`scipy.linalg.solve_discrete_are`, and symmetric results are returned
symmetrised so that round-off never leaks into a factorisation.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import DefinitenessError, DimensionError, NonFiniteError

__all__ = [
    "as_array",
    "as_batch",
    "as_matrix",
    "as_positive_definite",
    "as_positive_int",
    "as_positive_scalar",
    "as_psd",
    "as_square",
    "check_symmetric",
    "read_only",
]

#: Relative tolerance for symmetry, ``||M - M^T|| <= SYM_RTOL * ||M||``.
SYM_RTOL = 1e-10
#: Relative tolerance for definiteness, eigenvalues are compared against
#: ``-DEF_RTOL * ||M||`` (PSD) or ``DEF_RTOL * ||M||`` (PD).
DEF_RTOL = 1e-12


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return (
        "("
        + ", ".join("any" if s is None else str(s) for s in shape)
        + ("," if len(shape) == 1 else "")
        + ")"
    )


# The validators take ``value: Any`` on purpose: they are where anything a user passes in
# (a list, a string, None, an array of the wrong kind) is turned into a checked array or
# refused with a message that names it.  Their results are typed.


def _convert(name: str, value: Any) -> NDArray[np.float64]:
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a real numeric array, got {type(value).__name__}")
    if np.iscomplexobj(value):
        raise TypeError(f"{name} must be real, got complex values")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name} must be a real numeric array, got {type(value).__name__}"
        ) from exc


def as_array(
    name: str,
    value: Any,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    finite: bool = True,
) -> NDArray[np.float64]:
    """Convert ``value`` to a float array and check its shape and finiteness.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        Real numbers.
    ndim : int, optional
        Required number of dimensions.
    shape : tuple of int or None, optional
        Required shape; ``None`` entries match any length.
    finite : bool, default True
        Reject NaN and infinite entries.

    Returns
    -------
    numpy.ndarray
        ``value`` as a float64 array; a float64 ndarray is returned as it is
        (no copy).

    Raises
    ------
    TypeError
        If ``value`` is not real numeric data.
    DimensionError
        If the dimensions or shape differ from the requirement.
    NonFiniteError
        If ``finite`` and the array holds NaN or inf.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value  # the common case in a control loop: no conversion at all
    else:
        arr = _convert(name, value)
    if shape is not None:
        ndim = len(shape)
    if ndim is not None and arr.ndim != ndim:
        expected = _shape_text(shape) if shape is not None else f"{ndim}-D"
        raise DimensionError(f"{name} must have shape {expected}, got shape {arr.shape}")
    if shape is not None and any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        raise DimensionError(f"{name} must have shape {_shape_text(shape)}, got shape {arr.shape}")
    if finite and not np.isfinite(arr).all():
        raise NonFiniteError(f"{name} must be finite, got NaN or inf entries")
    return arr


def as_matrix(
    name: str, value: Any, shape: tuple[int | None, int | None] | None = None
) -> NDArray[np.float64]:
    """A finite 2-D float array, optionally of a given shape.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        Real numbers.
    shape : (int or None, int or None), optional
        Required shape; ``None`` entries match any length.

    Returns
    -------
    numpy.ndarray, shape (p, q)
        ``value`` as a float64 array.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        As :func:`as_array`.
    """
    return as_array(name, value, ndim=2, shape=shape)


def as_square(name: str, value: Any, n: int | None = None) -> NDArray[np.float64]:
    """A finite square matrix of order ``n``; a scalar is promoted to 1x1.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        Real numbers, 2-D square or a scalar.
    n : int, optional
        Required order.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``value`` as a float64 array.

    Raises
    ------
    TypeError, NonFiniteError
        As :func:`as_array`.
    DimensionError
        If ``value`` is not square, or not of order ``n``.
    """
    arr = as_array(name, value)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise DimensionError(f"{name} must be a square matrix, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise DimensionError(f"{name} must have shape ({n}, {n}), got shape {arr.shape}")
    return arr


def check_symmetric(
    name: str, M: NDArray[np.float64], rtol: float = SYM_RTOL
) -> NDArray[np.float64]:
    """Check symmetry relative to the norm and return the symmetrised matrix.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    M : numpy.ndarray, shape (n, n)
        A square float matrix.
    rtol : float, default :data:`SYM_RTOL`
        Largest ``||M - M^T||_1 / ||M||_1`` accepted.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``(M + M^T) / 2``, a new array.

    Raises
    ------
    DefinitenessError
        If ``M`` is not symmetric to ``rtol``.
    """
    scale = np.linalg.norm(M, 1)
    asym = np.linalg.norm(M - M.T, 1)
    if asym > rtol * max(scale, np.finfo(float).tiny):
        raise DefinitenessError(
            f"{name} must be symmetric; ||{name} - {name}^T|| / ||{name}|| = {asym / scale:.3g}"
        )
    return 0.5 * (M + M.T)


def _min_eig(M: NDArray[np.float64]) -> float:
    return float(np.linalg.eigvalsh(M)[0]) if M.size else 0.0


def as_psd(name: str, value: Any, n: int | None = None) -> NDArray[np.float64]:
    """A symmetric positive semidefinite matrix (symmetrised copy).

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        A square matrix, or a scalar for order 1.
    n : int, optional
        Required order.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        The symmetrised matrix.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        As :func:`as_square`.
    DefinitenessError
        If the matrix is not symmetric, or has an eigenvalue below
        ``-DEF_RTOL * max(||M||_2, 1)``.
    """
    M = check_symmetric(name, as_square(name, value, n))
    lam = _min_eig(M)
    if lam < -DEF_RTOL * max(float(np.linalg.norm(M, 2)), 1.0):
        raise DefinitenessError(
            f"{name} must be symmetric positive semidefinite (smallest eigenvalue {lam:.3g})"
        )
    return M


def as_positive_definite(name: str, value: Any, n: int | None = None) -> NDArray[np.float64]:
    """A symmetric positive definite matrix (symmetrised copy).

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        A square matrix, or a scalar for order 1.
    n : int, optional
        Required order.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        The symmetrised matrix.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        As :func:`as_square`.
    DefinitenessError
        If the matrix is not symmetric, or its smallest eigenvalue is not
        above ``DEF_RTOL * ||M||_2``.

    Examples
    --------
    >>> try:
    ...     as_positive_definite("R", [[1.0, 0.0], [0.0, -0.2]])
    ... except ValueError as exc:  # a DefinitenessError
    ...     print(exc)
    R must be symmetric positive definite (smallest eigenvalue -0.2)
    """
    M = check_symmetric(name, as_square(name, value, n))
    lam = _min_eig(M)
    if lam <= DEF_RTOL * np.linalg.norm(M, 2):
        raise DefinitenessError(
            f"{name} must be symmetric positive definite (smallest eigenvalue {lam:.3g})"
        )
    return M


def as_positive_scalar(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """A finite real number > 0 (or >= 0 with ``allow_zero``).

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : numbers.Real
        The number (booleans are refused).
    allow_zero : bool, default False
        Accept 0.

    Returns
    -------
    float
        ``value`` as a float.

    Raises
    ------
    TypeError
        If ``value`` is not a real number.
    NonFiniteError
        If it is NaN or infinite.
    ValueError
        If it is negative, or zero without ``allow_zero``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    x = float(value)
    if not np.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x}")
    if x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {bound}, got {x}")
    return x


def as_positive_int(name: str, value: Any, minimum: int = 1) -> int:
    """An integer >= ``minimum`` (booleans are refused).

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : numbers.Integral
        The integer.
    minimum : int, default 1
        Smallest value accepted.

    Returns
    -------
    int
        ``value`` as an int.

    Raises
    ------
    TypeError
        If ``value`` is not an integer.
    ValueError
        If it is below ``minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def as_batch(name: str, value: Any, n: int) -> NDArray[np.float64]:
    """A finite float array of vectors of length ``n``: shape ``(n,)``, ``(k, n)`` or ``(..., n)``.

    Parameters
    ----------
    name : str
        The argument's name, for the messages.
    value : array_like
        The vectors.
    n : int
        The length of each.

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    DimensionError
        If the last axis is not of length ``n``.
    TypeError, NonFiniteError
        As :func:`as_array`.

    Examples
    --------
    >>> as_batch("x", [[1, 2], [3, 4]], 2).shape
    (2, 2)
    """
    arr = as_array(name, value)
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise DimensionError(f"{name} must have shape ({n},) or (k, {n}), got shape {arr.shape}")
    return arr


def read_only(arr: NDArray[Any]) -> NDArray[Any]:
    """``arr`` itself, made read-only (for constant matrices built once and shared).

    Parameters
    ----------
    arr : numpy.ndarray
        An array the caller owns.

    Returns
    -------
    numpy.ndarray
        The same array, no longer writeable.

    Examples
    --------
    >>> read_only(np.zeros(2)).flags.writeable
    False
    """
    arr.setflags(write=False)
    return arr
