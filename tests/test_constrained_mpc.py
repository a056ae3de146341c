"""Constrained MPC through every QP backend (the formctl side of :mod:`solvers`).

References are independent of the backends under test: the paper's closed
form (Eq. (29), the unconstrained optimum) where no constraint is active; a
solution of an exact active-set method (DAQP) certified by its KKT conditions
-- multipliers solved for by least squares on its active set, stationarity and
their signs checked -- where constraints are active; closed forms for the
infeasible and the soft-constrained problems (the normalised pitch axis of
Eq. (44) is a chain of integrators, so ``th~_k`` under full braking is
``th~_0 - M_max (k dt)^2 / 2``); and the constraints themselves, evaluated on
``plan.states`` and ``plan.controls``.
"""

from __future__ import annotations

import functools
import math

import control as ct
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from qp_helpers import (
    CONSTRAINED,
    DETECTS_INFEASIBILITY,
    backends,
    installed_param,
    needs,
    tight,
)
from tolerances import TOL

import solvers
from formctl import paper
from formctl.constraints import (
    InputBox,
    InputRateBox,
    StateConstraint,
    speed_limit,
    tilt_limit,
)
from formctl.discretization import discretize
from formctl.exceptions import DimensionError, SolverError
from formctl.models import horizontal, vertical
from formctl.mpc import CondensedMPC, MPCSettings
from solvers import Backend, Status
from solvers.registry import BackendNotAvailableError

DT = paper.SAMPLE_TIME
N = 20
FORMULATIONS = ("condensed", "sparse")
#: FORMULATIONS for the matrices over every backend: the sparse QP (N (n + m)
#: variables, N n dynamics rows) costs each backend 3-6x the condensed one (its
#: half of these matrices took 8 of the module's 14 s), so every backend's sparse
#: half is the slow tier; the quick tier keeps the sparse QP on the exact backends
#: (test_sparse_and_condensed_agree), on OSQP's cold start and on the fallbacks.
FORMULATION_TIERS = ("condensed", pytest.param("sparse", marks=pytest.mark.slow))

#: The exact active-set method whose solutions are certified and used as reference.
EXACT = "daqp"
#: Exact methods (active set) whose two formulations must agree to round-off.
EXACT_BACKENDS = ("daqp", "qpsolvers:quadprog", "casadi:qpoases")

#: (backend, formulation, scenario) that fail today -> (reason, strict).  Strict
#: for our own code, so that a fix shows up as XPASS and the entry is removed;
#: not strict for a third-party solver whose behaviour may change with its version.
KNOWN_FAILURES = {
    ("casadi:highs", "sparse", scenario): (
        "HiGHS 1.13.1's QP solver stops with 'QP solver claims optimality, but with "
        "primal infeasibilities' (9.6e-5 on a dynamics row) -> model status 'Solve "
        "error'; the backend reports it honestly as NUMERICAL_ERROR",
        False,
    )
    for scenario in ("tilt+box", "tilt+rate")
}


# --------------------------------------------------------------------------- problems

SYSD_H = discretize(horizontal(), DT)
Q_H, R_H = paper.follower_horizontal_weights()  # Eq. (48); P from the DARE
SYSD_V = discretize(vertical(), DT)
Q_V, R_V, P_V = paper.follower_vertical_weights()  # Eq. (49), P = Q
X0 = np.zeros(8)
#: Follower at rest, toward a point 50 m away in x: far enough for the tilt limit to bind.
GOAL = np.zeros((N + 1, 8))
GOAL[:, 0] = 50.0
TILT = tilt_limit()
BOUND = float(TILT.upper[0])  # g * radians(25 deg) on th~, ph~

ACTIVE = {
    "tilt": (TILT,),
    "tilt+rate": (TILT, InputRateBox([-20.0, -20.0], [20.0, 20.0])),
    "tilt+box": (TILT, InputBox.symmetric([30.0, 30.0])),
    "tilt+speed": (TILT, speed_limit(3.0)),
}


def follower(solver: str, constraints, formulation: str = "condensed", **kw) -> CondensedMPC:
    return CondensedMPC(
        SYSD_H,
        Q_H,
        R_H,
        N,
        constraints=constraints,
        settings=MPCSettings(solver=solver, formulation=formulation, **kw),
    )


@functools.cache
def analytic_plan(x0: tuple, target: float):
    """The paper's closed form, Eq. (29), for the follower."""
    reference = np.zeros((N + 1, 8))
    reference[:, 0] = target
    return CondensedMPC(SYSD_H, Q_H, R_H, N).solve(np.array(x0), reference)


@functools.cache
def exact(scenario: str, formulation: str):
    """``(mpc, plan)`` of the exact backend on an active scenario."""
    mpc = follower(EXACT, ACTIVE[scenario], formulation)
    return mpc, mpc.solve(X0, GOAL)


# --------------------------------------------------------------------------- checks


