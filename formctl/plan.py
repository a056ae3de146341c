"""Finite-horizon plans and the linear planners that produce them.

The tracking problem of Section 4.2 (Eqs. (16)-(17)) has an optimum that is
linear in the initial state ``x_0`` and the reference ``r_0..r_N``.  Both
solvers of the paper, the linear quadratic tracker of Eq. (19)
(:class:`formctl.lqt.LQT`) and the condensed QP of Eq. (29)
(:class:`formctl.mpc.CondensedMPC`), therefore reduce to one gain matrix
computed at construction; :class:`LinearPlanner` holds that gain and does the
per-step work (a single matrix-vector product), and :class:`Plan` is what a
solve returns.
"""

from __future__ import annotations

from math import isfinite
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers import QPSolution, Status
from solvers.validation import (
    as_array,
    as_matrix,
    as_positive_definite,
    as_positive_int,
    as_psd,
    read_only,
)

from .exceptions import DimensionError, NonFiniteError

if TYPE_CHECKING:
    import control as ct

__all__ = ["LinearPlanner", "Plan", "prediction_matrices", "system_matrices"]


def system_matrices(
    sysd: ct.StateSpace,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B, C, D)`` of a discrete-time state-space model, Eq. (16).

    Parameters
    ----------
    sysd : control.StateSpace
        Discrete-time model (``sysd.dt`` a positive sample time or ``True``).

    Returns
    -------
    A, B, C, D : numpy.ndarray
        Float copies of the model matrices.

    Raises
    ------
    TypeError
        If ``sysd`` is not a :class:`control.StateSpace`.
    ValueError
        If ``sysd`` is not discrete-time, or has no state or no input.
    """
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    if not isinstance(sysd, ct.StateSpace):
        raise TypeError(f"sysd must be a control.StateSpace, got {type(sysd).__name__}")
    if not ct.isdtime(sysd, strict=True):
        raise ValueError(
            f"sysd must be discrete-time (sysd.dt > 0 or True), got dt={sysd.dt}; "
            "use formctl.discretization.discretize"
        )
    if sysd.nstates == 0 or sysd.ninputs == 0:
        raise ValueError(
            f"sysd must have at least one state and one input, got {sysd.nstates} states "
            f"and {sysd.ninputs} inputs"
        )
    A = as_matrix("sysd.A", sysd.A).copy()
    B = as_matrix("sysd.B", sysd.B).copy()
    C = as_matrix("sysd.C", sysd.C).copy()
    D = as_matrix("sysd.D", sysd.D).copy()
    return A, B, C, D


def prediction_matrices(
    A: ArrayLike, B: ArrayLike, horizon: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The prediction matrices ``A~`` and ``B~`` of Eq. (23).

    .. math::

        \\tilde x = [x_1; \\dots; x_N] = \\tilde A x_0 + \\tilde B \\tilde u,
        \\quad \\tilde A = [A; A^2; \\dots; A^N], \\quad
        \\tilde B_{ij} = A^{i-j} B \\ (j \\le i), \\ 0 \\ (j > i).

    Parameters
    ----------
    A : numpy.ndarray, shape (n, n)
        Discrete system matrix.
    B : numpy.ndarray, shape (n, m)
        Discrete input matrix.
    horizon : int
        Prediction horizon ``N >= 1`` [steps].

    Returns
    -------
    A_pred : numpy.ndarray, shape (n N, n)
    B_pred : numpy.ndarray, shape (n N, m N)

    Raises
    ------
    DimensionError
        If ``A`` is not square or ``B`` has a different number of rows.
    ValueError, TypeError
        If ``horizon`` is not an integer >= 1.

    Examples
    --------
    >>> import numpy as np
    >>> Ap, Bp = prediction_matrices(np.array([[2.0]]), np.array([[1.0]]), 3)
    >>> Ap.ravel().tolist(), Bp.tolist()
    ([2.0, 4.0, 8.0], [[1.0, 0.0, 0.0], [2.0, 1.0, 0.0], [4.0, 2.0, 1.0]])
    """
    A = as_matrix("A", A)
    n = A.shape[0]
    if A.shape != (n, n):
        raise DimensionError(f"A must be a square matrix, got shape {A.shape}")
    B = as_matrix("B", B, (n, None))
    N = as_positive_int("horizon", horizon)
    m = B.shape[1]
    powers = [np.eye(n)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    A_pred = np.vstack(powers[1:])
    impulse = [Ak @ B for Ak in powers[:N]]  # A^k B, k = 0..N-1
    B_pred = np.zeros((n * N, m * N))
    for i in range(N):
        for j in range(i + 1):
            B_pred[i * n : (i + 1) * n, j * m : (j + 1) * m] = impulse[i - j]
    return A_pred, B_pred


def _check_finite(xr: NDArray[np.float64]) -> None:
    """Raise NonFiniteError unless the stacked ``[x0; r]`` is finite."""
    # One dot product tells whether xr is finite: a NaN stays NaN and an inf
    # squares to +inf without the invalid-operation warning that 0 * inf in
    # the gain product would raise.
    if not isfinite(xr.dot(xr)):
        raise _not_finite()


def _not_finite() -> NonFiniteError:
    """The error of a non-finite ``[x0; r]``."""
    return NonFiniteError(
        "x0 and reference must be finite, got NaN or inf entries (or values so large "
        "that their squares overflow)"
    )


class Plan:
    """The optimal control sequence over the horizon and its predicted states.

    Returned by :meth:`LinearPlanner.solve`; read-only.  The predicted states
    are computed on first access of :attr:`states` (Eq. (23)), so that a
    receding-horizon loop that only applies :attr:`first` pays nothing for them.

    Parameters
    ----------
    planner : LinearPlanner
        The planner that solved it (its model predicts the states).
    xr : numpy.ndarray
        The stacked ``[x0; r]`` it was solved for (the planner's own copy).
    u : numpy.ndarray, shape (m N,)
        The stacked controls.
    status : solvers.Status, default OPTIMAL
        The QP solve's status (``OPTIMAL`` for the closed forms).
    solution : solvers.QPSolution, optional
        The backend's solution (``None`` for the closed forms).
    fallback : str, optional
        The fallback that produced ``u`` (``"previous"``, ``"analytic"``).
    """

    __slots__ = ("_planner", "_states", "_u", "_xr", "fallback", "solution", "status")

    def __init__(
        self,
        planner: LinearPlanner,
        xr: NDArray[np.float64],
        u: NDArray[np.float64],
        status: Status = Status.OPTIMAL,
        solution: QPSolution | None = None,
        fallback: str | None = None,
    ) -> None:
        # xr is the planner's private copy of [x0; reference], u the stacked controls.
        self._planner = planner
        self._xr = xr
        self._u = u
        self._states: NDArray[np.float64] | None = None
        #: Status of the QP solve (``OPTIMAL`` for the closed-form solutions).
        self.status = status
        #: The backend's :class:`solvers.QPSolution`, ``None`` for closed forms.
        self.solution = solution
        #: ``None``, or the fallback that produced :attr:`controls` because the
        #: backend did not return an accepted solution (``"previous"``,
        #: ``"analytic"``).
        self.fallback = fallback

    @property
    def controls(self) -> NDArray[np.float64]:
        """Controls ``u_0..u_{N-1}``, shape ``(N, m)`` (read-only view)."""
        return read_only(self._u.reshape(self._planner.horizon, -1))

    @property
    def first(self) -> NDArray[np.float64]:
        """The control applied in a receding-horizon loop, ``u_0``, shape ``(m,)``."""
        return read_only(self._u[: self._planner.n_inputs])

    @property
    def states(self) -> NDArray[np.float64]:
        """Predicted states ``x_0..x_N`` under :attr:`controls`, shape ``(N + 1, n)``."""
        if self._states is None:
            planner = self._planner
            self._states = read_only(planner._predict(self._xr[: planner.n_states], self._u))
        return self._states

    def __repr__(self) -> str:
        p = self._planner
        return f"Plan(horizon={p.horizon}, n_states={p.n_states}, n_inputs={p.n_inputs})"


class LinearPlanner:
    """Common part of the tracking solvers of Eqs. (19) and (29).

    Validates the problem of Eqs. (16)-(18) and, once a subclass has supplied
    the gains of the linear optimum ``u~ = G_x x_0 + G_r [r_0; ...; r_N]``,
    solves it with one matrix-vector product per call.

    Parameters
    ----------
    sysd : control.StateSpace
        Discrete-time model of Eq. (16) (``n`` states, ``m`` inputs).
    Q : array_like, shape (q, q)
        Output weight of the stage cost, symmetric PSD, Eq. (18).
    R : array_like, shape (m, m)
        Input weight, symmetric PD, Eq. (18); a scalar is accepted for ``m = 1``.
    horizon : int
        ``N >= 1`` [steps].
    C : array_like, shape (q, n), optional
        Output matrix of Eq. (16); defaults to ``sysd.C``.

    Raises
    ------
    TypeError, ValueError, DimensionError, DefinitenessError
        On an invalid model, weight, output matrix or horizon; the message
        names the argument.
    """

    def __init__(
        self,
        sysd: ct.StateSpace,
        Q: ArrayLike,
        R: ArrayLike,
        horizon: int,
        C: ArrayLike | None = None,
    ) -> None:
        A, B, C_sys, D = system_matrices(sysd)
        n, m = B.shape
        if C is None:
            if np.any(D != 0):
                raise ValueError(
                    "sysd has a non-zero feedthrough D, but Eq. (16) has y = C x; "
                    "pass the output matrix C explicitly"
                )
            C = C_sys
        C = as_matrix("C", C, (None, n))
        q = C.shape[0]
        if q == 0:
            raise DimensionError(f"C must have at least one row, got shape {C.shape}")
        self.A = read_only(A)
        self.B = read_only(B)
        self.C = read_only(C.copy())
        self.Q = read_only(as_psd("Q", Q, q))
        self.R = read_only(as_positive_definite("R", R, m))
        self.horizon = as_positive_int("horizon", horizon)
        self.n_states, self.n_inputs, self.n_outputs = n, m, q
        A_pred, B_pred = prediction_matrices(A, B, self.horizon)
        self.A_pred = read_only(A_pred)
        self.B_pred = read_only(B_pred)
        self._x0_shape = (n,)
        self._r_shape = (self.horizon + 1, q)
        self._rc_shape = (q,)
        # Lengths of [x0; r_0..r_N] and of [x0; r] (one constant reference).
        self._len_full = n + q * (self.horizon + 1)
        self._len_const = n + q

    def _check_terminal(self, P: ArrayLike) -> NDArray[np.float64]:
        return read_only(as_psd("P", P, self.n_outputs))

    def _set_gains(self, Gx: NDArray[np.float64], Gr: NDArray[np.float64]) -> None:
        """Store ``u~ = Gx x0 + Gr [r_0; ...; r_N]`` as the gains the solve uses."""
        q, N = self.n_outputs, self.horizon
        mN = self.n_inputs * N
        # One matrix on [x0; r_0..r_N] (a time-varying reference) and one on
        # [x0; r] (a constant one, the blocks of Gr summed) keep solve at a
        # single product.  r_0's zero block stays in so that a NaN there is seen.
        self._G = read_only(np.ascontiguousarray(np.hstack([Gx, Gr])))
        Gc = Gr.reshape(mN, N + 1, q).sum(axis=1)
        self._Gc = read_only(np.ascontiguousarray(np.hstack([Gx, Gc])))
        # The first control's rows, transposed for (k, n + q (N+1)) @ (., m).
        self._first_t = read_only(self._G[: self.n_inputs].T.copy())

    def solve(self, x0: ArrayLike, reference: ArrayLike) -> Plan:
        """Minimise the tracking cost of Eq. (17) from ``x0``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state.
        reference : array_like, shape (N + 1, q) or (q,)
            Output references ``r_0..r_N`` row by row, or one constant
            reference for every step.  ``r_0`` only adds a constant to the
            cost (Eq. (24)), so it does not change the optimum; it is still
            checked for finiteness.

        Returns
        -------
        Plan
            Controls ``(N, m)``, predicted states ``(N + 1, n)`` and ``first``.

        Raises
        ------
        DimensionError
            If ``x0`` or ``reference`` has the wrong shape.
        NonFiniteError
            If ``x0`` or ``reference`` holds NaN or inf.
        TypeError
            If they are not real numeric data.
        """
        xr, full = self._stacked(x0, reference)
        return Plan(self, xr, (self._G if full else self._Gc).dot(xr))

    def _stacked(self, x0: ArrayLike, reference: ArrayLike) -> tuple[NDArray[np.float64], bool]:
        """``xr = [x0; r]`` in a new buffer, validated, and whether ``r`` is the full
        reference ``r_0..r_N`` (else one constant row); the errors of :meth:`solve`."""
        try:
            x0 = np.asarray(x0, dtype=float)
            r = np.asarray(reference, dtype=float)
        except (TypeError, ValueError):
            as_array("x0", x0, finite=False)
            as_array("reference", reference, finite=False)
            raise
        if x0.shape != self._x0_shape:
            raise DimensionError(f"x0 must have shape ({self.n_states},), got shape {x0.shape}")
        n = self.n_states
        full = r.shape == self._r_shape
        if full:
            xr = np.empty(self._len_full)
            xr[n:] = r.ravel()
        elif r.shape == self._rc_shape:
            xr = np.empty(self._len_const)
            xr[n:] = r
        else:
            raise DimensionError(self._reference_message(r.shape))
        xr[:n] = x0
        _check_finite(xr)
        return xr, full

    def solve_stacked(self, xr: NDArray[np.float64]) -> Plan:
        """:meth:`solve` on ``xr = [x0; r_0; ...; r_N]``, shape ``(n + q (N + 1),)``.

        For a caller that builds the stacked vector itself as a new float
        array (:func:`formctl.horizontal_mpc.solve_horizontal` turns state and
        reference into the yaw frame in one product): the plan keeps ``xr``.
        Only its shape and finiteness are checked.

        Parameters
        ----------
        xr : numpy.ndarray, shape (n + q (N + 1),)
            The stacked initial state and reference.

        Returns
        -------
        Plan

        Raises
        ------
        DimensionError, NonFiniteError
            As :meth:`solve`.
        """
        if xr.shape != (self._len_full,):
            raise DimensionError(
                f"xr must have shape ({self._len_full},) ([x0; r_0..r_N]), got shape {xr.shape}"
            )
        _check_finite(xr)
        return Plan(self, xr, self._G.dot(xr))

    @property
    def first_gain(self) -> NDArray[np.float64]:
        """The first control's gain ``(m, n + q (N + 1))`` on ``[x0; r_0..r_N]`` (read-only):
        ``u_0 = first_gain @ [x0; r]``, the first ``m`` rows of eq. (29)'s (or eq. (19)'s)
        unconstrained optimum."""
        return self._G[: self.n_inputs]

    def first_controls(
        self, xr: NDArray[np.float64], *, gain: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """The first controls ``u_0`` of the unconstrained optimum of many problems at once.

        One product of the stacked rows with the first ``m`` rows of the gain
        (``u~ = G [x0; r_0..r_N]``): the closed form of Eq. (29) (or of the
        LQT, Eq. (19)) for ``k`` vehicles of this design, e.g. every follower
        of a formation in one step.  For a :class:`formctl.mpc.CondensedMPC`
        with constraints this is still the *unconstrained* optimum (what the
        paper's controller would command).

        Parameters
        ----------
        xr : numpy.ndarray, shape (k, n + q (N + 1))
            Rows ``[x0; r_0; ...; r_N]``, each a vehicle's initial state and
            reference (``r_0`` does not change the optimum but is checked).
        gain : numpy.ndarray, shape (n + q (N + 1), p), optional
            Another linear map of the same rows to apply instead of
            :attr:`first_gain` transposed (e.g. one composed with a change of
            frame, :func:`formctl.horizontal_mpc.solve_horizontal`); the rows are
            checked alike.

        Returns
        -------
        numpy.ndarray, shape (k, m) (or (k, p))
            A new array.

        Raises
        ------
        DimensionError
            If ``xr`` is not a float array of that shape.
        NonFiniteError
            If ``xr`` holds NaN or inf.
        """
        if type(xr) is not np.ndarray or xr.ndim != 2 or xr.shape[1] != self._len_full:
            raise DimensionError(
                f"xr must be a float array of shape (k, {self._len_full}) "
                f"([x0; r_0..r_N] rows), got {type(xr).__name__} of shape {np.shape(xr)}"
            )
        out = xr @ (self._first_t if gain is None else gain)
        # A NaN or inf entry of a row makes every output of its row NaN or inf (no
        # gain entry skips it: NaN * 0 is NaN): one sum of the small result tells.
        if not isfinite(float(out.sum())):
            raise _not_finite()
        return out

    def _reference_message(self, shape: tuple[int, ...]) -> str:
        N, q = self.horizon, self.n_outputs
        return (
            f"reference must have shape ({N + 1}, {q}) (rows r_0..r_N) or ({q},) "
            f"(constant), got shape {shape}"
        )

    def _inputs(
        self, x0: ArrayLike, reference: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Validated ``x0`` and the full reference ``(N + 1, q)`` (slow path)."""
        x0 = as_array("x0", x0, shape=self._x0_shape)
        r = as_array("reference", reference)
        if r.shape == self._rc_shape:
            r = np.broadcast_to(r, self._r_shape)
        elif r.shape != self._r_shape:
            raise DimensionError(self._reference_message(r.shape))
        return x0, np.array(r)

    def predict(self, x0: ArrayLike, controls: ArrayLike) -> NDArray[np.float64]:
        """States ``x_0..x_N`` of Eq. (21) under a given control sequence.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state.
        controls : array_like, shape (N, m)
            Controls ``u_0..u_{N-1}``.

        Returns
        -------
        numpy.ndarray, shape (N + 1, n)

        Raises
        ------
        DimensionError, NonFiniteError
            If an argument has the wrong shape or is not finite.
        """
        x0 = as_array("x0", x0, shape=self._x0_shape)
        u = as_array("controls", controls, shape=(self.horizon, self.n_inputs))
        return self._predict(x0, u.ravel())

    def _predict(self, x0: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        states = np.empty((self.horizon + 1, self.n_states))
        states[0] = x0
        states[1:] = (self.A_pred.dot(x0) + self.B_pred.dot(u)).reshape(self.horizon, -1)
        return states
