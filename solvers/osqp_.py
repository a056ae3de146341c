"""OSQP used directly: set up once, ``update`` and warm start every step."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from .backend import Backend
from .exceptions import SolverError
from .solution import Status

__all__ = ["OSQPBackend", "status_from_osqp"]

# Our defaults differ from OSQP's (eps 1e-3, no polish): closed-loop MPC needs
# the first control to ~1e-6, which OSQP reaches only with tight tolerances
# and polishing (the polished solution is exact on the detected active set).
_DEFAULTS: dict[str, Any] = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "eps_prim_inf": 1e-6,
    "eps_dual_inf": 1e-6,
    "max_iter": 10000,
    "polishing": True,
    "time_limit": None,
    "warm_starting": True,
    "adaptive_rho": True,
    "rho": 0.1,
    "sigma": 1e-6,
    "scaling": 10,
    "check_termination": 25,
    "verbose": False,
}


def status_from_osqp(status_val: int) -> Status:
    """Map an OSQP ``info.status_val`` to :class:`Status`."""
    import osqp

    S = osqp.SolverStatus
    table = {
        S.OSQP_SOLVED: Status.OPTIMAL,
        S.OSQP_SOLVED_INACCURATE: Status.OPTIMAL_INACCURATE,
        S.OSQP_PRIMAL_INFEASIBLE: Status.PRIMAL_INFEASIBLE,
        S.OSQP_PRIMAL_INFEASIBLE_INACCURATE: Status.PRIMAL_INFEASIBLE,
        S.OSQP_DUAL_INFEASIBLE: Status.DUAL_INFEASIBLE,
        S.OSQP_DUAL_INFEASIBLE_INACCURATE: Status.DUAL_INFEASIBLE,
        S.OSQP_MAX_ITER_REACHED: Status.MAX_ITERATIONS,
        S.OSQP_TIME_LIMIT_REACHED: Status.TIME_LIMIT,
    }
    return table.get(status_val, Status.NUMERICAL_ERROR)


class OSQPBackend(Backend):
    """OSQP on ``l <= [A; I] z <= u`` (identity rows only when a box is present).

    Settings are OSQP's own (``eps_abs``, ``eps_rel``, ``max_iter``,
    ``polishing``, ``time_limit`` [s, None = no limit], ``warm_starting``, ...), with
    tighter defaults than OSQP's; see ``OSQPBackend.default_settings``.
    A ``warm_start`` passed to :meth:`solve` sets the primal start (the dual
    start is the previous dual solution); otherwise OSQP starts from its
    previous iterate.
    """

    name: ClassVar[str] = "osqp"
    default_settings: ClassVar[dict[str, Any]] = _DEFAULTS

    def _setup(self) -> None:
        import osqp

        p = self.problem
        self._box = p.has_box
        blocks = [sp.csc_matrix(p.A)]
        if self._box:
            blocks.append(sp.identity(p.n, format="csc"))
        A = sp.vstack(blocks, format="csc") if blocks else sp.csc_matrix((0, p.n))
        settings = {k: v for k, v in self.settings.items() if v is not None}
        self._solver = osqp.OSQP()
        try:
            self._solver.setup(
                sp.triu(sp.csc_matrix(p.H), format="csc"),
                self.q,
                A,
                self._lower(),
                self._upper(),
                **settings,
            )
        except osqp.OSQPException as exc:
            raise SolverError(
                f"OSQP setup failed (error code {exc}); check the settings {settings}"
            ) from exc
        self._y: np.ndarray | None = None

    def _lower(self) -> np.ndarray:
        return np.concatenate([self.l, self.lb]) if self._box else self.l

    def _upper(self) -> np.ndarray:
        return np.concatenate([self.u, self.ub]) if self._box else self.u

    def _solve(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, Status, int, dict]:
        if not self._box and (np.isfinite(self.lb).any() or np.isfinite(self.ub).any()):
            raise ValueError(
                "this OSQP backend was built without variable bounds (the problem's lb/ub "
                "were infinite); build it from a QP with the bounds to update them"
            )
        # OSQP clips infinities to its own OSQP_INFTY internally.
        self._solver.update(q=self.q, l=self._lower(), u=self._upper())
        if warm_start is not None:
            self._solver.warm_start(x=warm_start, y=self._y)
        res = self._solver.solve(raise_error=False)
        status = status_from_osqp(res.info.status_val)
        extras = {
            "raw_status": res.info.status,
            "status_polish": res.info.status_polish,
            "osqp_solve_time": res.info.solve_time,
            "osqp_run_time": res.info.run_time,
            "dual_residual": res.info.dual_res,
            "y": res.y,
            "z_raw": res.x,
        }
        if status.found:
            self._y = res.y
        return res.x, status, res.info.iter, extras
