"""Condensed MPC, Eqs. (21)-(29) (Section 4.2.2): the closed form and constrained QPs.

The paper uses the unconstrained condensed QP, solved in closed form by
eq. (29), for the horizontal motion of leader and followers (Sections 5.1.1,
5.2.1) with the weights of Eqs. (45) and (48).  :class:`CondensedMPC` is that
closed form, and the same tracking problem with constraints
(:mod:`formctl.constraints`) solved by any :mod:`solvers` backend on the
condensed or the sparse transcription (:mod:`formctl.transcription`);
:class:`MPCSettings` says which, and what happens when a solve fails.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import solvers
from solvers import QP, QPSolution, Status
from solvers.analytic_ import AnalyticBackend
from solvers.validation import as_array, as_positive_scalar, read_only

from .constraints import Constraint, InputBox, validate_constraints
from .exceptions import DefinitenessError, SolverError
from .plan import LinearPlanner, Plan
from .terminal import terminal_weight
from .transcription import CondensedTranscription, SparseTranscription, Transcription

if TYPE_CHECKING:
    import control as ct

__all__ = ["FALLBACKS", "FORMULATIONS", "CondensedMPC", "MPCSettings"]

#: Failure policies: what a closed loop gets when the backend's answer is not accepted.
FALLBACKS = ("raise", "previous", "analytic")
#: QP transcriptions, see :mod:`formctl.transcription`.
FORMULATIONS = ("condensed", "sparse")


def _check_options(
    solver: object,
    formulation: object,
    fallback: object,
    accept_inaccurate: object,
    solver_settings: object,
    verify_tol: object,
) -> float:
    """The one check of how an MPC's QP is solved; returns the validated ``verify_tol``."""
    if not isinstance(solver, str):
        raise TypeError(f"solver must be a backend name (str), got {type(solver).__name__}")
    if not solver.strip():
        raise ValueError("solver must be a non-empty backend name, got ''")
    if formulation not in FORMULATIONS:
        raise ValueError(
            f"formulation must be one of {', '.join(FORMULATIONS)}, got {formulation!r}"
        )
    if fallback not in FALLBACKS:
        raise ValueError(f"fallback must be one of {', '.join(FALLBACKS)}, got {fallback!r}")
    if not isinstance(accept_inaccurate, bool):
        raise TypeError(
            f"accept_inaccurate must be a bool, got {type(accept_inaccurate).__name__}"
        )
    if solver_settings is not None and not isinstance(solver_settings, Mapping):
        raise TypeError(f"solver_settings must be a dict, got {type(solver_settings).__name__}")
    _check_solver_settings(solver, solver_settings or {})
    return as_positive_scalar("verify_tol", verify_tol)


# Any: each backend's settings have their own types (solvers.check_settings).
def _check_solver_settings(solver: str, settings: Mapping[str, Any]) -> None:
    """``settings`` checked by ``solver``'s backend now (names, types, values).

    A backend that is not installed here is not checked (``build`` says so);
    the message names the setting as ``solver_settings.<name>``.
    """
    try:
        solvers.check_settings(solver, dict(settings))
    except solvers.BackendNotAvailableError:
        return
    except (TypeError, ValueError) as exc:
        text = str(exc)
        if any(text.startswith(f"{key} ") for key in settings):
            raise type(exc)(f"solver_settings.{text}") from None
        raise type(exc)(
            f"solver_settings has {text}"
            if text.startswith("unknown")
            else (f"solver_settings are invalid: {text}")
        ) from None


