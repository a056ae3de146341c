"""Any solver qpsolvers finds installed, behind the common interface.

qpsolvers [1]_ states a QP as

.. math::

    \\min_z \\tfrac12 z^T P z + q^T z \\quad\\text{s.t.}\\quad
    G z \\le h, \\quad A_{eq} z = b, \\quad lb \\le z \\le ub .

Our rows ``l <= A z <= u`` map onto it as: rows with ``l == u`` become
equalities ``A_eq z = b``; finite upper bounds become ``A_i z <= u_i`` and
finite lower bounds ``-A_i z <= -l_i`` (one row each, so a two-sided row
gives two); rows with both bounds infinite are dropped.  The variable bounds
are passed as qpsolvers' ``lb`` / ``ub`` (infinite entries included).

qpsolvers' multipliers (``Solution.y`` of the equalities, ``z >= 0`` of
the rows of ``G``, ``z_box`` of the bounds, with
``P x + q + G^T z + A_eq^T y + z_box = 0``) are mapped back onto our rows:
``y_i = z`` of ``A_i z <= u_i`` minus ``z`` of ``-A_i z <= -l_i``, plus the
equality's ``y``; ``z_box`` is already in the common convention.

qpsolvers reports only ``Solution.found``; the solver-specific exit flags it
keeps in ``extras`` differ per solver and are missing for some (daqp,
quadprog).  This module maps what exists and, where nothing tells
"infeasible" from "failed", certifies infeasibility with a phase-1 LP
(:func:`solvers.feasibility.check_feasibility`) before saying so.

References
----------
.. [1] S. Caron et al., qpsolvers: Quadratic Programming Solvers in Python,
   https://github.com/qpsolvers/qpsolvers.
"""

from __future__ import annotations

import functools
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .backend import Backend, Outcome
from .exceptions import DefinitenessError
from .feasibility import check_feasibility
from .problem import QP
from .quiet import Quiet
from .registry import BackendNotAvailableError
from .solution import Status
from .validation import as_positive_scalar

if TYPE_CHECKING:
    import qpsolvers

__all__ = ["QpsolversBackend", "installed_solvers"]

#: Settings every variant accepts (see :class:`QpsolversBackend`).
_COMMON: dict[str, Any] = {
    "residual_tol": 1e-5,
    "verify_infeasibility": True,
    "solver_kwargs": {},
}

# Per-solver settings forwarded to the solver, with our defaults.  Tolerances
# are tighter than the solvers' own where those leave the first control of an
# MPC visibly off (OSQP's 1e-3); the others are the solvers' documented
# defaults, listed so that they can be set by name (and typos are refused).
_SOLVER_DEFAULTS: dict[str, dict[str, Any]] = {
    "clarabel": {
        "tol_gap_abs": 1e-8,
        "tol_gap_rel": 1e-8,
        "tol_feas": 1e-8,
        "max_iter": 200,
        "time_limit": float("inf"),
    },
    # CVXOPT arrives with RotorPy (formctl[rotorpy]); its own defaults (abstol 1e-7,
    # reltol 1e-6, feastol 1e-7) leave MPC solutions ~1e-4 off the exact active set.
    "cvxopt": {"abstol": 1e-10, "reltol": 1e-10, "feastol": 1e-10, "maxiters": 100},
    "daqp": {"primal_tol": 1e-6, "dual_tol": 1e-12, "iter_limit": 10000, "time_limit": 0.0},
    "osqp": {
        "eps_abs": 1e-6,
        "eps_rel": 1e-6,
        "eps_prim_inf": 1e-6,
        "eps_dual_inf": 1e-6,
        "max_iter": 50000,  # as solvers.osqp_: every call is a cold start here
        "polishing": True,
        "time_limit": None,
    },
    "quadprog": {},
}
# Passed to the solver always: qpsolvers' OSQP interface otherwise warns that
# its default will change to raising on failure; we want a status, not a raise.
_FIXED: dict[str, dict[str, Any]] = {"osqp": {"raise_error": False}}
# Solvers whose qpsolvers interface turns lb/ub into inequality rows entry by
# entry, infinite ones included: CVXOPT's interior point then carries rows with
# h = inf and diverges (gap 3e82 on the soft cart-pole, whose slacks have no
# upper bound).  These get their finite bounds as rows of G from us instead.
_BOX_AS_ROWS = frozenset({"cvxopt"})
# What a solve is wrapped in.  Solvers print through Python's sys.stdout (OSQP
# 1.x's "Polishing not needed ...") and qpsolvers' interfaces warn (OSQP's and
# Clarabel's exit statuses, quadprog's "quadprog raised a ValueError"), so by
# default the solve runs in Quiet() and records its warnings into extras.
# These variants' qpsolvers interfaces (read for every qpsolvers from 4.4, the
# oldest pyproject accepts, to 4.13) print nothing through Python's streams:
# Quiet() would only cost time (what C code prints to the descriptors, Quiet()
# without fds does not touch anyway).
_PRINT_NOTHING = frozenset({"daqp", "quadprog"})
# ... and these also warn only when ``verbose`` is set, which it never is here,
# so their warnings are not recorded: catch_warnings costs more than the rest of
# the wrapper's Python around the call.  A warning from within such a solve
# (none known) reaches Python's warning filters as any other would.
_WARN_NOTHING = frozenset({"daqp"})