def violation(constraints, plan, u_prev=None) -> float:
    """Largest ``v - upper`` or ``lower - v`` over the hard constraints of ``plan``.

    Positive: violated by that much; negative: satisfied with that margin.
    """
    u, X = plan.controls, plan.states
    worst = -np.inf
    for c in constraints:
        if isinstance(c, InputBox):
            v = u
        elif isinstance(c, InputRateBox):
            previous = np.zeros((1, u.shape[1])) if u_prev is None else np.atleast_2d(u_prev)
            v = np.diff(np.vstack([previous, u]), axis=0)
        elif c.soft:
            continue
        else:
            v = X[1:] @ c.matrix.T
        worst = max(worst, float(np.max(c.lower - v)), float(np.max(v - c.upper)))
    return worst


def active_set(qp, z, l, u, rtol=1e-9):
    """Rows of ``[A; I]`` at a bound at ``z``: (matrix, equality, upper, lower) masks."""
    G = np.vstack([qp.A, np.eye(qp.n)])
    lo, hi = np.concatenate([l, qp.lb]), np.concatenate([u, qp.ub])
    v = G @ z
    eq = lo == hi
    upper = ~eq & np.isfinite(hi) & (hi - v <= rtol * (1.0 + np.abs(hi)))
    lower = ~eq & np.isfinite(lo) & (v - lo <= rtol * (1.0 + np.abs(lo)))
    return G, eq, upper, lower


def kkt(qp, q, z, act) -> tuple[float, float]:
    """Stationarity and dual infeasibility of ``z`` on the active set ``act``.

    Multipliers ``y`` solve ``H z + q + G_act' y = 0`` by least squares;
    at an upper bound ``y >= 0``, at a lower one ``y <= 0``, free on
    equalities.  Both residuals are relative (to ``||H|| ||z|| + ||q|| + 1``
    and to ``max(1, |y|)``).
    """
    G, eq, upper, lower = act
    on = eq | upper | lower
    grad = qp.H @ z + q
    y = np.zeros(G.shape[0])
    if on.any():
        # QR with column pivoting: as accurate as the SVD here, several times cheaper.
        y[on] = scipy.linalg.lstsq(G[on].T, -grad, lapack_driver="gelsy")[0]
    scale = qp.hessian_norm * np.linalg.norm(z) + np.linalg.norm(q) + 1.0
    stationarity = float(np.max(np.abs(grad + G.T @ y)) / scale)
    wrong_sign = np.concatenate([-y[upper], y[lower], [0.0]])
    dual = float(np.max(wrong_sign) / max(1.0, np.max(np.abs(y))))
    return stationarity, dual


def step_data(mpc: CondensedMPC, x0, reference, u_prev=None):
    r = np.broadcast_to(reference, (mpc.horizon + 1, mpc.n_outputs)).copy()
    previous = np.zeros(mpc.n_inputs) if u_prev is None else u_prev
    return mpc.transcription.data(np.asarray(x0, float), r, previous)


def rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# --------------------------------------------------------------------------- inactive


INACTIVE_H = (
    TILT,
    InputBox.symmetric([100.0, 100.0]),
    InputRateBox([-100.0, -100.0], [100.0, 100.0]),
    speed_limit(10.0),
)
INACTIVE_V = (InputBox.symmetric([20.0]),)  # |dT| <= 20 N
X0_V = np.zeros(2)
GOAL_V = np.zeros((N + 1, 2))
GOAL_V[:, 0] = 1.0  # climb 1 m


@functools.cache
def analytic_vertical():
    """The closed form, Eq. (29), for the follower's vertical problem."""
    return CondensedMPC(SYSD_V, Q_V, R_V, N, P=P_V).solve(X0_V, GOAL_V)


def test_inactive_scenarios_are_strictly_inside():
    """The analytic plans satisfy every constraint with margin, so none is active."""
    plan = analytic_plan(tuple(X0), 5.0)
    assert violation(INACTIVE_H, plan) < -1.0
    assert np.max(np.abs(plan.states[1:, 4:6])) < 0.5 * BOUND
    assert violation(INACTIVE_V, analytic_vertical()) < -10.0


@pytest.mark.parametrize("formulation", FORMULATION_TIERS)
@backends(CONSTRAINED)
def test_inactive_constraints_give_the_analytic_first_control(name, formulation):
    """With constraints inactive every backend's u_0 is Eq. (29)'s to 1e-6."""
    goal = np.zeros((N + 1, 8))
    goal[:, 0] = 5.0  # 5 m away: the 25 deg tilt limit is not reached
    plan = follower(name, INACTIVE_H, formulation, solver_settings=tight(name)).solve(X0, goal)
    assert plan.status is Status.OPTIMAL
    assert plan.fallback is None
    assert rel(plan.first, analytic_plan(tuple(X0), 5.0).first) <= TOL["qp_backend_rel"]

    mpc_v = CondensedMPC(
        SYSD_V,
        Q_V,
        R_V,
        N,
        P=P_V,
        constraints=INACTIVE_V,
        settings=MPCSettings(solver=name, formulation=formulation, solver_settings=tight(name)),
    )
    plan_v = mpc_v.solve(X0_V, GOAL_V)
    assert plan_v.status is Status.OPTIMAL
    assert plan_v.fallback is None
    assert rel(plan_v.first, analytic_vertical().first) <= TOL["qp_backend_rel"]


