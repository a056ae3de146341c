"""Cross-backend tests of :mod:`solvers`: every installed backend, one set of checks.

References are independent of the code under test: ``numpy.linalg.solve``
for the unconstrained minimiser, the ``quadprog`` package called directly
(Goldfarb-Idnani, a dual active-set method unrelated to DAQP) for the
constrained one, certified by its KKT conditions, and a phase-1 LP for
feasibility.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from qp_helpers import (
    ALL,
    CONSTRAINED,
    DETECTS_INFEASIBILITY,
    EXPECTED,
    INSTALLED,
    QUICK_PROPERTY,
    backends,
    random_pd,
    rel_err,
    tight,
)
from tolerances import TOL

from solvers import Backend, Outcome, is_available, register
from solvers.exceptions import DefinitenessError, DimensionError, NonFiniteError
from solvers.feasibility import check_feasibility
from solvers.kkt import KKTResiduals, kkt_problem, kkt_residuals
from solvers.problem import QP
from solvers.quiet import Quiet
from solvers.registry import BackendNotAvailableError, available, check_settings, make
from solvers.solution import Status


def build(name: str, qp: QP, **settings):
    """Backend ``name`` tightened to the tests' accuracy (qp_helpers.TIGHT), then ``settings``."""
    return make(name, qp, **{**tight(name), **settings})


# --------------------------------------------------------------------------- references


