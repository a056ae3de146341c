"""Finite-horizon linear quadratic tracker, Eq. (19) (Section 4.2.1).

The paper uses it for the vertical motion of leader and followers
(Sections 5.1.2, 5.2.2) with the weights of Eqs. (46) and (49).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from solvers.validation import read_only

from .exceptions import SolverError
from .plan import LinearPlanner, Plan

if TYPE_CHECKING:
    import control as ct

__all__ = ["LQT"]


class LQT(LinearPlanner):
    """Linear quadratic tracker of Eq. (19) minimising the cost of Eq. (17).

    .. math::

        J = \\tfrac12 (y_N - r_N)^T P (y_N - r_N)
            + \\tfrac12 \\sum_{k=0}^{N-1} (y_k - r_k)^T Q (y_k - r_k) + u_k^T R u_k,
        \\qquad x_{k+1} = A x_k + B u_k, \\ y_k = C x_k.

    The gains of Eq. (19) are computed once, by the backward recursion

    .. math::

        S_N = C^T P C, \\quad
        K_k = (B^T S_{k+1} B + R)^{-1} B^T S_{k+1} A, \\quad
        K^v_k = (B^T S_{k+1} B + R)^{-1} B^T, \\quad
        S_k = A^T S_{k+1} (A - B K_k) + C^T Q C,

    and, since ``v_k`` and ``u_k = -K_k x_k + K^v_k v_{k+1}`` are linear in
    ``x_0`` and the reference, the whole recursion is also run once on
    matrices; :meth:`solve` is then one matrix-vector product.
    :meth:`solve_recursive` runs Eq. (19) step by step instead.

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
    P : array_like, shape (q, q)
        Terminal output weight, symmetric PSD.  Required: the paper gives it
        for every LQT (``P = Q``, Eqs. (46), (49)); for an LQR-equivalent
        terminal cost pass :func:`formctl.terminal.terminal_weight`.
    C : array_like, shape (q, n), optional
        Output matrix; defaults to ``sysd.C``.

    Attributes
    ----------
    K : numpy.ndarray, shape (N, m, n)
        Feedback gains ``K_0..K_{N-1}``.
    Kv : numpy.ndarray, shape (N, m, n)
        Feed-forward gains ``K^v_0..K^v_{N-1}``.
    S : numpy.ndarray, shape (N + 1, n, n)
        Riccati matrices ``S_0..S_N``.
    A, B, C, Q, R, P, horizon, A_pred, B_pred
        The validated problem; ``A_pred``, ``B_pred`` as in Eq. (23).

    Raises
    ------
    TypeError, ValueError, DimensionError, DefinitenessError
        On an invalid model, weight, output matrix or horizon.
    SolverError
        If some ``B^T S_{k+1} B + R`` is not numerically positive definite.

    Examples
    --------
    One step of ``x+ = x + u`` with unit weights: the optimum splits the
    error, ``u_0 = (r_1 - x_0) / 2``.

    >>> import control as ct
    >>> lqt = LQT(ct.ss(1, 1, 1, 0, dt=1), 1, 1, 1, P=1)
    >>> lqt.solve([0.0], [1.0]).first.round(12).tolist()
    [0.5]
    """

    def __init__(
        self,
        sysd: ct.StateSpace,
        Q: ArrayLike,
        R: ArrayLike,
        horizon: int,
        *,
        P: ArrayLike,
        C: ArrayLike | None = None,
    ) -> None:
        super().__init__(sysd, Q, R, horizon, C)
        self.P = self._check_terminal(P)
        self._riccati()
        self._linear_map()

    def _riccati(self) -> None:
        from scipy.linalg import cho_factor, cho_solve  # lazy: `import formctl` stays light

        A, B, C, R = self.A, self.B, self.C, self.R
        N, n, m = self.horizon, self.n_states, self.n_inputs
        CQC = C.T @ self.Q @ C
        S = np.empty((N + 1, n, n))
        K = np.empty((N, m, n))
        Kv = np.empty((N, m, n))
        S[N] = C.T @ self.P @ C
        for k in range(N - 1, -1, -1):
            M = B.T @ S[k + 1] @ B + R
            try:
                factor = cho_factor(M)
            except np.linalg.LinAlgError as exc:
                raise SolverError(
                    f"B' S_{k + 1} B + R of Eq. (19) is not numerically positive definite "
                    f"(condition number {np.linalg.cond(M):.3g})"
                ) from exc
            K[k] = cho_solve(factor, B.T @ S[k + 1] @ A)
            Kv[k] = cho_solve(factor, B.T)
            Sk = A.T @ S[k + 1] @ (A - B @ K[k]) + CQC
            # Exactly symmetric in exact arithmetic; keep it so in floating point.
            S[k] = 0.5 * (Sk + Sk.T)
        self.S, self.K, self.Kv = read_only(S), read_only(K), read_only(Kv)

    def _linear_map(self) -> None:
        """Run Eq. (19) on matrices: ``u_k = Ux_k x0 + Ur_k [r_0; ...; r_N]``."""
        A, B, C = self.A, self.B, self.C
        N, n, m, q = self.horizon, self.n_states, self.n_inputs, self.n_outputs
        width = q * (N + 1)
        # V[k] maps the stacked reference to v_k; v_0 is never used.
        V = np.zeros((N + 1, n, width))
        V[N][:, N * q :] = C.T @ self.P
        CQ = C.T @ self.Q
        for k in range(N - 1, 0, -1):
            V[k] = (A - B @ self.K[k]).T @ V[k + 1]
            V[k][:, k * q : (k + 1) * q] += CQ
        Gx = np.empty((m * N, n))
        Gr = np.empty((m * N, width))
        Xx, Xr = np.eye(n), np.zeros((n, width))
        for k in range(N):
            Ux = -self.K[k] @ Xx
            Ur = -self.K[k] @ Xr + self.Kv[k] @ V[k + 1]
            Gx[k * m : (k + 1) * m] = Ux
            Gr[k * m : (k + 1) * m] = Ur
            Xx, Xr = A @ Xx + B @ Ux, A @ Xr + B @ Ur
        self._set_gains(Gx, Gr)

    def solve_recursive(self, x0: ArrayLike, reference: ArrayLike) -> Plan:
        """Solve by running Eq. (19) step by step (backward ``v``, forward ``u``).

        Same arguments, result and errors as :meth:`solve`; slower (a Python
        loop over the horizon), kept as the literal form of Eq. (19).

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state ``x_0``.
        reference : array_like, shape (N + 1, q)
            Output reference ``r_0..r_N``.

        Returns
        -------
        Plan
            The optimal inputs ``u_0..u_{N-1}`` and their predicted states.

        Raises
        ------
        DimensionError, NonFiniteError
            If ``x0`` or ``reference`` has the wrong shape or non-finite values.
        """
        x0, r = self._inputs(x0, reference)
        A, B, C = self.A, self.B, self.C
        N, m = self.horizon, self.n_inputs
        v = np.empty((N + 1, self.n_states))
        v[N] = C.T @ self.P @ r[N]
        for k in range(N - 1, 0, -1):
            v[k] = (A - B @ self.K[k]).T @ v[k + 1] + C.T @ self.Q @ r[k]
        u = np.empty(m * N)
        x = x0
        for k in range(N):
            u[k * m : (k + 1) * m] = -self.K[k] @ x + self.Kv[k] @ v[k + 1]
            x = A @ x + B @ u[k * m : (k + 1) * m]
        return Plan(self, np.concatenate([x0, r.ravel()]), u)
