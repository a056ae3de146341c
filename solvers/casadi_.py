"""CasADi backends: the ``conic`` QP plugins and the same QP written with ``Opti``.

``casadi:<plugin>`` builds, once, a :func:`casadi.conic` solver for the
fixed ``H`` and ``A`` and evaluates it through a
:class:`casadi.FunctionBuffer` bound to NumPy arrays, so that a step copies
the new data (``q, l, u, lb, ub``) into place and converts nothing.
``casadi:opti`` writes the QP (Eq. (20) of the paper, in the two-sided form
of :class:`solvers.problem.QP`) with :class:`casadi.Opti` and solves it with
IPOPT; it is the starting point for nonlinear MPC (see
:class:`CasadiOptiBackend`).

Statuses are mapped from each plugin's own ``return_status`` text (CasADi's
``unified_return_status`` marks infeasibility for almost none of them); an
outcome that is not an unambiguous claim of the solver is NUMERICAL_ERROR
or MAX_ITERATIONS, and a failed solve can be settled by a phase-1 LP (see
``verify_infeasibility``).

Only this module imports :mod:`casadi`; :mod:`solvers.registry` imports it
lazily, so ``import solvers`` stays free of CasADi.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np
import scipy.sparse as sp

from .backend import Backend
from .feasibility import check_feasibility
from .kkt import kkt_problem
from .problem import QP
from .solution import Status
from .validation import as_positive_int, as_positive_scalar

__all__ = [
    "CasadiBackend",
    "CasadiConicBackend",
    "CasadiOptiBackend",
    "installed_plugins",
]

# IPOPT treats bounds beyond +-1e19 (its nlp_*_bound_inf) as absent; Opti
# parameters must be finite, so infinite bounds are passed as +-1e20.
_IPOPT_INF = 1e20


@dataclass(frozen=True)
class _Plugin:
    """How to talk to one conic plugin: option names and status strings."""

    #: Options that silence the plugin (``print=False``) or make it talk.
    quiet: dict[str, Any]
    loud: dict[str, Any]
    #: Our defaults: tight enough that the first control matches an exact
    #: solution to ~1e-6 relative (the issue's acceptance), as for OSQP.
    defaults: dict[str, Any]
    tol: Callable[[float], dict[str, Any]]
    max_iter: Callable[[int], dict[str, Any]]
    #: Raw ``return_status`` -> Status; anything else is NUMERICAL_ERROR.
    statuses: dict[Any, Status]
    time_limit: Callable[[float], dict[str, Any]] | None = None
    #: Stats key holding the iteration count when ``iter_count`` is -1.
    iter_key: str | None = None
    #: File descriptors the C library writes to on every solve, verbosity
    #: off notwithstanding; silenced at the descriptor level when quiet.
    chatty_fds: tuple[int, ...] = ()


def _nested(key: str) -> Callable[..., dict[str, Any]]:
    """Options for plugins that take a nested dict (``{"osqp": {...}}``)."""
    return lambda **kw: {key: kw}


_S = Status
# CasADi's own QRQP and its interior-point sibling take the same options.
_QRQP_FAMILY = _Plugin(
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

_PLUGINS: dict[str, _Plugin] = {
    "osqp": _Plugin(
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
    "qpoases": _Plugin(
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
    "proxqp": _Plugin(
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
    "piqp": _Plugin(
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
    "daqp": _Plugin(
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
    "highs": _Plugin(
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

#: IPOPT's return_status -> Status.  IPOPT's "local infeasibility" is a
#: minimiser of the constraint violation, global for linear constraints.
_IPOPT_STATUSES: dict[str, Status] = {
    "Solve_Succeeded": _S.OPTIMAL,
    "Solved_To_Acceptable_Level": _S.OPTIMAL_INACCURATE,
    "Infeasible_Problem_Detected": _S.PRIMAL_INFEASIBLE,
    "Maximum_Iterations_Exceeded": _S.MAX_ITERATIONS,
    "Maximum_CpuTime_Exceeded": _S.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": _S.TIME_LIMIT,
    # Diverging_Iterates, Restoration_Failed, Search_Direction_Becomes_Too_Small,
    # Error_In_Step_Computation, ...: failures, NUMERICAL_ERROR.
}

_SETTINGS: dict[str, Any] = {
    "options": None,
    "tol": None,
    "max_iter": None,
    "time_limit": None,
    "print": False,
    "verify_infeasibility": True,
}

#: Tiny QP with a row and a bound, both active at the optimum (-0.2, 0.7):
#: stationarity H z + g + 0.4 [1, 1] - 1.35 [1, 0] = 0 with both multipliers > 0.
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
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]:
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


@contextlib.contextmanager
def _silenced(active: bool) -> Iterator[io.StringIO]:
    """Collect what CasADi writes through Python's stdout and stderr.

    CasADi routes its plugins' text (qpOASES' banner, linear-solver
    warnings) through :mod:`sys`; with ``active`` it goes into the yielded
    buffer instead (about 1.5 us per use), so nothing is lost: a solve puts
    it in ``extras["solver_output"]``.
    """
    buf = io.StringIO()
    if not active:
        yield buf
        return
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        yield buf


@functools.cache
def _devnull() -> int:
    """One write descriptor on the null device for the whole process."""
    return os.open(os.devnull, os.O_WRONLY)


@contextlib.contextmanager
def _fd_silenced(fds: tuple[int, ...]) -> Iterator[None]:
    """Point file descriptors ``fds`` at the null device for the duration.

    For C libraries that print below Python's ``sys.stdout``/``sys.stderr``
    whatever their verbosity (OSQP 1.x "Polishing not needed ...", PIQP's
    note on unbounded rows): two ``dup2`` per descriptor, a few
    microseconds.  Output of other threads during the call is lost too.
    """
    if not fds:
        yield
        return
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        for fd in fds:
            os.dup2(_devnull(), fd)
        yield
    finally:
        for fd, copy in zip(fds, saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


def _merge(*dicts: dict[str, Any]) -> dict[str, Any]:
    """Merge option dicts left to right, merging nested plugin dicts too."""
    out: dict[str, Any] = {}
    for d in dicts:
        for key, value in d.items():
            if isinstance(value, dict) and isinstance(out.get(key), dict):
                out[key] = {**out[key], **value}
            else:
                out[key] = value
    return out


def _casadi_message(exc: RuntimeError) -> str:
    """CasADi's error text without source paths and the "Did you mean" list."""
    lines = []
    for line in str(exc).splitlines():
        line = re.sub(r"^\S*\.(cpp|hpp):\d+: ", "", line.strip())
        if line.startswith("Did you mean"):
            break
        if line:
            lines.append(line)
    return "; ".join(lines) or repr(exc)


