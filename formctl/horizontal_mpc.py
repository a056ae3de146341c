"""The horizontal MPC of ``k`` vehicles, each solved in its yaw frame (eqs. 29, 43-44).

The models of eqs. (13)/(44) hold in a vehicle's yaw frame
(:mod:`formctl.yawframe`); the strategies keep states and references
inertial, so :func:`solve_horizontal` turns them into each vehicle's frame
for the MPC and returns the first controls as body moments.  The closed
form of eq. (29) takes every vehicle of a design in one product, the turn
moved past its gain; a QP backend solves each vehicle's QP with its own
warm start.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .mpc import CondensedMPC
from .plan import Plan
from .yawframe import to_inertial, to_yaw_frame

__all__ = ["HorizontalSolve", "solve_horizontal"]


@dataclass(frozen=True)
class HorizontalSolve:
    """The horizontal MPC solves of ``k`` vehicles in their yaw frames (:func:`solve_horizontal`).

    Parameters
    ----------
    first : numpy.ndarray, shape (k, 2)
        Each vehicle's first control ``[M~theta, M~phi]`` of the body axes (the
        MPC's ``u_0`` in its yaw frame, eq. 43 units).
    stacked : numpy.ndarray, shape (k, 8 + 8 (N+1))
        The stacked ``[x0; r_0..r_N]`` of each vehicle, inertial.
    psi : numpy.ndarray, shape (k,)
        The yaws [rad] of their frames.
    solve_time : float
        Wall time of the MPC solves [s], all vehicles.
    plans : tuple of Plan or None
        The plans, one per vehicle: always with a QP backend (each vehicle's
        own solve), for the closed form only when asked for (``plans=True``).
    analytic : numpy.ndarray or None, shape (k, 2)
        The closed-form first controls of eq. (29) at the same states and
        references (body axes), when asked for.
    """

    first: NDArray[np.float64]
    stacked: NDArray[np.float64]
    psi: NDArray[np.float64]
    solve_time: float
    plans: tuple[Plan, ...] | None = None
    analytic: NDArray[np.float64] | None = None

    @functools.cached_property
    def xr(self) -> NDArray[np.float64]:
        """The stacked ``[x0; r_0..r_N]`` in each yaw frame, what the MPC solved (k, .)."""
        return to_yaw_frame(self.stacked, self.psi)

    def inertial_states(self, i: int = 0) -> NDArray[np.float64]:
        """Vehicle ``i``'s predicted states (N+1, 8) in the inertial frame (needs :attr:`plans`).

        Parameters
        ----------
        i : int, default 0
            The vehicle's row.

        Returns
        -------
        numpy.ndarray, shape (N+1, 8)
        """
        if self.plans is None:
            raise ValueError("the predicted states need the plans: solve with plans=True")
        return to_inertial(self.plans[i].states, float(self.psi[i]))


@functools.lru_cache(maxsize=32)
def _turned_gain(mpc: CondensedMPC) -> NDArray[np.float64]:
    """``[W | J W]`` (n + q (N+1), 4): eq. (29)'s first control on inertial rows.

    With ``W`` the first control's gain on the yaw-frame ``[x0; r]``
    (:attr:`LinearPlanner.first_gain`) and the yaw-frame turn of every pair
    ``R(psi)^T = cos(psi) I + sin(psi) J`` (``J [a, b] = [b, -a]``),
    ``u_0 = cos(psi) (x W) + sin(psi) (x J^T W)``: the turn moves past the gain
    and costs two numbers per vehicle instead of a turn of every row.
    """
    W = np.ascontiguousarray(mpc.first_gain.T)
    turned = np.empty_like(W)
    turned[0::2] = -W[1::2]
    turned[1::2] = W[0::2]
    K = np.hstack([W, turned])
    K.setflags(write=False)
    return K


def solve_horizontal(
    mpc: CondensedMPC | Sequence[CondensedMPC],
    xh: NDArray[np.float64],
    reference: NDArray[np.float64],
    psi: NDArray[np.float64],
    *,
    analytic: bool = False,
    plans: bool = False,
) -> HorizontalSolve:
    """Solve the horizontal MPC of ``k`` vehicles, each in its yaw frame.

    ``xh`` and ``reference`` are in the inertial frame (every planar pair
    ``[north, east]``, :func:`formctl.measurement.controller_states`); the
    models of eqs. (13)/(44) hold in the yaw frame (:mod:`formctl.yawframe`),
    so state and reference are turned into it (for the closed form, the turn is
    moved past its gain) and the first controls are body moments.

    Parameters
    ----------
    mpc : CondensedMPC or sequence of CondensedMPC
        One closed-form MPC (no QP backend) for every vehicle of the design,
        or one MPC per vehicle (a QP backend keeps each vehicle's warm start).
    xh : numpy.ndarray, shape (k, 8)
        The vehicles' (estimated) normalised horizontal states, inertial.
    reference : numpy.ndarray, shape (k, N+1, 8)
        Their references (flight paths, or the leader's waypoint reference).
    psi : numpy.ndarray, shape (k,)
        Their yaws [rad].
    analytic : bool, default False
        Also return the closed-form first controls (:attr:`HorizontalSolve.analytic`).
    plans : bool, default False
        Return the closed form's plans too (a QP backend's always are).

    Returns
    -------
    HorizontalSolve

    Raises
    ------
    SolverError
        If a QP backend's solution is not accepted and the MPC's fallback is ``"raise"``.
    NonFiniteError
        If a state or reference is not finite.
    """
    k = len(xh)
    stacked = np.empty((k, xh.shape[1] + reference[0].size))
    stacked[:, : xh.shape[1]] = xh
    stacked[:, xh.shape[1] :] = reference.reshape(k, -1)
    t0 = time.perf_counter()
    if isinstance(mpc, CondensedMPC):
        if mpc.backend is not None:
            raise ValueError(
                "a QP backend's MPC keeps one vehicle's warm start: pass one per vehicle"
            )
        if not plans:
            first = _turned_first(mpc, stacked, psi)
            solve_time = time.perf_counter() - t0
            closed = first.copy() if analytic else None
            return HorizontalSolve(first, stacked, psi, solve_time, None, closed)
        xr = to_yaw_frame(stacked, psi)
        solved = tuple(mpc.solve_stacked(row) for row in xr)
        solve_time = time.perf_counter() - t0
        first = np.array([p.first for p in solved])
        closed = first.copy() if analytic else None
    else:
        if len(mpc) != k:
            raise ValueError(f"mpc must hold one MPC per vehicle ({k}), got {len(mpc)}")
        n, q, M = mpc[0].n_states, mpc[0].n_outputs, mpc[0].horizon + 1
        xr = to_yaw_frame(stacked, psi)
        solved = tuple(
            m.solve(row[:n], row[n:].reshape(M, q)) for m, row in zip(mpc, xr, strict=True)
        )
        solve_time = time.perf_counter() - t0
        first = np.array([p.first for p in solved])
        # The same design: every vehicle's MPC has the same closed form.
        closed = _turned_first(mpc[0], stacked, psi) if analytic else None
    out = HorizontalSolve(first, stacked, psi, solve_time, solved, closed)
    out.__dict__["xr"] = xr  # the cached property, turned already
    return out


def _turned_first(
    mpc: CondensedMPC, stacked: NDArray[np.float64], psi: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The closed form's first controls (k, 2) of inertial ``stacked`` rows at yaws ``psi``."""
    Y = mpc.first_controls(stacked, gain=_turned_gain(mpc))  # (k, 4), checked finite
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    return c * Y[:, :2] + s * Y[:, 2:]
