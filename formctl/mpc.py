"""Unconstrained condensed MPC, Eqs. (21)-(29) (Section 4.2.2).

The paper uses it for the horizontal motion of leader and followers
(Sections 5.1.1, 5.2.1) with the weights of Eqs. (45) and (48).  The QP data
``H`` and ``F`` are exposed so that constrained QP backends can reuse them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import block_diag, cho_factor, cho_solve

from .exceptions import SolverError
from .plan import LinearPlanner, _read_only
from .terminal import terminal_weight

__all__ = ["CondensedMPC"]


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

    def __init__(
        self, sysd: Any, Q: Any, R: Any, horizon: Any, *, P: Any = None, C: Any = None
    ) -> None:
        super().__init__(sysd, Q, R, horizon, C)
        if P is None:
            if not np.array_equal(self.C, np.eye(self.n_states)):
                raise ValueError(
                    "P=None takes P from the DARE on the states, which needs C = I; "
                    f"C has shape {self.C.shape} and is not the identity, so pass P explicitly"
                )
            P = terminal_weight(sysd, self.Q, self.R)
        self.P = self._check_terminal(P)
        self._condense()

    def _condense(self) -> None:
        C, Q, P, R = self.C, self.Q, self.P, self.R
        N, n = self.horizon, self.n_states
        Q1 = block_diag(*([C.T @ Q @ C] * (N - 1) + [C.T @ P @ C]))
        Q2 = block_diag(*([C.T @ Q] * (N - 1) + [C.T @ P]))
        Q1B = Q1 @ self.B_pred
        H = self.B_pred.T @ Q1B + block_diag(*([R] * N))
        H = 0.5 * (H + H.T)
        F = np.vstack([self.A_pred.T @ Q1B, -Q2.T @ self.B_pred])
        try:
            factor = cho_factor(H)
        except np.linalg.LinAlgError as exc:
            raise SolverError(
                "H = B~' Q1 B~ + R~ of Eq. (27) is not numerically positive definite "
                f"(condition number {np.linalg.cond(H):.3g})"
            ) from exc
        gain = -cho_solve(factor, F.T)  # -H^-1 F', shape (mN, n + qN)
        self.H, self.F = _read_only(H), _read_only(F)
        q = self.n_outputs
        Gr = np.zeros((gain.shape[0], q * (N + 1)))
        Gr[:, q:] = gain[:, n:]  # r_0 does not enter Eq. (27)
        self._set_gains(gain[:, :n], Gr)

    def xbar(self, x0: Any, reference: Any) -> np.ndarray:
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

    def gradient(self, x0: Any, reference: Any) -> np.ndarray:
        """Linear term ``F^T x̄`` of the QP ``1/2 u~' H u~ + (F^T x̄)' u~`` (Eq. (27)).

        Same arguments and errors as :meth:`xbar`; returns shape ``(m N,)``.
        """
        return self.F.T @ self.xbar(x0, reference)
