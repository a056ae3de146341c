"""The closed-form solution of the unconstrained QP (the paper's eq. 29).

``z = -H^{-1} q`` with ``H`` factorised once (Cholesky).  For the condensed
MPC of the paper, ``q = F^T x_bar`` and this is ``u~ = -H^{-1} F^T x_bar``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from .backend import Backend, Outcome
from .exceptions import DefinitenessError
from .solution import Status

__all__ = ["AnalyticBackend"]

_POLICIES = ("raise", "ignore", "clip")
_DEFAULTS: dict[str, Any] = {"on_constraints": "raise"}


class AnalyticBackend(Backend):
    """Unconstrained minimiser ``z = -H^{-1} q`` (``H`` must be positive definite).

    The closed form of eq. (29) of the paper, as a backend.  Multipliers:
    ``y = 0`` and ``y_box = 0`` while every row and bound is infinite (``z``
    is then the exact minimiser and no bound exists to push on); ``None`` as
    soon as one is finite, since no multipliers make the unconstrained (or
    clipped) ``z`` a KKT point of a constrained problem.

    Parameters
    ----------
    problem : QP
        Structure (``H``, ``A``) and initial data.
    **settings
        The backend's settings, each with its default:

        on_constraints : {"raise", "ignore", "clip"}, default "raise"
            What to do when the problem has finite constraints, which this backend
            cannot honour: ``"raise"`` refuses at construction; ``"ignore"``
            returns the unconstrained solution flagged ``constraints_ignored``;
            ``"clip"`` does the same and then clips ``z`` into the variable box
            ``[lb, ub]`` (general rows ``l <= Az <= u`` stay ignored).  Neither is
            the constrained optimum; the flag says so.
    """

    name = "analytic"
    supports_constraints: ClassVar[bool] = False
    default_settings = _DEFAULTS

    def _setup(self) -> None:
        import scipy.linalg  # lazy: `import solvers` stays light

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
        # "raise" refused a constrained problem above, so this is "ignore" or "clip".
        self._ignores_constraints = self.problem.has_constraints
        self._clip = policy == "clip"
        self._unconstrained = not self.problem.has_constraints

    def _bounds_changed(self, rows: bool, box: bool) -> None:
        super()._bounds_changed(rows, box)
        self._unconstrained = not (np.isfinite(self._lo).any() or np.isfinite(self._hi).any())

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
        z = self.gain @ self.q
        if self._clip:
            z = np.clip(z, self.lb, self.ub)
        if not self._unconstrained:
            return Outcome(z, Status.OPTIMAL, 0, {})
        return Outcome(z, Status.OPTIMAL, 0, {}, np.zeros(self._m), np.zeros(self._n))
