"""DAQP used directly: set up once, ``update`` and hot start every step.

DAQP [1]_ is a dual active-set solver for small dense QPs.  Its workspace
keeps the working set of the previous solve, so a receding-horizon sequence of
nearby problems is *hot started*: typically a few active-set changes per step
instead of a solve from scratch.  That and the absence of any per-step
matrix work make it the fast backend that still solves the constrained MPC
exactly (to round-off on its active set), which a closed loop at the
paper's sample rate needs.

Our problem ``l <= A z <= u, lb <= z <= ub`` maps onto DAQP's form
``blower <= [I; A] z <= bupper`` with the ``n`` simple bounds first (DAQP
treats them without a matrix row) and the ``m`` general rows after them;
rows with ``l == u`` are marked as equalities (``sense = 5``).

References
----------
.. [1] D. Arnström, A. Bemporad, D. Axehill, "A dual active-set solver for
   embedded quadratic programming using recursive LDL' updates", IEEE TAC
   67(8), 2022.  Exit flags: ``daqp/include/constants.h``.
"""

from __future__ import annotations

from typing import Any

import daqp
import numpy as np
from numpy.typing import NDArray

from .backend import Backend, Outcome
from .exceptions import DefinitenessError, SolverError
from .feasibility import check_feasibility
from .solution import Status
from .validation import as_positive_int, as_positive_scalar

__all__ = ["EXIT_FLAGS", "DaqpBackend", "status_from_daqp"]

#: DAQP exit flags (``include/constants.h``) -> (status, meaning).
EXIT_FLAGS: dict[int, tuple[Status, str]] = {
    # SOFT_OPTIMAL: some soft constraint is violated.  This backend marks no
    # constraint soft, so the flag cannot certify a solution of our problem.
    2: (Status.NUMERICAL_ERROR, "soft optimal, but no constraint is soft"),
    1: (Status.OPTIMAL, "optimal"),
    -1: (Status.PRIMAL_INFEASIBLE, "infeasible"),
    -2: (Status.NUMERICAL_ERROR, "cycling"),
    -3: (Status.DUAL_INFEASIBLE, "unbounded"),
    -4: (Status.MAX_ITERATIONS, "iteration limit"),
    -5: (Status.NUMERICAL_ERROR, "nonconvex (Hessian could not be factored)"),
    -6: (Status.NUMERICAL_ERROR, "overdetermined initial working set"),
    -7: (Status.TIME_LIMIT, "time limit"),
    -8: (Status.NUMERICAL_ERROR, "unsupported problem"),
}

_EQUALITY = 5  # DAQP sense: ACTIVE | IMMUTABLE
_ACTIVE_UPPER = 1
_ACTIVE_LOWER = 3  # ACTIVE | LOWER

# DAQP's soft-constraint and mixed-integer settings are left out: this backend
# has neither soft nor binary constraints.
_DAQP_KEYS = (
    "primal_tol",
    "dual_tol",
    "zero_tol",
    "pivot_tol",
    "progress_tol",
    "cycle_tol",
    "iter_limit",
    "fval_bound",
    "eps_prox",
    "eta_prox",
    "rel_subopt",
    "abs_subopt",
    "sing_tol",
    "refactor_tol",
    "time_limit",
    "eq_reduction",
)
# DAQP's own defaults, read from the installed package so they never drift.
_DEFAULTS: dict[str, Any] = {
    **{k: v for k, v in daqp.Model().settings.items() if k in _DAQP_KEYS},
    "primal_warm_start": False,
    "verify_infeasibility": True,
}


def status_from_daqp(exitflag: int) -> Status:
    """Map a DAQP exit flag to :class:`Status` (unknown flags: ``NUMERICAL_ERROR``).

    Parameters
    ----------
    exitflag : int
        DAQP's exit flag (:data:`EXIT_FLAGS`).

    Returns
    -------
    Status
        The common status.

    Examples
    --------
    >>> status_from_daqp(1), status_from_daqp(-1), status_from_daqp(-4)
    (<Status.OPTIMAL: 'optimal'>, <Status.PRIMAL_INFEASIBLE: 'primal_infeasible'>, \
<Status.MAX_ITERATIONS: 'max_iterations'>)
    >>> status_from_daqp(-99)
    <Status.NUMERICAL_ERROR: 'numerical_error'>
    """
    return EXIT_FLAGS.get(int(exitflag), (Status.NUMERICAL_ERROR, ""))[0]


