"""LQT (eq. 19) vs condensed MPC (eq. 29): equality, optimality, LQR limit, errors."""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import paper
from formctl.discretization import discretize
from formctl.exceptions import (
    DefinitenessError,
    DimensionError,
    NonFiniteError,
    SolverError,
)
from formctl.lqt import LQT
from formctl.models import horizontal, vertical
from formctl.mpc import CondensedMPC
from formctl.terminal import terminal_weight

DT = paper.SAMPLE_TIME


@dataclass(frozen=True)
class Problem:
    """One tracking problem of eqs. (16)-(17), with an initial state and reference."""

    sysd: ct.StateSpace
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    C: np.ndarray
    horizon: int
    x0: np.ndarray
    reference: np.ndarray

    def planners(self) -> tuple[LQT, CondensedMPC]:
        kw = {"P": self.P, "C": self.C}
        return (
            LQT(self.sysd, self.Q, self.R, self.horizon, **kw),
            CondensedMPC(self.sysd, self.Q, self.R, self.horizon, **kw),
        )


def smooth_reference(N: int, q: int, rng: np.random.Generator) -> np.ndarray:
    """Sinusoids of random amplitude and phase per output: a non-trivial trajectory."""
    k = np.arange(N + 1)[:, None]
    return rng.uniform(0.5, 5.0, q) * np.sin(0.3 * k + rng.uniform(0, 2 * np.pi, q))


def paper_problem(name: str, rng: np.random.Generator, horizon: int = 20) -> Problem:
    if name in ("follower_h", "leader_h"):
        sysd = discretize(horizontal(), DT)
        weights = (
            paper.follower_horizontal_weights
            if name == "follower_h"
            else (paper.leader_horizontal_weights)
        )
        Q, R = weights()
        P = terminal_weight(sysd, Q, R)  # Section 7.1, Ref. [18]
    else:
        sysd = discretize(vertical(), DT)
        weights = (
            paper.follower_vertical_weights
            if name == "follower_v"
            else (paper.leader_vertical_weights)
        )
        Q, R, P = weights()
    n = sysd.nstates
    return Problem(
        sysd,
        Q,
        R,
        P,
        np.eye(n),
        horizon,
        rng.standard_normal(n) * 3.0,
        smooth_reference(horizon, n, rng),
    )


def random_problem(seed: int, n: int, m: int, q: int, N: int) -> Problem:
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    # Spectral norm <= 1.1 keeps ||A^k|| <= 1.1**15 ~ 4 over the horizon, so
    # H stays well conditioned and the 1e-9 comparison measures the algorithms.
    A = M / np.linalg.norm(M, 2) * rng.uniform(0.3, 1.1)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((q, n))

    def psd(k: int, rank: int) -> np.ndarray:
        L = rng.standard_normal((k, rank))
        return L @ L.T

    Q = psd(q, int(rng.integers(1, q + 1)))
    P = psd(q, int(rng.integers(0, q + 1)))  # may be zero
    R = psd(m, m) + 0.2 * np.eye(m)
    sysd = ct.ss(A, B, C, np.zeros((q, m)), dt=DT)
    return Problem(sysd, Q, R, P, C, N, rng.standard_normal(n), rng.standard_normal((N + 1, q)))


def direct_cost(pb: Problem, controls: np.ndarray) -> float:
    """Eq. (17) by simulating eq. (16) step by step (independent of the solvers)."""
    A, B, C = pb.sysd.A, pb.sysd.B, pb.C
    x, J = pb.x0, 0.0
    for k in range(pb.horizon):
        e = C @ x - pb.reference[k]
        J += 0.5 * (e @ pb.Q @ e + controls[k] @ pb.R @ controls[k])
        x = A @ x + B @ controls[k]
    e = C @ x - pb.reference[pb.horizon]
    return J + 0.5 * e @ pb.P @ e


def control_scale(mpc: CondensedMPC, pb: Problem) -> float:
    """``||H^-1 F'|| ||x̄||``: a bound on ``||u~||`` that round-off scales with."""
    gain = np.linalg.solve(mpc.H, mpc.F.T)
    return float(np.linalg.norm(gain, 2) * np.linalg.norm(mpc.xbar(pb.x0, pb.reference)))