_CLARABEL: dict[str, Status] = {
    "Solved": Status.OPTIMAL,
    "AlmostSolved": Status.OPTIMAL_INACCURATE,
    "PrimalInfeasible": Status.PRIMAL_INFEASIBLE,
    "AlmostPrimalInfeasible": Status.PRIMAL_INFEASIBLE,
    "DualInfeasible": Status.DUAL_INFEASIBLE,
    "AlmostDualInfeasible": Status.DUAL_INFEASIBLE,
    "MaxIterations": Status.MAX_ITERATIONS,
    "MaxTime": Status.TIME_LIMIT,
}


def installed_solvers() -> list[str]:
    """Names of the solvers qpsolvers finds installed, sorted.

    Every qpsolvers solver accepts the form above, so none is excluded.

    Returns
    -------
    list of str
        The names, as :class:`QpsolversBackend` takes them for ``variant``.

    Examples
    --------
    >>> names = installed_solvers()
    >>> names == sorted(names) and all(isinstance(s, str) for s in names)
    True
    """
    import qpsolvers

    return sorted(qpsolvers.available_solvers)


class QpsolversBackend(Backend):
    """One qpsolvers solver, ``variant``, on the problem mapped as above.

    Parameters
    ----------
    problem : QP
        Structure and initial data.
    variant : str
        qpsolvers solver name, one of :func:`installed_solvers`.
    **settings
        The common settings below, plus the solver's own settings known here
        (clarabel: ``tol_gap_abs``, ``tol_gap_rel``, ``tol_feas``,
        ``max_iter``, ``time_limit`` [s]; cvxopt: ``abstol``, ``reltol``,
        ``feastol``, ``maxiters``; daqp: ``primal_tol``, ``dual_tol``,
        ``iter_limit``, ``time_limit`` [s, 0 = none]; osqp: ``eps_abs``,
        ``eps_rel``, ``eps_prim_inf``, ``eps_dual_inf``, ``max_iter``,
        ``polishing``, ``time_limit`` [s, None = none]; quadprog: none).  Unknown
        names raise ``TypeError``; anything else goes through
        ``solver_kwargs``.  The common settings, with their defaults:

        residual_tol : float, default 1e-5
            A solution the solver calls found is reported ``OPTIMAL`` only if its
            largest constraint violation is at most this (absolute, in the units of
            the constraints); otherwise ``NUMERICAL_ERROR``.
        verify_infeasibility : bool, default True
            When the solver fails without a status that says why (daqp and
            quadprog through qpsolvers never give one; clarabel's
            ``NumericalError``, ``InsufficientProgress``, ... say nothing about
            feasibility), run the phase-1 LP of
            :func:`solvers.feasibility.check_feasibility`:
            ``PRIMAL_INFEASIBLE`` if the constraints are proved infeasible,
            ``NUMERICAL_ERROR`` otherwise.  Off: ``NUMERICAL_ERROR``.  Costs
            nothing on successful solves.
        solver_kwargs : dict, default {}
            Free-form keyword arguments forwarded to the solver unchecked, for
            settings not listed above (a key may not repeat a listed setting).

    Raises
    ------
    BackendNotAvailableError
        If qpsolvers does not find ``variant``.
    DefinitenessError
        For quadprog, if ``H`` is not positive definite (quadprog needs it).

    Notes
    -----
    ``warm_start`` is passed as qpsolvers' ``initvals`` (used by the solvers
    that support it: daqp, osqp, ...; ignored by clarabel and quadprog).
    qpsolvers builds the solver's workspace anew on every call, so this route
    has no hot start; :class:`solvers.daqp_.DaqpBackend` has.  ``extras``
    holds ``raw_status``, the qpsolvers ``Solution.extras``
    (``qpsolvers_extras``) and warnings raised during the solve
    (``warnings``, their messages), except for daqp, whose qpsolvers
    interface warns only when verbose: its solves are not wrapped in
    ``warnings.catch_warnings`` (a few microseconds each), so a warning
    from one would reach Python's filters as usual.  The
    multipliers, mapped as above, are :attr:`~solvers.QPSolution.y` and
    :attr:`~solvers.QPSolution.y_box` (``None`` if the solver returned none).
    What a solver prints through Python's stdout (OSQP's "Polishing not
    needed ...") is discarded; daqp and quadprog print nothing there, and
    their solves run without the redirection.

    Examples
    --------
    >>> import numpy as np
    >>> from solvers.problem import QP
    >>> qp = QP(np.eye(2), [-2.0, 0.5], A=[[1.0, 1.0]], u=[1.0], lb=[-1, -1], ub=[1, 1])
    >>> sol = QpsolversBackend(qp, variant="quadprog").solve()
    >>> sol.status.value, np.round(sol.z, 6).tolist()
    ('optimal', [1.0, -0.5])
    """

    name = "qpsolvers"

    def __init__(self, problem: QP, variant: str, **settings: Any) -> None:
        if not isinstance(variant, str):
            raise TypeError(f"variant must be a string, got {type(variant).__name__}")
        installed = installed_solvers()
        if variant not in installed:
            raise BackendNotAvailableError(
                f"qpsolvers does not find the solver {variant!r} "
                f"(pip install 'qpsolvers[{variant}]'); installed qpsolvers solvers: "
                f"{', '.join(installed) or 'none'}"
            )
        import qpsolvers

        # Imported on use, like in installed_solvers: importing this module
        # (e.g. for its docs) does not load qpsolvers and its solvers.
        self._qpsolvers = qpsolvers
        self.variant = variant
        # Instance attributes shadow the class ones: name and accepted
        # settings depend on the solver.
        self.name = f"qpsolvers:{variant}"
        self.default_settings = {**_COMMON, **_SOLVER_DEFAULTS.get(variant, {})}
        super().__init__(problem, **settings)

    def _setup(self) -> None:
        s = self.settings
        self._residual_limit = as_positive_scalar("residual_tol", s["residual_tol"])
        extra = s["solver_kwargs"]
        clash = sorted(set(extra) & set(self.default_settings))
        if clash:
            raise ValueError(
                f"solver_kwargs must not repeat named settings; pass {', '.join(clash)} "
                "directly instead"
            )
        p = self.problem
        if self.variant == "quadprog":
            try:
                np.linalg.cholesky(p.H)
            except np.linalg.LinAlgError as exc:
                lam = float(np.linalg.eigvalsh(p.H)[0])
                raise DefinitenessError(
                    f"H must be positive definite for quadprog (smallest eigenvalue {lam:.3g})"
                ) from exc
        # None means "the solver's own default" (OSQP refuses time_limit = 0).
        own = {k: s[k] for k in _SOLVER_DEFAULTS.get(self.variant, {}) if s[k] is not None}
        self._kwargs = {**own, **extra, **_FIXED.get(self.variant, {})}
        # Sparse-only solvers get CSC matrices once, instead of a conversion
        # (and a warning) on every call.
        qps = self._qpsolvers
        from qpsolvers.solvers import solve_function

        self._solve_fn = solve_function[self.variant]
        # One instance for every solve; inactive for the variants that print nothing.
        self._quiet = Quiet(self.variant not in _PRINT_NOTHING)
        self._record = self.variant not in _WARN_NOTHING
        self._sparse = self.variant in qps.sparse_solvers and self.variant not in qps.dense_solvers
        self._H = sp.csc_matrix(p.H) if self._sparse else p.H
        self._pattern = b""
        self._ibu = self._ibl = np.zeros(0, dtype=int)
        self._qp: qpsolvers.Problem | None = None

    def _matrix(
        self, rows: list[NDArray[np.float64]]
    ) -> NDArray[np.float64] | sp.csc_matrix | None:
        M = np.vstack(rows) if rows else np.zeros((0, self.problem.n))
        if M.shape[0] == 0:
            return None
        return sp.csc_matrix(M) if self._sparse else M

    def _refresh_structure(self) -> qpsolvers.Problem:
        """The qpsolvers problem, rebuilt only when the pattern of finite bounds changed.

        The pattern (which bounds are finite, which rows are equalities) is
        compared as bytes: two array operations per solve (``isfinite`` on
        the one buffer ``[lo; hi]``, ``equal``), where the rows it selects
        (``G`` and ``A``) are rebuilt only when it changes.
        """
        pattern = np.isfinite(self._bounds).tobytes() + np.equal(self._lo, self._hi).tobytes()
        if self._qp is not None and pattern == self._pattern:
            return self._qp
        self._pattern = pattern
        eq = self.l == self.u
        up = np.isfinite(self.u) & ~eq
        low = np.isfinite(self.l) & ~eq
        rows = self.variant in _BOX_AS_ROWS
        box_up = np.isfinite(self.ub) if rows else np.zeros(0, dtype=bool)
        box_lo = np.isfinite(self.lb) if rows else np.zeros(0, dtype=bool)
        A = self.problem.A
        self._iu, self._il, self._ie = np.flatnonzero(up), np.flatnonzero(low), np.flatnonzero(eq)
        self._ibu, self._ibl = np.flatnonzero(box_up), np.flatnonzero(box_lo)
        self._index = (self._iu, self._il, self._ie, self._ibu, self._ibl)
        # h = [u[iu]; -l[il]; ub[ibu]; -lb[ibl]] gathered from the base class's
        # one bounds buffer [l; lb; u; ub] with one take and one sign product.
        m, k = self.problem.m, self._lo.size
        self._h_take = np.concatenate([k + self._iu, self._il, k + m + self._ibu, m + self._ibl])
        self._h_sign = np.concatenate(
            [
                np.ones(self._iu.size),
                -np.ones(self._il.size),
                np.ones(self._ibu.size),
                -np.ones(self._ibl.size),
            ]
        )
        self._h = np.empty(self._h_take.size)
        eye = np.eye(self.problem.n)
        G = self._matrix([A[self._iu], -A[self._il], eye[self._ibu], -eye[self._ibl]])
        A_eq = self._matrix([A[self._ie]])
        # Box passed as qpsolvers' lb/ub, infinite entries included: without any
        # constraint qpsolvers hands clarabel (and others) to SciPy's LSQR, which is
        # neither that solver nor accurate to 1e-6.  The solvers of _BOX_AS_ROWS
        # get the finite bounds as rows instead.
        self._qp = self._qpsolvers.Problem(
            self._H,
            self.q,
            G,
            np.zeros(0) if G is not None else None,
            A_eq,
            np.zeros(0) if A_eq is not None else None,
            None if rows else self.lb,
            None if rows else self.ub,
        )
        return self._qp

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
        qp = self._refresh_structure()
        qp.q = self.q
        if self.variant not in _BOX_AS_ROWS:
            qp.lb, qp.ub = self.lb, self.ub
        if qp.G is not None:
            np.take(self._bounds, self._h_take, out=self._h)
            np.multiply(self._h, self._h_sign, out=self._h)
            qp.h = self._h
        if qp.A is not None:
            qp.b = self.u[self._ie]
        extras: dict[str, Any] = {}
        if self._record:
            with warnings.catch_warnings(record=True) as caught, self._quiet:
                warnings.simplefilter("always")
                sol = self._call(qp, warm_start, extras)
            if caught:
                extras["warnings"] = [str(w.message) for w in caught]
        else:
            with self._quiet:
                sol = self._call(qp, warm_start, extras)
        if sol is None:
            extras["raw_status"] = "exception"
            return Outcome(np.full(self.problem.n, np.nan), Status.NUMERICAL_ERROR, 0, extras)
        status, raw = self._status(sol)
        extras["raw_status"] = raw
        extras["qpsolvers_extras"] = sol.extras
        x = sol.x if sol.x is not None else np.full(self.problem.n, np.nan)
        if status.found:
            # The residual is checked against residual_tol by the base class
            # (Backend._residual_limit), on the same data.  The multipliers
            # are mapped on first access: qpsolvers builds the solver anew on
            # every call, so sol's arrays belong to this solve alone, and the
            # index arrays are replaced, never written to, when the pattern
            # changes.
            duals = functools.partial(self._duals, sol, self._index)
            return Outcome(x, status, _iterations(sol), extras, duals=duals)
        if status is Status.NUMERICAL_ERROR:
            status = self._verify_infeasible(extras)
        return Outcome(x, status, _iterations(sol), extras)

    def _call(
        self, qp: qpsolvers.Problem, warm_start: NDArray[np.float64] | None, extras: dict[str, Any]
    ) -> qpsolvers.Solution | None:
        """The solver's qpsolvers function; ``None`` (and ``extras["error"]``) if it raises.

        ``qpsolvers.solve_problem`` would look the function up by name and
        check that ``G`` comes with ``h`` and ``A`` with ``b``, which
        :meth:`_refresh_structure` and :meth:`_solve` ensure.
        """
        qps = self._qpsolvers
        try:
            return self._solve_fn(qp, initvals=warm_start, verbose=False, **self._kwargs)
        except (qps.ProblemError, qps.SolverError) as exc:
            extras["error"] = f"{type(exc).__name__}: {exc}"
            return None

    def _status(self, sol: qpsolvers.Solution) -> tuple[Status, str]:
        """Status from the solver's own flag where qpsolvers keeps one."""
        ex = sol.extras or {}
        if self.variant == "clarabel" and "status" in ex:
            raw = str(ex["status"])
            return _CLARABEL.get(raw, Status.NUMERICAL_ERROR), raw
        if self.variant == "osqp" and "info" in ex:
            from .osqp_ import status_from_osqp

            return status_from_osqp(ex["info"].status_val), str(ex["info"].status)
        if sol.found:
            return Status.OPTIMAL, "found"
        return Status.NUMERICAL_ERROR, "not found"

    def _verify_infeasible(self, extras: dict) -> Status:
        if not self.settings["verify_infeasibility"]:
            extras["reason"] = "solver failed without a reason; infeasibility not checked"
            return Status.NUMERICAL_ERROR
        feasible = check_feasibility(self.problem.A, self.l, self.u, self.lb, self.ub)
        extras["phase1_feasible"] = feasible
        if feasible is False:
            extras["reason"] = (
                "solver failed; a phase-1 LP (HiGHS) proves the constraints infeasible"
            )
            return Status.PRIMAL_INFEASIBLE
        extras["reason"] = (
            "solver failed on a problem a phase-1 LP (HiGHS) finds feasible"
            if feasible
            else "solver failed and the phase-1 LP (HiGHS) did not conclude"
        )
        return Status.NUMERICAL_ERROR

    def _duals(
        self, sol: qpsolvers.Solution, index: tuple[NDArray[np.intp], ...]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | tuple[None, None]:
        """Row and bound multipliers in our convention; ``(None, None)`` if there are none.

        ``index``: the rows of ``sol``'s problem that are upper, lower and
        equality rows, and the bounds passed as upper and lower rows (the
        pattern of its solve, ``_refresh_structure``).
        """
        n, m = self.problem.n, self.problem.m
        iu, il, ie, ibu, ibl = index
        nu, nl, ne = iu.size, il.size, ie.size
        # Some interfaces (clarabel) return lists.
        z, y_eq, z_box = (
            None if v is None else np.asarray(v, float) for v in (sol.z, sol.y, sol.z_box)
        )
        nbu, nbl = ibu.size, ibl.size
        if self.variant in _BOX_AS_ROWS and z is not None and z.size == nu + nl + nbu + nbl:
            z_box = np.zeros(n)  # the bounds' multipliers are those of their rows
            z_box[ibu] += z[nu + nl : nu + nl + nbu]
            z_box[ibl] -= z[nu + nl + nbu :]
            z = z[: nu + nl]
        if z_box is None or z_box.size != n:
            return None, None
        y = np.zeros(m)
        if nu + nl:
            if z is None or z.size != nu + nl:
                return None, None
            y[iu] += z[:nu]
            y[il] -= z[nu:]
        if ne:
            if y_eq is None or y_eq.size != ne:
                return None, None
            y[ie] += y_eq
        return y, z_box


def _iterations(sol: qpsolvers.Solution) -> int:
    ex = sol.extras or {}
    if "info" in ex and hasattr(ex["info"], "iter"):
        return int(ex["info"].iter)
    if "iterations" in ex:  # quadprog: (iterations, constraints dropped)
        it = ex["iterations"]
        # Indexed directly when a flat array (np.ravel costs 1.5 us a solve).
        return int(it[0] if getattr(it, "ndim", 0) == 1 else np.ravel(it)[0])
    return 0
