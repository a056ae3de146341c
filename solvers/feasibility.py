"""Phase-1 feasibility LP: does ``l <= A z <= u, lb <= z <= ub`` have a point?

Backends call :func:`check_feasibility` only after a failed solve, to tell an
infeasible problem from a failed solver (a claim of infeasibility is then
backed by evidence, or contradicted by a feasible point).  One
implementation serves every backend, so that they all judge feasibility the
same way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["check_feasibility"]


def check_feasibility(
    A: ArrayLike, l: ArrayLike, u: ArrayLike, lb: ArrayLike, ub: ArrayLike
) -> bool | None:
    """Whether ``{z : l <= A z <= u, lb <= z <= ub}`` is non-empty.

    Solves the LP ``min 0`` over the constraints with HiGHS
    (:func:`scipy.optimize.linprog`, its default feasibility tolerance
    1e-7).  Rows with ``l == u`` are equalities; infinite bounds are absent.

    Parameters
    ----------
    A : array_like, shape (m, n)
        Constraint matrix (``m`` may be 0).
    l, u : array_like, shape (m,)
        Row bounds.
    lb, ub : array_like, shape (n,)
        Variable bounds.

    Returns
    -------
    bool or None
        True if HiGHS finds a feasible point, False if it proves there is
        none (or a lower bound is ``+inf`` / an upper bound ``-inf``), None
        if the LP did not conclude.

    Examples
    --------
    >>> A = [[1.0, 1.0]]
    >>> check_feasibility(A, [3.0], [np.inf], [0.0, 0.0], [1.0, 1.0])
    False
    >>> check_feasibility(A, [1.5], [np.inf], [0.0, 0.0], [1.0, 1.0])
    True
    """
    from scipy.optimize import linprog

    A = np.atleast_2d(np.asarray(A, dtype=float))
    l, u = np.asarray(l, dtype=float), np.asarray(u, dtype=float)
    lb, ub = np.asarray(lb, dtype=float), np.asarray(ub, dtype=float)
    # A lower bound of +inf (or an upper one of -inf) can never hold; linprog
    # would reject it as data rather than report infeasibility.
    if np.isposinf(l).any() or np.isneginf(u).any() or np.isposinf(lb).any():
        return False
    if np.isneginf(ub).any():
        return False
    eq = l == u
    up, lo = np.isfinite(u) & ~eq, np.isfinite(l) & ~eq
    A_ub = np.vstack([A[up], -A[lo]])
    b_ub = np.concatenate([u[up], -l[lo]])
    bounds = [
        (a if np.isfinite(a) else None, b if np.isfinite(b) else None)
        for a, b in zip(lb, ub, strict=True)
    ]
    res = linprog(
        np.zeros(A.shape[1]),
        A_ub=A_ub if A_ub.shape[0] else None,
        b_ub=b_ub if A_ub.shape[0] else None,
        A_eq=A[eq] if eq.any() else None,
        b_eq=u[eq] if eq.any() else None,
        bounds=bounds,
        method="highs",
    )
    return {0: True, 2: False}.get(res.status)
