"""The closed-form solution of the unconstrained QP (the paper's eq. 29).

``z = -H^{-1} q`` with ``H`` factorised once (Cholesky).  For the condensed
MPC of the paper, ``q = F^T x_bar`` and this is ``u~ = -H^{-1} F^T x_bar``.
"""

from __future__ import annotations

import time
from typing import Any, ClassVar

import numpy as np
import scipy.linalg

from .backend import Backend
from .exceptions import DefinitenessError
from .solution import QPSolution, Status

__all__ = ["AnalyticBackend"]

_POLICIES = ("raise", "ignore", "clip")


class AnalyticBackend(Backend):
    """Unconstrained minimiser ``z = -H^{-1} q`` (``H`` must be positive definite).

    Settings
    --------
    on_constraints : {"raise", "ignore", "clip"}, default "raise"
        What to do when the problem has finite constraints, which this backend
        cannot honour: ``"raise"`` refuses at construction; ``"ignore"``
        returns the unconstrained solution flagged ``constraints_ignored``;
        ``"clip"`` does the same and then clips ``z`` into the variable box
        ``[lb, ub]`` (general rows ``l <= Az <= u`` stay ignored).  Neither is
        the constrained optimum; the flag says so.
    """

    name: ClassVar[str] = "analytic"
    supports_constraints: ClassVar[bool] = False
    default_settings: ClassVar[dict[str, Any]] = {"on_constraints": "raise"}

    def _setup(self) -> None:
        policy = self.settings["on_constraints"]
        if policy not in _POLICIES:
            raise ValueError(
                f"on_constraints must be one of {', '.join(_POLICIES)}, got {policy!r}"
            )
        if policy == "raise" and self.problem.has_constraints:
            raise ValueError(
                "the analytic backend cannot honour constraints; pass "
                "on_constraints='ignore' or 'clip' to accept the unconstrained solution, "
                "or choose a QP backend (see solvers.available())"
            )
        try:
            cho = scipy.linalg.cho_factor(self.problem.H, lower=True)
        except np.linalg.LinAlgError as exc:
            lam = float(np.linalg.eigvalsh(self.problem.H)[0])
            raise DefinitenessError(
                f"H must be positive definite for the analytic backend "
                f"(smallest eigenvalue {lam:.3g})"
            ) from exc
        # -H^-1 once, so that a solve is a single matrix-vector product.
        self.gain = -scipy.linalg.cho_solve(cho, np.eye(self.problem.n))

    def _solve(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, Status, int, dict]:
        return self.gain @ self.q, Status.OPTIMAL, 0, {}

    def solve(self, q=None, l=None, u=None, lb=None, ub=None, *, warm_start=None) -> QPSolution:
        if self.settings["on_constraints"] == "raise":
            return super().solve(q, l, u, lb, ub, warm_start=warm_start)
        t0 = time.perf_counter()
        sol = super().solve(q, l, u, lb, ub, warm_start=warm_start)
        z = sol.z
        if self.settings["on_constraints"] == "clip":
            z = np.clip(z, self.lb, self.ub)
        ignored = self.problem.has_constraints
        return self._finish(t0, z, sol.status, 0, {}, constraints_ignored=ignored)
