"""OSQP used directly: set up once, ``update`` and warm start every step."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from .backend import Backend, Outcome
from .quiet import Quiet
from .solution import Status

__all__ = ["OSQPBackend", "status_from_osqp"]

# Our defaults differ from OSQP's (eps 1e-3, no polish, max_iter 4000):
# closed-loop MPC needs the first control to ~1e-6, which OSQP reaches only
# with tight tolerances and polishing (the polished solution is exact on the
# detected active set).  At eps 1e-6 a cold start of the paper's follower
# problem with the tilt box active (rest -> 50 m, horizon 20) takes up to
# 1850 iterations condensed and 11500 (tilt + rate box) to 18475 (tilt +
# input box) sparse; max_iter 50000 leaves a 2.7x margin over the hardest.
# Warm-started closed-loop steps need tens (median ~40): a real-time loop
# bounds the time with time_limit, not with max_iter.
_DEFAULTS: dict[str, Any] = {
    "eps_abs": 1e-6,
    "eps_rel": 1e-6,
    "eps_prim_inf": 1e-6,
    "eps_dual_inf": 1e-6,
    "max_iter": 50000,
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


# What the per-step path calls on OSQP's compiled solver (see OSQPBackend._start).
_EXT_CALLS = ("update_data_vec", "warm_start", "solve", "info", "solution")


@functools.cache
def _status_table() -> dict[int, Status]:
    S = osqp.SolverStatus
    return {
        S.OSQP_SOLVED: Status.OPTIMAL,
        S.OSQP_SOLVED_INACCURATE: Status.OPTIMAL_INACCURATE,
        S.OSQP_PRIMAL_INFEASIBLE: Status.PRIMAL_INFEASIBLE,
        S.OSQP_PRIMAL_INFEASIBLE_INACCURATE: Status.PRIMAL_INFEASIBLE,
        S.OSQP_DUAL_INFEASIBLE: Status.DUAL_INFEASIBLE,
        S.OSQP_DUAL_INFEASIBLE_INACCURATE: Status.DUAL_INFEASIBLE,
        S.OSQP_MAX_ITER_REACHED: Status.MAX_ITERATIONS,
        S.OSQP_TIME_LIMIT_REACHED: Status.TIME_LIMIT,
    }


def status_from_osqp(status_val: int) -> Status:
    """Map an OSQP ``info.status_val`` to :class:`Status` (unknown: ``NUMERICAL_ERROR``).

    Parameters
    ----------
    status_val : int
        OSQP's ``info.status_val`` (an ``osqp.SolverStatus``).

    Returns
    -------
    Status
        The common status.

    Examples
    --------
    >>> status_from_osqp(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
    <Status.OPTIMAL_INACCURATE: 'optimal_inaccurate'>
    >>> status_from_osqp(-99)
    <Status.NUMERICAL_ERROR: 'numerical_error'>
    """
    return _status_table().get(status_val, Status.NUMERICAL_ERROR)


def _accepts(settings: dict[str, Any]) -> str | None:
    """Set OSQP up on a one-variable QP with ``settings``; OSQP's reason, if it refuses."""
    one = sp.csc_matrix(np.ones((1, 1)))
    with Quiet(keep=True) as quiet:
        try:
            osqp.OSQP().setup(one, np.zeros(1), one, -np.ones(1), np.ones(1), **settings)
        except osqp.OSQPException as exc:
            failure: str | None = f"error code {exc}"
        else:
            failure = None
    if failure is None:
        return None
    reasons = [
        line.split(":", 1)[1].strip()
        for line in quiet.output.splitlines()
        if line.startswith("ERROR in validate_settings:")
    ]
    return "; ".join(reasons) or failure


def _check_settings(settings: dict[str, Any]) -> None:
    """Let OSQP validate ``settings`` now, naming the ones it refuses and why.

    The real setup waits for the first solve (see :class:`OSQPBackend`), but
    a bad setting is a construction error.  OSQP prints its reason ("ERROR
    in validate_settings: eps_abs must be nonnegative"); it is captured and
    put in the message.  A value of a type OSQP's binding cannot convert
    (``time_limit = "x"``) is named by trying each setting alone.
    """
    try:
        failure = _accepts(settings)
    except TypeError:
        for key, value in settings.items():
            try:
                _accepts({"verbose": False, key: value})
            except TypeError:
                raise TypeError(
                    f"{key} must be a number for backend 'osqp', got {type(value).__name__} "
                    f"{value!r:.40}"
                ) from None
        raise
    if failure is not None:
        raise ValueError(
            f"OSQP rejected the settings: {failure}; see "
            "https://osqp.org/docs/interfaces/solver_settings.html"
        )


class OSQPBackend(Backend):
    """OSQP on ``l <= [A; I] z <= u`` (identity rows only when a box is present).

    Settings are OSQP's own (``eps_abs``, ``eps_rel``, ``max_iter``,
    ``polishing``, ``time_limit`` [s, None = no limit], ``warm_starting``, ...), with
    tighter defaults than OSQP's; see ``OSQPBackend.default_settings``.
    A ``warm_start`` passed to :meth:`solve` sets the primal start (the dual
    start is the previous dual solution); otherwise OSQP starts from its
    previous iterate.  OSQP's multipliers of ``[A; I]`` are split into
    :attr:`~solvers.QPSolution.y` and :attr:`~solvers.QPSolution.y_box`
    (OSQP's sign convention is the common one); ``y_box`` is zero when the
    problem has no box.

    OSQP is set up on the **first** :meth:`solve`, with that call's data, and
    only updated (``update(q=, l=, u=)``) afterwards.  The setup computes the
    problem scaling, including the cost scaling from ``q``; an MPC's QP is
    built with a placeholder ``q`` (zero), and scaling for it instead of a
    real step's ``q`` cost 3-4x the iterations and failed polishing on the
    sparse follower problem.  The settings are still validated at
    construction.

    Parameters
    ----------
    problem : QP
        Structure (``H``, ``A``) and initial data.
    **settings
        OSQP's own settings, by OSQP's names.

    Raises
    ------
    ValueError
        If OSQP rejects the settings (the message quotes OSQP's reason).
    """

    name = "osqp"
    default_settings = _DEFAULTS

    def _setup(self) -> None:
        p = self.problem
        self._box = p.has_box
        blocks = [sp.csc_matrix(p.A)]
        if self._box:
            blocks.append(sp.identity(p.n, format="csc"))
        self._P = sp.triu(sp.csc_matrix(p.H), format="csc")
        self._A_osqp = sp.vstack(blocks, format="csc")
        self._osqp_settings = {k: v for k, v in self.settings.items() if v is not None}
        _check_settings(self._osqp_settings)
        # OSQP's bounds are the base class's stacked buffers (or their row
        # part): views, never rebuilt.
        rows = p.m + (p.n if self._box else 0)
        self._l_osqp, self._u_osqp = self._lo[:rows], self._hi[:rows]
        self._has_rows = rows > 0
        self._solver: osqp.OSQP | None = None
        self._bounds_dirty = False
        self._y: NDArray[np.float64] | None = None
        self._ext: Any = None
        self._quiet = Quiet()  # one instance for every per-step solve

    def _bounds_changed(self, rows: bool, box: bool) -> None:
        super()._bounds_changed(rows, box)
        if box and not self._box and self._box_bounded:
            # Back to the only box this workspace can honour, so that a later
            # solve cannot ignore the refused bounds silently.
            self.lb.fill(-np.inf)
            self.ub.fill(np.inf)
            self._box_bounds_changed()  # no box again: the check's views without it
            raise ValueError(
                "this OSQP backend was built without variable bounds (the problem's lb/ub "
                "were infinite); build it from a QP with the bounds to update them"
            )
        self._bounds_dirty = self._has_rows
        if self._ext is not None and self._has_rows:
            self._clip()

    def _start(self) -> tuple[osqp.OSQP | None, dict]:
        """The setup of the first solve, with the current data."""
        solver = osqp.OSQP()
        try:
            solver.setup(
                self._P, self.q, self._A_osqp, self._l_osqp, self._u_osqp, **self._osqp_settings
            )
        except osqp.OSQPException as exc:
            # Settings were validated at construction; this is about the data.
            # Not kept: the next solve tries the setup again.
            return None, {"raw_status": "setup failed", "reason": f"OSQP setup failed ({exc})"}
        self._bounds_dirty = False
        # The per-step calls go to OSQP's compiled solver object, which the
        # public wrapper forwards to: its `update` clips the bounds to
        # OSQP_INFTY (done here in _bounds_changed) and its `solve` copies
        # all 18 fields of `info` into a new namespace (~40 us a step, more
        # than OSQP's own solve on an MPC of horizon 20).  Another wrapper
        # layout (a future osqp) falls back to the public calls.
        ext = getattr(solver, "_solver", None)
        self._ext = ext if all(hasattr(ext, a) for a in _EXT_CALLS) else None
        if self._ext is not None:
            self._infty = float(solver.constant("OSQP_INFTY"))
            self._l_clip, self._u_clip = np.empty_like(self._l_osqp), np.empty_like(self._u_osqp)
            self._clip()
        return solver, {}

    def _clip(self) -> None:
        np.maximum(self._l_osqp, -self._infty, out=self._l_clip)
        np.minimum(self._u_osqp, self._infty, out=self._u_clip)

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
        solver = self._solver
        if solver is None:
            solver, extras = self._start()
            if solver is None:
                return Outcome(np.full(self._n, np.nan), Status.NUMERICAL_ERROR, 0, extras)
            self._solver = solver
        elif self._ext is not None:
            return self._solve_ext(warm_start)
        elif self._bounds_dirty:
            # OSQP clips infinities to its own OSQP_INFTY internally.
            solver.update(q=self.q, l=self._l_osqp, u=self._u_osqp)
            self._bounds_dirty = False
        else:
            solver.update(q=self.q)
        if warm_start is not None:
            solver.warm_start(x=warm_start, y=self._y)
        # OSQP 1.x prints "Polishing not needed ..." through Python's stdout on
        # every solve without an active set, whatever `verbose` says.
        with Quiet():
            res = solver.solve(raise_error=False)
        return self._outcome(res.info, res.x, res.y)

    def _solve_ext(self, warm_start: NDArray[np.float64] | None) -> Outcome:
        """The same calls as :meth:`_solve`, on OSQP's compiled solver object."""
        ext = self._ext
        # Positional arguments: pybind11 parses keywords at ~0.3 us a call.
        if self._bounds_dirty:
            ext.update_data_vec(self.q, self._l_clip, self._u_clip)
            self._bounds_dirty = False
        else:
            ext.update_data_vec(self.q, None, None)
        if warm_start is not None:
            ext.warm_start(warm_start, self._y)
        with self._quiet:
            ext.solve()
        solution = ext.solution  # x and y are new arrays on every access
        return self._outcome(ext.info, solution.x, solution.y)

    def _outcome(self, info: Any, x: NDArray[np.float64], y: NDArray[np.float64]) -> Outcome:
        status = _status_table().get(info.status_val, Status.NUMERICAL_ERROR)
        extras = {
            "raw_status": info.status,
            "status_polish": info.status_polish,
            "osqp_solve_time": info.solve_time,
            # OSQP's own timer of the whole call: update + solve + polish
            # phases (plus the setup on the first call); solve_time alone
            # leaves OSQP's polishing out.
            "solver_time": info.run_time,
            "osqp_run_time": info.run_time,
            "dual_residual": info.dual_res,
            "z_raw": x,
        }
        if not status.found:
            return Outcome(x, status, info.iter, extras)
        self._y = y
        m = self._m
        y_box = y[m:] if self._box else np.zeros(self._n)
        return Outcome(x, status, info.iter, extras, y[:m], y_box)