def reference(qp: QP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact minimiser and multipliers from quadprog, in our sign convention.

    quadprog solves ``min 1/2 x'Gx - a'x  s.t.  C'x >= b`` (first ``meq``
    equalities).  Multipliers are returned as ``y`` (rows) and ``y_box`` with
    ``H z + q + A'y + y_box = 0``, positive at an upper bound.
    """
    quadprog = pytest.importorskip("quadprog")
    n = qp.n
    cols, rhs, kind = [], [], []  # kind: (target, index, sign of our multiplier)
    eq = qp.l == qp.u
    for i in np.flatnonzero(eq):
        cols.append(qp.A[i])
        rhs.append(qp.l[i])
        kind.append(("y", i, -1.0))
    for i in np.flatnonzero(~eq & np.isfinite(qp.u)):
        cols.append(-qp.A[i])
        rhs.append(-qp.u[i])
        kind.append(("y", i, 1.0))
    for i in np.flatnonzero(~eq & np.isfinite(qp.l)):
        cols.append(qp.A[i])
        rhs.append(qp.l[i])
        kind.append(("y", i, -1.0))
    for j in np.flatnonzero(np.isfinite(qp.ub)):
        cols.append(-np.eye(n)[j])
        rhs.append(-qp.ub[j])
        kind.append(("box", j, 1.0))
    for j in np.flatnonzero(np.isfinite(qp.lb)):
        cols.append(np.eye(n)[j])
        rhs.append(qp.lb[j])
        kind.append(("box", j, -1.0))
    C = np.array(cols).T if cols else np.zeros((n, 0))
    x, *_, lam, _ = quadprog.solve_qp(qp.H, -qp.q, C, np.array(rhs), int(eq.sum()))
    y, y_box = np.zeros(qp.m), np.zeros(n)
    for (target, i, sign), mult in zip(kind, lam, strict=True):
        (y if target == "y" else y_box)[i] += sign * mult
    res = kkt_residuals(qp, x, y, y_box)
    assert res.largest <= TOL["qp_reference_kkt"], res
    return x, y, y_box


# --------------------------------------------------------------------------- problems


@st.composite
def unconstrained_problems(draw) -> QP:
    n = draw(st.integers(1, 10))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    H = random_pd(rng, n, draw(st.floats(0.1, 2.0)))  # cond(H) <= ~50
    return QP(H, rng.standard_normal(n) * draw(st.floats(0.1, 100.0)))


@st.composite
def constrained_problems(draw) -> QP:
    """Random strictly feasible problems whose unconstrained minimiser lies outside.

    ``z0`` is feasible with margin; the minimiser is pulled to ``z_far``,
    far away, so some rows or bounds are active.  A quarter of the bounds is
    infinite, and one row may be an equality.
    """
    n, m = draw(st.integers(2, 8)), draw(st.integers(1, 5))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    H = random_pd(rng, n, 0.5)
    A = rng.standard_normal((m, n))
    z0 = rng.uniform(-0.5, 0.5, n)
    lb, ub = -1.0 - rng.uniform(0, 1, n), 1.0 + rng.uniform(0, 1, n)
    lb[rng.random(n) < 0.25] = -np.inf
    ub[rng.random(n) < 0.25] = np.inf
    l, u = A @ z0 - rng.uniform(0.05, 1, m), A @ z0 + rng.uniform(0.05, 1, m)
    l[rng.random(m) < 0.25] = -np.inf
    u[rng.random(m) < 0.25] = np.inf
    if draw(st.booleans()):
        l[0] = u[0] = A[0] @ z0
    z_far = z0 + rng.standard_normal(n) * draw(st.floats(2.0, 20.0))
    return QP(H, -H @ z_far, A, l, u, lb, ub)


def infeasible_problems() -> list[QP]:
    """``z in [0, 1]^2`` with ``z0 + z1 >= 3``, as an inequality and as an equality."""
    box = {"lb": [0.0, 0.0], "ub": [1.0, 1.0]}
    return [
        QP(np.eye(2), [1.0, -1.0], A=[[1.0, 1.0]], l=[3.0], **box),
        QP(np.eye(2), [1.0, -1.0], A=[[1.0, 1.0]], l=[3.0], u=[3.0], **box),
    ]


# --------------------------------------------------------------------------- accuracy


@backends(ALL, quick=QUICK_PROPERTY)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(qp=unconstrained_problems())
def test_unconstrained_matches_closed_form(name, qp):
    z_exact = np.linalg.solve(qp.H, -qp.q)
    sol = build(name, qp).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert rel_err(sol.z, z_exact) <= TOL["qp_backend_rel"]
    assert not sol.constraints_ignored
    # Without constraints every multiplier is zero and z stationary on its own.
    res = sol.kkt_residuals(qp)
    assert res.largest <= TOL["qp_kkt_rel"], res


@backends(CONSTRAINED, quick=QUICK_PROPERTY)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(qp=constrained_problems())
def test_constrained_matches_exact_active_set(name, qp):
    z_ref, _, _ = reference(qp)
    assume(qp.active_count(z_ref) >= 1)
    sol = build(name, qp).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert rel_err(sol.z, z_ref) <= TOL["qp_backend_rel"]
    assert qp.primal_residual(sol.z) <= TOL["qp_feasibility_abs"]
    assert sol.primal_residual <= TOL["qp_feasibility_abs"]
    f_ref = qp.objective(z_ref)
    assert abs(sol.objective - f_ref) <= TOL["qp_objective_rel"] * max(abs(f_ref), 1.0)
    res = sol.kkt_residuals(qp)  # the backend's own multipliers, in the common convention
    assert res.largest <= TOL["qp_kkt_rel"], res


def _known_problems():
    """Problems of known, unique solution and multipliers (a strategy).

    :func:`solvers.kkt.kkt_problem` with strict complementarity and at most
    ``n`` active rows and bounds, so that (generically) the active gradients
    are independent and the multipliers unique.
    """

    @st.composite
    def draw_known(draw):
        n, m = draw(st.integers(2, 10)), draw(st.integers(0, 8))
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        rows = int(rng.integers(0, min(m, n) + 1))
        box = int(rng.integers(0, n - rows + 1))
        return kkt_problem(rng, n, m, rows, box, equality=draw(st.booleans()) and rows > 0)

    return draw_known()


@backends(CONSTRAINED, quick=QUICK_PROPERTY)
@settings(max_examples=15, deadline=None, derandomize=True)
@given(known=_known_problems())
def test_multipliers_are_in_the_common_convention(name, known):
    """Every backend's y, y_box: H z + q + A'y + y_box = 0, + at an upper bound, - at a lower.

    On problems built from their KKT conditions the active set and the signs
    of its multipliers are known (magnitudes 0.5-2, strict complementarity),
    so a backend that returned them in its own convention (a sign, a
    stacking of [A; I], two rows for a two-sided bound) fails here.  The
    values are checked through the KKT residuals, not against the known
    ones: how far a multiplier may move for a given residual grows with the
    conditioning of the active gradients (up to ~4e3 on these draws).
    """
    qp = known.qp
    sol = build(name, qp).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert sol.y is not None, f"{name} gives no row multipliers"
    assert sol.y_box is not None, f"{name} gives no bound multipliers"
    assert sol.y.shape == (qp.m,)
    assert sol.y_box.shape == (qp.n,)
    res = sol.kkt_residuals(qp)
    assert res.largest <= TOL["qp_kkt_rel"], res
    for got, ref in ((sol.y, known.y), (sol.y_box, known.y_box)):
        active = ref != 0
        assert np.array_equal(np.sign(got[active]), np.sign(ref[active])), (got, ref)


@backends(CONSTRAINED)
def test_backends_agree_on_an_mpc_like_problem(name, rng):
    """A box-limited, rate-coupled problem (40 variables, many active bounds)."""
    n = 40
    D = np.eye(n) - np.eye(n, k=-1)  # first differences: couples neighbours
    H = D.T @ D + 0.1 * np.eye(n)
    q = -H @ (5.0 * np.sin(np.linspace(0, 3 * np.pi, n)) + rng.normal(0, 0.1, n))
    qp = QP(
        H, q, A=D, l=np.full(n, -0.5), u=np.full(n, 0.5), lb=-np.ones(n) * 3, ub=np.ones(n) * 3
    )
    z_ref, _, _ = reference(qp)
    assert qp.active_count(z_ref) >= 10  # the test is about active constraints
    sol = build(name, qp).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert np.linalg.norm(sol.z - z_ref) / np.linalg.norm(z_ref) <= TOL["qp_backend_rel"]
    assert sol.primal_residual <= TOL["qp_feasibility_abs"]


# --------------------------------------------------------------------------- statuses


@backends(CONSTRAINED)
@pytest.mark.parametrize("index", [0, 1], ids=["inequality", "equality"])
def test_infeasible_problem_is_never_found(name, index):
    qp = infeasible_problems()[index]
    sol = build(name, qp).solve()
    assert not sol.found
    assert np.all(np.isnan(sol.z))
    assert sol.y is None
    assert sol.y_box is None
    with pytest.raises(ValueError, match=rf"backend '{name}' found no solution \(status"):
        sol.kkt_residuals(qp)
    if name in DETECTS_INFEASIBILITY:
        assert sol.status is Status.PRIMAL_INFEASIBLE, (sol.status, sol.extras)


def test_analytic_refuses_an_infeasible_problem():
    with pytest.raises(ValueError, match="cannot honour constraints"):
        make("analytic", infeasible_problems()[0])


def _needs_iterations() -> QP:
    """Unconstrained minimiser far outside a box: many bounds become active."""
    n = 12
    rng = np.random.default_rng(7)
    H = random_pd(rng, n, 0.5)
    return QP(H, -H @ (10 * rng.standard_normal(n)), lb=-np.ones(n), ub=np.ones(n))


MAX_ITER_SETTINGS = {
    "osqp": {"max_iter": 1, "polishing": False, "check_termination": 1},
    "daqp": {"iter_limit": 1},
    "qpsolvers:osqp": {"max_iter": 1, "polishing": False},
    "qpsolvers:clarabel": {"max_iter": 1},
}


@backends(sorted(MAX_ITER_SETTINGS))
def test_forced_iteration_limit_gives_max_iterations(name):
    qp = _needs_iterations()
    baseline = make(name, qp).solve()
    assert baseline.found
    if baseline.iterations:  # qpsolvers reports no count for some solvers
        assert baseline.iterations > 1
    sol = make(name, qp, **MAX_ITER_SETTINGS[name]).solve()
    assert sol.status is Status.MAX_ITERATIONS, (sol.status, sol.extras)
    assert np.all(np.isnan(sol.z))
    assert np.isnan(sol.objective)


@backends(["qpsolvers:daqp", "qpsolvers:quadprog"])
def test_unverified_failure_is_numerical_error(name):
    sol = make(name, infeasible_problems()[0], verify_infeasibility=False).solve()
    assert sol.status is Status.NUMERICAL_ERROR
    assert "not checked" in sol.extras["reason"]


@backends(["qpsolvers:daqp", "qpsolvers:quadprog", "daqp"])
def test_infeasibility_claim_carries_its_evidence(name):
    sol = make(name, infeasible_problems()[1]).solve()
    assert sol.status is Status.PRIMAL_INFEASIBLE
    if name == "daqp" and sol.extras["raw_status"] == -1:
        return  # DAQP's own certificate
    assert sol.extras["phase1_feasible"] is False


@backends(["qpsolvers:osqp", "qpsolvers:daqp"])
def test_found_but_violating_solution_is_not_optimal(name):
    qp = _needs_iterations()
    # Loose solver tolerances against a residual_tol below the violation.
    loose = {
        "qpsolvers:osqp": {"eps_abs": 1e-2, "eps_rel": 1e-2, "polishing": False},
        "qpsolvers:daqp": {"primal_tol": 1e-2},
    }[name]
    sol = make(name, qp, residual_tol=1.0, **loose).solve()
    assert sol.found
    assert sol.primal_residual > 0  # the premise: a small violation exists
    sol = make(name, qp, residual_tol=0.5 * sol.primal_residual, **loose).solve()
    assert sol.status is Status.NUMERICAL_ERROR
    assert "exceeds residual_tol" in sol.extras["reason"]


@backends(CONSTRAINED)
@pytest.mark.parametrize("seed", [0, 1])
def test_active_count_and_residual_of_a_known_solution(name, seed):
    """The common fields against a QP whose active set is known by construction.

    Two rows and two bounds are active at z*; every other bound has a slack
    >= 0.1 and two rows are absent (infinite), so the count is exactly 4.
    """
    known = kkt_problem(np.random.default_rng(seed), 8, 6, 2, 2)
    qp = known.qp
    l, u = qp.l.copy(), qp.u.copy()
    free = [i for i in range(qp.m) if known.y[i] == 0][:2]
    l[free], u[free] = -np.inf, np.inf
    qp = QP(qp.H, qp.q, qp.A, l, u, qp.lb, qp.ub)
    sol = build(name, qp).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert np.linalg.norm(sol.z - known.z) <= TOL["qp_backend_rel"] * max(
        np.linalg.norm(known.z), 1.0
    )
    assert sol.active_constraints == 4
    assert sol.active_constraints == qp.active_count(sol.z)
    assert abs(sol.primal_residual - qp.primal_residual(sol.z)) <= TOL["residual_two_ways_abs"]
    assert abs(sol.objective - qp.objective(known.z)) <= TOL["qp_objective_rel"] * max(
        abs(qp.objective(known.z)), 1.0
    )


@backends(["osqp", "daqp"])
def test_infinite_bounds_are_never_active(name):
    qp = QP(np.eye(3), [1.0, -2.0, 0.5], A=np.ones((2, 3)), lb=np.full(3, -np.inf))
    sol = make(name, qp).solve()
    assert sol.status is Status.OPTIMAL
    assert sol.active_constraints == 0
    assert sol.primal_residual == 0.0


@backends(["osqp", "daqp"])
def test_rows_of_a_problem_without_rows(name):
    """Empty l and u are accepted (and ignored); anything else is a shape error."""
    backend = make(name, QP(np.eye(2), [1.0, -1.0], lb=[-0.5, -0.5], ub=[0.5, 0.5]))
    sol = backend.solve(q=[1.0, -1.0], l=np.zeros(0), u=np.zeros(0))
    assert sol.status is Status.OPTIMAL
    with pytest.raises(DimensionError, match=r"l must have shape \(0,\), got shape \(1,\)"):
        backend.solve(l=[1.0])
    with pytest.raises(DimensionError, match=r"u must have shape \(0,\), got shape \(2,\)"):
        backend.solve(u=[1.0, 2.0])


@backends(["osqp", "daqp", "qpsolvers:quadprog"])
def test_refused_update_leaves_the_data_unchanged(name):
    qp = QP(np.eye(2), [1.0, -1.0], A=[[1.0, 1.0]], l=[-1.0], u=[0.5], lb=[-1, -1], ub=[1, 1])
    backend = build(name, qp)
    before = backend.solve()
    with pytest.raises(ValueError, match=r"at index 0: l\[0\] = 3 > u\[0\] = 0.5"):
        backend.solve(q=[5.0, 5.0], l=[3.0])
    with pytest.raises(ValueError, match="lb and ub must not contain NaN"):
        backend.solve(lb=[np.nan, 0.0])
    assert np.array_equal(backend.q, qp.q)
    assert np.array_equal(backend.l, qp.l)
    assert np.array_equal(backend.lb, qp.lb)
    after = backend.solve()  # the same QP again, from this backend's warm state
    assert np.linalg.norm(after.z - before.z) <= TOL["qp_backend_rel"] * max(
        np.linalg.norm(before.z), 1.0
    )


# --------------------------------------------------------------------------- osqp details


@backends(["osqp"])
def test_osqp_is_set_up_with_the_first_solves_data(name, rng):
    """A placeholder q at construction changes nothing: OSQP scales for the real one."""
    known = kkt_problem(rng, 12, 8, 3, 2)
    qp = known.qp
    placeholder = QP(qp.H, np.zeros(qp.n), qp.A, qp.l, qp.u, qp.lb, qp.ub)
    late = make(name, placeholder)
    first = late.solve(q=qp.q)
    direct = make(name, qp).solve()
    assert first.status is Status.OPTIMAL
    assert np.array_equal(first.z, direct.z)
    assert first.iterations == direct.iterations
    # Set up once: later solves update the same workspace.
    workspace = late._solver
    again = late.solve(q=qp.q * 1.01)
    assert late._solver is workspace
    assert again.status is Status.OPTIMAL


def test_fast_solution_is_the_dataclass():
    """``QPSolution._fast`` (the per-step constructor) builds what ``__init__`` does."""
    import dataclasses

    from solvers.solution import QPSolution

    values = {f.name: object() for f in dataclasses.fields(QPSolution)}
    a, b = QPSolution(**values), QPSolution._fast(values)
    assert vars(a) == vars(b)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.z = None


def test_deferred_solution_fields():
    """Fields ``_fast`` is told to defer are computed once, on first access, and are
    then plain fields: for ``repr``, ``replace``, ``copy`` and ``pickle`` too."""
    import copy
    import dataclasses
    import pickle

    from solvers.solution import QPSolution

    values = {f.name: f.name for f in dataclasses.fields(QPSolution)}
    calls = []

    def duals():
        calls.append("duals")
        return {"y": "late y", "y_box": "late y_box"}

    def active():
        calls.append("active")
        return {"active_constraints": 7}

    def make_one():
        later = {"y": duals, "y_box": duals, "active_constraints": active}
        return QPSolution._fast(dict(values), later)

    sol = make_one()
    assert calls == []
    assert (sol.y, sol.y_box, sol.y) == ("late y", "late y_box", "late y")
    assert calls == ["duals"]
    assert sol.active_constraints == 7
    assert calls == ["duals", "active"]
    assert sol.z == "z"  # the others as given
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.y = None
    # Every way of reading the fields computes the deferred ones.
    assert "y='late y'" in repr(make_one())
    for clone in (
        pickle.loads(pickle.dumps(make_one())),
        copy.copy(make_one()),
        dataclasses.replace(make_one()),
    ):
        assert vars(clone) == {
            **values,
            "y": "late y",
            "y_box": "late y_box",
            "active_constraints": 7,
        }
    assert QPSolution.y is None  # the class attribute is still the field's default


def _sequence(qp: QP, rng: np.random.Generator, steps: int = 6):
    """Per-step data of a receding-horizon-like sequence: q and the row bounds move."""
    for _ in range(steps):
        shift = rng.standard_normal(qp.m) * 0.05
        yield qp.q + rng.standard_normal(qp.n) * 0.3, qp.l + shift, qp.u + shift


@backends(CONSTRAINED, quick=QUICK_PROPERTY)
@settings(max_examples=10, deadline=None, derandomize=True)
@given(qp=constrained_problems(), seed=st.integers(0, 2**32 - 1))
def test_step_is_solve_without_the_checks(name, qp, seed):
    """``step`` (the controller's trusted per-step path) returns what ``solve`` does."""
    checked, trusted = build(name, qp), build(name, qp)
    for q, l, u in _sequence(qp, np.random.default_rng(seed)):
        a, b = checked.solve(q, l, u), trusted.step(q, l, u)
        assert a.status is b.status
        assert np.array_equal(a.z, b.z, equal_nan=True)
        assert np.array_equal([a.primal_residual], [b.primal_residual], equal_nan=True)
        assert a.active_constraints == b.active_constraints
        assert a.objective == b.objective or (np.isnan(a.objective) and np.isnan(b.objective))


@backends(CONSTRAINED, quick=QUICK_PROPERTY)
@settings(max_examples=5, deadline=None, derandomize=True)
@given(qp=constrained_problems(), seed=st.integers(0, 2**32 - 1))
def test_deferred_diagnostics_belong_to_their_solve(name, qp, seed):
    """The active count and the multipliers, computed on first access, are those of
    their own solve even when read after later solves (and a change of pattern)."""
    now, later = build(name, qp), build(name, qp)
    kept, read = [], []
    steps = list(_sequence(qp, np.random.default_rng(seed)))
    steps.append((qp.q, np.full(qp.m, -np.inf), np.full(qp.m, np.inf)))  # rows dropped
    for q, l, u in steps:
        a = now.step(q, l, u)
        read.append((a.active_constraints, a.y, a.y_box))
        kept.append(later.step(q, l, u))
    for (active, y, y_box), b in zip(read, kept, strict=True):
        assert b.active_constraints == active
        for mine, theirs in ((b.y, y), (b.y_box, y_box)):
            assert (mine is None) == (theirs is None)
            if mine is not None:
                assert np.array_equal(mine, theirs)


@backends(["osqp"])
@settings(max_examples=10, deadline=None, derandomize=True)
@given(qp=constrained_problems(), seed=st.integers(0, 2**32 - 1))
def test_osqp_compiled_path_is_the_public_api(name, qp, seed):
    """The calls on OSQP's compiled solver give bit for bit what its public wrapper does."""
    fast, public = build(name, qp), build(name, qp)
    rng = np.random.default_rng(seed)
    for k, (q, l, u) in enumerate(_sequence(qp, rng)):
        warm = rng.standard_normal(qp.n) if k % 2 else None
        a = fast.solve(q, l, u, warm_start=warm)
        public._ext = None  # after the first solve's setup: the public calls from now on
        b = public.solve(q, l, u, warm_start=warm)
        assert fast._ext is not None
        assert a.status is b.status
        assert a.iterations == b.iterations
        assert np.array_equal(a.z, b.z, equal_nan=True)


@backends(["osqp"])
@pytest.mark.parametrize(("setting", "value"), [("eps_abs", -1.0), ("max_iter", 0), ("rho", -0.1)])
def test_osqp_rejects_bad_settings_at_construction(name, setting, value, capsys):
    # OSQP's own reason, captured from its printing, is in the one message.
    with pytest.raises(ValueError, match=rf"OSQP rejected the settings: {setting} must be"):
        make(name, _needs_iterations(), **{setting: value})
    assert capsys.readouterr().out == ""


@pytest.mark.parametrize(
    ("name", "setting", "value", "expected"),
    [
        ("osqp", "max_iter", "abc", "an integer"),
        ("osqp", "max_iter", 1.5, "an integer"),
        ("osqp", "polishing", 1, "a bool"),
        ("osqp", "eps_abs", "1e-6", "a number"),
        ("osqp", "time_limit", "x", "a number"),
        ("daqp", "iter_limit", True, "an integer"),
        ("qpsolvers:clarabel", "max_iter", "x", "an integer"),
        ("analytic", "on_constraints", 3, "a string"),
    ],
)
def test_settings_of_the_wrong_type_are_named_at_construction(name, setting, value, expected):
    if name not in available():
        pytest.skip(f"{name} not installed")
    with pytest.raises(TypeError, match=rf"^{setting} must be {expected} for backend '{name}'"):
        check_settings(name, {setting: value})
    with pytest.raises(TypeError, match=rf"^{setting} must be {expected}"):
        make(name, QP(np.eye(2)), **{setting: value})


def test_check_settings_accepts_what_make_accepts():
    # Integers where the default is a float are numbers too.
    check_settings("osqp", {"rho": 1, "eps_abs": 1e-7, "max_iter": 10, "time_limit": 2})
    with pytest.raises(TypeError, match=r"unknown setting.*'osqp': max_itr; accepted: "):
        check_settings("osqp", {"max_itr": 10})
    with pytest.raises(BackendNotAvailableError, match="unknown backend 'bogus'"):
        check_settings("bogus", {})


@backends(["osqp"])
def test_osqp_refuses_bounds_it_was_built_without(name):
    backend = build(name, QP(np.eye(2), [1.0, -1.0]))
    with pytest.raises(ValueError, match="built without variable bounds"):
        backend.solve(lb=[0.0, 0.0])
    # The refused bounds are not kept: the problem stays unbounded, z = -q.
    assert np.all(np.isneginf(backend.lb))
    z = backend.solve().z
    assert np.linalg.norm(z - [-1.0, 1.0]) <= TOL["qp_backend_rel"] * np.sqrt(2)


# --------------------------------------------------------------------------- kkt problems


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 12),
    m=st.integers(0, 12),
    equality=st.booleans(),
)
def test_kkt_problem_satisfies_its_kkt_conditions(seed, n, m, equality):
    rng = np.random.default_rng(seed)
    rows, box = int(rng.integers(0, m + 1)), int(rng.integers(0, n + 1))
    known = kkt_problem(rng, n, m, rows, box, equality=equality and rows > 0)
    qp = known.qp
    res = kkt_residuals(qp, known.z, known.y, known.y_box)
    assert res.largest <= TOL["qp_reference_kkt"], res
    assert qp.active_count(known.z) == rows + box
    assert np.count_nonzero(qp.l == qp.u) == (1 if equality and rows else 0)
    # The exact active-set reference finds the same minimiser.
    z_ref, _, _ = reference(qp)
    assert np.linalg.norm(z_ref - known.z) <= TOL["qp_reference_kkt"] * max(
        np.linalg.norm(known.z), 1.0
    )


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((3, 2, 3, 0), {}, "rows must be between 0 and m = 2, got 3"),
        ((3, 2, 1, 4), {}, "box must be between 0 and n = 3, got 4"),
        ((3, 2, 1, 1), {"shift": 0.0}, "shift must be > 0"),
    ],
)
def test_kkt_problem_validation(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        kkt_problem(np.random.default_rng(0), *args, **kwargs)


# --------------------------------------------------------------------------- warm start


@backends(CONSTRAINED)
def test_warm_start_changes_nothing(name, rng):
    n = 10
    H = random_pd(rng, n, 0.5)
    A = rng.standard_normal((4, n))
    qp = QP(H, np.zeros(n), A, -np.ones(4), np.ones(4), -np.ones(n), np.ones(n))
    warm = build(name, qp)
    z_prev = None
    for k in range(5):
        q = -H @ (3.0 * np.cos(0.4 * k + np.arange(n)))  # shifted targets
        sol = warm.solve(q=q, warm_start=z_prev)
        cold = build(name, QP(H, q, A, qp.l, qp.u, qp.lb, qp.ub)).solve()
        assert sol.status is Status.OPTIMAL
        assert cold.status is Status.OPTIMAL
        scale = max(np.linalg.norm(cold.z), 1.0)
        assert np.linalg.norm(sol.z - cold.z) / scale <= TOL["qp_backend_rel"]
        z_prev = sol.z


def _many_active() -> QP:
    n = 30
    rng = np.random.default_rng(11)
    H = random_pd(rng, n, 0.5)
    return QP(H, -H @ (5 * rng.standard_normal(n)), lb=-np.ones(n), ub=np.ones(n))


@backends(["daqp"])
def test_daqp_hot_start_needs_fewer_iterations(name):
    qp = _many_active()
    hot = make(name, qp)
    first = hot.solve()
    q2 = qp.q * (1 + 1e-3)
    second = hot.solve(q=q2)
    cold = make(name, QP(qp.H, q2, lb=qp.lb, ub=qp.ub)).solve()
    assert first.found
    assert second.found
    assert cold.found
    assert first.iterations >= 10  # the cold solve builds the working set
    assert second.iterations < cold.iterations
    np.testing.assert_allclose(second.z, cold.z, atol=TOL["qp_backend_rel"])


@backends(["daqp"])
def test_daqp_primal_warm_start(name):
    qp = _many_active()
    z_ref, _, _ = reference(qp)
    cold = make(name, qp).solve()
    warm = make(name, qp, primal_warm_start=True).solve(warm_start=z_ref)
    assert warm.found
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.z, z_ref, atol=TOL["qp_backend_rel"])