@st.composite
def generous_cases(draw):
    """Random stabilisable problems with constraints twice as wide as the analytic plan."""
    n, m, horizon = draw(st.integers(2, 5)), draw(st.integers(1, 3)), draw(st.integers(2, 10))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    M = rng.standard_normal((n, n))
    A = M / np.linalg.norm(M, 2) * rng.uniform(0.3, 1.1)
    B = rng.standard_normal((n, m))
    sysd = ct.ss(A, B, np.eye(n), np.zeros((n, m)), dt=DT)
    Q, R, P = (np.diag(rng.uniform(0.2, 2.0, k)) for k in (n, m, n))
    x0, ref = rng.standard_normal(n) * 3, rng.standard_normal((horizon + 1, n)) * 3
    plan = CondensedMPC(sysd, Q, R, horizon, P=P).solve(x0, ref)
    u, X = plan.controls, plan.states
    du = np.diff(np.vstack([np.zeros((1, m)), u]), axis=0)
    E = rng.standard_normal((2, n))
    Ex = X[1:] @ E.T
    wide = 2 * np.max(np.abs(du), axis=0) + 1
    constraints = (
        InputBox.symmetric(2 * np.max(np.abs(u), axis=0) + 1),
        InputRateBox(-wide, wide),
        StateConstraint(E, Ex.min(axis=0) - np.ptp(Ex, axis=0) - 1, Ex.max(axis=0) + 1),
    )
    return sysd, Q, R, P, horizon, constraints, x0, ref, plan.first


@pytest.mark.parametrize("formulation", FORMULATIONS)
@backends([EXACT, "osqp"])
@settings(max_examples=5, deadline=None, derandomize=True)
@given(case=generous_cases())
def test_inactive_constraints_random(name, formulation, case):
    sysd, Q, R, P, horizon, constraints, x0, ref, expected = case
    mpc = CondensedMPC(
        sysd,
        Q,
        R,
        horizon,
        P=P,
        constraints=constraints,
        settings=MPCSettings(solver=name, formulation=formulation, solver_settings=tight(name)),
    )
    plan = mpc.solve(x0, ref)
    assert plan.status is Status.OPTIMAL
    assert np.linalg.norm(plan.first - expected) <= TOL["qp_backend_rel"] * max(
        np.linalg.norm(expected), 1.0
    )


# --------------------------------------------------------------------------- active


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("scenario", sorted(ACTIVE))
@needs(EXACT)
def test_exact_reference_is_a_kkt_point(scenario, formulation):
    """The reference: feasible, stationary with correctly signed multipliers."""
    constraints = ACTIVE[scenario]
    # The constraints bind: the unconstrained optimum violates them by far.
    assert violation(constraints, analytic_plan(tuple(X0), 50.0)) > 1.0
    mpc, plan = exact(scenario, formulation)
    assert plan.status is Status.OPTIMAL
    assert plan.fallback is None
    z = plan.solution.z
    q, l, u = step_data(mpc, X0, GOAL)
    qp = mpc.qp
    assert qp.primal_residual(z, l, u) <= TOL["qp_reference_kkt"] * np.max(np.abs(z))
    act = active_set(qp, z, l, u)
    assert np.count_nonzero(act[2] | act[3]) > 0
    stationarity, dual = kkt(qp, q, z, act)
    assert stationarity <= TOL["qp_reference_kkt"]
    assert dual <= TOL["qp_reference_kkt"]


def _active_params():
    out = []
    for scenario in sorted(ACTIVE):
        for formulation in FORMULATIONS:
            for name in CONSTRAINED:
                marks = [pytest.mark.slow] if formulation == "sparse" else []  # FORMULATION_TIERS
                known = KNOWN_FAILURES.get((name, formulation, scenario))
                if known:
                    reason, strict = known
                    marks.append(pytest.mark.xfail(reason=reason, strict=strict))
                out.append(installed_param(name, formulation, scenario, backend=name, marks=marks))
    return out