@dataclass(frozen=True)
class MPCSettings:
    """How a :class:`CondensedMPC`'s QP is solved: backend, transcription, failure policy.

    Parameters
    ----------
    solver : str, default "analytic"
        QP backend name (:func:`solvers.available`); ``"analytic"`` without
        constraints is the paper's closed form of eq. (29).  Not checked
        against the installed backends here (that depends on the machine):
        :meth:`build` does, and lists them.
    solver_settings : mapping, default {}
        Passed to the backend; checked now by an installed backend
        (:func:`solvers.check_settings`: names, types, the solver's own
        validation), stored as a read-only copy.
    formulation : {"condensed", "sparse"}, default "condensed"
        QP transcription (:mod:`formctl.transcription`).
    fallback : {"raise", "previous", "analytic"}, default "raise"
        What the MPC does when the backend's answer is not accepted.
    accept_inaccurate : bool, default False
        Accept ``OPTIMAL_INACCURATE`` answers (still verified).
    verify_tol : float, default 1e-5
        An accepted answer satisfies every hard row and bound to this,
        relative to ``max(1, |bound|)``.

    Raises
    ------
    TypeError, ValueError
        On a bad value, naming the field.

    Examples
    --------
    >>> MPCSettings(solver="osqp", solver_settings={"eps_abs": 1e-7}).solver_settings["eps_abs"]
    1e-07
    """

    solver: str = "analytic"
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    formulation: str = "condensed"
    fallback: str = "raise"
    accept_inaccurate: bool = False
    verify_tol: float = 1e-5

    def __post_init__(self) -> None:
        tol = _check_options(
            self.solver,
            self.formulation,
            self.fallback,
            self.accept_inaccurate,
            self.solver_settings,
            self.verify_tol,
        )
        frozen = MappingProxyType(copy.deepcopy(dict(self.solver_settings or {})))
        object.__setattr__(self, "solver_settings", frozen)
        object.__setattr__(self, "verify_tol", tol)

    def build(
        self,
        sysd: ct.StateSpace,
        Q: ArrayLike,
        R: ArrayLike,
        horizon: int,
        *,
        P: ArrayLike | None = None,
        constraints: Constraint | Iterable[Constraint] | None = (),
    ) -> CondensedMPC:
        """A :class:`CondensedMPC` of the problem, solved as these settings say.

        Parameters
        ----------
        sysd : control.StateSpace
            Discrete-time model of Eq. (16).
        Q, R : array_like
            Stage weights on the outputs and the inputs.
        horizon : int
            ``N >= 1`` [steps].
        P : array_like, optional
            Terminal weight (default: the DARE's).
        constraints : sequence, optional
            :mod:`formctl.constraints` objects.

        Returns
        -------
        CondensedMPC

        Raises
        ------
        solvers.BackendNotAvailableError
            If :attr:`solver` is not installed (the message lists those that are).
        """
        if not solvers.is_available(self.solver):
            raise solvers.BackendNotAvailableError(
                f"solver {self.solver!r} is not installed; installed backends: "
                f"{', '.join(solvers.available())}"
            )
        return CondensedMPC(sysd, Q, R, horizon, P=P, constraints=constraints, settings=self)


