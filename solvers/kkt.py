"""QPs built from their KKT conditions, so that the solution is known exactly.

Used to probe a solver before listing it (:func:`solvers.casadi_.installed_plugins`)
and by the tests as a reference independent of every backend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import QP
from .validation import as_positive_scalar

__all__ = ["KnownQP", "kkt_problem"]


@dataclass(frozen=True, eq=False)
class KnownQP:
    """A QP with its minimiser ``z`` and multipliers ``y`` (rows), ``y_box`` (bounds).

    Sign convention: ``H z + q + A^T y + y_box = 0``, a multiplier positive
    at an active upper bound and negative at an active lower one (CasADi's
    and DAQP's convention).
    """

    qp: QP
    z: np.ndarray
    y: np.ndarray
    y_box: np.ndarray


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