@pytest.mark.parametrize(("name", "formulation", "scenario"), _active_params())
@needs(EXACT)
def test_active_constraints_every_backend(name, formulation, scenario):
    """Backends agree, hard constraints hold to 1e-5, KKT residuals are small."""
    constraints = ACTIVE[scenario]
    mpc = follower(name, constraints, formulation, solver_settings=tight(name))
    plan = mpc.solve(X0, GOAL)
    assert plan.status is Status.OPTIMAL, plan.solution.extras
    assert plan.fallback is None
    ref_mpc, ref_plan = exact(scenario, "condensed")
    assert rel(plan.controls, ref_plan.controls) <= TOL["qp_backend_rel"]
    assert rel(plan.first, ref_plan.first) <= TOL["qp_backend_rel"]
    # Tilt |th~|, |ph~| <= g rad(25 deg) at every predicted k = 1..N, and the rest.
    assert np.max(np.abs(plan.states[1:, 4:6])) <= BOUND + TOL["qp_feasibility_abs"]
    assert violation(constraints, plan) <= TOL["qp_feasibility_abs"]
    # KKT at this backend's z on the certified active set of the same formulation.
    ref_mpc, ref_plan = exact(scenario, formulation)
    q, l, u = step_data(mpc, X0, GOAL)
    act = active_set(ref_mpc.qp, ref_plan.solution.z, l, u)
    stationarity, dual = kkt(mpc.qp, q, plan.solution.z, act)
    assert stationarity <= TOL["qp_kkt_rel"]
    assert dual <= TOL["qp_kkt_rel"]
    # ... and with the backend's own multipliers, for this step's data.
    res = plan.solution.kkt_residuals(mpc.qp, q=q, l=l, u=u)
    assert res.largest <= TOL["qp_kkt_rel"], res


@pytest.mark.parametrize("scenario", sorted(ACTIVE))
@needs("osqp")
@needs(EXACT)
def test_osqp_defaults_solve_the_cold_start(scenario):
    """The default max_iter is enough for the hardest problem here: a cold start of the
    sparse formulation (up to 18475 iterations at OSQP's default-for-us eps 1e-6)."""
    mpc = follower("osqp", ACTIVE[scenario], "sparse")
    plan = mpc.solve(X0, GOAL)
    assert plan.status is Status.OPTIMAL, plan.solution.extras["raw_status"]
    assert plan.solution.extras["status_polish"] == 1  # polished: exact on its active set
    assert plan.solution.iterations < mpc.backend.settings["max_iter"]
    assert rel(plan.first, exact(scenario, "condensed")[1].first) <= TOL["qp_backend_rel"]


# --------------------------------------------------------------------------- infeasible

#: Pitched far beyond the limit (th~_0 = 10, i.e. 58 deg) and not rotating back:
#: with |M~| <= 100 the pitch axis cannot get inside the bound at k = 1.
TH0, M_MAX = 10.0, 100.0
X0_BAD = np.zeros(8)
X0_BAD[4] = TH0
HOVER = np.zeros((N + 1, 8))
BOX = InputBox.symmetric([M_MAX, M_MAX])


def minimum_tilt_violation() -> np.ndarray:
    """Smallest possible ``th~_k - bound`` (k = 1..N), by the chain of integrators.

    ``th~_k = th~_0 + sum_j b_{kj} M~_j`` with ``b_{kj} = (k - j - 1/2) dt^2 > 0``
    (ZOH of Eq. (44)), so every ``th~_k`` is smallest under full braking,
    ``th~_0 - M_max (k dt)^2 / 2``, simultaneously for all k.
    """
    k = np.arange(1, N + 1)
    return np.maximum(TH0 - M_MAX * (k * DT) ** 2 / 2 - BOUND, 0.0)


def test_infeasibility_follows_from_the_model():
    # The closed form above is the model's: one step of full braking.
    assert math.isclose(SYSD_H.B[4, 0], DT**2 / 2, rel_tol=TOL["roundoff_rel"])
    assert SYSD_H.A[4, 6] == pytest.approx(DT, rel=TOL["roundoff_rel"])
    assert minimum_tilt_violation()[0] > 5.0


@pytest.mark.parametrize("formulation", FORMULATION_TIERS)
@backends(CONSTRAINED)
def test_infeasible_problem_is_never_found(name, formulation):
    mpc = follower(name, (TILT, BOX), formulation, fallback="analytic")
    plan = mpc.solve(X0_BAD, HOVER)
    assert not plan.status.found
    assert not plan.solution.found
    if name in DETECTS_INFEASIBILITY:
        assert plan.status is Status.PRIMAL_INFEASIBLE, plan.solution.extras
    assert np.all(np.isnan(plan.solution.z))
    assert plan.fallback == "analytic"
    assert np.all(np.isfinite(plan.controls))


@pytest.mark.parametrize("formulation", FORMULATIONS)
@backends(["daqp", "osqp", "qpsolvers:quadprog"])
def test_infeasible_problem_raises_with_its_status(name, formulation):
    mpc = follower(name, (TILT, BOX), formulation)
    with pytest.raises(SolverError, match=r"returned status 'primal_infeasible'"):
        mpc.solve(X0_BAD, HOVER)


@pytest.mark.parametrize("formulation", FORMULATION_TIERS)
@backends(CONSTRAINED)
def test_soft_tilt_limit_violates_as_little_as_possible(name, formulation):
    mpc = follower(name, (tilt_limit(soft=True), BOX), formulation, solver_settings=tight(name))
    plan = mpc.solve(X0_BAD, HOVER)
    assert plan.status is Status.OPTIMAL
    assert plan.fallback is None
    over = np.maximum(np.abs(plan.states[1:, 4:6]) - BOUND, 0.0)
    expected = np.column_stack([minimum_tilt_violation(), np.zeros(N)])
    assert np.max(np.abs(over - expected)) <= TOL["qp_feasibility_abs"]
    assert violation((BOX,), plan) <= TOL["qp_feasibility_abs"]