def assert_same_controls(pb: Problem) -> None:
    lqt, mpc = pb.planners()
    u_qp = mpc.solve(pb.x0, pb.reference).controls
    scale = control_scale(mpc, pb)
    for u in (
        lqt.solve(pb.x0, pb.reference).controls,
        lqt.solve_recursive(pb.x0, pb.reference).controls,
    ):
        assert u.shape == (pb.horizon, pb.sysd.ninputs)
        assert np.linalg.norm(u - u_qp) <= TOL["lqt_vs_qp_rel"] * scale


PAPER = ["follower_h", "leader_h", "follower_v", "leader_v"]


@pytest.mark.parametrize("name", PAPER)
def test_lqt_equals_condensed_qp_on_paper_models(name: str, rng) -> None:
    pb = paper_problem(name, rng)
    assert_same_controls(pb)
    _, mpc = pb.planners()
    assert np.linalg.norm(mpc.solve(pb.x0, pb.reference).controls) > 1e-2  # non-trivial


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 5),
    m=st.integers(1, 3),
    q=st.integers(1, 4),
    N=st.integers(1, 15),
)
def test_lqt_equals_condensed_qp_random(seed: int, n: int, m: int, q: int, N: int) -> None:
    assert_same_controls(random_problem(seed, n, m, q, N))


@pytest.mark.parametrize("name", PAPER)
def test_solution_is_the_minimiser(name: str, rng) -> None:
    pb = paper_problem(name, rng)
    lqt, mpc = pb.planners()
    for planner in (lqt, mpc):
        u = planner.solve(pb.x0, pb.reference).controls
        J = direct_cost(pb, u)
        for size in (1e-3, 1e-1, 1.0):
            d = rng.standard_normal(u.shape) * size
            Jd = direct_cost(pb, u + d)
            assert Jd >= J
            # J is quadratic with Hessian H, so at the minimiser the linear
            # term vanishes and J(u + d) - J(u) = d'Hd / 2 exactly.
            dHd = 0.5 * d.ravel() @ mpc.H @ d.ravel()
            assert abs((Jd - J) - dHd) <= TOL["cost_identity_rel"] * (J + dHd)
        g = mpc.H @ u.ravel() + mpc.gradient(pb.x0, pb.reference)
        scale = np.linalg.norm(mpc.H, 2) * np.linalg.norm(u) + np.linalg.norm(
            mpc.gradient(pb.x0, pb.reference)
        )
        assert np.linalg.norm(g) <= TOL["stationarity_rel"] * scale


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 4),
    m=st.integers(1, 2),
    q=st.integers(1, 3),
    N=st.integers(1, 8),
)
def test_minimiser_random(seed: int, n: int, m: int, q: int, N: int) -> None:
    pb = random_problem(seed, n, m, q, N)
    lqt, _ = pb.planners()
    u = lqt.solve(pb.x0, pb.reference).controls
    J = direct_cost(pb, u)
    d = np.random.default_rng(seed + 1).standard_normal(u.shape)
    for t in (1e-2, 1.0):
        assert direct_cost(pb, u + t * d) >= J - TOL["cost_identity_rel"] * abs(J)


@pytest.mark.parametrize("name", ["follower_h", "leader_h"])
def test_first_control_is_lqr(name: str, rng) -> None:
    sysd = discretize(horizontal(), DT)
    Q, R = (
        paper.follower_horizontal_weights
        if name == "follower_h"
        else (paper.leader_horizontal_weights)
    )()
    K, S, _ = ct.dlqr(sysd.A, sysd.B, Q, R)
    x0 = rng.standard_normal(8)
    u_lqr = -K @ x0
    P = terminal_weight(sysd, Q, R)
    for N in range(1, 31):
        for planner in (CondensedMPC(sysd, Q, R, N), LQT(sysd, Q, R, N, P=P)):
            u = planner.solve(x0, np.zeros(8)).first
            assert np.linalg.norm(u - u_lqr) <= TOL["mpc_lqr_rel"] * np.linalg.norm(u_lqr)
    # With S_N = P the Riccati recursion of eq. (19) is stationary at the LQR.
    lqt = LQT(sysd, Q, R, 30, P=P)
    for k in range(30):
        assert np.linalg.norm(lqt.K[k] - K) <= TOL["mpc_lqr_rel"] * np.linalg.norm(K)
        assert np.linalg.norm(lqt.S[k] - S) <= TOL["mpc_lqr_rel"] * np.linalg.norm(S)


