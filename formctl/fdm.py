"""Finite differences of sampled trajectories: the FDM Algorithm of Figs. 5, 9 and 11.

The leader sends each follower only desired *positions* over the prediction
horizon (Section 2).  The follower rebuilds the velocities, attitudes and body
rates that the consensus control of eq. (15) and the vertical LQT need from the
central stencils of eq. (40):

.. math::

    f'_i &= \\frac{-f_{i+2} + 8 f_{i+1} - 8 f_{i-1} + f_{i-2}}{12 h}, \\\\
    f''_i &= \\frac{-f_{i+2} + 16 f_{i+1} - 30 f_i + 16 f_{i-1} - f_{i-2}}{12 h^2}, \\\\
    f'''_i &= \\frac{-f_{i+3} + 8 f_{i+2} - 13 f_{i+1} + 13 f_{i-1} - 8 f_{i-2} + f_{i-3}}
    {8 h^3}.

All three are fourth-order accurate; ``f'`` is exact on polynomials of degree
<= 4, ``f''`` on degree <= 5 and ``f'''`` on degree <= 6.  They need three
samples beyond each end of the trajectory; :data:`BOUNDARIES` lists the ways
to supply them.

References
----------
The paper, Section 5.2.1, eq. (40); Section 5.2.2; Section 6.2 (Figs. 9, 11).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from .exceptions import DimensionError

__all__ = [
    "BOUNDARIES",
    "DEFAULT_BOUNDARY",
    "MIN_SAMPLES",
    "DesiredStates",
    "derivatives",
    "differentiation_matrices",
    "horizontal_desired_states",
    "vertical_desired_states",
]

#: Boundary treatments accepted by :func:`derivatives`.
BOUNDARIES = ("cubic", "linear", "one_sided")
#: The boundary treatment used unless told otherwise (exact on cubics everywhere).
DEFAULT_BOUNDARY = "cubic"
#: Fewest samples each boundary treatment needs: two points fix the line,
#: four the cubic, and the one-sided stencils use seven points.
MIN_SAMPLES = {"linear": 2, "cubic": 4, "one_sided": 7}

#: Ghost points f_{-1}, f_{-2}, f_{-3} (rows) from f_0, f_1 (columns), eq. (40) text:
#: the line through the first two samples, f_{-k} = (1 + k) f_0 - k f_1.
_LINEAR_GHOSTS = np.array([[2.0, -1.0], [3.0, -2.0], [4.0, -3.0]])
#: Ghost points f_{-1}, f_{-2}, f_{-3} from f_0..f_3: the Lagrange cubic through
#: the first four samples evaluated at -1, -2, -3.
_CUBIC_GHOSTS = np.array(
    [[4.0, -6.0, 4.0, -1.0], [10.0, -20.0, 15.0, -4.0], [20.0, -45.0, 36.0, -10.0]]
)
_GHOSTS = {"linear": _LINEAR_GHOSTS, "cubic": _CUBIC_GHOSTS}

#: Central stencils of eq. (40): offsets -3..3 and denominators (times h^order).
_CENTRAL = {
    1: (np.array([0.0, 1.0, -8.0, 0.0, 8.0, -1.0, 0.0]), 12.0),
    2: (np.array([0.0, -1.0, 16.0, -30.0, 16.0, -1.0, 0.0]), 12.0),
    3: (np.array([1.0, -8.0, 13.0, 0.0, -13.0, 8.0, -1.0]), 8.0),
}

_ONE_SIDED_WIDTH = 7


def _fornberg_weights(x0: float, nodes: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Finite-difference weights for the ``order``-th derivative at ``x0`` on ``nodes``.

    Fornberg's recursion (Math. Comp. 51, 1988, 699-706), stable for any node
    set; used once at import to build the one-sided stencils.
    """
    n = len(nodes)
    c = np.zeros((n, order + 1))
    c[0, 0] = 1.0
    c1 = 1.0
    c4 = nodes[0] - x0
    for i in range(1, n):
        mn = min(i, order)
        c2 = 1.0
        c5 = c4
        c4 = nodes[i] - x0
        for j in range(i):
            c3 = nodes[i] - nodes[j]
            c2 *= c3
            if j == i - 1:
                for k in range(mn, 0, -1):
                    c[i, k] = c1 * (k * c[i - 1, k - 1] - c5 * c[i - 1, k]) / c2
                c[i, 0] = -c1 * c5 * c[i - 1, 0] / c2
            for k in range(mn, 0, -1):
                c[j, k] = (c4 * c[j, k] - k * c[j, k - 1]) / c3
            c[j, 0] = c4 * c[j, 0] / c3
        c1 = c2
    return c[:, order]


