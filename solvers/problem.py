"""The parametric quadratic program every backend solves.

.. math::

    \\min_z \\tfrac12 z^T H z + q^T z
    \\quad \\text{s.t.}\\quad l \\le A z \\le u, \\qquad lb \\le z \\le ub

``H`` and ``A`` are the *structure*: they are fixed when a backend is built
(factorisations and solver workspaces are set up once).  ``q``, ``l``, ``u``,
``lb`` and ``ub`` are the *data*: they change every step of a receding-horizon
loop and are passed to :meth:`solvers.Backend.solve`.  Infinite bounds
(``-inf``/``inf``) mean "no bound"; an equality row has ``l == u``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .exceptions import DimensionError
from .validation import as_array, as_matrix, as_psd

if TYPE_CHECKING:
    import scipy.sparse as sp

#: A row or bound counts as active within ``ACTIVE_TOL * (1 + |value|)`` of it.
ACTIVE_TOL = 1e-7

__all__ = ["ACTIVE_TOL", "QP", "check_bounds", "product_operator"]

# Measured here: a dense product costs ~0.5 us plus 1-2 ns per entry, a CSR
# one ~3-5 us of call overhead plus a few ns per nonzero.  CSR pays off only
# for large sparse matrices, as in the sparse MPC formulation (800 x 800 at
# 0.5 % density: 1.1 ms dense, 12 us CSR); at 40 x 40 dense wins (0.7 vs 6 us).
_SPARSE_MIN_ENTRIES = 4096
_SPARSE_MAX_DENSITY = 0.2


def product_operator(M: NDArray[np.float64]) -> NDArray[np.float64] | sp.csr_matrix:
    """``M`` in the form with the faster product ``M.dot(v)``.

    Parameters
    ----------
    M : numpy.ndarray, shape (p, q)
        A dense matrix.

    Returns
    -------
    numpy.ndarray or scipy.sparse.csr_matrix
        A CSR matrix when ``M`` has at least 4096 entries of which at most
        20 % are nonzero, else ``M`` itself.

    Examples
    --------
    >>> type(product_operator(np.eye(3))).__name__
    'ndarray'
    >>> product_operator(np.eye(100)).format
    'csr'
    """
    if M.size >= _SPARSE_MIN_ENTRIES and np.count_nonzero(M) <= _SPARSE_MAX_DENSITY * M.size:
        import scipy.sparse as sp  # lazy: `import formctl` / `import solvers` stay light

        return sp.csr_matrix(M)
    return M


def check_bounds(
    name_lo: str, lo: NDArray[np.float64], name_hi: str, hi: NDArray[np.float64]
) -> None:
    """Raise ``ValueError`` unless ``lo <= hi`` elementwise and neither is NaN.

    Parameters
    ----------
    name_lo : str
        Name of the lower bound in the message.
    lo : numpy.ndarray
        Lower bounds.
    name_hi : str
        Name of the upper bound in the message.
    hi : numpy.ndarray
        Upper bounds, of the shape of ``lo``.

    Raises
    ------
    ValueError
        If a bound is NaN, or ``lo > hi`` somewhere; the message gives the
        first such index.
    """
    if np.isnan(lo).any() or np.isnan(hi).any():
        raise ValueError(f"{name_lo} and {name_hi} must not contain NaN")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{name_lo} must be <= {name_hi} elementwise; at index {i}: "
            f"{name_lo}[{i}] = {lo[i]:.6g} > {name_hi}[{i}] = {hi[i]:.6g}"
        )


def _bounds(name: str, value: ArrayLike | None, n: int, fill: float) -> NDArray[np.float64]:
    if value is None:
        return np.full(n, fill)
    return as_array(name, value, shape=(n,), finite=False)


@dataclass(frozen=True, eq=False, init=False)
class QP:
    """A convex QP: minimise ``1/2 z'Hz + q'z`` over ``l <= Az <= u``, ``lb <= z <= ub``.

    Every attribute is a float array after construction (an omitted one
    filled as below), so ``dataclasses.replace`` works as for any dataclass.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Symmetric positive semidefinite Hessian (symmetrised on input).
    q : array_like, shape (n,), optional
        Linear term; zeros if omitted.
    A : array_like, shape (m, n), optional
        Constraint matrix; no general constraints if omitted.
    l, u : array_like, shape (m,), optional
        Constraint bounds; ``-inf`` / ``inf`` where omitted.
    lb, ub : array_like, shape (n,), optional
        Variable bounds; ``-inf`` / ``inf`` where omitted.

    Raises
    ------
    DimensionError
        On inconsistent shapes.
    DefinitenessError
        If ``H`` is not symmetric positive semidefinite.
    ValueError
        If a lower bound exceeds its upper bound, or a bound is NaN.

    Examples
    --------
    >>> import numpy as np
    >>> from solvers import QP
    >>> qp = QP(np.eye(2), [1.0, -1.0], lb=[-0.5, -0.5], ub=[0.5, 0.5])
    >>> qp.n, qp.m, qp.has_constraints
    (2, 0, True)
    """

    # The constructor takes array_like or None; the attributes are validated
    # arrays.  A generated __init__ would type them as the arguments.
    H: NDArray[np.float64]
    q: NDArray[np.float64]
    A: NDArray[np.float64]
    l: NDArray[np.float64]
    u: NDArray[np.float64]
    lb: NDArray[np.float64]
    ub: NDArray[np.float64]

    def __init__(
        self,
        H: ArrayLike,
        q: ArrayLike | None = None,
        A: ArrayLike | None = None,
        l: ArrayLike | None = None,
        u: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
    ) -> None:
        H_ = as_psd("H", H)
        n = H_.shape[0]
        q_ = np.zeros(n) if q is None else as_array("q", q, shape=(n,))
        if A is None:
            if l is not None or u is not None:
                raise ValueError("l and u need a constraint matrix A")
            A_ = np.zeros((0, n))
        else:
            A_ = as_matrix("A", A)
            if A_.shape[1] != n:
                raise DimensionError(
                    f"A must have {n} columns (the size of H), got shape {A_.shape}"
                )
        m = A_.shape[0]
        lo, hi = _bounds("l", l, m, -np.inf), _bounds("u", u, m, np.inf)
        check_bounds("l", lo, "u", hi)
        lb_, ub_ = _bounds("lb", lb, n, -np.inf), _bounds("ub", ub, n, np.inf)
        check_bounds("lb", lb_, "ub", ub_)
        for name, value in (
            ("H", H_),
            ("q", q_),
            ("A", A_),
            ("l", lo),
            ("u", hi),
            ("lb", lb_),
            ("ub", ub_),
        ):
            object.__setattr__(self, name, value)

    @cached_property
    def H_operator(self) -> NDArray[np.float64] | sp.csr_matrix:
        """``H`` for fast products (:func:`product_operator`), built once."""
        return product_operator(self.H)

    @cached_property
    def A_operator(self) -> NDArray[np.float64] | sp.csr_matrix:
        """``A`` for fast products (:func:`product_operator`), built once."""
        return product_operator(self.A)

    @cached_property
    def hessian_norm(self) -> float:
        """``||H||_2``, the largest eigenvalue of ``H`` (PSD), computed once."""
        return float(np.linalg.eigvalsh(self.H)[-1]) if self.n else 0.0

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.H.shape[0]

    @property
    def m(self) -> int:
        """Number of general constraint rows."""
        return self.A.shape[0]

    @property
    def has_box(self) -> bool:
        """True when some variable bound is finite."""
        return bool(np.isfinite(self.lb).any() or np.isfinite(self.ub).any())

    @property
    def has_constraints(self) -> bool:
        """True when any row or bound is finite (the problem is constrained)."""
        rows = np.isfinite(self.l).any() or np.isfinite(self.u).any()
        return bool(rows or self.has_box)

    def objective(self, z: NDArray[np.float64], q: NDArray[np.float64] | None = None) -> float:
        """The objective ``1/2 z'Hz + q'z`` at a point.

        Parameters
        ----------
        z : numpy.ndarray, shape (n,)
            A point.
        q : numpy.ndarray, shape (n,), optional
            Linear term; this problem's by default.

        Returns
        -------
        float
            The objective value.
        """
        q = self.q if q is None else q
        return float(0.5 * z @ self.H @ z + q @ z)

    def _data(
        self,
        l: NDArray[np.float64] | None,
        u: NDArray[np.float64] | None,
        lb: NDArray[np.float64] | None,
        ub: NDArray[np.float64] | None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The given bounds, or this problem's where ``None``."""
        return (
            self.l if l is None else l,
            self.u if u is None else u,
            self.lb if lb is None else lb,
            self.ub if ub is None else ub,
        )

    def primal_residual(
        self,
        z: NDArray[np.float64],
        l: NDArray[np.float64] | None = None,
        u: NDArray[np.float64] | None = None,
        lb: NDArray[np.float64] | None = None,
        ub: NDArray[np.float64] | None = None,
    ) -> float:
        """Largest constraint violation (inf-norm) of a point.

        Parameters
        ----------
        z : numpy.ndarray, shape (n,)
            A point.
        l, u : numpy.ndarray, shape (m,), optional
            Row bounds; this problem's where omitted.
        lb, ub : numpy.ndarray, shape (n,), optional
            Variable bounds; this problem's where omitted.

        Returns
        -------
        float
            The largest violation of a row or bound; 0 when ``z`` is feasible.
        """
        l, u, lb, ub = self._data(l, u, lb, ub)
        viol = 0.0
        if self.m:
            Az = self.A @ z
            viol = max(viol, float(np.max(np.maximum(l - Az, 0.0), initial=0.0)))
            viol = max(viol, float(np.max(np.maximum(Az - u, 0.0), initial=0.0)))
        viol = max(viol, float(np.max(np.maximum(lb - z, 0.0), initial=0.0)))
        viol = max(viol, float(np.max(np.maximum(z - ub, 0.0), initial=0.0)))
        return viol

    def active_count(
        self,
        z: NDArray[np.float64],
        l: NDArray[np.float64] | None = None,
        u: NDArray[np.float64] | None = None,
        lb: NDArray[np.float64] | None = None,
        ub: NDArray[np.float64] | None = None,
        tol: float = ACTIVE_TOL,
    ) -> int:
        """Rows and bounds active at ``z``: within ``tol * (1 + |value|)`` of a finite bound.

        The same rule as the backends' own count (:meth:`solvers.Backend.solve`).

        Parameters
        ----------
        z : numpy.ndarray, shape (n,)
            A point.
        l, u : numpy.ndarray, shape (m,), optional
            Row bounds; this problem's where omitted.
        lb, ub : numpy.ndarray, shape (n,), optional
            Variable bounds; this problem's where omitted.
        tol : float, default :data:`ACTIVE_TOL`
            Relative tolerance.

        Returns
        -------
        int
            Number of active rows and bounds.
        """
        l, u, lb, ub = self._data(l, u, lb, ub)
        count = 0
        if self.m:
            Az = self.A @ z
            count += _active(Az, l, u, tol)
        count += _active(z, lb, ub, tol)
        return count


def _active(
    v: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64], tol: float
) -> int:
    scale = tol * (1.0 + np.abs(v))
    at_lo = np.isfinite(lo) & (v - lo <= scale)
    at_hi = np.isfinite(hi) & (hi - v <= scale)
    return int(np.count_nonzero(at_lo | at_hi))