# --------------------------------------------------------------------------- fallbacks

SAFE = (TILT, InputBox.symmetric([30.0, 30.0]))
LO, HI = np.full((N, 2), -30.0), np.full((N, 2), 30.0)


def shifted(controls: np.ndarray) -> np.ndarray:
    return np.vstack([controls[1:], controls[-1:]])


@pytest.mark.parametrize("formulation", FORMULATIONS)
@needs("osqp")
@needs(EXACT)
def test_fallback_previous_shifts_the_last_plan(formulation):
    mpc = follower(EXACT, SAFE, formulation, fallback="previous")
    first = mpc.solve(X0, GOAL)
    assert first.fallback is None
    assert first.status is Status.OPTIMAL
    # A fresh OSQP allowed one iteration: a forced max-iterations failure.
    mpc.backend = solvers.make("osqp", mpc.qp, max_iter=1, polishing=False)
    x1 = SYSD_H.A @ X0 + SYSD_H.B @ first.first
    second = mpc.solve(x1, GOAL)
    assert second.status is Status.MAX_ITERATIONS
    assert second.fallback == "previous"
    assert np.all(np.isnan(second.solution.z))
    # The previous plan shifted one step, clipped to the box (DAQP's bounds can be
    # a few ulp outside).
    expected = np.clip(shifted(first.controls), LO, HI)
    assert np.array_equal(second.controls, expected)
    assert np.max(np.abs(expected - shifted(first.controls))) <= TOL["roundoff_rel"] * 30
    x2 = SYSD_H.A @ x1 + SYSD_H.B @ second.first
    third = mpc.solve(x2, GOAL)
    assert third.fallback == "previous"
    assert np.array_equal(third.controls, np.clip(shifted(expected), LO, HI))
    # A working backend again: its own solution, no fallback.
    mpc.backend = solvers.make(EXACT, mpc.qp)
    fourth = mpc.solve(x2, GOAL)
    assert fourth.fallback is None
    assert fourth.status is Status.OPTIMAL
    for plan in (first, second, third, fourth):
        assert np.all(np.isfinite(plan.controls))


def _clipped_analytic(x0) -> np.ndarray:
    return np.clip(analytic_plan(tuple(x0), 50.0).controls, LO, HI)


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize(
    ("name", "limit"),
    [
        installed_param("osqp", {"max_iter": 1, "polishing": False}, backend="osqp"),
        installed_param(EXACT, {"iter_limit": 1}, backend=EXACT),
    ],
)
def test_fallback_analytic_is_the_clipped_closed_form(name, limit, formulation):
    mpc = follower(name, SAFE, formulation, solver_settings=limit, fallback="analytic")
    plan = mpc.solve(X0, GOAL)
    assert plan.status is Status.MAX_ITERATIONS
    assert plan.fallback == "analytic"
    assert np.array_equal(plan.controls, _clipped_analytic(X0))
    # The closed form is Eq. (29): u~ = -H^-1 F' x_bar, here by a dense solve.
    xbar = mpc.xbar(X0, GOAL)
    u = np.linalg.solve(mpc.H, -mpc.F.T @ xbar).reshape(N, 2)
    err = np.max(np.abs(plan.controls - np.clip(u, LO, HI)))
    assert err <= TOL["gain_vs_solve_rel"] * np.max(np.abs(u))
    # "previous" without a previous plan falls back to the analytic one...
    mpc = follower(name, SAFE, formulation, solver_settings=limit, fallback="previous")
    plan = mpc.solve(X0, GOAL)
    assert plan.fallback == "analytic"
    assert np.array_equal(plan.controls, _clipped_analytic(X0))
    # ...and the next failure shifts that plan.
    again = mpc.solve(X0, GOAL)
    assert again.fallback == "previous"
    assert np.array_equal(again.controls, shifted(plan.controls))


@pytest.mark.parametrize(
    ("name", "limit"),
    [
        installed_param("osqp", {"max_iter": 1, "polishing": False}, backend="osqp"),
        installed_param(EXACT, {"iter_limit": 1}, backend=EXACT),
    ],
)
def test_fallback_raise_names_the_status(name, limit):
    mpc = follower(name, SAFE, solver_settings=limit)
    with pytest.raises(SolverError, match=r"returned status 'max_iterations'"):
        mpc.solve(X0, GOAL)


class Scripted(Backend):
    """A backend that returns a given ``z`` with a given status (for the policy)."""

    name = "scripted"

    def __init__(self, problem, z, status):
        self._z, self._status = z, status
        super().__init__(problem)

    def _solve(self, warm_start):
        return self._z.copy(), self._status, 1, {"raw_status": "scripted"}


