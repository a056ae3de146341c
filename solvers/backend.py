"""The interface every backend implements, and the shared bookkeeping."""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from .problem import ACTIVE_TOL, QP, check_bounds
from .solution import QPSolution, Status
from .validation import as_array

__all__ = ["ACTIVE_TOL", "Backend"]

_FLOAT = np.dtype(np.float64)


def _finite(v: np.ndarray) -> bool:
    """Every entry of ``v`` is finite (counting beats ``.all()``: half the cost)."""
    return np.count_nonzero(np.isfinite(v)) == v.size


def _vector(name: str, value: Any, n: int, *, finite: bool) -> np.ndarray:
    """Per-step validation of a data vector, cheap on the common path.

    A float64 array of the right shape is returned as is (no copy), checked
    for finiteness when ``finite``; anything else goes through the full
    validator, which converts and names the problem.  Bounds (``finite=False``)
    are checked for NaN by the caller's ``lo <= hi`` test, which fails on NaN.
    """
    plain = type(value) is np.ndarray and value.dtype == _FLOAT and value.shape == (n,)
    if plain and (not finite or _finite(value)):
        return value
    return as_array(name, value, shape=(n,), finite=finite)


def _no_rows(l: Any, u: Any) -> None:
    """Validate the (empty) ``l`` and ``u`` of a problem without rows."""
    for name, value in (("l", l), ("u", u)):
        if value is not None and not (type(value) is np.ndarray and value.shape == (0,)):
            as_array(name, value, shape=(0,), finite=False)