#: One-sided weights on the first seven samples for the first three points,
#: order -> (3, 7); exact on polynomials of degree <= 6 (at least as exact as the
#: central stencils they replace).
_ONE_SIDED = {
    m: np.array(
        [
            _fornberg_weights(float(i), np.arange(_ONE_SIDED_WIDTH, dtype=float), m)
            for i in range(3)
        ]
    )
    for m in (1, 2, 3)
}


def _pad(f: NDArray[np.float64], ghosts: NDArray[np.float64]) -> NDArray[np.float64]:
    """``f`` with three extrapolated samples before its start and after its end."""
    k = ghosts.shape[1]
    before = np.tensordot(ghosts, f[:k], axes=1)[::-1]
    # Time reversal maps the end onto the start, so the same weights apply.
    after = np.tensordot(ghosts, f[: -k - 1 : -1], axes=1)
    return np.concatenate((before, f, after))


def _central(padded: NDArray[np.float64], order: int, h: float) -> NDArray[np.float64]:
    """Eq. (40) on every sample of the unpadded range of ``padded``."""
    weights, denominator = _CENTRAL[order]
    n = padded.shape[0] - 6
    out = np.zeros((n, *padded.shape[1:]))
    for offset, w in enumerate(weights):
        if w:
            out += w * padded[offset : offset + n]
    return out / (denominator * h**order)


def _one_sided(f: NDArray[np.float64], order: int, h: float) -> NDArray[np.float64]:
    """Eq. (40) inside, seven-point one-sided stencils on the first/last three points."""
    n = f.shape[0]
    padded = np.concatenate((np.zeros((3, *f.shape[1:])), f, np.zeros((3, *f.shape[1:]))))
    out = _central(padded, order, h)
    scale = h**order
    w = _ONE_SIDED[order]
    out[:3] = np.tensordot(w, f[:_ONE_SIDED_WIDTH], axes=1) / scale
    # Reversing time flips the sign of odd derivatives.
    sign = (-1.0) ** order
    out[n - 3 :] = sign * np.tensordot(w, f[: -_ONE_SIDED_WIDTH - 1 : -1], axes=1)[::-1] / scale
    return out


def _checked(
    name: str, samples: ArrayLike, dt: float, boundary: str, *, converted: bool = False
) -> tuple[NDArray[np.float64], float]:
    """Validated ``(samples, dt)``; ``converted``: ``samples`` already passed ``as_array``."""
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")
    f = np.asarray(samples) if converted else as_array(name, samples)
    # The followers call this every control step with a float dt: the same
    # check as as_positive_scalar, without its generic conversion.
    h = dt if type(dt) is float and 0.0 < dt < math.inf else as_positive_scalar("dt", dt)
    need = MIN_SAMPLES[boundary]
    if f.ndim == 0 or f.shape[0] < need:
        got = "a scalar" if f.ndim == 0 else f"{f.shape[0]} samples"
        raise DimensionError(
            f"{name} must hold at least {need} samples along axis 0 for "
            f"boundary={boundary!r}, got {got}"
        )
    return f, h


def _derivative_fn(
    f: NDArray[np.float64], h: float, boundary: str
) -> Callable[[int], NDArray[np.float64]]:
    """A function of the derivative order; the padding is built once for all orders."""
    if boundary == "one_sided":
        return lambda order: _one_sided(f, order, h)
    padded = _pad(f, _GHOSTS[boundary])
    return lambda order: _central(padded, order, h)