@needs(EXACT)
def test_unverified_solution_is_not_applied():
    """A claimed optimum that violates a hard constraint is treated as a failure."""
    _, ref = exact("tilt", "condensed")
    mpc = follower(EXACT, ACTIVE["tilt"], fallback="analytic")
    bad = 1.01 * ref.solution.z  # the active tilt rows are now violated by ~1 %
    mpc.backend = Scripted(mpc.qp, bad, Status.OPTIMAL)
    plan = mpc.solve(X0, GOAL)
    assert plan.solution.primal_residual > 1e-3  # ~1 % of the 4.3 bound: no near miss
    assert plan.fallback == "analytic"
    assert np.array_equal(plan.controls, analytic_plan(tuple(X0), 50.0).controls)


def _two_rows_mpc(fallback: str = "analytic") -> CondensedMPC:
    """One step of ``x+ = x + u`` in 2-D with |x_1[0]| <= 0.01 and |x_1[1]| <= 1e6.

    From ``x0 = 0`` the QP variable is ``z = u_0 = x_1``, so a scripted ``z``
    sets both rows' values directly: a small bound next to a huge one.
    """
    sysd = ct.ss(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), dt=DT)
    rows = StateConstraint(np.eye(2), [-0.01, -1e6], [0.01, 1e6], name="two scales")
    return CondensedMPC(
        sysd,
        np.eye(2),
        np.eye(2),
        1,
        P=np.eye(2),
        constraints=[rows],
        # verify_tol explicit: the cases below are written for it.
        settings=MPCSettings(solver="osqp", fallback=fallback, verify_tol=1e-6),
    )


@needs("osqp")
@pytest.mark.parametrize(
    ("z", "accepted"),
    [
        # 1e-5 over the 0.01 bound: 10x verify_tol * max(1, 0.01) = 1e-6.  A
        # tolerance scaled by the largest bound (1e6) would have let it pass.
        ([0.01 + 1e-5, 0.0], False),
        ([0.01 + 0.5e-6, 0.0], True),  # within 1e-6 absolute (max(1, 0.01) = 1)
        ([0.0, 1e6 + 0.5], True),  # within 1e-6 * 1e6 of the huge bound
        ([0.0, 1e6 + 2.0], False),
        ([0.0, -1e6 - 2.0], False),  # the lower side too
        ([-0.01 - 1e-5, 0.0], False),
    ],
)
def test_verification_is_relative_to_each_bound(z, accepted):
    mpc = _two_rows_mpc()
    mpc.backend = Scripted(mpc.qp, np.array(z), Status.OPTIMAL)
    plan = mpc.solve(np.zeros(2), np.zeros((2, 2)))
    violation = max(np.max(np.abs(z) - np.array([0.01, 1e6])), 0.0)
    assert plan.solution.primal_residual == pytest.approx(violation, rel=TOL["closed_form_rel"])
    if accepted:
        assert plan.fallback is None
        assert np.array_equal(plan.first, z)
    else:
        assert plan.fallback == "analytic"
        # The analytic fallback: the unconstrained optimum from rest is u = 0.
        assert np.array_equal(plan.first, [0.0, 0.0])


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    size=st.integers(1, 12),
    log_scale=st.floats(-3.0, 7.0),
    tol=st.sampled_from([1e-9, 1e-6, 1e-3]),
)
def test_within_is_the_per_bound_rule(seed, size, log_scale, tol):
    """The fast path of the check against the rule written out elementwise."""
    from formctl.mpc import _within

    rng = np.random.default_rng(seed)
    centre = rng.standard_normal(size) * 10**log_scale
    width = rng.uniform(0.0, 1.0, size) * 10**log_scale
    lo, hi = centre - width, centre + width
    lo[rng.random(size) < 0.2] = -np.inf
    hi[rng.random(size) < 0.2] = np.inf
    # Values on, just inside and just outside the bounds, at the scale of tol.
    side = np.where(rng.random(size) < 0.5, lo, hi)
    side = np.where(np.isfinite(side), side, centre)
    nudge = rng.choice([-3.0, -1.0, -0.5, 0.0, 0.5, 1.0, 3.0], size) * tol
    v = side + nudge * np.maximum(1.0, np.abs(side))
    rule = (lo - v <= tol * np.maximum(1.0, np.abs(lo))) & (
        v - hi <= tol * np.maximum(1.0, np.abs(hi))
    )
    assert _within(v, lo, hi, tol) == bool(rule.all())


@needs("osqp")
def test_verification_checks_the_input_box_per_bound():
    sysd = ct.ss(np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), dt=DT)
    box = InputBox([-0.01, -1e6], [0.01, 1e6])
    mpc = CondensedMPC(
        sysd,
        np.eye(2),
        np.eye(2),
        1,
        P=np.eye(2),
        constraints=[box],
        # verify_tol explicit: the two cases below are written for it.
        settings=MPCSettings(solver="osqp", fallback="analytic", verify_tol=1e-6),
    )
    for z, fallback in (([0.01 + 1e-5, 0.0], "analytic"), ([0.0, 1e6 + 0.5], None)):
        mpc.backend = Scripted(mpc.qp, np.array(z), Status.OPTIMAL)
        assert mpc.solve(np.zeros(2), np.zeros((2, 2))).fallback == fallback