@pytest.mark.parametrize("name", PAPER)
def test_predicted_states_follow_the_model(name: str, rng) -> None:
    pb = paper_problem(name, rng)
    A, B = pb.sysd.A, pb.sysd.B
    for planner in pb.planners():
        plan = planner.solve(pb.x0, pb.reference)
        x, u = plan.states, plan.controls
        assert x.shape == (pb.horizon + 1, pb.sysd.nstates)
        np.testing.assert_array_equal(x[0], pb.x0)
        step = x[:-1] @ A.T + u @ B.T
        assert np.max(np.abs(x[1:] - step)) <= TOL["prediction_rel"] * np.max(np.abs(x))
        assert plan.states is x  # computed once
        np.testing.assert_array_equal(plan.first, u[0])
        np.testing.assert_array_equal(planner.predict(pb.x0, u), x)


def test_reference_r0_does_not_matter_and_constant_broadcasts(rng) -> None:
    pb = paper_problem("follower_h", rng)
    for planner in pb.planners():
        u = planner.solve(pb.x0, pb.reference).controls
        r = pb.reference.copy()
        r[0] += 100.0
        np.testing.assert_array_equal(planner.solve(pb.x0, r).controls, u)
        rc = pb.reference[3]
        u_c = planner.solve(pb.x0, rc).controls
        u_t = planner.solve(pb.x0, np.tile(rc, (pb.horizon + 1, 1))).controls
        assert np.linalg.norm(u_c - u_t) <= TOL["lqt_vs_qp_rel"] * np.linalg.norm(u_t)
        np.testing.assert_allclose(
            planner.solve(pb.x0, rc).states,
            planner.solve(pb.x0, np.tile(rc, (21, 1))).states,
            rtol=TOL["lqt_vs_qp_rel"],
            atol=TOL["lqt_vs_qp_rel"],
        )


def test_single_step_closed_form() -> None:
    # N = 1, C = I: J = 1/2 |A x0 + B u - r1|_P^2 + 1/2 u'Ru + const, so
    # u0 = (B'PB + R)^-1 B'P (r1 - A x0).
    rng = np.random.default_rng(7)
    A, B = rng.standard_normal((3, 3)), rng.standard_normal((3, 2))
    P, R = np.diag([1.0, 2.0, 3.0]), np.diag([0.5, 0.7])
    sysd = ct.ss(A, B, np.eye(3), np.zeros((3, 2)), dt=1)
    x0, r = rng.standard_normal(3), rng.standard_normal((2, 3))
    expected = np.linalg.solve(B.T @ P @ B + R, B.T @ P @ (r[1] - A @ x0))
    for planner in (LQT(sysd, np.eye(3), R, 1, P=P), CondensedMPC(sysd, np.eye(3), R, 1, P=P)):
        u = planner.solve(x0, r).first
        assert np.linalg.norm(u - expected) <= TOL["lqt_vs_qp_rel"] * np.linalg.norm(expected)


def test_condensed_matrices_follow_eqs_23_and_27(rng) -> None:
    pb = paper_problem("follower_v", rng, horizon=4)
    _, mpc = pb.planners()
    A, B = pb.sysd.A, pb.sysd.B
    n, m, N = 2, 1, 4
    assert mpc.A_pred.shape == (n * N, n)
    assert mpc.B_pred.shape == (n * N, m * N)
    assert mpc.H.shape == (m * N, m * N)
    assert mpc.F.shape == (n + n * N, m * N)
    for i in range(N):
        np.testing.assert_allclose(
            mpc.A_pred[i * n : (i + 1) * n],
            np.linalg.matrix_power(A, i + 1),
            rtol=TOL["repeat_rel"],
        )
        for j in range(N):
            block = mpc.B_pred[i * n : (i + 1) * n, j * m : (j + 1) * m]
            expected = np.linalg.matrix_power(A, i - j) @ B if j <= i else np.zeros((n, m))
            np.testing.assert_allclose(block, expected, rtol=TOL["repeat_rel"], atol=0)
    xbar = mpc.xbar(pb.x0, pb.reference)
    np.testing.assert_array_equal(xbar, np.concatenate([pb.x0, pb.reference[1:].ravel()]))
    np.testing.assert_allclose(
        mpc.gradient(pb.x0, pb.reference), mpc.F.T @ xbar, rtol=TOL["repeat_rel"]
    )