@backends(["daqp", "qpsolvers:daqp", "qpsolvers:quadprog", "qpsolvers:clarabel"])
def test_pattern_of_finite_bounds_can_change(name, rng):
    """Rows switch between absent, one-sided, two-sided and equality between solves."""
    n = 5
    H = random_pd(rng, n, 0.5)
    A = rng.standard_normal((3, n))
    q = -H @ (4 * rng.standard_normal(n))
    inf = np.inf
    patterns = [
        ([-inf, -inf, -inf], [inf, inf, inf]),
        ([-inf, -0.5, -inf], [0.5, inf, inf]),
        ([-0.5, -0.5, 0.2], [0.5, 0.5, 0.2]),
        ([-inf, -0.5, -inf], [0.5, inf, inf]),
        ([0.1, 0.1, -inf], [0.1, 0.1, inf]),
    ]
    backend = build(name, QP(H, q, A, lb=-2 * np.ones(n), ub=2 * np.ones(n)))
    for l, u in patterns:
        z_ref, _, _ = reference(QP(H, q, A, l, u, -2 * np.ones(n), 2 * np.ones(n)))
        sol = backend.solve(l=l, u=u)
        assert sol.status is Status.OPTIMAL, (l, u, sol.status)
        assert np.linalg.norm(sol.z - z_ref) <= TOL["qp_backend_rel"] * max(
            np.linalg.norm(z_ref), 1.0
        )


