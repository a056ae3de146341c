"""Helpers shared by the QP-backend tests (test_solvers*.py, test_constrained_mpc.py).

Which backends exist and are expected, how a test is parametrised over them
(a missing one is *skipped with the reason*, never silently not tested), the
settings that tighten each backend to the accuracy the tests ask for (built
from the solver tolerances of ``TOL`` in ``tolerances.py``), and small measures.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from tolerances import TOL

import solvers

INSTALLED = solvers.available()
#: Backends of the default install (pyproject's dependencies: osqp, qpsolvers
#: with clarabel, daqp and quadprog, casadi); listed so that a missing one is
#: reported as skipped, with the reason, rather than silently not tested.
EXPECTED = (
    "analytic",
    "daqp",
    "osqp",
    "qpsolvers:clarabel",
    "qpsolvers:daqp",
    "qpsolvers:osqp",
    "qpsolvers:quadprog",
    "casadi:qpoases",
    "casadi:opti",
)
#: Every backend a test over "all of them" runs on (or skips, with the reason).
ALL = sorted(set(EXPECTED) | set(INSTALLED))
#: The backends that honour constraints.
CONSTRAINED = [name for name in ALL if name != "analytic"]

#: Backends that report PRIMAL_INFEASIBLE on an infeasible problem, and how:
#: osqp, qpsolvers:osqp and qpsolvers:clarabel from the solver's own
#: certificate; daqp from its exit flag -1 (or a phase-1 LP after other
#: failures); qpsolvers:daqp and qpsolvers:quadprog, whose failures qpsolvers
#: reports without a reason, from the phase-1 LP; casadi:* from the plugin's
#: own claim (IPOPT's for casadi:opti) or their phase-1 LP (casadi:piqp on the
#: sparse MPC, which hits its iteration limit; verify_infeasibility is on by
#: default).
DETECTS_INFEASIBILITY = {
    "daqp",
    "osqp",
    "qpsolvers:clarabel",
    "qpsolvers:daqp",
    "qpsolvers:osqp",
    "qpsolvers:quadprog",
    *(name for name in INSTALLED if name.startswith("casadi:")),
}


def installed_param(*values: Any, backend: str, marks: Any = ()) -> Any:
    """``pytest.param(*values)`` skipped, with the reason, unless ``backend`` is installed."""
    reason = f"backend {backend!r} not installed (installed: {', '.join(INSTALLED)})"
    skip = pytest.mark.skipif(backend not in INSTALLED, reason=reason)
    return pytest.param(*values, marks=[skip, *marks], id="-".join(map(str, values)))


#: The backends whose property tests (hypothesis draws, ``backends(..., quick=...)``)
#: are in the quick tier: one per family -- the closed form, DAQP, OSQP, a qpsolvers
#: backend (quadprog) and a CasADi plugin (qpOASES).  Every other backend's
#: property tests are the slow tier (``-m slow``): each costs 0.2-0.7 s a test
#: (casadi:opti 2.5 s, an IPOPT problem per draw), 4 of test_solvers.py's 9 s in
#: all.  Their other tests, on fixed problems, stay quick.
QUICK_PROPERTY = ("analytic", "daqp", "osqp", "qpsolvers:quadprog", "casadi:qpoases")


def backends(names: Any, quick: Any = None) -> pytest.MarkDecorator:
    """Parametrise the test's ``name`` over ``names``, skipping those not installed.

    With ``quick`` given, the backends not in it are marked ``slow`` (the slow
    tier, ``-m slow``).
    """
    return pytest.mark.parametrize(
        "name",
        [
            installed_param(
                n,
                backend=n,
                marks=[pytest.mark.slow] if quick is not None and n not in quick else [],
            )
            for n in names
        ],
    )


def needs(name: str) -> pytest.MarkDecorator:
    """Skip the test unless backend ``name`` is installed."""
    return pytest.mark.skipif(name not in INSTALLED, reason=f"backend {name!r} not installed")


# Settings that tighten a backend to the accuracy the tests ask for; a backend
# without an entry runs with its defaults, which are at least as tight as
# TOL["casadi_tol"] in every tolerance: casadi:piqp (eps_abs 1e-9, eps_rel
# 1e-10), casadi:proxqp (eps_abs 1e-12), casadi:opti (IPOPT tol 1e-10) and
# daqp, qpsolvers:daqp, qpsolvers:quadprog, casadi:qpoases' exact active sets.
_OSQP = {
    "eps_abs": TOL["osqp_eps"],
    "eps_rel": TOL["osqp_eps"],
    # A cold start at eps 1e-10 needs more than the backend's 50000 on the
    # sparse MPC; the limit only keeps a broken solve from running forever.
    "max_iter": 200_000,
}
TIGHT: dict[str, dict[str, Any]] = {
    "osqp": _OSQP,
    "qpsolvers:osqp": _OSQP,
    "qpsolvers:clarabel": {
        "tol_gap_abs": TOL["clarabel_tol"],
        "tol_gap_rel": TOL["clarabel_tol"],
        "tol_feas": TOL["clarabel_tol"],
        # Interior point: iterations grow with log(1 / tol); 1000 is 5x the default.
        "max_iter": 1000,
    },
    # casadi:osqp stops "solved inaccurate" at its default 10000 iterations on
    # the sparse MPC problems; its eps is TOL["casadi_tol"] already by default.
    "casadi:osqp": {"tol": TOL["casadi_tol"], "max_iter": 100_000},
    # tol sets qpOASES' terminationTolerance (default 1.1e-9) ...
    "casadi:qpoases": {"tol": TOL["casadi_tol"]},
    # ... and HiGHS' primal and dual feasibility tolerances (default 1e-7).
    "casadi:highs": {"tol": TOL["casadi_tol"]},
    # DAQP's primal_tol only (default 1e-6): tol would also raise its dual_tol
    # from 1e-12 to 1e-9.
    "casadi:daqp": {"options": {"daqp": {"primal_tol": TOL["casadi_tol"]}}},
}


def tight(name: str) -> dict[str, Any]:
    """The settings of :data:`TIGHT` for backend ``name`` (a copy; none if it has none)."""
    return dict(TIGHT.get(name, {}))


def random_pd(rng: np.random.Generator, n: int, shift: float) -> np.ndarray:
    """``M M^T / n + shift I``: eigenvalues in ``[shift, ~shift + 4]``.

    So ``cond <= ~(shift + 4) / shift`` (~41 at shift 0.1, ~9 at 0.5).
    """
    M = rng.standard_normal((n, n))
    return M @ M.T / n + shift * np.eye(n)


def rel_err(z: Any, z_ref: Any) -> float:
    """The measure of ``TOL["qp_backend_rel"]``: ``||z - z_ref|| / max(||z_ref||, 1)``."""
    z, z_ref = np.asarray(z, dtype=float), np.asarray(z_ref, dtype=float)
    return float(np.linalg.norm(z - z_ref) / max(np.linalg.norm(z_ref), 1.0))
