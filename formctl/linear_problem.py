"""Any linear MPC problem: a model, a cost, box constraints and a closed-loop task.

The quadrotor's horizontal QP is one instance of the tracking MPC of eqs.
(16)-(29); :class:`LinearMPCProblem` states any other (a cart-pole, an
aircraft's pitch, a mass-spring chain), so that the solver comparison of
:mod:`sims.qpbench` can answer "which QP backend for *my* MPC?".  It builds
the same :class:`formctl.CondensedMPC` the strategies use, for any backend,
horizon and transcription.

Examples
--------
>>> import numpy as np
>>> p = LinearMPCProblem.from_continuous(
...     "double integrator",
...     [[0, 1], [0, 0]],
...     [[0], [1]],
...     0.1,
...     Q=[1, 1],
...     R=[0.1],
...     u_min=[-1],
...     u_max=[1],
...     x0=[1, 0],
...     steps=50,
...     horizon=10,
... )
>>> mpc = p.mpc("daqp")
>>> round(float(mpc.solve(p.x0, p.reference_rows(10)).first[0]), 9)
-1.0
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import (
    as_array,
    as_positive_definite,
    as_positive_int,
    as_positive_scalar,
    as_psd,
)

from .constraints import Constraint, InputBox, StateConstraint
from .mpc import CondensedMPC, MPCSettings
from .terminal import terminal_weight

if TYPE_CHECKING:
    import control as ct

__all__ = ["TERMINALS", "LinearMPCProblem"]

#: Terminal weight choices besides an explicit matrix.
TERMINALS = ("dare", "none")


def _weight(name: str, value: ArrayLike, n: int, *, positive: bool) -> NDArray[np.float64]:
    """A diagonal (length ``n``) or full ``n x n`` weight, by the solvers' validators."""
    arr = as_array(name, value)
    if arr.ndim == 1:
        if arr.shape != (n,):
            raise ValueError(f"{name} must have {n} diagonal entries, got {arr.shape[0]}")
        arr = np.diag(arr)
    return (as_positive_definite if positive else as_psd)(name, arr, n)


def _bounds(name: str, value: ArrayLike | None, n: int, default: float) -> NDArray[np.float64]:
    if value is None:
        return np.full(n, default)
    arr = as_array(name, value, shape=(n,), finite=False)
    if np.isnan(arr).any():
        raise ValueError(f"{name} must not hold NaN")
    return arr