# --------------------------------------------------------------------------- daqp details


# Source: DAQP include/constants.h (EXIT_* flags).
@pytest.mark.parametrize(
    ("flag", "status"),
    [
        (1, Status.OPTIMAL),
        (2, Status.NUMERICAL_ERROR),  # soft optimal: we mark no constraint soft
        (-1, Status.PRIMAL_INFEASIBLE),
        (-2, Status.NUMERICAL_ERROR),
        (-3, Status.DUAL_INFEASIBLE),
        (-4, Status.MAX_ITERATIONS),
        (-5, Status.NUMERICAL_ERROR),
        (-6, Status.NUMERICAL_ERROR),
        (-7, Status.TIME_LIMIT),
        (0, Status.NUMERICAL_ERROR),
        (-42, Status.NUMERICAL_ERROR),
    ],
)
def test_daqp_exit_flags(flag, status):
    daqp_ = pytest.importorskip("solvers.daqp_")
    assert daqp_.status_from_daqp(flag) is status


@backends(["daqp"])
def test_daqp_inconsistent_equalities_are_infeasible(name):
    qp = QP(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0], [1.0, 1.0]], l=[1.0, 2.0], u=[1.0, 2.0])
    backend = make(name, qp)  # data DAQP rejects must not break construction
    sol = backend.solve()
    assert sol.status is Status.PRIMAL_INFEASIBLE
    assert sol.extras["phase1_feasible"] is False
    # ... and the workspace recovers once the data are consistent again.
    sol = backend.solve(l=[1.0, 1.0], u=[1.0, 1.0])
    assert sol.status is Status.OPTIMAL
    np.testing.assert_allclose(sol.z, [0.5, 0.5], atol=TOL["roundoff_abs"])


