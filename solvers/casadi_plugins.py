"""CasADi ``conic`` plugins: how to talk to each, and which ones work here.

The table :data:`PLUGINS` says, for each plugin CasADi may ship, which
options silence it or make it talk, our default options, how the common
settings (``tol``, ``max_iter``, ``time_limit``) map onto its own, and how
its ``return_status`` maps onto :class:`solvers.Status`.
:func:`installed_plugins` probes each candidate once on QPs of known
solution and lists those that solve them.  The backends built on this are
in :mod:`solvers.casadi_`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .kkt import kkt_problem
from .quiet import Quiet
from .solution import Status

__all__ = ["PLUGINS", "Plugin", "installed_plugins", "merge_options", "sparse_dm"]


@dataclass(frozen=True)
class Plugin:
    """How to talk to one conic plugin: option names and status strings.

    Plugin options are CasADi's: a dict of option name to a value of the type
    the plugin wants (numbers, strings, nested dicts), hence ``dict[str, Any]``.

    Parameters
    ----------
    quiet : dict
        Options that silence the plugin (``print=False``).
    loud : dict
        Options that make it talk.
    defaults : dict
        Our defaults: tight enough that the first control of the MPC matches
        an exact solution to ~1e-6 relative, as for OSQP.
    tol : callable
        ``tol(t)``: the options that set the plugin's tolerance to ``t``.
    max_iter : callable
        ``max_iter(k)``: the options that cap its iterations at ``k``.
    statuses : dict
        Raw ``return_status`` (a string or number) -> :class:`Status`;
        anything else is ``NUMERICAL_ERROR``.
    time_limit : callable, optional
        ``time_limit(s)``: the options that cap its run time at ``s`` seconds;
        ``None`` if it has none.
    iter_key : str, optional
        Stats key holding the iteration count when ``iter_count`` is -1.
    chatty_fds : tuple of int, default ()
        File descriptors the C library writes to on every solve, verbosity
        off notwithstanding; silenced at the descriptor level when quiet.
    """

    quiet: dict[str, Any]
    loud: dict[str, Any]
    defaults: dict[str, Any]
    tol: Callable[[float], dict[str, Any]]
    max_iter: Callable[[int], dict[str, Any]]
    statuses: dict[Any, Status]
    time_limit: Callable[[float], dict[str, Any]] | None = None
    iter_key: str | None = None
    chatty_fds: tuple[int, ...] = ()


def _nested(key: str) -> Callable[..., dict[str, Any]]:
    """Options for plugins that take a nested dict (``{"osqp": {...}}``)."""
    return lambda **kw: {key: kw}


_S = Status
# CasADi's own QRQP and its interior-point sibling take the same options.
_QRQP_FAMILY = Plugin(
    quiet={"print_iter": False, "print_header": False, "print_info": False},
    loud={"print_iter": True, "print_header": True, "print_info": True},
    defaults={},
    tol=lambda t: {"constr_viol_tol": t, "dual_inf_tol": t},
    max_iter=lambda k: {"max_iter": k},
    statuses={
        "success": _S.OPTIMAL,
        "Maximum number of iterations reached": _S.MAX_ITERATIONS,
    },
)

#: Plugin name -> how to talk to it.
PLUGINS: dict[str, Plugin] = {
    "osqp": Plugin(
        quiet=_nested("osqp")(verbose=False),
        loud=_nested("osqp")(verbose=True),
        # OSQP's own eps 1e-3 leaves the first control off by ~1e-2.  The
        # polished solution is exact on the detected active set, but with no
        # active set there is no polish and z is only eps-accurate (1.5e-6
        # at eps 1e-6 on a 1-variable QP), hence 1e-9.
        defaults=_nested("osqp")(
            eps_abs=1e-9,
            eps_rel=1e-9,
            eps_prim_inf=1e-6,
            eps_dual_inf=1e-6,
            polish=True,
            max_iter=10000,
        ),
        tol=lambda t: _nested("osqp")(eps_abs=t, eps_rel=t),
        max_iter=lambda k: _nested("osqp")(max_iter=k),
        chatty_fds=(1,),
        statuses={
            "solved": _S.OPTIMAL,
            "solved inaccurate": _S.OPTIMAL_INACCURATE,
            "primal infeasible": _S.PRIMAL_INFEASIBLE,
            "primal infeasible inaccurate": _S.PRIMAL_INFEASIBLE,
            "dual infeasible": _S.DUAL_INFEASIBLE,
            "dual infeasible inaccurate": _S.DUAL_INFEASIBLE,
            "maximum iterations reached": _S.MAX_ITERATIONS,
            "run time limit reached": _S.TIME_LIMIT,
        },
    ),
    "qpoases": Plugin(
        quiet={"printLevel": "none"},
        loud={"printLevel": "medium"},
        defaults={},
        tol=lambda t: {"terminationTolerance": t},
        max_iter=lambda k: {"nWSR": k},
        # No time_limit: the CPUtime option is accepted but not enforced by
        # this build (a 6 ms solve with CPUtime=1e-6 runs to the end).
        statuses={
            "Successful return.": _S.OPTIMAL,
            "Maximum number of working set recalculations performed.": _S.MAX_ITERATIONS,
            "Initial QP could not be solved due to infeasibility!": _S.PRIMAL_INFEASIBLE,
            "Premature homotopy termination because QP is infeasible.": _S.PRIMAL_INFEASIBLE,
            "Addition of constraint to working set failed (due to QP infeasibility).": (
                _S.PRIMAL_INFEASIBLE
            ),
            "Addition of bound to working set failed (due to QP infeasibility).": (
                _S.PRIMAL_INFEASIBLE
            ),
            "Initial QP could not be solved due to unboundedness!": _S.DUAL_INFEASIBLE,
            "QP is unbounded.": _S.DUAL_INFEASIBLE,
            "Premature homotopy termination because QP is unbounded.": _S.DUAL_INFEASIBLE,
            # "QP is infeasible." is also qpOASES' text for a failed
            # linear-independence repair (cycling), so it is left ambiguous
            # (NUMERICAL_ERROR) and settled by the phase-1 LP.
        },
    ),
    "proxqp": Plugin(
        quiet=_nested("proxqp")(verbose=False),
        loud=_nested("proxqp")(verbose=True),
        # ProxQP stops on primal and dual residuals only (CasADi exposes no
        # duality-gap test), so complementarity can lag: on 300 random
        # problems the z error reached 3e4 eps_abs (3e-5 at eps_abs = 1e-9,
        # with both active rows 2e-5 off their bounds).  Hence eps_abs is
        # 1e-3 tol, and 1e-12 by default (z error <= 5e-8 measured).
        defaults=_nested("proxqp")(eps_abs=1e-12, eps_rel=0.0, max_iter=10000),
        tol=lambda t: _nested("proxqp")(eps_abs=1e-3 * t),
        max_iter=lambda k: _nested("proxqp")(max_iter=k),
        statuses={
            "PROXQP_SOLVED": _S.OPTIMAL,
            "PROXQP_MAX_ITER_REACHED": _S.MAX_ITERATIONS,
            "PROXQP_PRIMAL_INFEASIBLE": _S.PRIMAL_INFEASIBLE,
            "PROXQP_DUAL_INFEASIBLE": _S.DUAL_INFEASIBLE,
        },
    ),
    "piqp": Plugin(
        quiet=_nested("piqp")(verbose=False),
        loud=_nested("piqp")(verbose=True),
        defaults=_nested("piqp")(eps_abs=1e-9, eps_rel=1e-10),
        tol=lambda t: _nested("piqp")(eps_abs=t, eps_rel=t),
        max_iter=lambda k: _nested("piqp")(max_iter=k),
        chatty_fds=(2,),
        statuses={
            "solved": _S.OPTIMAL,
            "max iterations reached": _S.MAX_ITERATIONS,
            "primal infeasible": _S.PRIMAL_INFEASIBLE,
            "dual infeasible": _S.DUAL_INFEASIBLE,
        },
    ),
    "daqp": Plugin(
        quiet={},
        loud={},
        defaults={},
        tol=lambda t: _nested("daqp")(primal_tol=t, dual_tol=t),
        max_iter=lambda k: _nested("daqp")(iter_limit=k),
        # DAQP exit flags (daqp/constants.h).  2 = "soft optimal" relaxes
        # soft constraints, which a hard QP has none of: not a solution here.
        statuses={
            1: _S.OPTIMAL,
            -1: _S.PRIMAL_INFEASIBLE,
            -3: _S.DUAL_INFEASIBLE,
            -4: _S.MAX_ITERATIONS,
        },
    ),
    "highs": Plugin(
        quiet=_nested("highs")(output_flag=False),
        loud=_nested("highs")(output_flag=True),
        defaults={},
        tol=lambda t: _nested("highs")(
            primal_feasibility_tolerance=t, dual_feasibility_tolerance=t
        ),
        max_iter=lambda k: _nested("highs")(qp_iteration_limit=k),
        time_limit=lambda t: _nested("highs")(time_limit=t),
        iter_key="qp_iteration_count",
        statuses={
            "Optimal": _S.OPTIMAL,
            "Infeasible": _S.PRIMAL_INFEASIBLE,
            "Unbounded": _S.DUAL_INFEASIBLE,
            # "Primal infeasible or unbounded" says neither: left ambiguous.
            "Iteration limit reached": _S.MAX_ITERATIONS,
            "Time limit reached": _S.TIME_LIMIT,
        },
    ),
    "qrqp": _QRQP_FAMILY,
    "ipqp": _QRQP_FAMILY,
}

#: Tiny QP with a row and a bound, both active at the optimum (-0.2, 0.7):
#: stationarity H z + g + 0.4 [1, 1] - 1.35 [1, 0] = 0, the row at its upper
#: bound (multiplier 0.4), z_0 at its lower one (-1.35), both nonzero.
_PROBE_H = np.array([[2.0, 0.5], [0.5, 1.0]])
_PROBE_A = np.array([[1.0, 1.0]])
_PROBE_DATA = {
    "g": np.array([1.0, -1.0]),
    "lba": np.array([-np.inf]),
    "uba": np.array([0.5]),
    "lbx": np.array([-0.2, -np.inf]),
    "ubx": np.array([np.inf, np.inf]),
}
_PROBE_Z = np.array([-0.2, 0.7])


def _stress_probe(
    equality: bool,
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]], NDArray[np.float64]
]:
    """A 10-variable QP built from its KKT conditions, so its solution is known.

    :func:`solvers.kkt.kkt_problem` with seed 0: three rows and two bounds
    active (with ``equality``, the first active row is an equality), ``H``
    with eigenvalues >= 0.1.  CasADi's qrqp cycles on the inequality version
    (and on 19 of 30 such problems), its ipqp stalls on the equality version
    (and on 52 of 80 random problems with an equality row); every listed
    plugin solved all of those.
    """
    known = kkt_problem(np.random.default_rng(0), 10, 10, 3, 2, equality=equality, shift=0.1)
    qp = known.qp
    data = {"g": qp.q, "lba": qp.l, "uba": qp.u, "lbx": qp.lb, "ubx": qp.ub}
    return qp.H, qp.A, data, known.z


def merge_options(*dicts: dict[str, Any]) -> dict[str, Any]:
    """Merge option dicts left to right, merging nested plugin dicts too.

    Parameters
    ----------
    *dicts : dict
        CasADi option dicts; a later one wins, and a nested dict (a plugin's
        own options, ``{"osqp": {...}}``) is merged key by key.

    Returns
    -------
    dict
        A new dict.

    Examples
    --------
    >>> merge_options({"osqp": {"eps_abs": 1e-9}, "a": 1}, {"osqp": {"verbose": False}})
    {'osqp': {'eps_abs': 1e-09, 'verbose': False}, 'a': 1}
    """
    out: dict[str, Any] = {}
    for d in dicts:
        for key, value in d.items():
            if isinstance(value, dict) and isinstance(out.get(key), dict):
                out[key] = {**out[key], **value}
            else:
                out[key] = value
    return out


def sparse_dm(M: NDArray[np.float64]) -> ca.DM:
    """A CasADi matrix with the structural zeros of ``M`` dropped (smaller solver patterns).

    Parameters
    ----------
    M : numpy.ndarray, shape (p, q)
        A dense matrix.

    Returns
    -------
    casadi.DM
        The sparse DM of ``M``'s nonzeros (an empty ``p x q`` one when ``p = 0``).
    """
    if M.shape[0] == 0:
        return ca.DM(M.shape[0], M.shape[1])
    return ca.DM(sp.csc_matrix(M))


@functools.cache
def installed_plugins() -> list[str]:
    """CasADi ``conic`` plugins that solve a convex QP with general constraints here.

    Each candidate is loaded (:func:`casadi.has_conic`) and tried once, with
    our default settings, on three QPs of known solution (a 2-variable one
    and two 10-variable ones built from their KKT conditions, with active
    rows and bounds, one with an equality row); only those that report
    success and return the solution to 1e-6 are listed.  The result is
    cached for the process.  CasADi's own ``qrqp`` and ``ipqp`` load but
    fail there (cycling; stalling on equality rows), so they are not listed;
    they can still be built by name (:class:`solvers.casadi_.CasadiConicBackend`).

    ``hpipm`` and ``fatrop`` are not candidates (they need the OCP stage
    structure), nor ``clp``/``cbc`` (LP only), ``cplex``/``gurobi`` (need a
    licensed library) and ``superscs`` (a cone solver without status text).

    Returns
    -------
    list of str
        Sorted plugin names, e.g. ``["daqp", "highs", "osqp", "piqp", ...]``.
    """
    return sorted(p for p in PLUGINS if _probe(p))


def _probe(plugin: str) -> bool:
    problems = [(_PROBE_H, _PROBE_A, _PROBE_DATA, _PROBE_Z)]
    problems += [_stress_probe(equality) for equality in (False, True)]
    spec = PLUGINS[plugin]
    opts = merge_options({"print_time": False, "error_on_fail": False}, spec.quiet, spec.defaults)
    try:
        with Quiet(streams=("stdout", "stderr")):
            if not ca.has_conic(plugin):
                return False
            for H, A, data, z_star in problems:
                structure = {"h": sparse_dm(H).sparsity(), "a": sparse_dm(A).sparsity()}
                solver = ca.conic("probe", plugin, structure, opts)
                z = np.asarray(solver(h=H, a=A, **data)["x"]).ravel()
                if not solver.stats().get("success", False):
                    return False
                if np.max(np.abs(z - z_star)) > 1e-6 * max(1.0, np.max(np.abs(z_star))):
                    return False
    except RuntimeError:
        return False
    return True