@dataclass(frozen=True, eq=False)
class LinearMPCProblem:
    """A discrete linear MPC problem and the closed loop it is flown in.

    The tracking MPC of eqs. (16)-(29) for any model: every array is validated
    and stored as a float array (the attributes have the parameters' names).

    Parameters
    ----------
    name : str
        Label of the problem in reports.
    A, B : array_like, shape (n, n) and (n, m)
        Discrete model ``x+ = A x + B u``, sample time ``dt``.
    dt : float
        Sample time [s], > 0.
    Q : array_like, shape (n,) or (n, n)
        Stage state weight, PSD; a vector is its diagonal.
    R : array_like, shape (m,) or (m, m)
        Stage input weight, PD; a vector is its diagonal.
    terminal : {"dare", "none"} or array_like, shape (n, n), default "dare"
        Terminal weight ``P``: the DARE solution (the LQR cost-to-go), zero, or given (PSD).
    u_min, u_max : array_like, shape (m,), optional
        Input bounds (``-inf``/``inf`` or omitted: none).
    x_min, x_max : array_like, shape (n,), optional
        State bounds (``-inf``/``inf`` or omitted: none).
    soft : bool, default False
        State bounds slack-penalised (:class:`formctl.constraints.StateConstraint`).
    x0 : array_like, shape (n,), optional
        Initial state of the closed loop; zero by default.
    reference : array_like, shape (n,), optional
        Constant state reference; zero by default.
    steps : int, default 100
        Closed-loop steps, >= 1.
    horizon : int, default 20
        Default horizon ``N``, >= 1.
    noise : float, default 0.0
        1-sigma of additive Gaussian state noise per step on the plant (0: none).
    soft_penalty : float, optional
        Linear penalty of the soft state bounds, > 0; default from
        :meth:`default_soft_penalty`.

    Raises
    ------
    ValueError, TypeError
        On shapes that do not match, non-(semi)definite weights, ``min > max``.
    """

    name: str
    # Given as array_like, stored as float arrays by __post_init__.
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    dt: float
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    terminal: str | ArrayLike = "dare"
    # Any: given as array_like or None, stored as a float array by __post_init__; a
    # dataclass field has one type for both, and readers need the array's.
    u_min: Any = None
    u_max: Any = None
    x_min: Any = None
    x_max: Any = None
    soft: bool = False
    x0: Any = None
    reference: Any = None
    steps: int = 100
    horizon: int = 20
    noise: float = 0.0
    soft_penalty: float | None = None
    _P: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        A = as_array("A", self.A, ndim=2)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {A.shape}")
        B = as_array("B", self.B, ndim=2)
        if B.shape[0] != n:
            raise ValueError(f"B must have {n} rows (A is {n} x {n}), got shape {B.shape}")
        m = B.shape[1]
        s = object.__setattr__
        s(self, "A", A)
        s(self, "B", B)
        s(self, "dt", as_positive_scalar("dt", self.dt))
        s(self, "Q", _weight("Q", self.Q, n, positive=False))
        s(self, "R", _weight("R", self.R, m, positive=True))
        for name, size, default in (
            ("u_min", m, -np.inf),
            ("u_max", m, np.inf),
            ("x_min", n, -np.inf),
            ("x_max", n, np.inf),
        ):
            s(self, name, _bounds(name, getattr(self, name), size, default))
        for lo, hi in (("u_min", "u_max"), ("x_min", "x_max")):
            bad = np.flatnonzero(getattr(self, lo) > getattr(self, hi))
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    f"{lo}[{i}] must be <= {hi}[{i}], got {getattr(self, lo)[i]} > "
                    f"{getattr(self, hi)[i]}"
                )
        if not isinstance(self.soft, bool):
            raise TypeError(f"soft must be true or false, got {type(self.soft).__name__}")
        s(self, "x0", np.zeros(n) if self.x0 is None else as_array("x0", self.x0, shape=(n,)))
        ref = np.zeros(n) if self.reference is None else self.reference
        s(self, "reference", as_array("reference", ref, shape=(n,)))
        s(self, "steps", as_positive_int("steps", self.steps))
        s(self, "horizon", as_positive_int("horizon", self.horizon))
        s(self, "noise", as_positive_scalar("noise", self.noise, allow_zero=True))
        if self.soft_penalty is not None:
            s(self, "soft_penalty", as_positive_scalar("soft_penalty", self.soft_penalty))
        s(self, "_P", self._terminal(n))

    def _terminal(self, n: int) -> NDArray[np.float64]:
        t = self.terminal
        if isinstance(t, str):
            if t not in TERMINALS:
                raise ValueError(f"terminal must be one of {TERMINALS} or a matrix, got {t!r}")
            if t == "none":
                return np.zeros((n, n))
            return terminal_weight(self.model, self.Q, self.R)
        return _weight("terminal", t, n, positive=False)

    @classmethod
    def from_continuous(
        cls,
        name: str,
        A: ArrayLike,
        B: ArrayLike,
        dt: float,
        **kwargs: Any,  # Any: the other fields of the class, of their several types
    ) -> LinearMPCProblem:
        """The problem of a continuous model discretised with python-control's ``c2d`` (ZOH).

        Parameters
        ----------
        name : str
            Label of the problem in reports.
        A, B : array_like, shape (n, n) and (n, m)
            Continuous model ``x' = A x + B u``.
        dt : float
            Sample time [s] of the discretisation, > 0.
        **kwargs
            The other parameters of the class (``Q``, ``R``, bounds, ...).

        Returns
        -------
        LinearMPCProblem
            The problem of the discretised model.
        """
        import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

        A = as_array("A", A, ndim=2)
        B = as_array("B", B, ndim=2)
        dt = as_positive_scalar("dt", dt)
        sysd = ct.c2d(ct.ss(A, B, np.eye(A.shape[0]), np.zeros((A.shape[0], B.shape[1]))), dt)
        return cls(name, np.asarray(sysd.A), np.asarray(sysd.B), dt, **kwargs)

    # --- what a comparison needs ---------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return int(self.B.shape[1])

    @property
    def model(self) -> ct.StateSpace:
        """The discrete model as a python-control system (``C = I``)."""
        import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

        n, m = self.n_states, self.n_inputs
        return ct.ss(self.A, self.B, np.eye(n), np.zeros((n, m)), self.dt)

    @property
    def P(self) -> NDArray[np.float64]:
        """The terminal weight (a copy)."""
        return self._P.copy()

    @property
    def has_constraints(self) -> bool:
        """True when any input or state bound is finite."""
        return bool(
            np.isfinite(self.u_min).any()
            or np.isfinite(self.u_max).any()
            or np.isfinite(self.x_min).any()
            or np.isfinite(self.x_max).any()
        )

    def default_soft_penalty(self) -> float:
        """Penalty of the soft state bounds: 10x the largest weight of ``Q``, ``P``, at least 10.

        The slack of a soft bound costs ``rho s + rho s^2 / 2`` per step.  The
        linear part makes the penalty exact (the soft problem's solution is
        the hard one's wherever that is feasible) once ``rho`` exceeds the
        bound's Lagrange multiplier, the price of the bound in units of the
        cost, so ``rho`` scales with the weights.  Measured on
        ``examples/cartpole.toml`` (soft velocity bound, ``formctl compare
        --horizons 10,20,40``, 100 closed-loop steps warm and cold): every
        penalty from 1 to 1e5 is exact (DAQP's soft and hard controls agree to
        1e-15); with this rule (5219 there) all 14 backends solve every step at
        N = 10 and 20, while 10x ``Q`` alone (100) loses OSQP 4 steps at
        N = 20 (solutions off their bounds by more than ``verify_tol``).  At
        N = 40 the condensed ``H`` is too ill-conditioned for the first-order
        solvers with any penalty (hard bounds too; ``--formulation sparse``).
        ``tests/test_linear_problem.py`` checks exactness and every backend.

        Returns
        -------
        float
            ``10 max(|Q|, |P|, 1)``, elementwise maxima.
        """
        scale = max(float(np.abs(self.Q).max()), float(np.abs(self._P).max()), 1.0)
        return 10.0 * scale

    def constraints(self) -> list[Constraint]:
        """The :mod:`formctl.constraints` objects of the box bounds.

        Returns
        -------
        list of Constraint
            An :class:`~formctl.constraints.InputBox` if an input bound is
            finite, a :class:`~formctl.constraints.StateConstraint` on the
            states with a finite bound (soft if :attr:`soft`).
        """
        out: list[Constraint] = []
        if np.isfinite(self.u_min).any() or np.isfinite(self.u_max).any():
            out.append(InputBox(self.u_min, self.u_max))
        rows = np.flatnonzero(np.isfinite(self.x_min) | np.isfinite(self.x_max))
        if rows.size:
            E = np.eye(self.n_states)[rows]
            kwargs: dict[str, Any] = {}
            if self.soft:
                rho = self.soft_penalty or self.default_soft_penalty()
                kwargs = {"soft": True, "penalty": rho, "linear_penalty": rho}
            out.append(StateConstraint(E, self.x_min[rows], self.x_max[rows], **kwargs))
        return out

    def mpc(
        self,
        solver: str = "analytic",
        horizon: int | None = None,
        *,
        formulation: str = "condensed",
        # Any: each backend's settings have their own types (solvers.check_settings).
        solver_settings: dict[str, Any] | None = None,
        fallback: str = "raise",
    ) -> CondensedMPC:
        """The :class:`formctl.CondensedMPC` of this problem for ``solver``.

        The analytic backend gets no constraints (the unconstrained closed form
        of eq. 29, the paper's); every other backend gets all of them.

        Parameters
        ----------
        solver : str, default "analytic"
            A backend name of :func:`solvers.available`.
        horizon : int, optional
            Horizon ``N``; :attr:`horizon` by default.
        formulation : {"condensed", "sparse"}, default "condensed"
            QP transcription (:mod:`formctl.transcription`).
        solver_settings : dict, optional
            The backend's settings (:func:`solvers.check_settings`).
        fallback : str, default "raise"
            What the controller does when a solve fails (:class:`formctl.CondensedMPC`).

        Returns
        -------
        CondensedMPC
            The controller, with this problem's model, weights and ``P``.
        """
        constraints = [] if solver == "analytic" else self.constraints()
        return CondensedMPC(
            self.model,
            self.Q,
            self.R,
            self.horizon if horizon is None else horizon,
            P=self._P,
            constraints=constraints,
            settings=MPCSettings(
                solver=solver,
                formulation=formulation,
                solver_settings=solver_settings or {},
                fallback=fallback,
            ),
        )

    def reference_rows(self, horizon: int | None = None) -> NDArray[np.float64]:
        """The constant reference over a horizon.

        Parameters
        ----------
        horizon : int, optional
            Horizon ``N``; :attr:`horizon` by default.

        Returns
        -------
        numpy.ndarray, shape (N + 1, n)
            :attr:`reference` in every row.
        """
        n = self.horizon if horizon is None else horizon
        return np.tile(self.reference, (n + 1, 1))

    def step(
        self,
        x: NDArray[np.float64],
        u: NDArray[np.float64],
        rng: np.random.Generator | None = None,
    ) -> NDArray[np.float64]:
        """The plant: ``A x + B u`` plus the state noise (drawn from ``rng``).

        Parameters
        ----------
        x : numpy.ndarray, shape (n,)
            State.
        u : numpy.ndarray, shape (m,)
            Input applied over the step.
        rng : numpy.random.Generator, optional
            Source of the noise; without it (or with ``noise == 0``) the step
            is noiseless.

        Returns
        -------
        numpy.ndarray, shape (n,)
            The next state.
        """
        out = self.A @ x + self.B @ u
        if self.noise and rng is not None:
            out = out + self.noise * rng.standard_normal(self.n_states)
        return out