@backends(["daqp"])
def test_daqp_semidefinite_hessian(name):
    qp = QP(np.diag([1.0, 0.0]), [1.0, 1.0], lb=[-1.0, -1.0], ub=[1.0, 1.0])
    sol = make(name, qp).solve()  # DAQP regularises (eps_prox < 0 by default)
    # DAQP regularises the singular Hessian (proximal-point iterations), so z is
    # off the exact vertex by its iterations' tolerance (measured 1e-11); a wrong
    # vertex is 2 away.
    np.testing.assert_allclose(sol.z, [-1.0, -1.0], atol=1e-6)
    with pytest.raises(DefinitenessError, match="positive definite for DAQP"):
        make(name, qp, eps_prox=0.0)


@backends(["daqp"])
@pytest.mark.parametrize(
    ("setting", "value", "error", "match"),
    [
        ("iter_limit", 0, ValueError, "iter_limit must be >= 1, got 0"),
        ("iter_limit", 2.5, TypeError, "iter_limit must be an integer"),
        ("primal_tol", -1e-6, ValueError, "primal_tol must be > 0"),
        ("time_limit", -1.0, ValueError, "time_limit must be >= 0"),
        (
            "primal_warm_start",
            "yes",
            TypeError,
            "primal_warm_start must be a bool for backend 'daqp', got str",
        ),
        (
            "verify_infeasibility",
            1,
            TypeError,
            "verify_infeasibility must be a bool for backend 'daqp', got int",
        ),
    ],
)
def test_daqp_setting_validation(name, setting, value, error, match):
    with pytest.raises(error, match=match):
        make(name, _many_active(), **{setting: value})


