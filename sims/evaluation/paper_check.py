"""Recompute every number of the paper that the code can reproduce.

Each check computes a value with formctl and compares it with the paper's
printed value (or with an independent algorithm where the paper prints
none).  Used by ``formctl check``; the tests hold the same comparisons.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import control as ct
import numpy as np

import formctl
from formctl import fdm, paper
from formctl.consensus import ConsensusGains, Topology, spectral_radius
from formctl.models import horizontal, linearized, vertical

__all__ = ["Check", "run_checks"]


@dataclass(frozen=True)
class Check:
    """One comparison: what was computed, against what, and whether it holds.

    Parameters
    ----------
    name : str
        What is checked (``"DARE terminal weight P"``).
    source : str
        Where the paper states it (``"eq. 48"``).
    value : float
        The error computed (a difference to the paper's value, or a residual).
    limit : float
        The largest error that passes.
    detail : str, default ""
        What ``value`` measures, for a reader.
    """

    name: str
    source: str
    value: float
    limit: float
    detail: str = ""

    @property
    def ok(self) -> bool:
        """True when ``value`` is finite and at most ``limit``."""
        return bool(np.isfinite(self.value) and self.value <= self.limit)


def _eq13_14() -> Check:
    p = formctl.QuadrotorParams()
    lin = linearized(p)
    g, m = p.g, p.m
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    # Eq. (13), pitch axis (x, u, theta, q) and roll axis (y, v, phi, p);
    # eq. (14), (z, w, psi, r).  Indices in the 12-state order.
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[3, 7], A[4, 6] = -g, g
    A[7, 10] = A[6, 9] = A[8, 11] = 1.0
    B[10, 2], B[9, 1] = 1 / p.Iyy, 1 / p.Ixx
    B[5, 0], B[11, 3] = -1 / m, 1 / p.Izz
    err = max(np.abs(lin.A - A).max(), np.abs(lin.B - B).max())
    return Check("hover linearisation", "eqs. 13-14", float(err), 1e-12, "max |A - A_13,14|")


def _eq44() -> Check:
    A = np.diag(np.ones(6), 2)
    B = np.zeros((8, 2))
    B[6, 0] = B[7, 1] = 1.0
    h = horizontal()
    err = max(np.abs(h.A - A).max(), np.abs(h.B - B).max())
    return Check("normalised horizontal model", "eq. 44", float(err), 1e-12, "max |A~ - A~_44|")


def _eq48() -> Check:
    sysd = formctl.discretize(horizontal(), paper.SAMPLE_TIME)
    P = formctl.terminal_weight(sysd, *paper.follower_horizontal_weights())
    printed = np.array(paper.FOLLOWER_H_P_PRINTED)
    upper = np.triu_indices(8)
    err = float(np.abs(P[upper] - printed[upper]).max())
    typo = f"printed P[4,2] = {printed[4, 2]} (typo), computed {P[4, 2]:.4f}"
    return Check("DARE terminal weight P", "eq. 48", err, 0.5e-4 + 1e-9, typo)


def _lqt_vs_qp() -> Check:
    sysd = formctl.discretize(vertical(), paper.SAMPLE_TIME)
    Q, R, P = paper.follower_vertical_weights()
    N = 20
    lqt = formctl.LQT(sysd, Q, R, N, P=P)
    mpc = formctl.CondensedMPC(sysd, Q, R, N, P=P)
    ref = np.column_stack([np.linspace(0, 8, N + 1), np.full(N + 1, -4.0)])
    x0 = np.array([0.5, 0.2])
    u1, u2 = lqt.solve(x0, ref).controls, mpc.solve(x0, ref).controls
    rel = float(np.abs(u1 - u2).max() / np.abs(u2).max())
    return Check(
        "LQT (eq. 19) vs condensed QP (eq. 29)", "eqs. 19, 29", rel, 1e-9, "vertical, N=20"
    )


def _mpc_vs_lqr() -> Check:
    sysd = formctl.discretize(horizontal(), paper.SAMPLE_TIME)
    Q, R = paper.follower_horizontal_weights()
    K, _, _ = ct.dlqr(sysd.A, sysd.B, Q, R)
    x0 = np.array([3.0, -2.0, 0.5, 0.1, 0.2, -0.3, 0.1, 0.05])
    worst = 0.0
    for N in (1, 5, 20):
        u = formctl.CondensedMPC(sysd, Q, R, N).solve(x0, np.zeros(8)).first
        worst = max(worst, float(np.abs(u + K @ x0).max() / np.abs(K @ x0).max()))
    return Check("MPC with DARE P equals LQR", "Ref. [18]", worst, 1e-9, "N = 1, 5, 20")


def _consensus() -> Check:
    sysd = formctl.discretize(horizontal(), paper.SAMPLE_TIME)
    rho = spectral_radius(Topology.paper(), sysd, ConsensusGains())
    euler = (np.eye(8) + 0.1 * horizontal().A, 0.1 * horizontal().B)
    rho_e = spectral_radius(Topology.paper(), euler, ConsensusGains())
    return Check(
        "consensus rollout stable (ZOH)",
        "eqs. 15, 47",
        rho,
        1.0 - 1e-9,
        f"spectral radius; forward Euler would give {rho_e:.4f}",
    )


def _fdm_boundary() -> Check:
    t = np.arange(21) * 0.1
    _, d2, _ = fdm.derivatives(0.5 * 2.0 * t**2, 0.1, boundary="linear")
    err = abs(d2[0] - (-2.0 / 12))
    return Check(
        "FDM linear extrapolation end value",
        "eq. 40",
        float(err),
        1e-9,
        f"d2 at the end of a = 2 m/s^2 trajectory: {d2[0]:.4f} (= -a/12)",
    )


CHECKS: tuple[Callable[[], Check], ...] = (
    _eq13_14,
    _eq44,
    _eq48,
    _lqt_vs_qp,
    _mpc_vs_lqr,
    _consensus,
    _fdm_boundary,
)


def run_checks() -> list[Check]:
    """Run every check.

    Returns
    -------
    list of Check
        One per number of the paper the code reproduces, in a fixed order.
    """
    return [check() for check in CHECKS]
