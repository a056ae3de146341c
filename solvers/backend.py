"""The interface every backend implements, and the shared bookkeeping."""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from .problem import QP, check_bounds
from .solution import QPSolution, Status
from .validation import as_array

__all__ = ["ACTIVE_TOL", "Backend"]

#: A row or bound counts as active within this tolerance, relative to max(1, |bound|).
ACTIVE_TOL = 1e-7


def _vector(name: str, value: Any, n: int, *, finite: bool) -> np.ndarray:
    """Per-step validation of a data vector, cheap on the common path.

    A float64 array of the right shape costs one ufunc pass; anything else
    (or a failing check) goes through the full validator, which names the
    problem.  Returns a private copy.
    """
    plain = type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n,)
    if plain and (np.isfinite(value).all() if finite else not np.isnan(value).any()):
        return value.copy()
    arr = as_array(name, value, shape=(n,), finite=finite)
    if not finite and np.isnan(arr).any():
        raise ValueError(f"{name} must not contain NaN")
    return arr.copy()


class Backend:
    """A QP solver built once for a fixed ``(H, A)`` and re-solved with new data.

    Subclasses implement :meth:`_setup` (called once) and :meth:`_solve`
    (called every step with validated data) and set :attr:`name`.  The base
    class validates the per-step data, keeps the current ``q, l, u, lb, ub``
    (a ``None`` argument keeps the previous value, as OSQP's ``update``),
    times the call and fills the common fields of :class:`QPSolution`.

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
        self.q = problem.q.copy()
        self.l, self.u = problem.l.copy(), problem.u.copy()
        self.lb, self.ub = problem.lb.copy(), problem.ub.copy()
        self._last_z: np.ndarray | None = None
        self._n, self._m = problem.n, problem.m
        self._H, self._A = problem.H, problem.A
        self._rows_changed()
        self._setup()

    # --- to implement ------------------------------------------------------
    def _setup(self) -> None:
        """Build the solver workspace for ``self.problem`` (called once)."""

    def _solve(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, Status, int, dict]:
        """Solve with the current data; return ``(z, status, iterations, extras)``."""
        raise NotImplementedError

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
        """
        t0 = time.perf_counter()
        n, m = self._n, self._m
        if q is not None:
            self.q = _vector("q", q, n, finite=True)
        if l is not None or u is not None:
            if l is not None:
                self.l = _vector("l", l, m, finite=False)
            if u is not None:
                self.u = _vector("u", u, m, finite=False)
            if (self.l > self.u).any():
                check_bounds("l", self.l, "u", self.u)
            self._rows_changed()
        if lb is not None or ub is not None:
            if lb is not None:
                self.lb = _vector("lb", lb, n, finite=False)
            if ub is not None:
                self.ub = _vector("ub", ub, n, finite=False)
            if (self.lb > self.ub).any():
                check_bounds("lb", self.lb, "ub", self.ub)
            self._rows_changed()
        if warm_start is not None:
            warm_start = _vector("warm_start", warm_start, n, finite=True)
        z, status, iterations, extras = self._solve(warm_start)
        return self._finish(t0, z, status, iterations, extras)

    def _rows_changed(self) -> None:
        self._lo = self._hi = None

    def _check(self, z: np.ndarray) -> tuple[float, int]:
        """Largest violation and number of active rows/bounds at ``z``.

        Rows and bounds are checked together as ``lo <= [A; I] z <= hi`` so
        that the check costs a handful of vector operations per solve.
        """
        if self._lo is None:
            self._lo = np.concatenate([self.l, self.lb])
            self._hi = np.concatenate([self.u, self.ub])
            self._tol_lo = ACTIVE_TOL * np.maximum(1.0, np.abs(self._lo))
            self._tol_hi = ACTIVE_TOL * np.maximum(1.0, np.abs(self._hi))
        v = np.concatenate([self._A.dot(z), z]) if self._m else z
        below, above = self._lo - v, v - self._hi
        violation = max(float(below.max()), float(above.max()), 0.0)
        active = int(np.count_nonzero((below >= -self._tol_lo) | (above >= -self._tol_hi)))
        return violation, active

    def _finish(
        self,
        t0: float,
        z: np.ndarray,
        status: Status,
        iterations: int,
        extras: dict,
        constraints_ignored: bool = False,
    ) -> QPSolution:
        if status.found and not np.isfinite(z).all():
            extras = {**extras, "reason": "backend reported success with non-finite z"}
            status = Status.NUMERICAL_ERROR
        if status.found:
            self._last_z = z
            objective = float(0.5 * z.dot(self._H.dot(z)) + self.q.dot(z))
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