# --------------------------------------------------------------------------- qpsolvers details


@pytest.fixture
def qps():
    return pytest.importorskip("solvers.qpsolvers_")


@pytest.mark.parametrize(
    ("problem", "expected"),
    [
        (QP(np.eye(2)), True),  # nothing to satisfy
        (QP(np.eye(2), A=[[1.0, 1.0]], l=[2.0], lb=[0, 0], ub=[1, 1]), True),  # the corner
        (QP(np.eye(2), A=[[1.0, 1.0]], l=[3.0], lb=[0, 0], ub=[1, 1]), False),
        (QP(np.eye(2), A=[[1.0, 1.0]], l=[2.001], u=[2.001], lb=[0, 0], ub=[1, 1]), False),
        (QP(np.eye(2), A=[[1.0, 1.0]], l=[0.4], ub=[0.2, 0.2]), True),  # on the edge
        (QP(np.eye(2), A=[[1.0, 1.0]], l=[0.41], ub=[0.2, 0.2]), False),
        (QP(np.eye(2), A=[[1.0, 0.0], [1.0, 0.0]], l=[1.0, 2.0], u=[1.0, 2.0]), False),
        (QP(np.eye(2), A=[[1.0, 0.0], [0.0, 1.0]], l=[1.0, 2.0], u=[1.0, 2.0]), True),
        (QP(np.eye(2), A=[[1.0, 0.0]], l=[np.inf], u=[np.inf]), False),  # z0 >= inf
        (QP(np.eye(2), lb=[-np.inf, -np.inf], ub=[np.inf, -np.inf]), False),  # z1 <= -inf
    ],
    ids=[
        "free",
        "corner",
        "rows_vs_box",
        "equality_vs_box",
        "edge",
        "just_outside",
        "equalities_clash",
        "equalities_agree",
        "lower_bound_inf",
        "upper_bound_minus_inf",
    ],
)
def test_phase1_lp_closed_cases(problem, expected):
    """The one phase-1 LP every backend uses, on cases decided by inspection."""
    p = problem
    assert check_feasibility(p.A, p.l, p.u, p.lb, p.ub) is expected


def test_qpsolvers_unknown_variant_lists_installed(qps):
    with pytest.raises(BackendNotAvailableError, match=r"installed qpsolvers solvers: .+"):
        make("qpsolvers:no_such_solver", _many_active())
    with pytest.raises(TypeError, match="variant must be a string, got int"):
        qps.QpsolversBackend(_many_active(), variant=3)


@backends(["qpsolvers:quadprog"])
def test_quadprog_needs_definite_hessian(name):
    qp = QP(np.diag([1.0, 0.0]), [1.0, 1.0], lb=[-1.0, -1.0], ub=[1.0, 1.0])
    with pytest.raises(DefinitenessError, match=r"positive definite for quadprog \(smallest"):
        make(name, qp)


@backends(["qpsolvers:daqp"])
@pytest.mark.parametrize(
    ("settings_", "error", "match"),
    [
        (
            {"solver_kwargs": [1]},
            TypeError,
            r"solver_kwargs must be a table \(dict\)",
        ),
        ({"solver_kwargs": {"primal_tol": 1e-9}}, ValueError, "pass primal_tol directly"),
        ({"residual_tol": 0.0}, ValueError, "residual_tol must be > 0"),
        ({"verify_infeasibility": "no"}, TypeError, "verify_infeasibility must be a bool"),
    ],
)
def test_qpsolvers_setting_validation(name, settings_, error, match):
    with pytest.raises(error, match=match):
        make(name, _many_active(), **settings_)


@backends(["qpsolvers:daqp"])
def test_qpsolvers_solver_kwargs_reach_the_solver(name):
    qp = _many_active()
    assert make(name, qp, solver_kwargs={"cycle_tol": 10}).solve().found
    # A dual objective bound below any value makes DAQP give up at once: the
    # free-form setting reached it.  The problem is feasible, so the honest
    # status is a numerical error, backed by the phase-1 LP.
    sol = make(name, qp, solver_kwargs={"fval_bound": -1e30}).solve()
    assert sol.status is Status.NUMERICAL_ERROR
    assert sol.extras["phase1_feasible"] is True
    assert "finds feasible" in sol.extras["reason"]


_INFEASIBLE = QP(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0]], l=[3.0], lb=[0, 0], ub=[1, 1])