def derivatives(
    samples: ArrayLike, dt: float, *, boundary: str = DEFAULT_BOUNDARY
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """First, second and third time derivatives of uniformly sampled data, eq. (40).

    Parameters
    ----------
    samples : array_like, shape (N+1, ...)
        Samples ``f(t_0 + k dt)``, ``k = 0..N``, along axis 0; any trailing
        shape (e.g. ``(N+1, 2)`` for ``[x, y]``) is differentiated column-wise.
    dt : float
        Sample interval ``h`` [s], > 0.
    boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        How the three samples missing beyond each end are supplied:

        ``"linear"``
            The paper's treatment (Section 5.2.1): linear extrapolation
            backward from the first two samples and forward from the last two.
            Needs >= 2 samples.
        ``"cubic"``
            Extrapolation with the cubic through the first (last) four
            samples.  Needs >= 4 samples.
        ``"one_sided"``
            Eq. (40) inside; on the first and last three points, one-sided
            seven-point stencils (Fornberg weights) exact on polynomials of
            degree <= 6.  Needs >= 7 samples.

    Returns
    -------
    d1, d2, d3 : numpy.ndarray
        Same shape as ``samples``; units of ``samples`` per s, s^2 and s^3.

    Raises
    ------
    ValueError
        If ``boundary`` is unknown or ``dt`` is not a finite number > 0.
    DimensionError
        If there are fewer samples than ``boundary`` needs (see above).
    NonFiniteError
        If ``samples`` holds NaN or inf.
    TypeError
        If ``samples`` is not real numeric data.

    Notes
    -----
    The default is ``"cubic"`` because it makes the central stencils exact on
    every cubic at *every* sample, the ends included, whereas the paper's
    linear extrapolation bends a straight-line continuation onto a curved
    trajectory.  For a constant-acceleration trajectory
    :math:`f = a t^2 / 2` sampled at :math:`t_k = k h`, ``k = 0..N``
    (``N >= 6``), the ``"linear"`` treatment gives on the first three points
    ``p = 0, 1, 2`` and on the last three points ``k = N - q``, ``q = 0, 1, 2``:

    ==========  ====================================  ====================================
    derivative  at ``k = p``                          at ``k = N - q``
    ==========  ====================================  ====================================
    ``d1``      :math:`a t_k + a h (5, -1, 0)/12`     :math:`a t_k - a h (5, -1, 0)/12`
    ``d2``      :math:`a (-1, 13, 12)/12`             :math:`a (-1, 13, 12)/12`
    ``d3``      :math:`(a / h) (5, 5, -1)/8`          :math:`-(a / h) (5, 5, -1)/8`
    ==========  ====================================  ====================================

    (exact values: ``a t_k``, ``a``, ``0``; from the fourth point on, all three
    are exact).  So the end-point acceleration is ``-a/12`` instead of ``a``
    and, at ``h = 0.1`` s, a spurious jerk of ``6.25 a`` [1/s] appears at the
    start of the horizon, which is exactly where the consensus rollout and the
    MPC weigh the reference most.

    On smooth data all treatments are fourth-order accurate from the fourth
    point on.  At the end points the error is :math:`O(h, 1, h^{-1})` for
    ``(d1, d2, d3)`` with ``"linear"`` (the jerk does not converge),
    :math:`O(h^3, h^2, h)` with ``"cubic"`` and :math:`O(h^6, h^5, h^4)` with
    ``"one_sided"``, whose large one-sided weights (up to 62 for ``d3``) in
    exchange amplify noise in the samples more.

    Examples
    --------
    >>> import numpy as np
    >>> t = 0.1 * np.arange(8)
    >>> d1, d2, d3 = derivatives(t**3, 0.1)
    >>> bool(np.allclose(d3, 6.0))
    True
    >>> float(derivatives(0.5 * t**2, 0.1, boundary="linear")[1][0].round(12))
    -0.083333333333
    """
    f, h = _checked("samples", samples, dt, boundary)
    derivative = _derivative_fn(f, h, boundary)
    return derivative(1), derivative(2), derivative(3)


@functools.lru_cache(maxsize=64)
def _operator(n: int, h: float, boundary: str) -> NDArray[np.float64]:
    """``[I; D1; D2; D3]`` of shape (4 n, n): eq. (40) on ``n`` samples as one matrix.

    Every boundary treatment is linear in the samples, so applying
    :func:`derivatives` to the identity gives its matrices once; the per-step
    work is then one product.
    """
    d1, d2, d3 = derivatives(np.eye(n), h, boundary=boundary)
    op = np.vstack((np.eye(n), d1, d2, d3))
    op.setflags(write=False)
    return op


def differentiation_matrices(
    n: int, dt: float, *, boundary: str = DEFAULT_BOUNDARY
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Matrices ``D1, D2, D3`` (each ``n x n``) with ``D_m @ f`` = :func:`derivatives` of ``f``.

    Every boundary treatment is linear in the samples, so eq. (40) on ``n``
    samples is one matrix per derivative order.

    Parameters
    ----------
    n : int
        Number of samples, at least :data:`MIN_SAMPLES` ``[boundary]``.
    dt : float
        Sample interval ``h`` [s], > 0.
    boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        Boundary treatment, see :func:`derivatives`.

    Returns
    -------
    D1, D2, D3 : numpy.ndarray, shape (n, n)
        First, second and third derivative operators [1/s, 1/s^2, 1/s^3];
        cached per ``(n, dt, boundary)`` and read-only.

    Raises
    ------
    ValueError
        If ``boundary`` is unknown, ``n`` is too small or ``dt`` is not > 0.
    TypeError
        If ``n`` is not an integer.

    Examples
    --------
    >>> D1, D2, D3 = differentiation_matrices(8, 0.5)
    >>> t = 0.5 * np.arange(8)
    >>> np.allclose(D2 @ t**3, 6 * t)  # exact on cubics with the default boundary
    True
    """
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary must be one of {BOUNDARIES}, got {boundary!r}")
    n = as_positive_int("n", n, minimum=MIN_SAMPLES[boundary])
    op = _operator(n, as_positive_scalar("dt", dt), boundary)
    return op[n : 2 * n], op[2 * n : 3 * n], op[3 * n :]


def horizontal_desired_states(
    positions: ArrayLike,
    dt: float,
    *,
    boundary: str = DEFAULT_BOUNDARY,
) -> NDArray[np.float64]:
    """Normalised desired horizontal states of eq. (43) from desired positions.

    In the normalised model of eq. (44) each axis is a chain of integrators,
    ``x' = u``, ``u' = th~``, ``th~' = q~`` (and ``y' = v``, ``v' = ph~``,
    ``ph~' = p~``), so the desired state follows from the derivatives of the
    desired position, eq. (40):

    .. math::

        \\tilde{x}_d = [x, y, x', y', x'', y'', x''', y'''].

    Parameters
    ----------
    positions : array_like, shape (N+1, 2) or (m, N+1, 2)
        Desired ``[x, y]`` [m] at ``t_k = k dt``, as sent by the leader
        (Section 5.1.1); or ``m`` such trajectories, differentiated in one
        product.
    dt : float
        Sample interval [s], > 0 (0.1 s in the paper, Section 6.1).
    boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        Boundary treatment, see :func:`derivatives`.

    Returns
    -------
    numpy.ndarray, shape (N+1, 8) or (m, N+1, 8)
        ``[x, y, u, v, th~, ph~, q~, p~]`` in [m, m, m/s, m/s, m/s^2, m/s^2,
        m/s^3, m/s^3].

    Raises
    ------
    DimensionError
        If ``positions`` is not ``(N+1, 2)`` or has too few samples.
    ValueError, NonFiniteError, TypeError
        As :func:`derivatives`.

    Notes
    -----
    The body velocities ``u, v`` are set equal to the inertial velocities
    ``x', y'``: the linearisation of eq. (13) is about hover at zero yaw
    (Table 1), where the two coincide.

    Examples
    --------
    >>> import numpy as np
    >>> t = 0.1 * np.arange(10)
    >>> xd = horizontal_desired_states(np.column_stack((2.0 * t, 0.5 * t**2)), 0.1)
    >>> xd[4].round(12).tolist()
    [0.8, 0.08, 2.0, 0.4, 0.0, 1.0, 0.0, 0.0]
    """
    p = as_array("positions", positions)
    if p.ndim == 3 and p.shape[2] == 2:  # several trajectories at once: one product
        _, h = _checked("positions", p.swapaxes(0, 1), dt, boundary, converted=True)
        return _desired_states(p.shape[1], h, boundary).horizontal(p)
    p = as_array("positions", p, shape=(None, 2))
    f, h = _checked("positions", p, dt, boundary, converted=True)
    return _desired_states(len(f), h, boundary).horizontal(f[None])[0]


def vertical_desired_states(
    altitudes: ArrayLike,
    dt: float,
    *,
    boundary: str = DEFAULT_BOUNDARY,
) -> NDArray[np.float64]:
    """Desired vertical states ``[h, w]`` of eq. (38) from desired altitudes.

    With ``h = -z`` the altitude and ``w`` the body z-velocity (down positive),
    ``h' = -w``, so ``w_d = -h_d'`` with ``h_d'`` from eq. (40).

    Parameters
    ----------
    altitudes : array_like, shape (N+1,) or (m, N+1)
        Desired altitude ``h`` [m] at ``t_k = k dt`` (Section 5.1.2); or ``m``
        such profiles in rows, differentiated in one product.
    dt : float
        Sample interval [s], > 0.
    boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        Boundary treatment, see :func:`derivatives`.

    Returns
    -------
    numpy.ndarray, shape (N+1, 2) or (m, N+1, 2)
        ``[h, w]`` in [m, m/s].

    Raises
    ------
    DimensionError
        If ``altitudes`` is not 1-D or has too few samples.
    ValueError, NonFiniteError, TypeError
        As :func:`derivatives`.

    Examples
    --------
    >>> import numpy as np
    >>> vertical_desired_states(4.0 * 0.1 * np.arange(5), 0.1)[:, 1].round(12).tolist()
    [-4.0, -4.0, -4.0, -4.0, -4.0]
    """
    a = as_array("altitudes", altitudes)
    if a.ndim == 2:  # several profiles at once: one product
        if boundary in BOUNDARIES and a.shape[1] < MIN_SAMPLES[boundary]:
            raise DimensionError(
                f"altitudes must hold at least {MIN_SAMPLES[boundary]} samples per profile "
                f"for boundary={boundary!r}, got shape {a.shape}"
            )
        _, h = _checked("altitudes", a.T, dt, boundary, converted=True)
        return _desired_states(a.shape[1], h, boundary).vertical(a)
    if a.ndim != 1:
        raise DimensionError(f"altitudes must have shape (N+1,) or (m, N+1), got shape {a.shape}")
    f, h = _checked("altitudes", a, dt, boundary, converted=True)
    return _desired_states(len(f), h, boundary).vertical(f[None])[0]


@functools.lru_cache(maxsize=64)
def _desired_states(n: int, h: float, boundary: str) -> DesiredStates:
    """The functions' :class:`DesiredStates` of ``n`` samples, built once."""
    return DesiredStates(n, h, boundary=boundary)


class DesiredStates:
    """Eq. (40) for trajectories of one length and period: the operator built once.

    :func:`horizontal_desired_states` and :func:`vertical_desired_states`
    for a control loop that differentiates ``samples``-long trajectories
    every step: the operators are built and checked here, and each call is
    one product on a stacked array.  The functions evaluate eq. (40) through
    it (one instance per length, period and boundary).

    Parameters
    ----------
    samples : int
        Samples per trajectory ``N + 1``, at least :data:`MIN_SAMPLES` ``[boundary]``.
    dt : float
        Sample interval [s], > 0.
    boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        Boundary treatment, see :func:`derivatives`.

    Raises
    ------
    ValueError, DimensionError, TypeError
        On a bad ``samples``, ``dt`` or ``boundary``.

    Examples
    --------
    >>> import numpy as np
    >>> t = 0.1 * np.arange(10)
    >>> eq40 = DesiredStates(10, 0.1)
    >>> eq40.horizontal(np.column_stack((2.0 * t, 0.5 * t**2))[None])[0, 4].round(12).tolist()
    [0.8, 0.08, 2.0, 0.4, 0.0, 1.0, 0.0, 0.0]
    >>> eq40.vertical(4.0 * t[None])[0, :3, 1].round(12).tolist()
    [-4.0, -4.0, -4.0]
    """

    def __init__(self, samples: int, dt: float, *, boundary: str = DEFAULT_BOUNDARY) -> None:
        n = as_positive_int("samples", samples)
        if boundary in BOUNDARIES and n < MIN_SAMPLES[boundary]:
            raise DimensionError(
                f"samples must be at least {MIN_SAMPLES[boundary]} for boundary={boundary!r}, "
                f"got {n}"
            )
        _, h = _checked("samples", np.zeros(n), dt, boundary, converted=True)
        self.samples, self.dt, self.boundary = n, h, boundary
        op = _operator(n, h, boundary)  # rows [I; D1; D2; D3], (4 n, n)
        # The rows reordered sample by sample (the value and its three derivatives
        # at t_k together): the product on (n, 2) positions is then (4 n, 2), read
        # as the (n, 8) rows [x, y, x', y', x'', y'', x''', y'''] without a transpose.
        by_sample = op.reshape(4, n, n).transpose(1, 0, 2).reshape(4 * n, n)
        self._horizontal = _frozen(by_sample)
        self._rate_t = _frozen(-op[n : 2 * n].T)  # w = -h', applied on the right

    def horizontal(self, positions: ArrayLike) -> NDArray[np.float64]:
        """The desired states of eq. (40) of ``m`` trajectories at once.

        Parameters
        ----------
        positions : array_like, shape (m, N+1, 2)
            Desired ``[x, y]`` [m], finite (a float array takes the cheap path).

        Returns
        -------
        numpy.ndarray, shape (m, N+1, 8)
            ``[x, y, u, v, th~, ph~, q~, p~]`` (a new array), as
            :func:`horizontal_desired_states`.

        Raises
        ------
        DimensionError, NonFiniteError
            If ``positions`` is not a finite array of that shape.
        """
        p = _stacked("positions", positions, (self.samples, 2))
        return np.matmul(self._horizontal, p).reshape(len(p), self.samples, 8)

    def vertical(self, altitudes: ArrayLike) -> NDArray[np.float64]:
        """The desired vertical states ``[h, w]`` of ``m`` altitude profiles at once.

        Parameters
        ----------
        altitudes : array_like, shape (m, N+1)
            Desired altitudes ``h`` [m], finite (a float array takes the cheap path).

        Returns
        -------
        numpy.ndarray, shape (m, N+1, 2)
            ``[h, w]`` [m, m/s] (a new array), as :func:`vertical_desired_states`.

        Raises
        ------
        DimensionError, NonFiniteError
            If ``altitudes`` is not a finite array of that shape.
        """
        a = _stacked("altitudes", altitudes, (self.samples,))
        out = np.empty((len(a), self.samples, 2))
        out[:, :, 0] = a
        np.matmul(a, self._rate_t, out=out[:, :, 1])
        return out


def _frozen(a: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.ascontiguousarray(a)
    out.setflags(write=False)
    return out


def _stacked(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``value`` as a finite float array ``(m, *shape)`` (:func:`~solvers.validation.as_array`)."""
    return as_array(name, value, shape=(None, *shape))