class Backend:
    """A QP solver built once for a fixed ``(H, A)`` and re-solved with new data.

    Subclasses implement :meth:`_setup` (called once) and :meth:`_solve`
    (called every step with validated data) and set :attr:`name`.  The base
    class validates the per-step data, keeps the current ``q, l, u, lb, ub``
    (a ``None`` argument keeps the previous value, as OSQP's ``update``),
    times the call and fills the common fields of :class:`QPSolution`.

    The bounds live in two stacked buffers, ``[l; lb]`` and ``[u; ub]`` (the
    bounds of the rows ``[A; I]``), allocated once; ``l``, ``u``, ``lb`` and
    ``ub`` are views into them, updated in place, so that neither the check
    of a solution nor a backend that stacks the bounds (OSQP) concatenates
    anything per step.

    Parameters
    ----------
    problem : QP
        Structure (``H``, ``A``) and initial data.
    **settings
        Backend-specific settings; unknown names raise ``TypeError``.
    """

    #: Registry name, e.g. ``"osqp"`` or ``"qpsolvers:daqp"``.
    name: ClassVar[str] = "backend"
    #: Whether the backend honours constraints.
    supports_constraints: ClassVar[bool] = True
    #: Settings accepted by the backend, with defaults.
    default_settings: ClassVar[dict[str, Any]] = {}

    def __init__(self, problem: QP, **settings: Any) -> None:
        if not isinstance(problem, QP):
            raise TypeError(f"problem must be a solvers.QP, got {type(problem).__name__}")
        unknown = sorted(set(settings) - set(self.default_settings))
        if unknown:
            known = ", ".join(sorted(self.default_settings)) or "none"
            raise TypeError(
                f"unknown setting(s) for backend {self.name!r}: {', '.join(unknown)}; "
                f"accepted: {known}"
            )
        self.problem = problem
        self.settings: dict[str, Any] = {**self.default_settings, **settings}
        n, m = problem.n, problem.m
        self._n, self._m = n, m
        self.q = problem.q.copy()
        self._lo = np.concatenate([problem.l, problem.lb])
        self._hi = np.concatenate([problem.u, problem.ub])
        self.l, self.lb = self._lo[:m], self._lo[m:]
        self.u, self.ub = self._hi[:m], self._hi[m:]
        # Matrices for the per-step products (objective, residual), CSR when
        # large and sparse (the sparse MPC formulation), dense otherwise.
        self._H_op, self._A_op = problem.H_operator, problem.A_operator
        # Work arrays of _check: [A z; z] and two gaps.
        self._v, self._g1, self._g2 = np.empty(m + n), np.empty(m + n), np.empty(m + n)
        self._last_z: np.ndarray | None = None
        self._box_bounds_changed()
        self._setup()

    # --- to implement ------------------------------------------------------
    def _setup(self) -> None:
        """Build the solver workspace for ``self.problem`` (called once)."""

    def _solve(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, Status, int, dict]:
        """Solve with the current data; return ``(z, status, iterations, extras)``."""
        raise NotImplementedError

    def _bounds_changed(self, rows: bool, box: bool) -> None:
        """Hook: new ``l``/``u`` (``rows``) or ``lb``/``ub`` (``box``) were stored.

        Subclasses that cache anything derived from the bounds extend it
        (and call ``super()``).
        """
        if box:
            self._box_bounds_changed()

    # --- shared ------------------------------------------------------------
    def solve(
        self,
        q: np.ndarray | None = None,
        l: np.ndarray | None = None,
        u: np.ndarray | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
        *,
        warm_start: np.ndarray | None = None,
    ) -> QPSolution:
        """Solve the QP with updated data.

        Parameters
        ----------
        q, l, u, lb, ub : array_like, optional
            New data; ``None`` keeps the current value.
        warm_start : array_like, shape (n,), optional
            Primal starting point (e.g. the previous solution shifted one
            step).  Backends without a warm start ignore it.

        Returns
        -------
        QPSolution
            Never raises for a solver failure: the status says what happened
            and ``z`` is NaN unless :attr:`QPSolution.found`.

        Raises
        ------
        DimensionError, NonFiniteError, TypeError, ValueError
            On data of the wrong shape, a non-finite ``q`` or ``warm_start``,
            a NaN bound or a lower bound above its upper bound.  The stored
            data are unchanged then.
        """
        t0 = time.perf_counter()
        if q is not None:
            q = _vector("q", q, self._n, finite=True)
        rows = l is not None or u is not None
        if rows and not self._m:
            # Nothing to store: only the shape is checked (an MPC without
            # rows still passes its empty l and u every step).
            _no_rows(l, u)
            rows = False
        box = lb is not None or ub is not None
        if rows:
            l, u = self._pair("l", l, self.l, "u", u, self.u, self._m)
        if box:
            lb, ub = self._pair("lb", lb, self.lb, "ub", ub, self.ub, self._n)
        if warm_start is not None:
            warm_start = _vector("warm_start", warm_start, self._n, finite=True)
        # Everything is validated: only now is the stored data replaced.
        if q is not None:
            np.copyto(self.q, q)
        if rows:
            np.copyto(self.l, l)
            np.copyto(self.u, u)
        if box:
            np.copyto(self.lb, lb)
            np.copyto(self.ub, ub)
        if rows or box:
            self._bounds_changed(rows, box)
        z, status, iterations, extras = self._solve(warm_start)
        return self._finish(t0, z, status, iterations, extras)

    @staticmethod
    def _pair(name_lo, lo, cur_lo, name_hi, hi, cur_hi, k) -> tuple[np.ndarray, np.ndarray]:
        lo = cur_lo if lo is None else _vector(name_lo, lo, k, finite=False)
        hi = cur_hi if hi is None else _vector(name_hi, hi, k, finite=False)
        if np.count_nonzero(lo <= hi) != k:  # NaN compares false too
            check_bounds(name_lo, lo, name_hi, hi)
        return lo, hi

    def _box_bounds_changed(self) -> None:
        # The box part of the check is skipped while no variable bound is
        # finite; the views the check works on are cut here, not per solve.
        m = self._m
        self._box_bounded = bool(np.isfinite(self.lb).any() or np.isfinite(self.ub).any())
        stop = m + self._n if self._box_bounded else m
        self._check_views = (
            (self._v[:stop], self._lo[:stop], self._hi[:stop], self._g1[:stop], self._g2[:stop])
            if stop
            else None
        )

    def _check(self, z: np.ndarray) -> tuple[float, int]:
        """Largest violation and number of active rows/bounds at ``z``.

        Rows and bounds are checked together as ``lo <= [A; I] z <= hi`` on
        the stacked buffers, in preallocated arrays: a handful of vector
        operations per solve.  A bound is active when its gap is at most
        ``ACTIVE_TOL * (1 + |v|)`` with ``v`` the value of its row; that is
        the tolerance relative to the bound (an active bound equals ``v`` to
        within it), and an infinite bound is never active.
        """
        views = self._check_views
        if views is None:
            return 0.0, 0
        v, lo, hi, gap, other = views
        m = self._m
        if m:
            v[:m] = self._A_op.dot(z)
        if v.size > m:
            v[m:] = z
        np.subtract(v, lo, out=gap)
        np.subtract(hi, v, out=other)
        np.minimum(gap, other, out=gap)
        violation = -float(gap.min())
        np.abs(v, out=other)
        other += 1.0
        other *= ACTIVE_TOL
        # max(0.0, .) so that a feasible point reports 0.0, not -0.0.
        return max(0.0, violation), int(np.count_nonzero(gap <= other))

    def _finish(
        self,
        t0: float,
        z: np.ndarray,
        status: Status,
        iterations: int,
        extras: dict,
        constraints_ignored: bool = False,
    ) -> QPSolution:
        if status.found and not _finite(z):
            extras = {**extras, "reason": "backend reported success with non-finite z"}
            status = Status.NUMERICAL_ERROR
        if status.found:
            self._last_z = z
            objective = float(0.5 * z.dot(self._H_op.dot(z)) + self.q.dot(z))
            residual, active = self._check(z)
        else:
            z = np.full(self._n, np.nan)
            objective, residual, active = float("nan"), float("nan"), 0
        return QPSolution(
            z=z,
            status=status,
            backend=self.name,
            iterations=int(iterations),
            solve_time=time.perf_counter() - t0,
            objective=objective,
            primal_residual=residual,
            active_constraints=active,
            constraints_ignored=constraints_ignored,
            extras=extras,
        )

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} n={self.problem.n} m={self.problem.m}>"
