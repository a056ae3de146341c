"""What every backend returns: one status vocabulary, timings, residuals."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["QPSolution", "Status"]


class Status(enum.Enum):
    """Outcome of one solve, the same for every backend.

    Only :attr:`OPTIMAL` and :attr:`OPTIMAL_INACCURATE` carry a usable ``z``;
    see :attr:`QPSolution.found`.
    """

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    MAX_ITERATIONS = "max_iterations"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    DUAL_INFEASIBLE = "dual_infeasible"
    NUMERICAL_ERROR = "numerical_error"
    TIME_LIMIT = "time_limit"

    @property
    def found(self) -> bool:
        """True for the statuses that return a solution."""
        return self in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)


@dataclass(frozen=True, eq=False)
class QPSolution:
    """Result of :meth:`solvers.Backend.solve`.

    Attributes
    ----------
    z : numpy.ndarray
        Primal solution, shape (n,).  Filled with NaN when nothing was found,
        so an unchecked use can never pass for a real input.
    status : Status
        Outcome, in the common vocabulary.
    backend : str
        Registry name of the backend that produced it.
    iterations : int
        Iterations reported by the backend (0 for the analytic solution).
    solve_time : float
        Wall time of the whole ``solve`` call [s], measured by the wrapper.
    objective : float
        ``1/2 z'Hz + q'z`` at ``z`` (NaN when nothing was found).
    primal_residual : float
        Largest constraint violation of ``z`` (inf-norm, 0 when feasible).
    active_constraints : int
        Rows and bounds active at ``z``.
    constraints_ignored : bool
        True when the backend solved the problem *without* its constraints
        (analytic backend with ``on_constraints="ignore"`` or ``"clip"``).
    extras : dict
        Backend-specific information (raw status, dual variables, ...).
    """

    z: np.ndarray
    status: Status
    backend: str
    iterations: int = 0
    solve_time: float = float("nan")
    objective: float = float("nan")
    primal_residual: float = float("nan")
    active_constraints: int = 0
    constraints_ignored: bool = False
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        """True when ``status`` carries a usable solution."""
        return self.status.found