def test_plan_is_read_only(rng) -> None:
    pb = paper_problem("follower_v", rng)
    plan = pb.planners()[1].solve(pb.x0, pb.reference)
    for arr in (plan.controls, plan.first, plan.states):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0
    with pytest.raises(AttributeError):
        plan.controls = np.zeros(3)
    assert "horizon=20" in repr(plan)


def test_plan_does_not_alias_inputs(rng) -> None:
    pb = paper_problem("follower_h", rng)
    _, mpc = pb.planners()
    x0 = pb.x0.copy()
    plan = mpc.solve(x0, pb.reference)
    x0[:] = 1e3  # a loop that overwrites its state array in place
    np.testing.assert_array_equal(plan.states[0], pb.x0)


def test_default_terminal_weight_is_the_dare() -> None:
    sysd = discretize(horizontal(), DT)
    Q, R = paper.follower_horizontal_weights()
    mpc = CondensedMPC(sysd, Q, R, 5)
    np.testing.assert_array_equal(mpc.P, terminal_weight(sysd, Q, R))


# --- errors ---------------------------------------------------------------

SYSD = discretize(vertical(), DT)
QV, RV, PV = paper.follower_vertical_weights()


def build(cls, *args, **kw):
    if cls is LQT:
        kw.setdefault("P", PV)
    return cls(*args, **kw)


BOTH = pytest.mark.parametrize("cls", [LQT, CondensedMPC])


@BOTH
def test_continuous_system_raises(cls) -> None:
    with pytest.raises(ValueError, match="sysd must be discrete-time"):
        build(cls, vertical(), QV, RV, 5)


@BOTH
def test_not_a_state_space_raises(cls) -> None:
    with pytest.raises(TypeError, match=r"sysd must be a control\.StateSpace"):
        build(cls, np.eye(2), QV, RV, 5)


@BOTH
@pytest.mark.parametrize(
    ("kw", "exc", "match"),
    [
        ({"Q": np.eye(3)}, DimensionError, r"Q must have shape \(2, 2\)"),
        ({"R": np.eye(2)}, DimensionError, r"R must have shape \(1, 1\)"),
        ({"P": np.eye(3)}, DimensionError, r"P must have shape \(2, 2\)"),
        ({"C": np.eye(3)}, DimensionError, r"C must have shape \(any, 2\)"),
        ({"C": np.zeros((0, 2))}, DimensionError, "C must have at least one row"),
        ({"Q": [[3.0, 1e-6], [0.0, 10.0]]}, DefinitenessError, "Q must be symmetric"),
        ({"Q": np.diag([3.0, -1.0])}, DefinitenessError, "Q must be symmetric positive semi"),
        ({"P": np.diag([3.0, -1.0])}, DefinitenessError, "P must be symmetric positive semi"),
        ({"R": 0.0}, DefinitenessError, "R must be symmetric positive definite"),
        ({"R": -0.5}, DefinitenessError, "R must be symmetric positive definite"),
        ({"Q": np.diag([3.0, np.inf])}, NonFiniteError, "Q must be finite"),
        ({"horizon": 0}, ValueError, "horizon must be >= 1"),
        ({"horizon": 2.5}, TypeError, "horizon must be an integer"),
        ({"horizon": True}, TypeError, "horizon must be an integer"),
    ],
)
def test_invalid_problem_raises(cls, kw, exc, match) -> None:
    args = {"Q": QV, "R": RV, "horizon": 5, "P": PV}
    args.update(kw)
    with pytest.raises(exc, match=match):
        cls(SYSD, args.pop("Q"), args.pop("R"), args.pop("horizon"), **args)


def test_symmetry_is_judged_relative_to_the_norm() -> None:
    Q = np.array([[3e6, 1e-6], [0.0, 1e7]])  # asymmetry 1e-13 of the norm: round-off
    for cls in (LQT, CondensedMPC):
        planner = build(cls, SYSD, Q, RV, 5)
        np.testing.assert_array_equal(planner.Q, planner.Q.T)