@pytest.mark.parametrize("accept", [True, False])
@needs(EXACT)
def test_inaccurate_solutions_only_on_request(accept):
    _, ref = exact("tilt", "condensed")
    mpc = follower(EXACT, ACTIVE["tilt"], fallback="analytic", accept_inaccurate=accept)
    mpc.backend = Scripted(mpc.qp, ref.solution.z, Status.OPTIMAL_INACCURATE)
    plan = mpc.solve(X0, GOAL)
    assert plan.status is Status.OPTIMAL_INACCURATE
    if accept:
        assert plan.fallback is None
        assert np.array_equal(plan.controls.ravel(), ref.solution.z)
    else:
        assert plan.fallback == "analytic"


# --------------------------------------------------------------------------- formulations


@pytest.mark.parametrize("scenario", [*sorted(ACTIVE), "soft-infeasible"])
# casadi:qpoases' half is the slow tier: its sparse QPs take ~0.3 s each (1.7 of
# the test's 2 s); DAQP and quadprog keep the agreement in the quick tier.
@backends(EXACT_BACKENDS, quick=("daqp", "qpsolvers:quadprog"))
def test_sparse_and_condensed_agree(name, scenario):
    if scenario == "soft-infeasible":
        constraints, x0, reference = (tilt_limit(soft=True), BOX), X0_BAD, HOVER
    else:
        constraints, x0, reference = ACTIVE[scenario], X0, GOAL
    plans = [follower(name, constraints, f).solve(x0, reference) for f in FORMULATIONS]
    assert all(p.status is Status.OPTIMAL for p in plans)
    assert rel(plans[1].first, plans[0].first) <= TOL["formulation_rel"]
    assert rel(plans[1].controls, plans[0].controls) <= TOL["formulation_rel"]


@st.composite
def feasible_cases(draw):
    """Random problems with every kind of constraint, feasible by construction.

    A random control sequence inside the box and its simulated states fix the
    bounds (box, rates, ``E x_k``) with a margin; a far reference pulls the
    optimum onto some of them.
    """
    n, m, horizon = draw(st.integers(2, 5)), draw(st.integers(1, 2)), draw(st.integers(2, 8))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    M = rng.standard_normal((n, n))
    A = M / np.linalg.norm(M, 2) * rng.uniform(0.3, 1.1)
    B = rng.standard_normal((n, m))
    sysd = ct.ss(A, B, np.eye(n), np.zeros((n, m)), dt=DT)
    Q, R, P = (np.diag(rng.uniform(0.2, 2.0, k)) for k in (n, m, n))
    x0 = rng.standard_normal(n)
    u_prev = rng.uniform(-0.5, 0.5, m)
    u = rng.uniform(-0.5, 0.5, (horizon, m))
    X = [x0]
    for k in range(horizon):
        X.append(A @ X[-1] + B @ u[k])
    X = np.array(X)
    du = np.diff(np.vstack([u_prev, u]), axis=0)
    E = rng.standard_normal((2, n))
    Ex = X[1:] @ E.T
    margin = rng.uniform(0.05, 0.5)
    constraints = (
        InputBox.symmetric(np.full(m, 0.5 + margin)),
        InputRateBox(du.min(axis=0) - margin, du.max(axis=0) + margin),
        StateConstraint(E, Ex.min(axis=0) - margin, Ex.max(axis=0) + margin),
    )
    reference = rng.standard_normal((horizon + 1, n)) * 10
    return sysd, Q, R, P, horizon, constraints, x0, reference, u_prev


@needs(EXACT)
@settings(max_examples=15, deadline=None, derandomize=True)
@given(case=feasible_cases())
def test_random_constrained_problems(case):
    """DAQP: both formulations agree and the condensed solution is a KKT point."""
    sysd, Q, R, P, horizon, constraints, x0, reference, u_prev = case
    plans, mpcs = [], []
    for formulation in FORMULATIONS:
        mpc = CondensedMPC(
            sysd,
            Q,
            R,
            horizon,
            P=P,
            constraints=constraints,
            settings=MPCSettings(solver=EXACT, formulation=formulation),
        )
        plans.append(mpc.solve(x0, reference, u_prev=u_prev))
        mpcs.append(mpc)
    assert all(p.status is Status.OPTIMAL for p in plans)
    scale = max(np.linalg.norm(plans[0].controls), 1.0)
    assert np.linalg.norm(plans[1].controls - plans[0].controls) <= TOL["formulation_rel"] * scale
    assert violation(constraints, plans[0], u_prev) <= TOL["qp_feasibility_abs"]
    mpc, z = mpcs[0], plans[0].solution.z
    q, l, u = mpc.transcription.data(x0, reference, u_prev)
    act = active_set(mpc.qp, z, l, u)
    assert np.count_nonzero(act[2] | act[3]) > 0  # the far reference makes some bind
    stationarity, dual = kkt(mpc.qp, q, z, act)
    assert stationarity <= TOL["qp_reference_kkt"]
    assert dual <= TOL["qp_reference_kkt"]