@backends(["qpsolvers:daqp", "qpsolvers:quadprog"])
def test_qpsolvers_silent_variants_print_nothing(name, capsys):
    """daqp and quadprog run without Quiet(): their solves, found or not, print nothing,
    and daqp's (run without catch_warnings) warn nothing either."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error" if name == "qpsolvers:daqp" else "default")
        for qp in (_many_active(), _INFEASIBLE):
            backend = make(name, qp)
            backend.solve()
            backend.solve(warm_start=np.zeros(qp.n))
    assert capsys.readouterr() == ("", "")


@backends(["qpsolvers:quadprog"])
def test_qpsolvers_warnings_of_a_solve_are_recorded(name, monkeypatch):
    """A warning raised within a solve lands in extras["warnings"], every time (not
    once per call site) and without reaching the caller's filters."""
    import warnings

    from qpsolvers.solvers import solve_function

    real = solve_function["quadprog"]

    def warns(*args, **kwargs):
        for _ in range(2):
            warnings.warn("from the solver", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setitem(solve_function, "quadprog", warns)
    backend = make(name, _many_active())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(2):
            sol = backend.solve()
            assert sol.found
            assert sol.extras["warnings"] == ["from the solver"] * 2


@backends(["qpsolvers:daqp"])
def test_qpsolvers_daqp_warnings_are_not_recorded(name, monkeypatch):
    """qpsolvers:daqp does not record warnings (its interface has none without
    verbose): one raised within a solve reaches the caller's filters."""
    from qpsolvers.solvers import solve_function

    real = solve_function["daqp"]

    def warns(*args, **kwargs):
        import warnings

        warnings.warn("from the solver", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setitem(solve_function, "daqp", warns)
    with pytest.warns(UserWarning, match="from the solver"):
        sol = make(name, _many_active()).solve()
    assert sol.found
    assert "warnings" not in sol.extras


# --------------------------------------------------------------------------- registry


def test_expected_backends_are_installed():
    missing = sorted(set(EXPECTED) - set(INSTALLED))
    if missing:
        pytest.skip(f"not installed: {', '.join(missing)}")
    assert INSTALLED[0] == "analytic"


def test_available_skips_a_family_that_fails_to_import(monkeypatch):
    import importlib

    from solvers import registry

    real = importlib.import_module

    def broken(module, *args):
        if module == "solvers.qpsolvers_":
            raise ImportError("simulated broken wrapper")
        return real(module, *args)

    monkeypatch.setattr(registry.importlib, "import_module", broken)
    names = registry.available()
    assert not any(n.startswith("qpsolvers:") for n in names)
    assert "analytic" in names


def test_make_unknown_name_lists_installed():
    with pytest.raises(BackendNotAvailableError, match=r"unknown backend 'nope'.*analytic"):
        make("nope", _many_active())
    with pytest.raises(BackendNotAvailableError, match="installed backends: analytic"):
        make("qpsolvers", _many_active())
    with pytest.raises(TypeError, match="name must be a string, got int"):
        make(3, _many_active())


@backends(ALL)
def test_unknown_setting_is_refused_by_name(name):
    with pytest.raises(TypeError, match=r"unknown setting\(s\) .*: bogus_setting"):
        make(name, QP(np.eye(2), [1.0, 1.0]), bogus_setting=1)


def test_analytic_with_constraints():
    qp = QP(np.eye(2), [-2.0, 0.5], A=[[1.0, 1.0]], u=[1.0], lb=[-1, -1], ub=[1, 1])
    with pytest.raises(ValueError, match="on_constraints='ignore' or 'clip'"):
        make("analytic", qp)
    with pytest.raises(ValueError, match="on_constraints must be one of raise, ignore, clip"):
        make("analytic", qp, on_constraints="maybe")
    ignored = make("analytic", qp, on_constraints="ignore").solve()
    np.testing.assert_allclose(ignored.z, [2.0, -0.5], atol=TOL["repeat_abs"])
    assert ignored.constraints_ignored
    clipped = make("analytic", qp, on_constraints="clip").solve()
    np.testing.assert_allclose(clipped.z, [1.0, -0.5], atol=TOL["repeat_abs"])
    assert clipped.constraints_ignored
    assert np.all(clipped.z >= qp.lb)
    assert np.all(clipped.z <= qp.ub)
    free = make("analytic", QP(np.eye(2), [-2.0, 0.5])).solve()
    assert not free.constraints_ignored
    # Multipliers only where z is the problem's KKT point: unconstrained.
    assert np.array_equal(free.y, np.zeros(0))
    assert np.array_equal(free.y_box, np.zeros(2))
    for sol in (ignored, clipped):
        assert sol.y is None
        assert sol.y_box is None
        with pytest.raises(ValueError, match="backend 'analytic' gives no multipliers here"):
            sol.kkt_residuals(qp)
    # ... and not once a bound of the data is finite.
    late = make("analytic", QP(np.eye(2), [-2.0, 0.5]), on_constraints="clip")
    assert late.solve(ub=[1.0, 1.0]).y is None
    assert late.solve(ub=[np.inf, np.inf]).y_box is not None


# --------------------------------------------------------------------------- multipliers


def test_kkt_residuals_measure_each_condition():
    """The three residuals of solvers.kkt on a hand case, z* = (1, -0.5) with z0 <= 1 active."""
    box = {"lb": [-1.0, -1.0], "ub": [1.0, 1.0]}
    qp = QP(np.eye(2), [-2.0, 0.5], A=[[1.0, 1.0]], u=[1.0], **box)
    z, y, y_box = np.array([1.0, -0.5]), np.zeros(1), np.array([1.0, 0.0])
    assert kkt_residuals(qp, z, y, y_box) == KKTResiduals(0.0, 0.0, 0.0)
    s = qp.hessian_norm * np.linalg.norm(z) + np.linalg.norm(qp.q) + 1.0
    b = 1.0 + 1.0  # 1 + max |[z; A z]|
    # A wrong sign: stationarity off by 2, and a lower-bound multiplier on z0,
    # 2 away from its lower bound (the gap, capped at b = 2).
    res = kkt_residuals(qp, z, y, -y_box)
    assert res.stationarity == pytest.approx(2.0 / s, rel=TOL["closed_form_rel"])
    assert res.complementarity == pytest.approx(1.0 * 2.0 / (s * b), rel=TOL["closed_form_rel"])
    # Multipliers 0.5 on the inactive row (gap 1 - 0.5) and on z1's inactive
    # lower bound (gap -0.5 + 1), stationary together with z0's active one.
    res = kkt_residuals(qp, z, np.array([0.5]), np.array([0.5, -0.5]))
    assert res.stationarity == 0.0
    assert res.complementarity == pytest.approx(0.5 * 0.5 / (s * b), rel=TOL["closed_form_rel"])
    # An infeasible point: A z = 1.25, 0.25 over the row bound (b = 2.25 there).
    assert kkt_residuals(qp, np.array([1.0, 0.25]), y, y_box).primal == pytest.approx(
        0.25 / 2.25, rel=TOL["closed_form_rel"]
    )
    # The data of a later solve replace the problem's: with q = (-2, 0) the
    # gradient's second entry is -0.5 and nothing balances it.
    res = kkt_residuals(qp, z, y, y_box, q=[-2.0, 0.0], ub=[1.0, 0.0])
    s_new = qp.hessian_norm * np.linalg.norm(z) + 2.0 + 1.0
    assert res.stationarity == pytest.approx(0.5 / s_new, rel=TOL["closed_form_rel"])
    assert res.primal == 0.0


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((np.zeros(3), np.zeros(1), np.zeros(2)), r"z must have shape \(2,\), got shape \(3,\)"),
        ((np.zeros(2), np.zeros(2), np.zeros(2)), r"y must have shape \(1,\)"),
        ((np.zeros(2), np.zeros(1), np.zeros(1)), r"y_box must have shape \(2,\)"),
    ],
)
def test_kkt_residuals_name_the_wrong_argument(args, match):
    qp = QP(np.eye(2), [-2.0, 0.5], A=[[1.0, 1.0]], u=[1.0])
    with pytest.raises(DimensionError, match=match):
        kkt_residuals(qp, *args)