class CondensedMPC(LinearPlanner):
    """Condensed QP form of the tracking problem, solved by Eq. (29).

    With ``x~ = A~ x_0 + B~ u~`` (Eq. (23)) the cost of Eq. (17) becomes, up
    to a constant (Eqs. (24)-(27)),

    .. math::

        \\bar J = \\tfrac12 \\tilde u^T H \\tilde u + \\bar x^T F \\tilde u,
        \\qquad H = \\tilde B^T \\tilde Q_1 \\tilde B + \\tilde R, \\quad
        F = \\begin{bmatrix} \\tilde A^T \\tilde Q_1 \\tilde B \\\\
                              -\\tilde Q_2^T \\tilde B \\end{bmatrix},

    with ``Q~1 = blkdiag(C'QC, ..., C'QC, C'PC)``,
    ``Q~2 = blkdiag(C'Q, ..., C'Q, C'P)``, ``R~ = blkdiag(R, ..., R)`` and
    ``x̄ = [x_0; r_1; ...; r_N]``.  The minimiser is Eq. (29),
    ``u~ = -H^{-1} F^T x̄``; the gain ``-H^{-1} F^T`` is computed once with a
    Cholesky factorisation.  (Eq. (29) as printed writes ``F^T x̄^T`` because
    the paper's ``x̄`` is a row vector; here every vector is a column.)

    Parameters
    ----------
    sysd : control.StateSpace
        Discrete-time model of Eq. (16) (``n`` states, ``m`` inputs).
    Q : array_like, shape (q, q)
        Output weight of the stage cost, symmetric PSD.
    R : array_like, shape (m, m)
        Input weight, symmetric PD (a scalar for ``m = 1``).
    horizon : int
        ``N >= 1`` [steps].
    P : array_like, shape (q, q), optional
        Terminal output weight, symmetric PSD.  Default: the DARE solution
        :func:`formctl.terminal.terminal_weight` for ``(A, B, Q, R)``
        (Section 7.1, Ref. [18]); only allowed when ``C`` is the identity.
    C : array_like, shape (q, n), optional
        Output matrix; defaults to ``sysd.C``.
    constraints : sequence, optional
        :class:`~formctl.constraints.InputBox`,
        :class:`~formctl.constraints.InputRateBox` and any number of
        :class:`~formctl.constraints.StateConstraint` (e.g.
        :func:`~formctl.constraints.tilt_limit`).
    settings : MPCSettings, optional
        How the QP is solved: the backend (``"analytic"`` without constraints
        is the paper's closed form, one matrix-vector product per step;
        ``"osqp"``, ``"daqp"``, ``"qpsolvers:<name>"``, ``"casadi:<plugin>"``,
        ``"casadi:opti"``), its settings, the transcription, the failure
        policy and the acceptance check (:class:`MPCSettings`, validated
        there, once).  Default ``MPCSettings()``: the closed form.

        On the transcription, measured on the paper's follower with the tilt
        box active (``benchmarks/bench_solvers.py --scaling``, horizons
        10-320): the condensed QP is faster for OSQP at every horizon (from
        N = 80 on an OSQP iteration on the sparse QP is cheaper, 2x at 80 and
        6x at 320, but OSQP needs 5-20x more of them there).  Choose sparse
        when the dense condensed matrices become too large to form or factor
        (memory grows as N^2, the setup as N^3) or for a backend that exploits
        the band structure; an active-set method on the condensed QP
        (``"daqp"``) is the fastest exact choice at every horizon measured.

        On failure (the backend's answer not accepted): ``fallback="raise"``
        raises :class:`~formctl.exceptions.SolverError` with the status;
        ``"previous"`` reuses the previous plan shifted one step (the
        analytic one before any); ``"analytic"`` the unconstrained solution
        clipped to the input box.  The plan records the status and the
        fallback used.  An accepted solution satisfies every hard row and
        bound of the QP to ``verify_tol`` relative to that bound.

    Attributes
    ----------
    A_pred : numpy.ndarray, shape (n N, n)
        ``A~`` of Eq. (23).
    B_pred : numpy.ndarray, shape (n N, m N)
        ``B~`` of Eq. (23).
    H : numpy.ndarray, shape (m N, m N)
        Hessian of Eq. (27), symmetric PD.
    F : numpy.ndarray, shape (n + q N, m N)
        Linear-term matrix of Eq. (27).
    A, B, C, Q, R, P, horizon
        The validated problem.

    Raises
    ------
    TypeError, ValueError, DimensionError, DefinitenessError
        On an invalid model, weight, output matrix or horizon, or
        ``P=None`` with ``C`` not the identity.
    SolverError
        If the DARE for the default ``P`` has no stabilising solution, or
        ``H`` is not numerically positive definite.

    Examples
    --------
    One step of ``x+ = x + u`` with unit weights: ``u_0 = (r_1 - x_0) / 2``.

    >>> import control as ct
    >>> mpc = CondensedMPC(ct.ss(1, 1, 1, 0, dt=1), 1, 1, 1, P=1)
    >>> mpc.solve([0.0], [1.0]).first.round(12).tolist()
    [0.5]
    >>> mpc.H.tolist(), mpc.F.tolist()
    ([[2.0]], [[1.0], [-1.0]])
    """

    #: The condensed Hessian and linear-term matrix of eq. (27); ``None`` only for a sparse
    #: MPC whose condensing failed (:attr:`condensing_error`).
    H: NDArray[np.float64]
    F: NDArray[np.float64]

    def __init__(
        self,
        sysd: ct.StateSpace,
        Q: ArrayLike,
        R: ArrayLike,
        horizon: int,
        *,
        P: ArrayLike | None = None,
        C: ArrayLike | None = None,
        constraints: Constraint | Iterable[Constraint] | None = None,
        settings: MPCSettings | None = None,
    ) -> None:
        if settings is None:
            settings = MPCSettings()
        if not isinstance(settings, MPCSettings):
            raise TypeError(f"settings must be an MPCSettings, got {type(settings).__name__}")
        super().__init__(sysd, Q, R, horizon, C)
        if P is None:
            if not np.array_equal(self.C, np.eye(self.n_states)):
                raise ValueError(
                    "P=None takes P from the DARE on the states, which needs C = I; "
                    f"C has shape {self.C.shape} and is not the identity, so pass P explicitly"
                )
            P = terminal_weight(sysd, self.Q, self.R)
        self.P = self._check_terminal(P)
        #: Why the condensed matrices could not be built (``None``: they were).
        self.condensing_error: str | None = None
        try:
            self._condense()
        except SolverError as exc:
            # The sparse QP keeps x as variables and needs no condensing: an
            # unstable A at a long horizon (A^N ~ 1e17) is exactly where it is used.
            if settings.formulation != "sparse":
                raise
            if settings.fallback == "analytic":
                raise ValueError(
                    f"fallback='analytic' needs the condensed closed form of eq. (29), which "
                    f"cannot be built here: {exc}; use fallback='previous' or 'raise'"
                ) from exc
            self.condensing_error = str(exc)
            self.H = self.F = None  # type: ignore[assignment]  # sparse only
        self._setup_backend(settings, constraints)

    def _condense(self) -> None:
        from scipy.linalg import block_diag  # lazy: `import formctl` stays light

        C, Q, P, R = self.C, self.Q, self.P, self.R
        N, n = self.horizon, self.n_states
        Q1 = block_diag(*([C.T @ Q @ C] * (N - 1) + [C.T @ P @ C]))
        Q2 = block_diag(*([C.T @ Q] * (N - 1) + [C.T @ P]))
        Q1B = Q1 @ self.B_pred
        H = self.B_pred.T @ Q1B + block_diag(*([R] * N))
        H = 0.5 * (H + H.T)
        F = np.vstack([self.A_pred.T @ Q1B, -Q2.T @ self.B_pred])
        try:
            # The closed form of eq. (29) lives in the analytic backend; here it
            # is composed with F' once, so a solve is one matrix-vector product.
            analytic = AnalyticBackend(QP(H))
        except DefinitenessError as exc:
            raise SolverError(
                "H = B~' Q1 B~ + R~ of Eq. (27) is not numerically positive definite "
                f"(condition number {np.linalg.cond(H):.3g})"
            ) from exc
        gain = analytic.gain @ F.T  # -H^-1 F', shape (mN, n + qN)
        self.H, self.F = read_only(H), read_only(F)
        q = self.n_outputs
        Gr = np.zeros((gain.shape[0], q * (N + 1)))
        Gr[:, q:] = gain[:, n:]  # r_0 does not enter Eq. (27)
        self._set_gains(gain[:, :n], Gr)

    # --- constrained MPC through a QP backend ----------------------------------
    def _setup_backend(
        self, settings: MPCSettings, constraints: Constraint | Iterable[Constraint] | None
    ) -> None:
        #: How the QP is solved (validated by :class:`MPCSettings`, once).
        self.settings = settings
        solver, formulation = settings.solver, settings.formulation
        self.constraints = validate_constraints(constraints, self.n_states, self.n_inputs)
        self.solver, self.formulation, self.fallback = solver, formulation, settings.fallback
        self.accept_inaccurate, self.verify_tol = settings.accept_inaccurate, settings.verify_tol
        box = next((c for c in self.constraints if isinstance(c, InputBox)), None)
        m, N = self.n_inputs, self.horizon
        self._u_lo = np.tile(box.lower, N) if box is not None else None
        self._u_hi = np.tile(box.upper, N) if box is not None else None
        self._last: NDArray[np.float64] | None = None
        self._warm: NDArray[np.float64] | None = None
        self.backend: solvers.Backend | None = None
        self.transcription: Transcription | None = None
        if solver == "analytic" and not self.constraints and formulation == "condensed":
            return  # the paper's closed form: the gain path of LinearPlanner
        if solver == "analytic" and formulation == "sparse":
            raise ValueError(
                "the sparse formulation keeps the dynamics as equality constraints, which the "
                "analytic backend cannot honour; use formulation='condensed' or a QP backend"
            )
        cls = CondensedTranscription if formulation == "condensed" else SparseTranscription
        self.transcription = cls(self, self.constraints)
        qp = self.transcription.qp
        self.backend = solvers.make(solver, qp, **settings.solver_settings)
        self._u_prev = np.zeros(m)
        # For _accepted: the rows through the QP's own matrix (CSR for the
        # sparse formulation), and the box only where it is finite.
        self._verify_A = qp.A_operator if qp.m else None
        bounded = np.isfinite(qp.lb) | np.isfinite(qp.ub)
        self._verify_box = (qp.lb, qp.ub) if bounded.any() else None

    def clear_warm_start(self) -> None:
        """Start the next solve without a primal guess (a cold start, e.g. for a benchmark)."""
        self._warm = None

    @property
    def qp(self) -> QP | None:
        """The QP the backend solves (``None`` on the closed-form path)."""
        return None if self.transcription is None else self.transcription.qp

    def solve(
        self, x0: ArrayLike, reference: ArrayLike, *, u_prev: ArrayLike | None = None
    ) -> Plan:
        """Solve the (constrained) tracking problem from ``x0``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state, as in :meth:`formctl.plan.LinearPlanner.solve`.
        reference : array_like, shape (N + 1, q) or (q,)
            Output references, as there.
        u_prev : array_like, shape (m,), optional
            Input applied at the previous control period, for
            :class:`~formctl.constraints.InputRateBox`; default: the first
            control of the previous plan (zero before the first solve).

        Returns
        -------
        Plan
            With :attr:`~formctl.plan.Plan.status`,
            :attr:`~formctl.plan.Plan.solution` and
            :attr:`~formctl.plan.Plan.fallback` recorded.

        Raises
        ------
        SolverError
            If the backend's solution is not accepted and ``fallback="raise"``.
        """
        if self.backend is None:  # the closed form (LinearPlanner's, without super()'s lookup)
            return LinearPlanner.solve(self, x0, reference)
        xr, full = self._stacked(x0, reference)
        if u_prev is None:
            u_prev = self._u_prev
        else:
            u_prev = as_array("u_prev", u_prev, shape=(self.n_inputs,))
        tx = self.transcription
        assert tx is not None  # a backend always comes with its transcription
        q, lo, hi = tx.step_data(xr, full, u_prev)
        # The data are this controller's own (validated x0 and reference,
        # constant rows checked at build), so the backend's per-step path
        # skips its validation.
        sol = self.backend.step(q, lo, hi, warm_start=self._warm)
        if self._accepted(sol, lo, hi):
            u = tx.controls(sol.z).copy()
            self._warm = tx.shifted(sol.z)
            used = None
        else:
            u, used = self._fall_back(xr, full, sol, lo, hi)
            self._warm = None
        self._last = u
        self._u_prev = u[: self.n_inputs].copy()
        return Plan(self, xr, u, status=sol.status, solution=sol, fallback=used)

    def _accepted(self, sol: QPSolution, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> bool:
        """Status accepted, and ``z`` satisfies every hard row and bound, each relative
        to its own bound: ``violation_i <= verify_tol * max(1, |bound_i|)``.

        Checked here on the data this controller produced (``lo``, ``hi``
        from the transcription, the QP's box), not on what the backend
        reports about itself.
        """
        ok = sol.status is Status.OPTIMAL or (
            self.accept_inaccurate and sol.status is Status.OPTIMAL_INACCURATE
        )
        if not ok or sol.constraints_ignored:
            return ok
        z, tol = sol.z, self.verify_tol
        if sol.primal_residual <= tol:
            # The backend base class measured the violation itself, on the
            # data passed (``lo``, ``hi`` and the QP's box), never the
            # solver's own report; max(1, |bound|) >= 1 makes an absolute
            # violation within tol pass every relative test below.
            return True
        if np.count_nonzero(np.isfinite(z)) != z.size:
            return False
        if self._verify_box is not None and not _within(z, *self._verify_box, tol):
            return False
        return self._verify_A is None or _within(self._verify_A.dot(z), lo, hi, tol)

    def _rejection(self, sol: QPSolution, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> str:
        """Why :meth:`_accepted` refused ``sol``, naming the bound and by how much."""
        head = f"backend {sol.backend!r} returned status {sol.status.value!r}"
        if not sol.found:
            return f"{head} with no solution ({sol.iterations} iterations)"
        if sol.status is Status.OPTIMAL_INACCURATE and not self.accept_inaccurate:
            return f"{head}, not accepted (accept_inaccurate=False)"
        z, tol = sol.z, self.verify_tol
        if not np.isfinite(z).all():
            return f"{head} with a non-finite solution"
        checks = []
        if self._verify_box is not None:
            checks.append(("variable", z, *self._verify_box))
        if self._verify_A is not None:
            checks.append(("constraint row", self._verify_A.dot(z), lo, hi))
        worst = (0.0, "")
        for what, v, lower, upper in checks:
            for side, excess, bound in (
                ("lower", lower - v, lower),
                ("upper", v - upper, upper),
            ):
                scaled = excess / np.maximum(1.0, np.abs(bound))
                scaled[~np.isfinite(bound)] = -np.inf
                i = int(np.argmax(scaled))
                if scaled[i] > worst[0]:
                    worst = (
                        float(scaled[i]),
                        f"{what} {i} is {v[i]:.6g} against its {side} bound {bound[i]:.6g} "
                        f"(off by {excess[i]:.3g}, allowed {tol * max(1.0, abs(bound[i])):.3g})",
                    )
        return f"{head} but its solution breaks a hard bound: {worst[1]}"

    def _fall_back(
        self,
        xr: NDArray[np.float64],
        full: bool,
        sol: QPSolution,
        lo: NDArray[np.float64],
        hi: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], str]:
        if self.fallback == "raise":
            raise SolverError(
                f"{self._rejection(sol, lo, hi)}; "
                "choose fallback='previous' or 'analytic' to keep a closed loop running"
            )
        m = self.n_inputs
        if self.fallback == "previous" and self._last is not None:
            u = np.concatenate([self._last[m:], self._last[-m:]])
            used = "previous"
        elif self.condensing_error is not None:
            raise SolverError(
                f"backend {sol.backend!r} returned status {sol.status.value!r} before any "
                "accepted plan, and there is no closed form to fall back on (the condensed "
                f"matrices could not be built: {self.condensing_error})"
            )
        else:
            u = (self._G if full else self._Gc).dot(xr)
            used = "analytic"
        if self._u_lo is not None:
            u = np.clip(u, self._u_lo, self._u_hi)
        if not np.all(np.isfinite(u)):
            raise SolverError(
                f"backend {sol.backend!r} failed ({sol.status.value!r}) and the {used!r} "
                "fallback is not finite either"
            )
        return u, used

    def xbar(self, x0: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]:
        """``x̄ = [x_0; r_1; ...; r_N]`` of Eq. (27), as a column (1-D) vector.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state.
        reference : array_like, shape (N + 1, q) or (q,)
            As in :meth:`solve`; ``r_0`` is dropped.

        Returns
        -------
        numpy.ndarray, shape (n + q N,)

        Raises
        ------
        DimensionError, NonFiniteError
            If an argument has the wrong shape or is not finite.
        """
        x0, r = self._inputs(x0, reference)
        return np.concatenate([x0, r[1:].ravel()])

    def gradient(self, x0: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]:
        """Linear term ``F^T x̄`` of the QP ``1/2 u~' H u~ + (F^T x̄)' u~`` (Eq. (27)).

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state.
        reference : array_like, shape (N + 1, q) or (q,)
            As in :meth:`solve`.

        Returns
        -------
        numpy.ndarray, shape (m N,)

        Raises
        ------
        DimensionError, NonFiniteError
            As :meth:`xbar`.
        SolverError
            If the condensed form could not be built (a sparse-only MPC).
        """
        if self.F is None:
            raise SolverError(
                f"no condensed form to take the gradient of: {self.condensing_error}"
            )
        return self.F.T @ self.xbar(x0, reference)


def _within(
    v: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64], tol: float
) -> bool:
    """``lo - v <= tol max(1, |lo|)`` and ``v - hi <= tol max(1, |hi|)`` elementwise.

    The common case costs three vector operations: when no entry is off by
    more than ``tol`` (the smallest tolerance any bound gets) all pass, and
    only entries beyond it are judged against their own bound.  An entry can
    violate one side only (``lo <= hi``); infinite bounds never fail.
    """
    below, above = lo - v, v - hi
    worst = np.maximum(below, above)
    over = worst > tol
    if not np.count_nonzero(over):
        return True
    bad = np.flatnonzero(over)
    bound = np.where(below[bad] >= above[bad], lo[bad], hi[bad])
    return bool((worst[bad] <= tol * np.maximum(1.0, np.abs(bound))).all())