# --------------------------------------------------------------------------- validation


def vertical_mpc(constraints=(), **kw) -> CondensedMPC:
    return CondensedMPC(
        SYSD_V, Q_V, R_V, 5, P=P_V, constraints=constraints, settings=MPCSettings(**kw)
    )


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"formulation": "dense"}, ValueError, r"formulation must be one of condensed, sparse"),
        ({"fallback": "ignore"}, ValueError, r"fallback must be one of raise, previous, analytic"),
        ({"solver": 3}, TypeError, r"solver must be a backend name \(str\), got int"),
        (
            {"solver": "gurobi"},
            BackendNotAvailableError,
            r"unknown backend 'gurobi'; installed backends: analytic",
        ),
        (
            {"constraints": [InputBox.symmetric([1.0, 1.0])]},
            ValueError,
            r"constraints\[0\] \(InputBox\) must bound 1 inputs, got bounds of shape \(2,\)",
        ),
        (
            {"constraints": [InputBox.symmetric([1.0]), TILT]},
            ValueError,
            r"constraints\[1\] \(StateConstraint 'tilt'\) must act on 2 states",
        ),
        (
            {"constraints": [InputRateBox([-1.0, -1.0], [1.0, 1.0])]},
            ValueError,
            r"constraints\[0\] \(InputRateBox\) must bound 1 inputs",
        ),
        (
            {"constraints": [InputBox.symmetric([1.0]), InputBox.symmetric([2.0])]},
            ValueError,
            r"constraints\[1\]: at most one InputBox is allowed",
        ),
        (
            {"constraints": [InputRateBox([-1.0], [1.0])] * 2},
            ValueError,
            r"constraints\[1\]: at most one InputRateBox is allowed",
        ),
        ({"constraints": [object()]}, TypeError, r"constraints\[0\] must be an InputBox"),
        ({"constraints": 5}, TypeError, r"constraints must be a sequence .*, got int"),
        (
            {"constraints": [InputBox.symmetric([1.0])]},
            ValueError,
            r"the analytic backend cannot honour constraints",
        ),
        (
            {"formulation": "sparse"},
            ValueError,
            r"the sparse formulation keeps the dynamics as equality constraints",
        ),
        (
            {"solver": "osqp", "accept_inaccurate": 1},
            TypeError,
            r"accept_inaccurate must be a bool, got int",
        ),
        ({"solver": "osqp", "verify_tol": 0.0}, ValueError, r"verify_tol must be > 0"),
        (
            {"solver": "osqp", "solver_settings": {"eps": 1e-3}},
            TypeError,
            r"unknown setting\(s\) for backend 'osqp': eps",
        ),
        (
            {"solver_settings": {"eps": 1e-3}},
            TypeError,
            r"unknown setting\(s\) for backend 'analytic': eps",
        ),
        (
            {"solver_settings": {"on_constraints": "drop"}},
            ValueError,
            r"on_constraints must be one of raise, ignore, clip, got 'drop'",
        ),
        (
            {"solver": "osqp", "solver_settings": [("eps_abs", 1e-3)]},
            TypeError,
            r"solver_settings must be a dict, got list",
        ),
    ],
)
def test_invalid_arguments_raise(kwargs, error, match):
    with pytest.raises(error, match=match):
        vertical_mpc(**kwargs)


@needs("osqp")
def test_invalid_u_prev_raises():
    mpc = vertical_mpc(solver="osqp", constraints=[InputRateBox([-1.0], [1.0])])
    with pytest.raises(DimensionError, match=r"u_prev must have shape \(1,\), got shape \(2,\)"):
        mpc.solve(X0_V, GOAL_V[:6], u_prev=[0.0, 0.0])


def test_single_constraint_is_accepted():
    mpc = vertical_mpc(
        solver="analytic",
        constraints=InputBox.symmetric([1.0]),
        solver_settings={"on_constraints": "clip"},
    )
    assert len(mpc.constraints) == 1


def test_analytic_backend_clips_on_request():
    """Analytic + constraints: the unconstrained solution, flagged and clipped to the box."""
    mpc = follower(
        "analytic",
        (TILT, InputBox.symmetric([30.0, 30.0])),
        solver_settings={"on_constraints": "clip"},
    )
    plan = mpc.solve(X0, GOAL)
    assert plan.solution.constraints_ignored
    assert plan.fallback is None
    free = analytic_plan(tuple(X0), 50.0).controls
    assert np.all(np.abs(plan.controls) <= 30.0)
    # The backend's own -H^-1 q vs the planner's gain: the same system, two products.
    err = np.max(np.abs(plan.controls - np.clip(free, LO, HI)))
    assert err <= TOL["gain_vs_solve_rel"] * np.max(np.abs(free))
    # Only the box is honoured: the tilt rows stay ignored (the flag says so).
    assert np.max(np.abs(plan.states[1:, 4])) > BOUND
