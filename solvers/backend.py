"""The interface every backend implements, and the shared bookkeeping."""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np

from .problem import QP, check_bounds
from .solution import QPSolution, Status
from .validation import as_array

__all__ = ["Backend"]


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
        p = self.problem
        if q is not None:
            self.q = as_array("q", q, shape=(p.n,))
        if l is not None or u is not None:
            if l is not None:
                self.l = as_array("l", l, shape=(p.m,), finite=False)
            if u is not None:
                self.u = as_array("u", u, shape=(p.m,), finite=False)
            check_bounds("l", self.l, "u", self.u)
        if lb is not None or ub is not None:
            if lb is not None:
                self.lb = as_array("lb", lb, shape=(p.n,), finite=False)
            if ub is not None:
                self.ub = as_array("ub", ub, shape=(p.n,), finite=False)
            check_bounds("lb", self.lb, "ub", self.ub)
        if warm_start is not None:
            warm_start = as_array("warm_start", warm_start, shape=(p.n,))
        z, status, iterations, extras = self._solve(warm_start)
        return self._finish(t0, z, status, iterations, extras)

    def _finish(
        self,
        t0: float,
        z: np.ndarray,
        status: Status,
        iterations: int,
        extras: dict,
        constraints_ignored: bool = False,
    ) -> QPSolution:
        p = self.problem
        if status.found and not np.all(np.isfinite(z)):
            extras = {**extras, "reason": "backend reported success with non-finite z"}
            status = Status.NUMERICAL_ERROR
        if status.found:
            self._last_z = z
            objective = float(0.5 * z @ p.H @ z + self.q @ z)
            residual = p.primal_residual(z, self.l, self.u, self.lb, self.ub)
            active = p.active_count(z, self.l, self.u, self.lb, self.ub)
        else:
            z = np.full(p.n, np.nan)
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
