"""KKT conditions of the QP: residuals of a candidate, and problems built from them.

One formula, :func:`kkt_residuals`, measures how far ``(z, y, y_box)`` is from
satisfying the KKT conditions; :meth:`solvers.QPSolution.kkt_residuals` and
the tests use it.  :func:`kkt_problem` builds QPs from their KKT conditions,
so that the solution is known exactly; it is used to probe a solver before
listing it (:func:`solvers.casadi_plugins.installed_plugins`) and by the
tests as a reference independent of every backend.

Sign convention of the multipliers (OSQP's, the one of
:class:`solvers.QPSolution`): ``y`` for the rows ``l <= A z <= u`` and
``y_box`` for the bounds ``lb <= z <= ub`` satisfy

.. math:: H z + q + A^T y + y_{box} = 0,

a multiplier is positive at an active upper bound, negative at an active
lower one (either sign on an equality ``l = u``) and zero when inactive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .problem import QP
from .validation import as_array, as_positive_scalar

__all__ = ["KKTResiduals", "KnownQP", "kkt_problem", "kkt_residuals"]


@dataclass(frozen=True)
class KKTResiduals:
    """Relative KKT residuals of a candidate ``(z, y, y_box)``; all ~0 iff it is optimal.

    With ``s = ||H||_2 ||z||_2 + ||q||_2 + 1`` (the size of the terms of the
    gradient) and ``b = 1 + max |[z; A z]|`` (the size of the constrained
    values), as :func:`kkt_residuals` computes them:

    Parameters
    ----------
    stationarity : float
        ``||H z + q + A^T y + y_box||_inf / s``.
    primal : float
        Largest violation of a row or bound (inf-norm,
        :meth:`solvers.QP.primal_residual`) divided by ``b``.
    complementarity : float
        Largest ``|multiplier| x gap`` over rows and bounds, divided by
        ``s b``, where the gap is the distance of the value to the bound the
        multiplier's sign points at (the upper one when positive), capped at
        ``b``.  A multiplier on an inactive bound counts, and so does one of
        the wrong sign (it points at a bound the value is away from, or at an
        absent one: the cap makes that ``|multiplier| / s``), so this also
        measures dual feasibility.  An equality row has gap 0 on both sides:
        its multiplier is free.
    """

    stationarity: float
    primal: float
    complementarity: float

    @property
    def largest(self) -> float:
        """The largest of the three (the one number a tolerance is compared with)."""
        return max(self.stationarity, self.primal, self.complementarity)


def _complementarity(
    v: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    mult: NDArray[np.float64],
    cap: float,
) -> float:
    """Largest ``|multiplier| x gap`` to the bound the multiplier pushes on, gap capped.

    The cap keeps round-off dust on the multiplier of an absent (infinite)
    bound at ``dust x cap`` instead of ``inf x dust``.
    """
    up, down = np.maximum(mult, 0.0), np.maximum(-mult, 0.0)
    cu = up * np.minimum(np.abs(hi - v), cap)
    cl = down * np.minimum(np.abs(v - lo), cap)
    return float(np.max(np.concatenate([cu, cl]), initial=0.0))


def kkt_residuals(
    qp: QP,
    z: ArrayLike,
    y: ArrayLike,
    y_box: ArrayLike,
    *,
    q: ArrayLike | None = None,
    l: ArrayLike | None = None,
    u: ArrayLike | None = None,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
) -> KKTResiduals:
    """KKT residuals of ``(z, y, y_box)`` for ``qp`` (see :class:`KKTResiduals`).

    Parameters
    ----------
    qp : QP
        The problem; its ``H`` and ``A``, and its data unless given.
    z : array_like, shape (n,)
        Primal candidate.
    y : array_like, shape (m,)
        Row multipliers, in the convention of this module.
    y_box : array_like, shape (n,)
        Bound multipliers, same convention.
    q, l, u, lb, ub : array_like, optional
        Data the candidate was computed for, where it differs from ``qp``'s
        (a backend re-solved with new data, as in a receding-horizon loop).

    Returns
    -------
    KKTResiduals
        The three relative residuals.

    Raises
    ------
    DimensionError, NonFiniteError
        If an argument has the wrong shape or ``z``, ``y``, ``y_box``,
        ``q`` are not finite.

    Examples
    --------
    >>> known = kkt_problem(np.random.default_rng(0), 4, 3, 1, 1)
    >>> res = kkt_residuals(known.qp, known.z, known.y, known.y_box)
    >>> bool(res.largest < 1e-14)
    True
    >>> wrong = kkt_residuals(known.qp, known.z, -known.y, known.y_box)
    >>> bool(wrong.stationarity > 0.1), bool(wrong.complementarity > 0.01)
    (True, True)
    """
    n, m = qp.n, qp.m
    z = as_array("z", z, shape=(n,))
    y = as_array("y", y, shape=(m,))
    y_box = as_array("y_box", y_box, shape=(n,))
    q = qp.q if q is None else as_array("q", q, shape=(n,))
    l = qp.l if l is None else as_array("l", l, shape=(m,), finite=False)
    u = qp.u if u is None else as_array("u", u, shape=(m,), finite=False)
    lb = qp.lb if lb is None else as_array("lb", lb, shape=(n,), finite=False)
    ub = qp.ub if ub is None else as_array("ub", ub, shape=(n,), finite=False)
    Az = qp.A @ z
    scale = qp.hessian_norm * float(np.linalg.norm(z)) + float(np.linalg.norm(q)) + 1.0
    bound_scale = 1.0 + float(np.max(np.abs(np.concatenate([z, Az])), initial=0.0))
    gradient = qp.H @ z + q + qp.A.T @ y + y_box
    complementarity = max(
        _complementarity(Az, l, u, y, bound_scale),
        _complementarity(z, lb, ub, y_box, bound_scale),
    )
    return KKTResiduals(
        stationarity=float(np.max(np.abs(gradient), initial=0.0)) / scale,
        primal=qp.primal_residual(z, l, u, lb, ub) / bound_scale,
        complementarity=complementarity / (scale * bound_scale),
    )


@dataclass(frozen=True, eq=False)
class KnownQP:
    """A QP with its minimiser ``z`` and multipliers ``y`` (rows), ``y_box`` (bounds).

    Multipliers in the convention of this module (that of
    :class:`solvers.QPSolution`): ``H z + q + A^T y + y_box = 0``, positive
    at an active upper bound, negative at an active lower one.  Built by
    :func:`kkt_problem`.

    Parameters
    ----------
    qp : QP
        The problem.
    z : numpy.ndarray, shape (n,)
        Its unique minimiser.
    y : numpy.ndarray, shape (m,)
        The row multipliers at ``z``.
    y_box : numpy.ndarray, shape (n,)
        The bound multipliers at ``z``.
    """

    qp: QP
    z: NDArray[np.float64]
    y: NDArray[np.float64]
    y_box: NDArray[np.float64]


def kkt_problem(
    rng: np.random.Generator,
    n: int,
    m: int,
    rows: int,
    box: int,
    *,
    equality: bool = False,
    shift: float = 0.2,
) -> KnownQP:
    """A random QP whose solution is ``z*`` by construction of its KKT conditions.

    ``H = M M^T / n + shift I`` (positive definite, so ``z*`` is the unique
    minimiser), ``A`` and ``z*`` are random; ``rows`` rows and ``box``
    variable bounds are made active with multipliers of magnitude 0.5-2 (upper
    or lower side at random; with ``equality`` the first active row becomes
    an equality ``l = u``), every other bound gets a slack of 0.1-1, and
    ``q = -H z* - A^T y - y_box``.  Strict complementarity makes the
    multipliers unique too.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness (the problem is a function of its state).
    n, m : int
        Numbers of variables and rows.
    rows, box : int
        Numbers of active rows (``<= m``) and active bounds (``<= n``).
    equality : bool, default False
        Make the first active row an equality.
    shift : float, default 0.2
        Lower bound on the eigenvalues of ``H`` (> 0).

    Returns
    -------
    KnownQP
        The problem with its solution and multipliers.

    Raises
    ------
    ValueError
        If ``rows > m``, ``box > n`` or ``shift <= 0``.

    Examples
    --------
    >>> known = kkt_problem(np.random.default_rng(0), 4, 3, 1, 1)
    >>> qp = known.qp
    >>> r = qp.H @ known.z + qp.q + qp.A.T @ known.y + known.y_box
    >>> bool(np.abs(r).max() < 1e-12), qp.active_count(known.z)
    (True, 2)
    """
    shift = as_positive_scalar("shift", shift)
    if not 0 <= rows <= m:
        raise ValueError(f"rows must be between 0 and m = {m}, got {rows}")
    if not 0 <= box <= n:
        raise ValueError(f"box must be between 0 and n = {n}, got {box}")
    # The order of the draws is part of the contract: the CasADi probe's
    # problems (rng seed 0) must stay the ones its docstring measured.
    M = rng.standard_normal((n, n))
    H = M @ M.T / n + shift * np.eye(n)
    A = rng.standard_normal((m, n))
    z = rng.uniform(-1.0, 1.0, n)
    Az = A @ z
    l, u = Az - rng.uniform(0.1, 1.0, m), Az + rng.uniform(0.1, 1.0, m)
    y, y_box = np.zeros(m), np.zeros(n)
    for k, i in enumerate(rng.choice(m, rows, replace=False)):
        upper = rng.random() < 0.5
        (u if upper else l)[i] = Az[i]
        y[i] = rng.uniform(0.5, 2.0) * (1.0 if upper else -1.0)
        if equality and k == 0:
            l[i] = u[i] = Az[i]
    lb, ub = z - rng.uniform(0.1, 1.0, n), z + rng.uniform(0.1, 1.0, n)
    for j in rng.choice(n, box, replace=False):
        upper = rng.random() < 0.5
        (ub if upper else lb)[j] = z[j]
        y_box[j] = rng.uniform(0.5, 2.0) * (1.0 if upper else -1.0)
    q = -H @ z - A.T @ y - y_box
    return KnownQP(QP(H, q, A, l, u, lb, ub), z, y, y_box)