def test_lqt_requires_P() -> None:
    with pytest.raises(TypeError, match="'P'"):
        LQT(SYSD, QV, RV, 5)


def test_default_P_needs_identity_C() -> None:
    with pytest.raises(ValueError, match="pass P explicitly"):
        CondensedMPC(SYSD, np.eye(1), RV, 5, C=[[1.0, 0.0]])


def test_feedthrough_needs_explicit_C() -> None:
    sysd = ct.ss(SYSD.A, SYSD.B, np.eye(2), [[1.0], [0.0]], dt=DT)
    with pytest.raises(ValueError, match="feedthrough"):
        CondensedMPC(sysd, QV, RV, 5, P=PV)
    CondensedMPC(sysd, QV, RV, 5, P=PV, C=np.eye(2))  # explicit C: y = C x


@BOTH
def test_ill_conditioned_hessian_raises(cls) -> None:
    # H = B'PB + R with B'PB of rank one and R at 1e-20: PD in exact
    # arithmetic, not in floating point.
    sysd = ct.ss([[1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]], dt=1)
    with pytest.raises(SolverError, match="not numerically positive definite"):
        cls(sysd, 1.0, 1e-20 * np.eye(2), 1, P=1.0)


@BOTH
@pytest.mark.parametrize(
    ("x0", "reference", "exc", "match"),
    [
        ([1.0, 2.0, 3.0], np.zeros(2), DimensionError, r"x0 must have shape \(2,\)"),
        ([[1.0, 2.0]], np.zeros(2), DimensionError, r"x0 must have shape \(2,\)"),
        ([1.0, 2.0], np.zeros((5, 2)), DimensionError, r"reference must have shape \(6, 2\)"),
        ([1.0, 2.0], np.zeros(3), DimensionError, r"reference must have shape"),
        ([np.nan, 2.0], np.zeros(2), NonFiniteError, "x0 and reference must be finite"),
        ([np.inf, 2.0], np.zeros(2), NonFiniteError, "x0 and reference must be finite"),
        ([1.0, 2.0], [np.nan, 0.0], NonFiniteError, "x0 and reference must be finite"),
        ("ab", np.zeros(2), TypeError, "x0 must be a real numeric array"),
        ([1.0, 2.0], "ab", TypeError, "reference must be a real numeric array"),
    ],
)
def test_invalid_solve_arguments_raise(cls, x0, reference, exc, match) -> None:
    planner = build(cls, SYSD, QV, RV, 5)
    with pytest.raises(exc, match=match):
        planner.solve(x0, reference)


@BOTH
def test_nan_anywhere_in_the_inputs_raises(cls) -> None:
    planner = build(cls, SYSD, QV, RV, 3)
    for bad in (np.nan, np.inf, -np.inf):
        for i in range(2):
            x0 = np.zeros(2)
            x0[i] = bad
            with pytest.raises(NonFiniteError, match="x0 and reference"):
                planner.solve(x0, np.zeros((4, 2)))
        for idx in np.ndindex(4, 2):  # including r_0, which has zero gain
            r = np.zeros((4, 2))
            r[idx] = bad
            with pytest.raises(NonFiniteError, match="x0 and reference"):
                planner.solve(np.zeros(2), r)


def test_slow_paths_validate_too() -> None:
    lqt = LQT(SYSD, QV, RV, 5, P=PV)
    mpc = CondensedMPC(SYSD, QV, RV, 5, P=PV)
    with pytest.raises(NonFiniteError, match="x0 must be finite"):
        lqt.solve_recursive([np.nan, 0.0], np.zeros(2))
    with pytest.raises(DimensionError, match="reference must have shape"):
        lqt.solve_recursive([0.0, 0.0], np.zeros((2, 2)))
    with pytest.raises(DimensionError, match=r"controls must have shape \(5, 1\)"):
        mpc.predict([0.0, 0.0], np.zeros((4, 1)))
    with pytest.raises(DimensionError, match=r"x0 must have shape \(2,\)"):
        mpc.xbar([0.0], np.zeros(2))
    with pytest.raises(NonFiniteError, match="reference must be finite"):
        mpc.gradient([0.0, 0.0], [np.nan, 0.0])
