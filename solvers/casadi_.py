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
``verify_infeasibility``).  How to talk to each plugin, and which plugins
are listed, is in :mod:`solvers.casadi_plugins`.

CasADi's multipliers follow the common convention (CasADi's ``conic`` and
``nlpsol`` documentation: ``H x + g + A' lam_a + lam_x = 0``, negative at an
active lower bound, positive at an active upper one): ``lam_a`` and
``lam_x`` of a plugin, IPOPT's ``lam_g`` for ``opti``, are
:attr:`~solvers.QPSolution.y` and :attr:`~solvers.QPSolution.y_box` as they
are.

Only this module and :mod:`solvers.casadi_plugins` import :mod:`casadi`;
:mod:`solvers.registry` imports them lazily, so ``import solvers`` stays
free of CasADi.
"""

from __future__ import annotations

import contextlib
import re
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .backend import Backend, Outcome
from .casadi_plugins import PLUGINS, installed_plugins, merge_options, sparse_dm
from .feasibility import check_feasibility
from .problem import QP
from .quiet import Quiet, Stream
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

_S = Status
#: Python-level streams CasADi routes its plugins' text through (qpOASES'
#: banner, linear-solver warnings); kept, not lost, in extras["solver_output"].
_STREAMS: tuple[Stream, ...] = ("stdout", "stderr")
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
    solver's own ``x``, also on failure), and ``solver_output`` when CasADi
    wrote text (banners, warnings) that ``print=False`` kept off the screen.
    The multipliers are :attr:`~solvers.QPSolution.y` and
    :attr:`~solvers.QPSolution.y_box` (see the module docstring).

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

    name = "casadi"
    default_settings = _SETTINGS

    def __new__(cls, problem: QP, variant: str | None = None, **settings: Any) -> CasadiBackend:
        if cls is CasadiBackend:
            cls = CasadiOptiBackend if variant == "opti" else CasadiConicBackend
        return super().__new__(cls)

    def __init__(self, problem: QP, variant: str, **settings: Any) -> None:
        self.variant = self._check_variant(variant)
        self.name = f"casadi:{self.variant}"
        super().__init__(problem, **settings)

    def _check_variant(self, variant: str) -> str:
        raise NotImplementedError

    def _common_settings(self) -> dict[str, Any]:
        """Validated ``options``, ``tol``, ``max_iter``, ``time_limit``, ``print``."""
        s = self.settings
        options = {} if s["options"] is None else s["options"]
        if not isinstance(options, dict):
            raise TypeError(f"options must be a dict, got {type(options).__name__}")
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

    Parameters
    ----------
    problem : QP
        Structure and initial data.
    variant : str
        A plugin name from :func:`installed_plugins`.
    **settings
        As for :class:`CasadiBackend`.
    """

    def _check_variant(self, variant: str) -> str:
        if not isinstance(variant, str):
            raise TypeError(f"variant must be a string, got {type(variant).__name__}")
        if variant in installed_plugins():
            return variant
        # Known plugins that load but failed the probe stay buildable by
        # name (for experiments); they are just not listed or tested.
        if variant in PLUGINS:
            with Quiet(streams=_STREAMS):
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
        spec = PLUGINS[self.variant]
        time_limit: dict[str, Any] = {}
        if c["time_limit"] is not None:
            if spec.time_limit is None:
                supported = [*sorted(p for p, s in PLUGINS.items() if s.time_limit), "opti"]
                raise ValueError(
                    f"time_limit is not supported by casadi:{self.variant}; "
                    f"supported by: {', '.join(supported)}"
                )
            time_limit = spec.time_limit(c["time_limit"])
        options = merge_options(
            {"print_time": c["print"], "error_on_fail": False},
            spec.loud if c["print"] else spec.quiet,
            spec.defaults,
            spec.tol(c["tol"]) if c["tol"] is not None else {},
            spec.max_iter(c["max_iter"]) if c["max_iter"] is not None else {},
            time_limit,
            c["options"],
        )
        self._spec, self._quiet = spec, not c["print"]
        self._chatty = spec.chatty_fds if self._quiet else ()
        p = self.problem
        H, A = sparse_dm(p.H), sparse_dm(p.A)
        # Without rows, CasADi's qpOASES uses QProblemB and re-initialises
        # every call; one structurally empty, unbounded row makes it use
        # SQProblem, which hot-starts (measured: 42 -> 0 working-set changes
        # and half the time per solve for a 40-variable box-only QP).
        self._pad_row = self.variant == "qpoases" and p.m == 0
        if self._pad_row:
            A = ca.DM(1, p.n)
        structure = {"h": H.sparsity(), "a": A.sparsity()}
        try:
            with Quiet(self._quiet, streams=_STREAMS):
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
        with Quiet(self._quiet, streams=_STREAMS):
            self._buffer, self._evaluate = solver.buffer()
        # casadi's stub lists the byte size as an argument; the SWIG typemap
        # takes it from the buffer and refuses it as a third argument.
        for i, key in enumerate(solver.name_in()):
            if key in self._in:
                self._buffer.set_arg(i, self._in[key].data)  # type: ignore[call-arg]
        for i, key in enumerate(solver.name_out()):
            self._buffer.set_res(i, self._out[key].data)  # type: ignore[call-arg]

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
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
        with Quiet(self._quiet, streams=_STREAMS, keep=True, fds=self._chatty) as output:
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
        if output.output:
            extras["solver_output"] = output.output
        iterations = int(stats.get("iter_count", -1))
        if iterations < 0 and self._spec.iter_key is not None:
            iterations = int(stats.get(self._spec.iter_key, -1))
        if status.found:
            # The multipliers stay in the input buffers: the next warm start.
            np.copyto(inp["lam_x0"], self._out["lam_x"])
            np.copyto(inp["lam_a0"], self._out["lam_a"])
            y = inp["lam_a0"][: self._m].copy()  # without qpOASES' padding row
            return Outcome(z, status, iterations, extras, y, inp["lam_x0"].copy())
        status = self._verify(status, extras)
        inp["lam_x0"].fill(0.0)
        inp["lam_a0"].fill(0.0)
        if self.variant == "qpoases":
            self._bind()
        return Outcome(np.full(self.problem.n, np.nan), status, iterations, extras)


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
    so it is skipped when :meth:`formulate` is overridden.  For the same
    reason the multipliers (IPOPT's ``lam_g`` of the rows and of the box)
    are reported only for the QP's own formulation; an interior-point
    method leaves those of inactive constraints at the size of its ``tol``.

    Parameters
    ----------
    problem : QP
        Structure and initial data.
    variant : {"opti"}, default "opti"
        The only variant.
    **settings
        As for :class:`CasadiBackend`.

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

        Override for nonlinear MPC.

        Parameters
        ----------
        opti : casadi.Opti
            The problem being built; add the objective and constraints to it.
        z : casadi.MX
            The decision variables, shape (n, 1).
        parameters : dict of str to casadi.MX
            The per-step data ``q, l, u, lb, ub`` as Opti parameters.
        """
        p = self.problem
        H, A = sparse_dm(p.H), sparse_dm(p.A)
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
        options = merge_options({"print_time": c["print"], "ipopt": ipopt}, c["options"])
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
        # The QP's own formulation puts its rows, then its box, into g.
        self._own_formulation = type(self).formulate is CasadiOptiBackend.formulate
        plugin_options = {k: v for k, v in options.items() if k != "ipopt"}
        try:
            # Opti builds its solver only at the first solve, where a bad option
            # would pass for a solver failure: try the options on a tiny NLP now.
            x = ca.MX.sym("x")
            with Quiet(streams=_STREAMS):
                ca.nlpsol("options_check", "ipopt", {"x": x, "f": x**2}, options)
            self.opti.solver("ipopt", plugin_options, options["ipopt"])
        except RuntimeError as exc:
            raise ValueError(
                f"CasADi rejected the options for opti: {_casadi_message(exc)}"
            ) from exc

    def _solve(self, warm_start: NDArray[np.float64] | None) -> Outcome:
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
            with Quiet(not self.settings["print"], streams=_STREAMS, keep=True) as output:
                sol = opti.solve_limited()
        except RuntimeError as exc:
            extras["message"] = _casadi_message(exc)
        if output.output:
            extras["solver_output"] = output.output
        try:
            stats = opti.stats()
        except RuntimeError:  # the solver never ran (e.g. an error in the NLP)
            stats = {}
        raw = stats.get("return_status")
        status = Status.NUMERICAL_ERROR
        if isinstance(raw, str):
            status = _IPOPT_STATUSES.get(raw, Status.NUMERICAL_ERROR)
        if sol is None and status.found:
            status = Status.NUMERICAL_ERROR
        extras.update(raw_status=raw, unified_return_status=stats.get("unified_return_status"))
        iterations = int(stats.get("iter_count", -1))
        if sol is not None and status.found:
            z = _vector(sol.value(self.z))
            extras["z_raw"] = z
            if not self._own_formulation:
                return Outcome(z, status, iterations, extras)
            return Outcome(z, status, iterations, extras, *self._multipliers(sol))
        with contextlib.suppress(RuntimeError):
            extras["z_debug"] = _vector(opti.debug.value(self.z))
        if status is Status.NUMERICAL_ERROR:
            extras["reason"] = f"IPOPT returned {raw!r}, not a recognised outcome"
        if self._own_formulation:
            status = self._verify(status, extras)
        return Outcome(np.full(p.n, np.nan), status, iterations, extras)

    def _multipliers(self, sol: ca.OptiSol) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``y``, ``y_box`` from IPOPT's ``lam_g`` (the layout of :meth:`formulate`)."""
        p = self.problem
        if not self.opti.ng:
            return np.zeros(p.m), np.zeros(p.n)
        lam_g = _vector(sol.value(self.opti.lam_g))
        y = lam_g[: p.m] if p.m else np.zeros(0)
        y_box = lam_g[p.m : p.m + p.n] if p.has_box else np.zeros(p.n)
        return y, y_box


def _vector(value: float | ca.DM | ArrayLike) -> NDArray[np.float64]:
    """A CasADi value (float, DM or array) as a 1-D float array."""
    return np.atleast_1d(np.asarray(value, dtype=float)).ravel()