def _sparse_dm(M: np.ndarray) -> ca.DM:
    """A DM with the structural zeros of ``M`` dropped (smaller solver patterns)."""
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
    they can still be built by name (:class:`CasadiConicBackend`).

    ``hpipm`` and ``fatrop`` are not candidates (they need the OCP stage
    structure), nor ``clp``/``cbc`` (LP only), ``cplex``/``gurobi`` (need a
    licensed library) and ``superscs`` (a cone solver without status text).

    Returns
    -------
    list of str
        Sorted plugin names, e.g. ``["daqp", "highs", "ipqp", "osqp", ...]``.
    """
    return sorted(p for p in _PLUGINS if _probe(p))


def _probe(plugin: str) -> bool:
    problems = [(_PROBE_H, _PROBE_A, _PROBE_DATA, _PROBE_Z)]
    problems += [_stress_probe(equality) for equality in (False, True)]
    spec = _PLUGINS[plugin]
    opts = _merge({"print_time": False, "error_on_fail": False}, spec.quiet, spec.defaults)
    try:
        with _silenced(True):
            if not ca.has_conic(plugin):
                return False
            for H, A, data, z_star in problems:
                structure = {"h": _sparse_dm(H).sparsity(), "a": _sparse_dm(A).sparsity()}
                solver = ca.conic("probe", plugin, structure, opts)
                z = np.asarray(solver(h=H, a=A, **data)["x"]).ravel()
                if not solver.stats().get("success", False):
                    return False
                if np.max(np.abs(z - z_star)) > 1e-6 * max(1.0, np.max(np.abs(z_star))):
                    return False
    except RuntimeError:
        return False
    return True


class CasadiBackend(Backend):
    """CasADi backend ``casadi:<variant>``: a ``conic`` plugin, or ``"opti"``.

    ``CasadiBackend(problem, variant="qpoases")`` returns a
    :class:`CasadiConicBackend`; ``variant="opti"`` a
    :class:`CasadiOptiBackend`.

    Parameters
    ----------
    problem : QP
        Structure and initial data.
    variant : str
        A name from :func:`installed_plugins`, or ``"opti"`` (IPOPT).
    **settings
        ``options`` : dict, optional
            CasADi options passed on unchanged (for a conic plugin, the
            ``conic`` options including the plugin's nested dict, e.g.
            ``{"osqp": {"rho": 0.1}}``; for ``opti``, ``nlpsol`` options with
            IPOPT's under ``"ipopt"``).  They take precedence over the
            settings below.
        ``tol`` : float, optional
            Tolerance, mapped to the plugin's own names (``eps_abs``/``eps_rel``,
            ``terminationTolerance``, ``primal_tol``/``dual_tol``, IPOPT ``tol``,
            ...).  Default: tight enough for ~1e-6 relative accuracy.
        ``max_iter`` : int, optional
            Iteration limit (qpOASES: working-set recalculations ``nWSR``).
        ``time_limit`` : float, optional
            Time limit [s]; only highs and opti have one.
        ``print`` : bool, default False
            Let the solver print (CasADi's ``print_time`` and the plugin's
            verbosity).
        ``verify_infeasibility`` : bool, default True
            After a failed solve (other than a time limit or a dual
            infeasibility claim), settle feasibility with a phase-1 LP
            (HiGHS through :func:`scipy.optimize.linprog`): a problem it
            proves infeasible is reported as ``PRIMAL_INFEASIBLE``, an
            infeasibility claim it contradicts becomes ``NUMERICAL_ERROR``;
            ``extras["phase1_feasible"]`` (True, False or None =
            inconclusive) and ``extras["reason"]`` say so.  Costs nothing on
            successful solves.

    Raises
    ------
    solvers.registry.BackendNotAvailableError
        If ``variant`` is not an installed plugin nor ``"opti"``.
    TypeError, ValueError
        On unknown or invalid settings, or options CasADi rejects.

    Notes
    -----
    ``iterations`` is -1 when the plugin does not report a count (osqp,
    proxqp, piqp, daqp, ipqp).  ``extras`` holds ``raw_status``,
    ``unified_return_status``, ``success`` (CasADi's verdict), ``z_raw`` (the
    solver's own ``x``, also on failure), on success ``lam_x``/``lam_a``
    (CasADi's sign convention: positive at an active upper bound), and
    ``solver_output`` when CasADi wrote text (banners, warnings) that
    ``print=False`` kept off the screen.

    Statuses come from the plugin's ``return_status``.  A text that claims
    a solution while CasADi's ``success`` is False is NUMERICAL_ERROR; an
    inaccurate solution (OSQP's "solved inaccurate", for which CasADi's
    ``success`` is always False) is OPTIMAL_INACCURATE with a ``reason``,
    for the caller to verify or refuse.

    Examples
    --------
    >>> import numpy as np
    >>> from solvers.problem import QP
    >>> qp = QP(np.eye(2), [1.0, -1.0], lb=[-0.5, -0.5], ub=[0.5, 0.5])
    >>> sol = CasadiBackend(qp, variant="qpoases").solve()
    >>> sol.status.name, np.round(sol.z, 9).tolist()
    ('OPTIMAL', [-0.5, 0.5])
    """

    name: ClassVar[str] = "casadi"
    default_settings: ClassVar[dict[str, Any]] = _SETTINGS

    def __new__(cls, problem: QP, variant: str | None = None, **settings: Any) -> CasadiBackend:
        if cls is CasadiBackend:
            cls = CasadiOptiBackend if variant == "opti" else CasadiConicBackend
        return super().__new__(cls)

    def __init__(self, problem: QP, variant: str, **settings: Any) -> None:
        self.variant = self._check_variant(variant)
        self.name = f"casadi:{self.variant}"  # type: ignore[misc]
        super().__init__(problem, **settings)

    def _check_variant(self, variant: str) -> str:
        raise NotImplementedError

    def _common_settings(self) -> dict[str, Any]:
        """Validated ``options``, ``tol``, ``max_iter``, ``time_limit``, ``print``."""
        s = self.settings
        options = {} if s["options"] is None else s["options"]
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict, got {type(options).__name__}")
        for flag in ("print", "verify_infeasibility"):
            if not isinstance(s[flag], bool):
                raise TypeError(f"{flag} must be True or False, got {s[flag]!r}")
        return {
            "options": options,
            "tol": None if s["tol"] is None else as_positive_scalar("tol", s["tol"]),
            "max_iter": None
            if s["max_iter"] is None
            else as_positive_int("max_iter", s["max_iter"]),
            "time_limit": None
            if s["time_limit"] is None
            else as_positive_scalar("time_limit", s["time_limit"]),
            "print": s["print"],
        }

    def _verify(self, status: Status, extras: dict) -> Status:
        """Back or contradict a failure with the phase-1 LP (failure path only)."""
        if status.found or status in (Status.TIME_LIMIT, Status.DUAL_INFEASIBLE):
            return status
        if not self.settings["verify_infeasibility"]:
            return status
        feasible = check_feasibility(self.problem.A, self.l, self.u, self.lb, self.ub)
        extras["phase1_feasible"] = feasible
        if feasible is False:
            if status is not Status.PRIMAL_INFEASIBLE:
                extras["reason"] = (
                    f"{self.name} failed ({extras.get('raw_status')}); a phase-1 LP "
                    "(HiGHS) proves the constraints infeasible"
                )
            return Status.PRIMAL_INFEASIBLE
        if feasible and status is Status.PRIMAL_INFEASIBLE:
            extras["reason"] = (
                f"{self.name} claimed infeasibility ({extras.get('raw_status')}); "
                "a phase-1 LP (HiGHS) found a feasible point"
            )
            return Status.NUMERICAL_ERROR
        return status


class CasadiConicBackend(CasadiBackend):
    """A CasADi ``conic`` plugin (qpOASES, OSQP, ProxQP, DAQP, HiGHS, ...).

    Built once: the ``conic`` solver for the sparsity of ``H`` and ``A``, and
    a :class:`casadi.FunctionBuffer` bound to NumPy arrays that hold the
    nonzeros of ``H`` and ``A`` (written once) and the per-step data.  A
    step copies ``q, l, u, lb, ub`` (the box as CasADi's ``lbx``/``ubx``) and
    the warm start into those arrays and evaluates: no conversion to
    :class:`casadi.DM`, which would otherwise cost more than a small solve.

    Warm start: ``x0`` is the ``warm_start`` given to :meth:`solve`, else the
    previous solution; ``lam_x0``/``lam_a0`` are the previous multipliers
    (used by OSQP, ProxQP, ...).  qpOASES ignores them and hot-starts from
    its own previous active set (``SQProblem::hotstart``, automatic in
    CasADi after the first call of a memory object); after a failed solve
    the buffer, and with it the qpOASES object, is renewed so that the next
    solve starts cold from a clean state.  With no general rows (``m == 0``)
    CasADi's qpOASES would re-initialise every call; one empty, unbounded
    row is added for it so that it hot-starts there too.

    Costs outside our control: CasADi's OSQP interface passes ``H`` and ``A``
    to OSQP at every call (one refactorisation per solve) and its DAQP
    interface refactorises ``H`` per call.

    See :class:`CasadiBackend` for the settings.
    """

    def _check_variant(self, variant: str) -> str:
        if not isinstance(variant, str):
            raise TypeError(f"variant must be a string, got {type(variant).__name__}")
        if variant in installed_plugins():
            return variant
        # Known plugins that load but failed the probe stay buildable by
        # name (for experiments); they are just not listed or tested.
        if variant in _PLUGINS:
            with _silenced(True):
                loads = ca.has_conic(variant)
            if loads:
                return variant
        from .registry import BackendNotAvailableError, available

        raise BackendNotAvailableError(
            f"CasADi conic plugin {variant!r} is not usable here; usable plugins: "
            f"{', '.join(installed_plugins())} (and 'opti'); installed backends: "
            f"{', '.join(available())}"
        )

    def _setup(self) -> None:
        c = self._common_settings()
        spec = _PLUGINS[self.variant]
        if c["time_limit"] is not None and spec.time_limit is None:
            supported = [*sorted(p for p, s in _PLUGINS.items() if s.time_limit), "opti"]
            raise ValueError(
                f"time_limit is not supported by casadi:{self.variant}; "
                f"supported by: {', '.join(supported)}"
            )
        options = _merge(
            {"print_time": c["print"], "error_on_fail": False},
            spec.loud if c["print"] else spec.quiet,
            spec.defaults,
            spec.tol(c["tol"]) if c["tol"] is not None else {},
            spec.max_iter(c["max_iter"]) if c["max_iter"] is not None else {},
            spec.time_limit(c["time_limit"]) if c["time_limit"] is not None else {},
            c["options"],
        )
        self._spec, self._quiet = spec, not c["print"]
        self._chatty = spec.chatty_fds if self._quiet else ()
        p = self.problem
        H, A = _sparse_dm(p.H), _sparse_dm(p.A)
        # Without rows, CasADi's qpOASES uses QProblemB and re-initialises
        # every call; one structurally empty, unbounded row makes it use
        # SQProblem, which hot-starts (measured: 42 -> 0 working-set changes
        # and half the time per solve for a 40-variable box-only QP).
        self._pad_row = self.variant == "qpoases" and p.m == 0
        if self._pad_row:
            A = ca.DM(1, p.n)
        structure = {"h": H.sparsity(), "a": A.sparsity()}
        try:
            with _silenced(self._quiet):
                self._solver = ca.conic("qp", self.variant, structure, options)
        except RuntimeError as exc:
            raise ValueError(
                f"CasADi rejected the options for plugin {self.variant!r}: {_casadi_message(exc)}"
            ) from exc
        # The buffers the solver reads and writes; they must outlive it.
        rows = A.size1()
        self._in = {
            "h": np.array(H.nonzeros(), dtype=float),
            "a": np.array(A.nonzeros(), dtype=float),
            "g": np.zeros(p.n),
            "lba": np.full(rows, -np.inf),
            "uba": np.full(rows, np.inf),
            "lbx": np.zeros(p.n),
            "ubx": np.zeros(p.n),
            "x0": np.zeros(p.n),
            "lam_x0": np.zeros(p.n),
            "lam_a0": np.zeros(rows),
        }
        self._out = {"x": np.zeros(p.n), "cost": np.zeros(1), "lam_a": np.zeros(rows)}
        self._out["lam_x"] = np.zeros(p.n)
        self._bind()

    def _bind(self) -> None:
        """A fresh buffer (and solver memory: qpOASES starts cold) on our arrays."""
        solver = self._solver
        with _silenced(self._quiet):
            self._buffer, self._evaluate = solver.buffer()
        for i, key in enumerate(solver.name_in()):
            if key in self._in:
                self._buffer.set_arg(i, memoryview(self._in[key]))
        for i, key in enumerate(solver.name_out()):
            self._buffer.set_res(i, memoryview(self._out[key]))

    def _solve(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, Status, int, dict]:
        x0 = warm_start if warm_start is not None else self._last_z
        inp = self._in
        np.copyto(inp["g"], self.q)
        if not self._pad_row:
            np.copyto(inp["lba"], self.l)
            np.copyto(inp["uba"], self.u)
        np.copyto(inp["lbx"], self.lb)
        np.copyto(inp["ubx"], self.ub)
        if x0 is not None:
            np.copyto(inp["x0"], x0)
        with _silenced(self._quiet) as output, _fd_silenced(self._chatty):
            self._evaluate()
        stats = self._buffer.stats()
        raw = stats.get("return_status")
        status = self._spec.statuses.get(raw, Status.NUMERICAL_ERROR)
        success = bool(stats.get("success", False))
        z = self._out["x"].copy()
        extras: dict[str, Any] = {
            "raw_status": raw,
            "unified_return_status": stats.get("unified_return_status"),
            "return_code": self._buffer.ret(),
            "success": success,
            "z_raw": z,
        }
        if status is Status.OPTIMAL and not success:
            # The plugin's text says solved, CasADi's verdict says not: the
            # contradiction is not resolved in favour of the solution.
            status = Status.NUMERICAL_ERROR
            extras["reason"] = f"{self.name} returned {raw!r}, but CasADi reports success=False"
        elif status is Status.OPTIMAL_INACCURATE:
            # CasADi's success flag is False here by definition (it means
            # "solved to the requested tolerance"); the status says exactly
            # that, and the caller verifies the solution before using it.
            extras["reason"] = (
                f"{self.name} returned {raw!r}: converged to the plugin's relaxed "
                "tolerance only, not the requested one"
            )
        elif status is Status.NUMERICAL_ERROR:
            extras["reason"] = f"{self.name} returned {raw!r}, not a recognised outcome"
        if output.getvalue():
            extras["solver_output"] = output.getvalue()
        iterations = int(stats.get("iter_count", -1))
        if iterations < 0 and self._spec.iter_key is not None:
            iterations = int(stats.get(self._spec.iter_key, -1))
        if status.found:
            # The multipliers stay in the input buffers: the next warm start.
            np.copyto(inp["lam_x0"], self._out["lam_x"])
            np.copyto(inp["lam_a0"], self._out["lam_a"])
            m = self.problem.m
            extras.update(lam_x=inp["lam_x0"].copy(), lam_a=inp["lam_a0"][:m].copy())
            return z, status, iterations, extras
        status = self._verify(status, extras)
        inp["lam_x0"].fill(0.0)
        inp["lam_a0"].fill(0.0)
        if self.variant == "qpoases":
            self._bind()
        return np.full(self.problem.n, np.nan), status, iterations, extras


class CasadiOptiBackend(CasadiBackend):
    """The QP written with :class:`casadi.Opti` and solved by IPOPT.

    The NLP is built once with the data as Opti *parameters* (``q``, ``l``,
    ``u``, ``lb``, ``ub``), so a step only sets their values, sets the
    initial guess (``warm_start``, else the previous solution) and solves.
    Infinite bounds are passed as +-1e20, which IPOPT treats as absent.

    This is the starting point for nonlinear MPC: subclass and override
    :meth:`formulate`, replacing the quadratic objective by the stage costs
    of a predicted trajectory and adding the (nonlinear) dynamics as
    equality constraints ``opti.subject_to(x[k + 1] == f(x[k], u[k]))``.
    :attr:`opti`, :attr:`z` and :attr:`parameters` are public for that.

    IPOPT's ``return_status`` is mapped as: ``Solve_Succeeded`` -> OPTIMAL,
    ``Solved_To_Acceptable_Level`` -> OPTIMAL_INACCURATE,
    ``Infeasible_Problem_Detected`` -> PRIMAL_INFEASIBLE,
    ``Maximum_Iterations_Exceeded`` -> MAX_ITERATIONS,
    ``Maximum_{Cpu,Wall}Time_Exceeded`` -> TIME_LIMIT, anything else ->
    NUMERICAL_ERROR.  On failure ``extras["z_debug"]`` holds IPOPT's last
    iterate (``opti.debug``).  See :class:`CasadiBackend` for the settings;
    the phase-1 LP of ``verify_infeasibility`` checks the QP's constraints,
    so it is skipped when :meth:`formulate` is overridden.

    Examples
    --------
    A subclass adding a constraint, as nonlinear MPC adds its dynamics:

    >>> import numpy as np
    >>> from solvers.problem import QP
    >>> class Pinned(CasadiOptiBackend):
    ...     def formulate(self, opti, z, parameters):
    ...         super().formulate(opti, z, parameters)
    ...         opti.subject_to(z[0] == 0.25)
    >>> sol = Pinned(QP(np.eye(2), [1.0, -1.0])).solve()
    >>> sol.status.name, np.round(sol.z, 6).tolist()
    ('OPTIMAL', [0.25, 1.0])
    """

    def __init__(self, problem: QP, variant: str = "opti", **settings: Any) -> None:
        super().__init__(problem, variant, **settings)

    def _check_variant(self, variant: str) -> str:
        if variant != "opti":
            raise ValueError(f"variant of CasadiOptiBackend must be 'opti', got {variant!r}")
        return variant

    def formulate(self, opti: ca.Opti, z: ca.MX, parameters: dict[str, ca.MX]) -> None:
        """Objective and constraints of the QP (Eq. (20) of the paper).

        Override for nonlinear MPC.  ``parameters`` holds ``q, l, u, lb, ub``.
        """
        p = self.problem
        H, A = _sparse_dm(p.H), _sparse_dm(p.A)
        opti.minimize(0.5 * ca.bilin(H, z, z) + ca.dot(parameters["q"], z))
        if p.m:
            opti.subject_to(opti.bounded(parameters["l"], ca.mtimes(A, z), parameters["u"]))
        if p.has_box:
            opti.subject_to(opti.bounded(parameters["lb"], z, parameters["ub"]))

    def _setup(self) -> None:
        c = self._common_settings()
        p = self.problem
        ipopt = {"print_level": 5 if c["print"] else 0, "sb": "yes", "tol": 1e-10}
        if c["tol"] is not None:
            ipopt["tol"] = c["tol"]
        if c["max_iter"] is not None:
            ipopt["max_iter"] = c["max_iter"]
        if c["time_limit"] is not None:
            ipopt["max_wall_time"] = c["time_limit"]
        options = _merge({"print_time": c["print"], "ipopt": ipopt}, c["options"])
        self.opti = ca.Opti()
        self.z = self.opti.variable(p.n)
        self.parameters = {
            "q": self.opti.parameter(p.n),
            "l": self.opti.parameter(p.m),
            "u": self.opti.parameter(p.m),
            "lb": self.opti.parameter(p.n),
            "ub": self.opti.parameter(p.n),
        }
        self.formulate(self.opti, self.z, self.parameters)
        plugin_options = {k: v for k, v in options.items() if k != "ipopt"}
        try:
            # Opti builds its solver only at the first solve, where a bad option
            # would pass for a solver failure: try the options on a tiny NLP now.
            x = ca.MX.sym("x")
            with _silenced(True):
                ca.nlpsol("options_check", "ipopt", {"x": x, "f": x**2}, options)
            self.opti.solver("ipopt", plugin_options, options["ipopt"])
        except RuntimeError as exc:
            raise ValueError(
                f"CasADi rejected the options for opti: {_casadi_message(exc)}"
            ) from exc

    def _solve(self, warm_start: np.ndarray | None) -> tuple[np.ndarray, Status, int, dict]:
        p = self.problem
        if not p.has_box and (np.isfinite(self.lb).any() or np.isfinite(self.ub).any()):
            raise ValueError(
                "this Opti backend was built without variable bounds (the problem's lb/ub "
                "were infinite); build it from a QP with the bounds to update them"
            )
        opti, par = self.opti, self.parameters
        opti.set_value(par["q"], self.q)
        for key in ("l", "u", "lb", "ub"):
            opti.set_value(par[key], np.clip(getattr(self, key), -_IPOPT_INF, _IPOPT_INF))
        x0 = warm_start if warm_start is not None else self._last_z
        if x0 is not None:
            opti.set_initial(self.z, x0)
        extras: dict[str, Any] = {}
        sol = None
        try:
            with _silenced(not self.settings["print"]) as output:
                sol = opti.solve_limited()
        except RuntimeError as exc:
            extras["message"] = _casadi_message(exc)
        if output.getvalue():
            extras["solver_output"] = output.getvalue()
        try:
            stats = opti.stats()
        except RuntimeError:  # the solver never ran (e.g. an error in the NLP)
            stats = {}
        raw = stats.get("return_status")
        status = _IPOPT_STATUSES.get(raw, Status.NUMERICAL_ERROR)
        if sol is None and status.found:
            status = Status.NUMERICAL_ERROR
        extras.update(raw_status=raw, unified_return_status=stats.get("unified_return_status"))
        iterations = int(stats.get("iter_count", -1))
        if status.found:
            z = np.atleast_1d(np.asarray(sol.value(self.z), dtype=float)).ravel()
            extras["z_raw"] = z
            return z, status, iterations, extras
        with contextlib.suppress(RuntimeError):
            extras["z_debug"] = np.atleast_1d(opti.debug.value(self.z)).ravel()
        if status is Status.NUMERICAL_ERROR:
            extras["reason"] = f"IPOPT returned {raw!r}, not a recognised outcome"
        if type(self).formulate is CasadiOptiBackend.formulate:
            status = self._verify(status, extras)
        return np.full(p.n, np.nan), status, iterations, extras
