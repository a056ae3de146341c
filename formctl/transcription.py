"""Transcriptions of the constrained tracking MPC into a :class:`solvers.QP`.

Both build the QP **once** (the structure ``H``, ``A`` is constant) and then
produce, every step, only the data that depends on the initial state, the
reference and the previous input: ``q``, ``l``, ``u``.

- :class:`CondensedTranscription`: variables ``[u~; s]`` (controls and the
  slacks of soft constraints); the states are eliminated with the
  prediction matrices of eq. (23), so ``H`` is the dense Hessian of eq. (27).
  Small and dense: best for active-set solvers and short horizons.
- :class:`SparseTranscription`: variables ``[u~; x_1..x_N; s]`` with the
  dynamics as equality rows.  Larger but sparse and banded: its matrices
  grow linearly with the horizon instead of quadratically.  Measured here
  (``python benchmarks/bench_solvers.py --scaling``), OSQP per iteration is
  2-6x cheaper on it from N = 80 but needs 5-20x more iterations, so the
  condensed form is faster at every horizon up to 320; the sparse form is for
  horizons whose dense condensed matrices are too big to build or factor.

Rows are ordered: input-rate rows, then for each state constraint its rows
for ``k = 1..N`` (hard: one set; soft: an upper and a lower set), then, in
the sparse form, the dynamics rows.  Input boxes are variable bounds.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers import QP
from solvers.validation import as_array

from .constraints import Constraint, InputBox, InputRateBox, StateConstraint

if TYPE_CHECKING:
    from .mpc import CondensedMPC

__all__ = ["CondensedTranscription", "SparseTranscription", "Transcription"]


def _split(
    constraints: tuple[Constraint, ...],
) -> tuple[InputBox | None, InputRateBox | None, list[StateConstraint]]:
    box = next((c for c in constraints if isinstance(c, InputBox)), None)
    rate = next((c for c in constraints if isinstance(c, InputRateBox)), None)
    states = [c for c in constraints if isinstance(c, StateConstraint)]
    return box, rate, states


class Transcription:
    """Common part: variable layout, input bounds, rate rows and warm starts.

    Built once per controller (by :class:`formctl.CondensedMPC`, from its
    ``formulation``); the subclasses differ in their variables and rows.

    Parameters
    ----------
    mpc : CondensedMPC
        The controller whose model, weights, prediction matrices (eq. 23) and
        condensed ``H``, ``F`` (eq. 27) are transcribed; read, not copied.
    constraints : tuple of Constraint
        Validated constraints (:func:`formctl.constraints.validate_constraints`).

    Attributes
    ----------
    qp : solvers.QP
        The QP whose structure ``(H, A)`` is fixed; its data are replaced
        every step by :meth:`step_data`.
    n_controls : int
        Number of decision variables that are controls (``m N``).
    n_slack : int
        Number of slack variables of the soft state constraints.
    """

    #: Number of decision variables that are controls (``m N``).
    n_controls: int
    # Set by _build: the constant row bounds, and the rows that move with x0
    # (``None``: none) with the matrix they move by (l = l0 - Mx x0 there).
    _l0: NDArray[np.float64]
    _u0: NDArray[np.float64]
    _moving: slice | None
    _Mx: NDArray[np.float64] | None

    def __init__(self, mpc: CondensedMPC, constraints: tuple[Constraint, ...]) -> None:
        # The MPC already holds everything a transcription needs (model,
        # weights, prediction matrices, H and F): read it, do not copy it.
        self.model = mpc
        n, m = mpc.B.shape
        N = mpc.horizon
        self.n, self.m, self.N = n, m, N
        self.n_controls = m * N
        self.box, self.rate, self.states = _split(constraints)
        self.n_slack = sum(c.rows * N for c in self.states if c.soft)
        self.qp = self._build()
        self._prepare_step()

    # --- layout ------------------------------------------------------------
    def _n_state_vars(self) -> int:
        return 0

    def _slack_offset(self) -> int:
        return self.n_controls + self._n_state_vars()

    def _variable_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        nz = self._slack_offset() + self.n_slack
        lb, ub = np.full(nz, -np.inf), np.full(nz, np.inf)
        if self.box is not None:
            lb[: self.n_controls] = np.tile(self.box.lower, self.N)
            ub[: self.n_controls] = np.tile(self.box.upper, self.N)
        lb[self._slack_offset() :] = 0.0
        return lb, ub

    def _rate_rows(
        self, nz: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``u_k - u_{k-1}`` rows; bounds without the ``u_prev`` shift of row block 0."""
        m, N = self.m, self.N
        if self.rate is None:
            return np.zeros((0, nz)), np.zeros(0), np.zeros(0)
        D = np.zeros((m * N, nz))
        D[:, : m * N] = np.eye(m * N) - np.eye(m * N, k=-m)
        return D, np.tile(self.rate.lower, N), np.tile(self.rate.upper, N)

    def _slack_penalties(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        quad, lin = [], []
        for c in self.states:
            if c.soft:
                quad.append(np.full(c.rows * self.N, c.penalty))
                lin.append(np.full(c.rows * self.N, c.linear_penalty))
        if not quad:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(quad), np.concatenate(lin)

    def _state_rows(
        self, EX: list[NDArray[np.float64]], nz: int
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        list[tuple[slice, StateConstraint]],
    ]:
        """Rows for every state constraint, given ``EX[i]``: ``(I (x) E_i)`` times the
        map from the variables to ``x_1..x_N`` (without the ``x0`` part).

        Returns the rows, their constant bounds, and for each block of rows
        the slice and the matrix ``M`` such that the bounds shift by
        ``-M x0`` every step (``M`` = 0 where nothing depends on ``x0``).
        """
        rows, lo, hi, shifts = [], [], [], []
        r0 = 0
        slack = self._slack_offset()
        for c, ex in zip(self.states, EX, strict=True):
            p = c.rows * self.N
            lower, upper = np.tile(c.lower, self.N), np.tile(c.upper, self.N)
            if not c.soft:
                rows.append(ex)
                lo.append(lower)
                hi.append(upper)
                shifts.append((slice(r0, r0 + p), c))
                r0 += p
                continue
            S = np.zeros((p, nz))
            S[:, slack : slack + p] = np.eye(p)
            rows += [ex - S, ex + S]
            lo += [np.full(p, -np.inf), lower]
            hi += [upper, np.full(p, np.inf)]
            shifts.append((slice(r0, r0 + p), c))
            shifts.append((slice(r0 + p, r0 + 2 * p), c))
            slack += p
            r0 += 2 * p
        if not rows:
            return np.zeros((0, nz)), np.zeros(0), np.zeros(0), []
        return np.vstack(rows), np.concatenate(lo), np.concatenate(hi), shifts

    # --- per step ----------------------------------------------------------
    def _build(self) -> QP:
        raise NotImplementedError

    def _prepare_step(self) -> None:
        """Buffers of the per-step data, allocated once.

        ``l`` and ``u`` keep their constant entries from the build; a step
        rewrites only the rows that move: the state rows ``_moving`` shift by
        ``-_Mx x0`` and the first rate block by ``u_prev``.
        """
        self._q = np.empty(self.qp.n)
        self._l, self._u = self._l0.copy(), self._u0.copy()
        # The views a step reads and writes, cut once (a slice costs as much
        # as a small subtraction).
        moving, Mx = self._moving, self._Mx
        self._step_views = (
            None
            if moving is None or Mx is None
            else (Mx, self._l0[moving], self._u0[moving], self._l[moving], self._u[moving])
        )

    def data(
        self, x0: ArrayLike, reference: ArrayLike, u_prev: ArrayLike | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The QP data ``(q, l, u)`` of one step, validated as :meth:`CondensedMPC.solve` does.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state.
        reference : array_like, shape (N+1, q) or (q,)
            Output reference ``r_0..r_N``, or one constant reference.
        u_prev : array_like, shape (m,), optional
            Input applied at the previous period (the rate rows' ``u_{-1}``);
            ``None``: the rate rows bound ``u_0`` itself.

        Returns
        -------
        q, l, u : numpy.ndarray
            Gradient and row bounds of :attr:`qp` for this step, new arrays.
        """
        xr, full = self.model._stacked(x0, reference)
        prev = None if u_prev is None else as_array("u_prev", u_prev, shape=(self.m,))
        q, l, u = self.step_data(xr, full, prev)
        return q.copy(), l.copy(), u.copy()

    def step_data(
        self, xr: NDArray[np.float64], full: bool, u_prev: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`data` on the per-step path: ``(q, l, u)`` for ``xr = [x0; r]``.

        Parameters
        ----------
        xr : numpy.ndarray
            ``[x0; r]``, validated by the caller (:meth:`LinearPlanner._stacked`):
            the full reference ``r_0..r_N`` stacked when ``full``, one constant
            reference otherwise.
        full : bool
            Whether ``xr`` holds the full reference.
        u_prev : numpy.ndarray, shape (m,), optional
            As in :meth:`data`.

        Returns
        -------
        q, l, u : numpy.ndarray
            This transcription's buffers, overwritten by the next call.
        """
        q, l, u = self._q, self._l, self._u
        self._gradient(xr, full, q)
        views = self._step_views
        if views is not None:
            Mx, l0, u0, l_moving, u_moving = views
            shift = Mx.dot(xr[: self.n])
            np.subtract(l0, shift, out=l_moving)
            np.subtract(u0, shift, out=u_moving)
        if self.rate is not None:
            m = self.m
            if u_prev is None:  # no previous input: the rate rows bound u_0 itself
                l[:m], u[:m] = self._l0[:m], self._u0[:m]
            else:
                np.add(self._l0[:m], u_prev, out=l[:m])
                np.add(self._u0[:m], u_prev, out=u[:m])
        return q, l, u

    def _gradient(self, xr: NDArray[np.float64], full: bool, out: NDArray[np.float64]) -> None:
        """Write ``q`` for ``xr`` into ``out``."""
        raise NotImplementedError

    def controls(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """The stacked controls ``u~`` inside a solution.

        Parameters
        ----------
        z : numpy.ndarray, shape (n_z,)
            A solution of :attr:`qp`.

        Returns
        -------
        numpy.ndarray, shape (m N,)
            Its first ``m N`` entries, a view.
        """
        return z[: self.n_controls]

    def shifted(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Warm start for the next step.

        Parameters
        ----------
        z : numpy.ndarray, shape (n_z,)
            A solution of :attr:`qp`.

        Returns
        -------
        numpy.ndarray, shape (n_z,)
            A copy with every block of controls (and states) moved one step
            earlier, the last one repeated; the slacks as they were.
        """
        out = z.copy()
        m = self.m
        out[: self.n_controls - m] = z[m : self.n_controls]
        ns = self._n_state_vars()
        if ns:
            n, s0 = self.n, self.n_controls
            out[s0 : s0 + ns - n] = z[s0 + n : s0 + ns]
        return out


class CondensedTranscription(Transcription):
    """Variables ``[u~; s]``; ``H`` of eq. (27) plus the slack penalties.

    Parameters
    ----------
    mpc : CondensedMPC
        As for :class:`Transcription`.
    constraints : tuple of Constraint
        As for :class:`Transcription`.
    """

    def _build(self) -> QP:
        from scipy.linalg import block_diag  # lazy: `import formctl` stays light

        mdl = self.model
        nu = self.n_controls
        nz = nu + self.n_slack
        quad, lin = self._slack_penalties()
        H = block_diag(mdl.H, np.diag(quad)) if self.n_slack else mdl.H
        self._q_slack = lin
        lb, ub = self._variable_bounds()
        D, dlo, dhi = self._rate_rows(nz)
        EX: list[NDArray[np.float64]] = []
        for c in self.states:
            EN = np.kron(np.eye(self.N), c.matrix)
            ex = np.zeros((EN.shape[0], nz))
            ex[:, :nu] = EN @ mdl.B_pred
            EX.append(ex)
        S, slo, shi, shifts = self._state_rows(EX, nz)
        self._n_rate = D.shape[0]
        # Every state row moves with x0: row block sl of constraint c by
        # -(I (x) E_c) A~ x0, all of them stacked into one matrix.
        self._moving = slice(self._n_rate, self._n_rate + S.shape[0]) if shifts else None
        self._Mx = (
            np.vstack([np.kron(np.eye(self.N), c.matrix) @ mdl.A_pred for _, c in shifts])
            if shifts
            else None
        )
        A = np.vstack([D, S])
        self._l0, self._u0 = np.concatenate([dlo, slo]), np.concatenate([dhi, shi])
        # q = F' xbar of eq. (27) as one product on [x0; r]: the block of r_0
        # (not in xbar) is zero in the full form; the constant form sums the
        # blocks of r_1..r_N.  The slack rows hold their linear penalties.
        FT = mdl.F.T
        n, q_out, N = self.n, mdl.n_outputs, self.N
        self._F_full = np.ascontiguousarray(
            np.hstack([FT[:, :n], np.zeros((nu, q_out)), FT[:, n:]])
        )
        self._F_const = np.ascontiguousarray(
            np.hstack([FT[:, :n], FT[:, n:].reshape(nu, N, q_out).sum(axis=1)])
        )
        return QP(H, np.zeros(nz), A, self._l0, self._u0, lb, ub)

    def _prepare_step(self) -> None:
        super()._prepare_step()
        self._q[self.n_controls :] = self._q_slack
        self._q_controls = self._q[: self.n_controls]

    def _gradient(self, xr: NDArray[np.float64], full: bool, out: NDArray[np.float64]) -> None:
        np.dot(self._F_full if full else self._F_const, xr, out=self._q_controls)


class SparseTranscription(Transcription):
    """Variables ``[u~; x_1..x_N; s]`` with the dynamics as equality rows.

    Parameters
    ----------
    mpc : CondensedMPC
        As for :class:`Transcription`.
    constraints : tuple of Constraint
        As for :class:`Transcription`.
    """

    def _n_state_vars(self) -> int:
        return self.n * self.N

    def _build(self) -> QP:
        import scipy.sparse as sp
        from scipy.linalg import block_diag  # lazy: `import formctl` stays light

        mdl = self.model
        n, N = self.n, self.N
        nu, nx = self.n_controls, n * N
        nz = nu + nx + self.n_slack
        CQC, CPC = mdl.C.T @ mdl.Q @ mdl.C, mdl.C.T @ mdl.P @ mdl.C
        quad, lin = self._slack_penalties()
        H = block_diag(*([mdl.R] * N), *([CQC] * (N - 1)), CPC, np.diag(quad))
        self._q_slack = lin
        # q = [0; -C'Q r_1; ...; -C'P r_N; lin]: a fixed map from the reference.
        Qr = block_diag(*([mdl.C.T @ mdl.Q] * (N - 1)), mdl.C.T @ mdl.P)
        lb, ub = self._variable_bounds()
        D, dlo, dhi = self._rate_rows(nz)
        EX = []
        for c in self.states:
            ex = np.zeros((c.rows * N, nz))
            ex[:, nu : nu + nx] = np.kron(np.eye(N), c.matrix)
            EX.append(ex)
        S, slo, shi, _ = self._state_rows(EX, nz)
        # Dynamics: x_{k+1} - A x_k - B u_k = 0, the first row block = A x0.
        dyn = np.zeros((nx, nz))
        dyn[:, nu : nu + nx] = np.eye(nx) - np.kron(np.eye(N, k=-1), mdl.A)
        dyn[:, :nu] = -np.kron(np.eye(N), mdl.B)
        dyn0 = D.shape[0] + S.shape[0]
        A = np.vstack([D, S, dyn])
        self._l0 = np.concatenate([dlo, slo, np.zeros(nx)])
        self._u0 = np.concatenate([dhi, shi, np.zeros(nx)])
        # Only the first dynamics block moves with x0 (l = u = A x0 there).
        self._moving = slice(dyn0, dyn0 + n)
        self._Mx = -mdl.A
        # q = [0; -C'Q r_1; ...; -C'P r_N; lin]: a fixed (block-diagonal, so
        # sparse) map from r_1..r_N, or the sum of its blocks for a constant r.
        q_out = mdl.n_outputs
        self._Qr = sp.csr_matrix(-Qr)
        self._Qr_const = np.ascontiguousarray(-Qr.reshape(nx, N, q_out).sum(axis=1))
        return QP(H, np.zeros(nz), A, self._l0, self._u0, lb, ub)

    def _prepare_step(self) -> None:
        super()._prepare_step()
        nu, nx = self.n_controls, self.n * self.N
        self._q[:nu] = 0.0
        self._q[nu + nx :] = self._q_slack
        self._q_states = self._q[nu : nu + nx]

    def _gradient(self, xr: NDArray[np.float64], full: bool, out: NDArray[np.float64]) -> None:
        n, q_out = self.n, self.model.n_outputs
        if full:
            self._q_states[:] = self._Qr.dot(xr[n + q_out :])
        else:
            np.dot(self._Qr_const, xr[n:], out=self._q_states)