class _PlainTuple(Backend):
    """A user backend written before multipliers existed: it returns a 4-tuple."""

    name = "plain-tuple"

    def _solve(self, warm_start):
        return np.linalg.solve(self.problem.H, -self.q), Status.OPTIMAL, 1, {}


def test_a_backend_returning_a_plain_tuple_still_works():
    register("plain-tuple", _PlainTuple)
    sol = make("plain-tuple", QP(np.eye(2), [1.0, -1.0])).solve()
    assert sol.status is Status.OPTIMAL
    np.testing.assert_array_equal(sol.z, [-1.0, 1.0])
    assert sol.y is None
    assert sol.y_box is None
    assert isinstance(Outcome(sol.z, Status.OPTIMAL, 0, {}), tuple)


def test_quiet_silences_python_streams_and_descriptors(capfd):
    """The one silencing helper: Python-level text kept or dropped, fds muted, all restored."""
    import os
    import sys

    stdout, stderr = sys.stdout, sys.stderr
    with Quiet(streams=("stdout", "stderr"), keep=True, fds=(1, 2)) as quiet:
        print("python out")
        print("python err", file=sys.stderr)
        os.write(1, b"c out\n")
        os.write(2, b"c err\n")
    assert quiet.output == "python out\npython err\n"
    assert (sys.stdout, sys.stderr) == (stdout, stderr)
    with Quiet(active=False, keep=True) as loud:
        print("shown")
    assert loud.output == ""
    with pytest.raises(RuntimeError, match="inside"), Quiet(fds=(1,)):
        raise RuntimeError("inside")
    assert sys.stdout is stdout
    # The common case (stdout only): one instance reused, nested, and left by a raise.
    plain = Quiet()
    for _ in range(2):
        with plain:
            print("dropped")
            with plain:
                print("dropped too")
            assert sys.stdout is not stdout
        assert sys.stdout is stdout
    with pytest.raises(RuntimeError, match="inside"), plain:
        raise RuntimeError("inside")
    assert sys.stdout is stdout
    os.write(1, b"after\n")
    out, err = capfd.readouterr()
    assert out == "shown\nafter\n"
    assert err == ""


@backends(["osqp", "qpsolvers:osqp"])
def test_osqp_prints_nothing(name, capfd):
    """OSQP prints "Polishing not needed" through Python's stdout when nothing is active.

    The first solve sets OSQP up; the later ones (the compiled per-step path
    of the OSQP backend) must be as quiet.
    """
    backend = make(name, QP(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0]], u=[5.0]))
    for q in ([1.0, 1.0], [1.0, -0.5], [0.5, 0.5]):
        assert backend.solve(q=q).status is Status.OPTIMAL
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"H": [[1.0, 0.0], [0.0, -1.0]]}, DefinitenessError, "positive semidefinite"),
        ({"H": [[1.0, 2.0], [0.0, 1.0]]}, DefinitenessError, "H must be symmetric"),
        ({"H": np.ones((2, 3))}, DimensionError, r"H must be a square matrix, got shape \(2, 3\)"),
        ({"q": [1.0, 2.0, 3.0]}, DimensionError, r"q must have shape \(2,\), got shape \(3,\)"),
        ({"A": np.ones((1, 3))}, DimensionError, "A must have 2 columns"),
        ({"A": np.ones((2, 2)), "l": [0.0]}, DimensionError, r"l must have shape \(2,\)"),
        (
            {"A": np.ones((2, 2)), "l": [0.0, 2.0], "u": [1.0, 1.0]},
            ValueError,
            r"at index 1: l\[1\] = 2 > u\[1\] = 1",
        ),
        ({"lb": [0.0, 1.0], "ub": [1.0, 0.0]}, ValueError, r"at index 1: lb\[1\] = 1"),
        ({"lb": [np.nan, 0.0]}, ValueError, "must not contain NaN"),
        ({"u": [1.0, 1.0]}, ValueError, "l and u need a constraint matrix A"),
        ({"q": [np.inf, 0.0]}, ValueError, "q must be finite"),
    ],
)
def test_qp_validation_errors(kwargs, error, match):
    args = {"H": np.eye(2), **kwargs}
    with pytest.raises(error, match=match):
        QP(**args)


@backends(["daqp", "qpsolvers:daqp"])
def test_solve_time_validation(name):
    backend = make(name, QP(np.eye(2), [1.0, 1.0], A=[[1.0, 0.0]], l=[-1.0], u=[1.0]))
    with pytest.raises(DimensionError, match=r"q must have shape \(2,\)"):
        backend.solve(q=[1.0])
    with pytest.raises(ValueError, match=r"at index 0: l\[0\] = 3 > u\[0\] = 1"):
        backend.solve(l=[3.0])
    with pytest.raises(DimensionError, match=r"warm_start must have shape \(2,\)"):
        backend.solve(warm_start=[0.0])
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(NonFiniteError, match="q must be finite, got NaN or inf"):
            backend.solve(q=np.array([bad, 1.0]))
        with pytest.raises(NonFiniteError, match="warm_start must be finite"):
            backend.solve(warm_start=np.array([0.0, bad]))
    with pytest.raises(ValueError, match="l and u must not contain NaN"):
        backend.solve(u=np.array([np.nan]))


def test_active_count_is_the_same_rule_two_ways(rng):
    # The backend's fused count and QP.active_count must agree (one definition).
    n = 6
    H = np.eye(n)
    A = rng.standard_normal((4, n))
    qp = QP(H, rng.standard_normal(n) * 5, A, -np.ones(4), np.ones(4), -0.3 * np.ones(n), None)
    sol = make("daqp", qp).solve()
    assert sol.found
    assert sol.active_constraints == qp.active_count(sol.z)
    assert sol.active_constraints >= 1


def test_is_available_agrees_with_available():
    """is_available(name) probes one family; it must answer as ``name in available()``."""
    names = available()
    for name in names:
        assert is_available(name), name
    for name in (
        "nope",
        "qpsolvers:",
        "casadi:",
        "qpsolvers:nope",
        "casadi:nope",
        "osqp:x",
        "",
        3,
    ):
        assert not is_available(name), name