_UNKNOWN = (Status.NUMERICAL_ERROR, "unknown exit flag")


def _meaning(exitflag: int) -> str:
    return EXIT_FLAGS.get(int(exitflag), _UNKNOWN)[1]


class DaqpBackend(Backend):
    """DAQP on ``blower <= [I; A] z <= bupper``, hot started from the last working set.

    Parameters
    ----------
    problem : QP
        Structure (``H``, ``A``) and initial data.
    **settings
        The backend's settings, each with its default:

        DAQP's own settings
            ``primal_tol``, ``dual_tol``, ``zero_tol``, ``pivot_tol``,
            ``progress_tol``, ``cycle_tol``, ``iter_limit``, ``fval_bound``,
            ``eps_prox``, ``eta_prox``, ``rel_subopt``, ``abs_subopt``,
            ``sing_tol``, ``refactor_tol``, ``time_limit``, ``eq_reduction``,
            with DAQP's defaults (see
            https://darnstrom.github.io/daqp/parameters; ``time_limit`` in s,
            0 = none).  ``primal_tol`` bounds the constraint violation of the
            answer; ``eps_prox < 0`` lets DAQP regularise a semidefinite ``H``.
        primal_warm_start : bool, default False
            Off: a ``warm_start`` passed to :meth:`solve` is ignored and DAQP
            starts from the working set of its previous solve (the hot start).
            On: the working set is rebuilt from the constraints active at
            ``warm_start`` (e.g. the previous solution shifted one step).
        verify_infeasibility : bool, default True
            DAQP's own ``infeasible`` flag is a certificate and is reported as
            ``PRIMAL_INFEASIBLE``.  Its other failures (cycling, inconsistent
            equality rows, ...) say nothing about feasibility; for those a phase-1
            LP (:func:`solvers.feasibility.check_feasibility`) decides:
            ``PRIMAL_INFEASIBLE`` if it proves the constraints infeasible,
            ``NUMERICAL_ERROR`` otherwise.  Costs nothing on successful solves.

    Raises
    ------
    DefinitenessError
        If DAQP cannot factor ``H`` (semidefinite ``H`` with ``eps_prox = 0``).
    SolverError
        If the DAQP setup fails otherwise.

    Notes
    -----
    DAQP's multipliers ``lam`` (bounds first, then rows) are already in the
    common convention (positive at an upper bound); they are split into
    :attr:`~solvers.QPSolution.y` and :attr:`~solvers.QPSolution.y_box`.
    ``extras`` holds ``raw_status`` (the exit flag) and DAQP's own
    ``daqp_solve_time`` [s].  After a failed solve the next one starts from
    an empty working set.

    Examples
    --------
    >>> import numpy as np
    >>> from solvers.problem import QP
    >>> qp = QP(np.eye(2), [-2.0, 0.5], A=[[1.0, 1.0]], u=[1.0], lb=[-1, -1], ub=[1, 1])
    >>> sol = DaqpBackend(qp).solve()
    >>> sol.status.value, np.round(sol.z, 6).tolist()
    ('optimal', [1.0, -0.5])
    >>> DaqpBackend(qp).solve(q=[-2.0, -2.0]).z.round(6).tolist()
    [0.5, 0.5]
    """

    name = "daqp"
    default_settings = _DEFAULTS
    _box_first = True

    def _setup(self) -> None:
        s = self.settings
        as_positive_scalar("primal_tol", s["primal_tol"])
        as_positive_scalar("dual_tol", s["dual_tol"])
        as_positive_int("iter_limit", s["iter_limit"])
        as_positive_scalar("time_limit", s["time_limit"], allow_zero=True)
        p = self.problem
        self._n = p.n
        # C-contiguous copies: DAQP reads raw row-major memory.
        self._A = np.ascontiguousarray(p.A, dtype=float)
        # DAQP's bounds are the base class's stacked buffers, box first.
        self._bu, self._bl = self._hi, self._lo
        unbounded = np.full(p.n + p.m, np.inf)
        self._model = daqp.Model()
        self._model.settings = {k: s[k] for k in _DAQP_KEYS}
        # Set up with every bound infinite: the setup then depends on H only,
        # so data that DAQP rejects (inconsistent equality rows) surfaces as a
        # status of the first solve rather than as an exception here.
        flag, _ = self._model.setup(
            np.ascontiguousarray(p.H),
            self.q.copy(),
            self._A,
            unbounded,
            -unbounded,
            np.zeros(p.n + p.m, dtype=np.intc),
        )
        if flag < 0:
            message = f"DAQP setup failed with exit flag {flag} ({_meaning(flag)})"
            if flag == -5:
                raise DefinitenessError(
                    f"{message}: H must be positive definite for DAQP, or set eps_prox != 0"
                )
            raise SolverError(message)
        self._eq = np.zeros(p.n + p.m, dtype=bool)
        self._eq_now = np.empty(p.n + p.m, dtype=bool)
        self._no_eq = True
        self._cold = True
        self._bounds_changed(True, True)

    def _sense(self, active: NDArray[np.int8] | None = None) -> NDArray[np.intc]:
        sense = np.zeros(self._bu.size, dtype=np.intc)
        if active is not None:
            sense[active > 0] = _ACTIVE_UPPER
            sense[active < 0] = _ACTIVE_LOWER
        sense[self._eq] = _EQUALITY
        return sense

    def _active_at(self, w: NDArray[np.float64]) -> NDArray[np.int8]:
        """+1 / -1 where ``w`` lies on an upper / lower bound (within primal_tol), else 0."""
        v = np.concatenate([w, self._A @ w])
        tol = self.settings["primal_tol"]
        bu, bl = self._bu, self._bl
        active = np.zeros(v.size, dtype=np.int8)
        active[np.isfinite(bu) & (bu - v <= tol * np.maximum(1.0, np.abs(bu)))] = 1
        active[np.isfinite(bl) & (v - bl <= tol * np.maximum(1.0, np.abs(bl)))] = -1
        return active

    def _bounds_changed(self, rows: bool, box: bool) -> None:
        # The equality pattern is read only when the bounds change.
        super()._bounds_changed(rows, box)
        eq = np.equal(self._bl, self._bu, out=self._eq_now)
        if self._no_eq and not np.count_nonzero(eq):
            return  # no equality before or now: one count settles it
        if not np.array_equal(eq, self._eq):
            self._eq[:] = eq
            self._cold = True
        self._no_eq = not self._eq.any()

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
        n, bu, bl = self._n, self._bu, self._bl
        sense = None
        if self._cold:
            sense = self._sense()
        if warm_start is not None and self.settings["primal_warm_start"]:
            sense = self._sense(self._active_at(warm_start))
        model = self._model
        # Passing sense replaces the hot-start working set, so it is passed
        # only when the equality pattern changed, after a failure, or on request.
        if sense is None:
            flag = model.update(f=self.q, bupper=bu, blower=bl)
        else:
            flag = model.update(f=self.q, bupper=bu, blower=bl, sense=sense)
        y = y_box = None
        extras: dict[str, Any]
        if flag < 0:
            # The update itself failed (e.g. inconsistent equality rows):
            # there is no solution to read.
            x, iterations, extras = np.full(n, np.nan), 0, {}
        else:
            x, _, flag, info = model.solve()
            lam = info["lam"]  # a new array every solve
            iterations = info["iterations"]
            y, y_box = lam[n:], lam[:n]
            t = info["solve_time"]
            extras = {"daqp_solve_time": t, "solver_time": t}
        entry = EXIT_FLAGS.get(flag, _UNKNOWN)
        extras["raw_status"] = flag
        extras["raw_status_text"] = entry[1]
        status = entry[0]
        self._cold = status is not Status.OPTIMAL
        if status is Status.NUMERICAL_ERROR and self.settings["verify_infeasibility"]:
            status = self._verify(extras)
        return Outcome(x, status, iterations, extras, y, y_box)

    def _verify(self, extras: dict) -> Status:
        feasible = check_feasibility(self._A, self.l, self.u, self.lb, self.ub)
        extras["phase1_feasible"] = feasible
        if feasible is False:
            extras["reason"] = (
                f"DAQP failed ({_meaning(extras['raw_status'])}); a phase-1 LP (HiGHS) "
                "proves the constraints infeasible"
            )
            return Status.PRIMAL_INFEASIBLE
        return Status.NUMERICAL_ERROR
