"""CasADi backends (``casadi:<plugin>``, ``casadi:opti``): what only they do.

References are independent of the code under test: closed forms
(``z = -H^{-1} q``, an equality-constrained KKT solve), problems built from
their KKT conditions (:func:`solvers.kkt.kkt_problem`: the solution and
multipliers are known exactly), and a phase-1 LP.  The backend-generic
contract (all of ``solvers.available()`` against quadprog) is in
``tests/test_solvers.py``.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("casadi", reason="the casadi:* backends need the casadi package")

from qp_helpers import random_pd, rel_err
from tolerances import TOL

import solvers.casadi_
from solvers.casadi_ import CasadiBackend, CasadiConicBackend, CasadiOptiBackend
from solvers.casadi_plugins import PLUGINS as PLUGIN_TABLE
from solvers.casadi_plugins import installed_plugins
from solvers.exceptions import DimensionError
from solvers.feasibility import check_feasibility
from solvers.kkt import kkt_problem
from solvers.problem import QP
from solvers.registry import BackendNotAvailableError, available, make
from solvers.solution import Status

PLUGINS = installed_plugins()
BACKENDS = [*PLUGINS, "opti"]
#: Plugins the default casadi wheel ships and that pass the probe here.
EXPECTED_PLUGINS = {"daqp", "highs", "osqp", "piqp", "proxqp", "qpoases"}
#: Report PRIMAL_INFEASIBLE on the problems of ``infeasible_problems`` by
#: themselves (no phase-1 LP): DAQP exit flag -1, HiGHS "Infeasible", OSQP
#: "primal infeasible", qpOASES' homotopy, IPOPT Infeasible_Problem_Detected.
#: piqp and proxqp run into their iteration limits there instead.
SELF_DETECTING = {"daqp", "highs", "osqp", "qpoases", "opti"}
#: Report an iteration count (qpOASES: working-set recalculations).
COUNTS_ITERATIONS = {"highs", "qpoases", "opti"}
#: Have a time limit.
TIME_LIMITED = {"highs", "opti"}

backends = pytest.mark.parametrize("name", BACKENDS)


# --------------------------------------------------------------------------- problems


def infeasible_problems() -> dict[str, QP]:
    """Hard constraints that contradict each other in three ways."""
    eye = np.eye(2)
    return {
        # z0 + z1 >= 1 but z <= 0.2
        "rows_vs_box": QP(eye, [0.0, 0.0], A=[[1.0, 1.0]], l=[1.0], ub=[0.2, 0.2]),
        # z0 >= 1 and z0 <= 0 as two rows
        "rows_vs_rows": QP(
            eye,
            [1.0, 0.0],
            A=[[1.0, 0.0], [1.0, 0.0]],
            l=[1.0, -np.inf],
            u=[
                np.inf,
                0.0,
            ],
        ),
        # z0 + z1 + z2 == 3.5 with z in [-1, 1]^3
        "equality_vs_box": QP(
            np.eye(3),
            np.ones(3),
            A=np.ones((1, 3)),
            l=[3.5],
            u=[3.5],
            lb=-np.ones(3),
            ub=np.ones(3),
        ),
    }


# --------------------------------------------------------------------------- plugins


def test_installed_plugins_are_the_verified_ones():
    assert sorted(PLUGINS) == PLUGINS
    assert set(PLUGINS) <= set(PLUGIN_TABLE)
    assert set(PLUGINS) >= EXPECTED_PLUGINS, f"missing: {EXPECTED_PLUGINS - set(PLUGINS)}"
    # CasADi's own qrqp (cycling) and ipqp (stalls on equality rows) fail the probe.
    assert "qrqp" not in PLUGINS
    assert "ipqp" not in PLUGINS
    assert installed_plugins() is installed_plugins()  # cached
    # Still importable from the backends' module, where it used to live.
    assert solvers.casadi_.installed_plugins is installed_plugins


def test_registry_lists_and_builds_casadi_backends():
    names = available()
    assert {f"casadi:{b}" for b in BACKENDS} <= set(names)
    qp = QP(np.eye(2), [1.0, -1.0], lb=[-0.5, -0.5], ub=[0.5, 0.5])
    conic = make("casadi:qpoases", qp)
    assert isinstance(conic, CasadiConicBackend)
    assert conic.name == "casadi:qpoases"
    opti = make("casadi:opti", qp)
    assert isinstance(opti, CasadiOptiBackend)
    assert opti.name == "casadi:opti"
    assert isinstance(CasadiBackend(qp, variant="opti"), CasadiOptiBackend)


def test_probe_failures_stay_buildable_by_name():
    known = kkt_problem(np.random.default_rng(1), 4, 2, 1, 1)
    sol = CasadiBackend(known.qp, variant="ipqp").solve()
    assert sol.status is Status.OPTIMAL
    assert rel_err(sol.z, known.z) <= TOL["qp_backend_rel"]


def test_import_solvers_and_formctl_stays_free_of_casadi():
    code = "import sys, solvers, solvers.registry, formctl; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------- accuracy


@backends
@settings(max_examples=8, deadline=None)
@given(
    n=st.integers(1, 12),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(0.1, 100.0),
    with_inf=st.booleans(),
)
def test_unconstrained_matches_closed_form(name, n, seed, scale, with_inf):
    rng = np.random.default_rng(seed)
    H = random_pd(rng, n, 0.5)
    q = scale * rng.standard_normal(n)
    # Rows and bounds that are present but infinite must change nothing.
    extra = {"A": rng.standard_normal((2, n)), "lb": np.full(n, -np.inf)} if with_inf else {}
    sol = CasadiBackend(QP(H, q, **extra), variant=name).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert rel_err(sol.z, np.linalg.solve(H, -q)) <= TOL["qp_backend_rel"]


CASES = {  # (n, m, active rows, active bounds, equality)
    "small": (6, 4, 2, 1, False),
    "equality": (10, 10, 3, 2, True),
    "horizon20": (40, 80, 10, 8, False),
    "box_only": (30, 0, 0, 12, False),
}


@backends
@pytest.mark.parametrize("case", CASES)
def test_constrained_matches_kkt_solution(name, case, rng):
    *shape, equality = CASES[case]
    known = kkt_problem(rng, *shape, equality=equality)
    sol = CasadiBackend(known.qp, variant=name).solve()
    assert sol.status is Status.OPTIMAL, (sol.status, sol.extras.get("reason"))
    assert rel_err(sol.z, known.z) <= TOL["qp_backend_rel"]
    assert sol.primal_residual <= TOL["qp_feasibility_abs"]
    # CasADi's multipliers, in the common convention as they are (lam_a, lam_x;
    # IPOPT's lam_g for opti), against the known ones.
    for got, ref in ((sol.y, known.y), (sol.y_box, known.y_box)):
        assert rel_err(got, ref) <= TOL["qp_kkt_rel"], (got, ref)
    res = sol.kkt_residuals(known.qp)
    assert res.largest <= TOL["qp_kkt_rel"], res


@pytest.mark.parametrize("name", ["highs", "proxqp"])
def test_rare_plugin_failures_are_reported_not_hidden(name):
    """Two problems a plugin gets wrong here; the status must say so.

    Found by hypothesis (tests/test_solvers.py): HiGHS' QP solver reaches a
    NaN objective ("Solve error"), ProxQP claims infeasibility of a feasible
    problem.  Either the plugin solves them (a fixed release) or the status
    is NUMERICAL_ERROR, never a wrong "optimal" nor a false "infeasible".
    """
    qp = RARE_FAILURES[name]
    z_ref = CasadiBackend(qp, variant="qpoases").solve().z
    sol = CasadiBackend(qp, variant=name).solve()
    if sol.found:
        assert rel_err(sol.z, z_ref) <= TOL["qp_backend_rel"]
    else:
        assert sol.status is Status.NUMERICAL_ERROR, sol.extras
        assert sol.extras["phase1_feasible"] is True
        assert name in sol.extras["reason"]


# --------------------------------------------------------------------------- statuses


@backends
@pytest.mark.parametrize("problem", infeasible_problems())
def test_infeasible_problem_is_never_found(name, problem):
    qp = infeasible_problems()[problem]
    own = CasadiBackend(qp, variant=name, verify_infeasibility=False).solve()
    assert not own.found
    assert np.all(np.isnan(own.z))
    assert "phase1_feasible" not in own.extras
    if name in SELF_DETECTING:
        assert own.status is Status.PRIMAL_INFEASIBLE, own.extras["raw_status"]
    checked = CasadiBackend(qp, variant=name).solve()
    assert checked.status is Status.PRIMAL_INFEASIBLE, checked.extras
    assert checked.extras["phase1_feasible"] is False


def _spec_with(backend: CasadiConicBackend, statuses: dict) -> None:
    backend._spec = dataclasses.replace(backend._spec, statuses=statuses)


def test_contradicted_infeasibility_claim_becomes_numerical_error():
    qp = QP(np.eye(2), [1.0, -1.0], A=[[1.0, 1.0]], u=[0.5])
    backend = CasadiBackend(qp, variant="osqp")
    _spec_with(backend, {"solved": Status.PRIMAL_INFEASIBLE})  # a solver that lies
    sol = backend.solve()
    assert sol.status is Status.NUMERICAL_ERROR
    assert sol.extras["phase1_feasible"] is True
    assert "found a feasible point" in sol.extras["reason"]


@pytest.mark.parametrize("verify", [True, False])
def test_unrecognised_status_is_numerical_error(verify):
    qp = QP(np.eye(2), [1.0, -1.0], A=[[1.0, 1.0]], u=[0.5])
    backend = CasadiBackend(qp, variant="osqp", verify_infeasibility=verify)
    _spec_with(backend, {})
    sol = backend.solve()
    assert sol.status is Status.NUMERICAL_ERROR
    assert np.all(np.isnan(sol.z))
    assert "'solved', not a recognised outcome" in sol.extras["reason"]
    assert sol.extras["raw_status"] == "solved"


def _slow_osqp_problem() -> QP:
    """Six variables, four two-sided rows and a box; OSQP needs ~100 iterations."""
    rng = np.random.default_rng(3)
    H = random_pd(rng, 6, 0.2)
    A = rng.standard_normal((4, 6))
    q = -H @ (3 * rng.standard_normal(6))
    return QP(H, q, A, -np.ones(4), np.ones(4), -np.ones(6), np.ones(6))


def test_solved_inaccurate_is_optimal_inaccurate():
    """OSQP's "solved inaccurate" is a solution to its relaxed tolerance, not an error.

    OSQP checks termination every iteration here and, at ``max_iter``, reports
    "solved inaccurate" when the residuals meet 10x its tolerances (measured:
    for ``max_iter`` 88-98; 99 iterations solve it).  CasADi's ``success`` is
    False for it by definition; the status must still carry the solution.
    """
    qp = _slow_osqp_problem()
    eps = 1e-4
    osqp_opts = {"max_iter": 90, "eps_abs": eps, "eps_rel": eps, "check_termination": 1}
    sol = CasadiBackend(
        qp, variant="osqp", options={"osqp": {**osqp_opts, "polishing": False}}
    ).solve()
    assert sol.extras["raw_status"] == "solved inaccurate"  # the premise
    assert sol.extras["success"] is False
    assert sol.status is Status.OPTIMAL_INACCURATE
    assert sol.found
    assert np.all(np.isfinite(sol.z))
    assert "relaxed tolerance" in sol.extras["reason"]
    # OSQP's relaxed primal test: violation <= 10 (eps_abs + eps_rel max|[Az; z]|).
    scale = max(np.max(np.abs(qp.A @ sol.z)), np.max(np.abs(sol.z)))
    assert sol.primal_residual <= 10 * eps * (1.0 + scale)
    # Approximate, not exact: off by about the relaxed tolerance (measured 3.6e-5;
    # cond(H) ~ 20, so 10 eps leaves room).
    exact = CasadiBackend(qp, variant="qpoases").solve()
    assert 0 < rel_err(sol.z, exact.z) <= 10 * eps


def test_claimed_solution_without_casadi_success_is_numerical_error():
    backend = CasadiBackend(_slow_osqp_problem(), variant="osqp", max_iter=1)
    # A status table that reads OSQP's iteration limit as a solution: CasADi's
    # success=False contradicts it, and the contradiction is not trusted.
    _spec_with(backend, {"maximum iterations reached": Status.OPTIMAL})
    sol = backend.solve()
    assert sol.status is Status.NUMERICAL_ERROR
    assert np.all(np.isnan(sol.z))
    assert sol.extras["reason"] == (
        "casadi:osqp returned 'maximum iterations reached', but CasADi reports success=False"
    )


@backends
def test_forced_iteration_limit_gives_max_iterations(name):
    qp = kkt_problem(np.random.default_rng(3), 20, 20, 5, 4).qp
    baseline = CasadiBackend(qp, variant=name).solve()
    assert baseline.found
    if name in COUNTS_ITERATIONS:
        assert baseline.iterations > 1
    else:
        assert baseline.iterations == -1  # documented: not reported
    sol = CasadiBackend(qp, variant=name, max_iter=1).solve()
    assert sol.status is Status.MAX_ITERATIONS, sol.extras
    assert np.all(np.isnan(sol.z))
    assert np.isnan(sol.objective)
    assert sol.extras["phase1_feasible"] is True


@pytest.mark.parametrize("name", sorted(TIME_LIMITED))
def test_time_limit_gives_time_limit(name):
    qp = kkt_problem(np.random.default_rng(3), 20, 20, 5, 4).qp
    sol = CasadiBackend(qp, variant=name, time_limit=1e-9).solve()
    assert sol.status is Status.TIME_LIMIT, sol.extras
    assert np.all(np.isnan(sol.z))


# --------------------------------------------------------------------------- warm starts


@backends
def test_warm_start_and_new_data_give_the_new_solution(name, rng):
    first = kkt_problem(rng, 8, 6, 2, 2)
    backend = CasadiBackend(first.qp, variant=name)
    sol = backend.solve()
    again = backend.solve(warm_start=sol.z)
    assert again.status is Status.OPTIMAL
    assert rel_err(again.z, first.z) <= TOL["qp_backend_rel"]
    # A different problem on the same H and A: every data vector changes.
    H, A = first.qp.H, first.qp.A
    z = rng.uniform(-1.0, 1.0, 8)
    y = np.array([1.0, -0.5, 0, 0, 0, 0])
    l, u = A @ z - 0.5, A @ z + 0.5
    u[0], l[1] = A[0] @ z, A[1] @ z
    lb, ub = z - 0.5, z + 0.5
    ub[3] = z[3]
    y_box = np.zeros(8)
    y_box[3] = 2.0
    q = -H @ z - A.T @ y - y_box
    new = backend.solve(q=q, l=l, u=u, lb=lb, ub=ub, warm_start=sol.z)
    assert new.status is Status.OPTIMAL
    assert rel_err(new.z, z) <= TOL["qp_backend_rel"]


@pytest.mark.parametrize("case", ["rows", "box_only"])
def test_qpoases_hot_start_takes_fewer_iterations(case, rng):
    shape = (30, 40, 6, 5) if case == "rows" else (30, 0, 0, 12)
    known = kkt_problem(rng, *shape)
    nearby = dataclasses.replace(
        known.qp, q=known.qp.q + 1e-3 * np.linalg.norm(known.qp.q) * rng.standard_normal(30)
    )
    hot = CasadiBackend(known.qp, variant="qpoases")
    first = hot.solve()
    second = hot.solve(q=nearby.q)
    cold = CasadiBackend(nearby, variant="qpoases").solve()
    assert first.iterations >= 5  # a cold solve builds the working set
    assert second.iterations < cold.iterations
    assert rel_err(second.z, cold.z) <= TOL["qp_backend_rel"]


def test_qpoases_starts_cold_after_a_failure(rng):
    known = kkt_problem(rng, 20, 20, 5, 4)
    backend = CasadiBackend(known.qp, variant="qpoases")
    backend.solve()
    # Pin z far outside the rows (both sides finite): no point is left.
    pinned = known.z + 10.0
    assert check_feasibility(known.qp.A, known.qp.l, known.qp.u, pinned, pinned) is False
    failed = backend.solve(lb=pinned, ub=pinned)
    assert failed.status is Status.PRIMAL_INFEASIBLE
    again = backend.solve(lb=known.qp.lb, ub=known.qp.ub)
    fresh = CasadiBackend(known.qp, variant="qpoases").solve()
    assert again.status is Status.OPTIMAL
    assert again.iterations == fresh.iterations  # the working set was rebuilt
    assert rel_err(again.z, known.z) <= TOL["qp_backend_rel"]


# --------------------------------------------------------------------------- output


def test_backends_print_nothing_when_quiet(capfd):
    installed_plugins.cache_clear()  # the probe must be quiet too
    installed_plugins()
    feasible = kkt_problem(np.random.default_rng(0), 6, 4, 2, 1).qp
    inactive = QP(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0]])  # OSQP's "no active set" note
    for name in [*BACKENDS, "ipqp"]:
        for qp in (feasible, inactive, infeasible_problems()["rows_vs_box"]):
            CasadiBackend(qp, variant=name).solve()
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


def test_print_setting_lets_the_solver_talk(capfd):
    qp = QP(np.eye(2), [1.0, -1.0], A=[[1.0, 1.0]], u=[0.5])
    CasadiBackend(qp, variant="osqp", print=True).solve()
    out, _ = capfd.readouterr()
    assert "OSQP" in out


# --------------------------------------------------------------------------- opti


def test_opti_formulation_can_be_extended_and_skips_the_qp_lp():
    """A subclass adds a constraint, as nonlinear MPC adds its dynamics."""
    rng = np.random.default_rng(5)
    H, q = random_pd(rng, 4, 0.5), rng.standard_normal(4)

    class Pinned(CasadiOptiBackend):
        pin = 0.3

        def formulate(self, opti, z, parameters):
            super().formulate(opti, z, parameters)
            opti.subject_to(z[0] == self.pin)

    sol = Pinned(QP(H, q)).solve()
    # Closed form: [[H, e0], [e0', 0]] [z; mu] = [-q; 0.3].
    e0 = np.eye(4)[:, :1]
    kkt = np.block([[H, e0], [e0.T, np.zeros((1, 1))]])
    z_ref = np.linalg.solve(kkt, np.concatenate([-q, [0.3]]))[:4]
    assert sol.status is Status.OPTIMAL
    assert rel_err(sol.z, z_ref) <= TOL["qp_backend_rel"]
    # The NLP is no longer the QP: its multipliers are not the QP's.
    assert sol.y is None
    assert sol.y_box is None
    # Infeasible only through the added constraint: the QP's LP would be wrong.
    Pinned.pin = 5.0
    bad = Pinned(QP(H, q, lb=-np.ones(4), ub=np.ones(4))).solve()
    assert not bad.found
    assert "phase1_feasible" not in bad.extras
    assert bad.extras["z_debug"].shape == (4,)


def test_opti_needs_the_box_it_is_asked_to_update():
    backend = CasadiBackend(QP(np.eye(2), [1.0, 1.0]), variant="opti")
    with pytest.raises(ValueError, match="built without variable bounds"):
        backend.solve(lb=[0.0, 0.0])


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("name", ["qpoases", "opti"])
@pytest.mark.parametrize(
    ("settings_", "error", "match"),
    [
        ({"nope": 1}, TypeError, "unknown setting.*nope"),
        ({"options": [1]}, TypeError, "options must be a dict, got list"),
        ({"tol": -1.0}, ValueError, "tol must be > 0, got -1.0"),
        ({"tol": "tight"}, TypeError, "tol must be a real number, got str"),
        ({"max_iter": 0}, ValueError, "max_iter must be >= 1, got 0"),
        ({"max_iter": 2.5}, TypeError, "max_iter must be an integer, got float"),
        ({"time_limit": 0.0}, ValueError, "time_limit must be > 0, got 0.0"),
        ({"print": 1}, TypeError, "print must be a bool for backend 'casadi:.*', got int 1"),
        ({"verify_infeasibility": "yes"}, TypeError, "verify_infeasibility must be a bool"),
    ],
)
def test_setting_validation(name, settings_, error, match):
    qp = QP(np.eye(2), [1.0, 1.0], lb=[0.0, 0.0])
    if name == "qpoases" and "time_limit" in settings_:
        match = "time_limit"  # refused either way
    with pytest.raises(error, match=match):
        CasadiBackend(qp, variant=name, **settings_)


@pytest.mark.parametrize(
    ("name", "options", "match"),
    [
        ("osqp", {"osqp": {"nope": 1}}, r"plugin 'osqp'.*Not recognised"),
        ("qpoases", {"nope": 1}, r"plugin 'qpoases'.*Unknown option: nope"),
        ("proxqp", {"proxqp": {"nope": 1}}, r"plugin 'proxqp'.*'nope' not recognized"),
        ("opti", {"ipopt": {"nope": 1}}, r"opti.*No such IPOPT option: nope"),
        ("opti", {"nope": 1}, r"opti.*Unknown option: nope"),
    ],
)
def test_options_casadi_rejects_are_reported_at_construction(name, options, match):
    qp = QP(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0]], u=[1.0])
    with pytest.raises(ValueError, match=match):
        CasadiBackend(qp, variant=name, options=options)


def test_time_limit_on_a_plugin_without_one_is_refused():
    qp = QP(np.eye(2), [1.0, 1.0], lb=[0.0, 0.0])
    with pytest.raises(ValueError, match=r"time_limit is not supported by casadi:osqp; .*highs"):
        CasadiBackend(qp, variant="osqp", time_limit=1.0)


def test_variant_validation():
    qp = QP(np.eye(2), [1.0, 1.0])
    with pytest.raises(BackendNotAvailableError, match="'nonesuch' is not usable here; usable"):
        CasadiBackend(qp, variant="nonesuch")
    with pytest.raises(BackendNotAvailableError, match="installed backends"):
        make("casadi:nonesuch", qp)
    with pytest.raises(TypeError, match="variant must be a string, got int"):
        CasadiBackend(qp, variant=3)
    with pytest.raises(ValueError, match="variant of CasadiOptiBackend must be 'opti'"):
        CasadiOptiBackend(qp, variant="osqp")
    with pytest.raises(TypeError, match=r"problem must be a solvers\.QP"):
        CasadiBackend(np.eye(2), variant="osqp")


def test_per_step_data_is_validated():
    backend = CasadiBackend(QP(np.eye(2), [1.0, 1.0], A=[[1.0, 1.0]]), variant="qpoases")
    with pytest.raises(DimensionError, match=r"q must have shape \(2,\)"):
        backend.solve(q=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="l must be <= u"):
        backend.solve(l=[2.0], u=[1.0])


# --------------------------------------------------------------------------- data

#: Problems found by hypothesis on which a plugin fails (see the test above).
RARE_FAILURES = {
    "highs": QP(
        np.array(
            [
                [
                    1.15345885,
                    0.13737505,
                    0.11167172,
                    0.13020491,
                    -0.30457039,
                    0.18098242,
                    -0.35667202,
                    -0.07332335,
                ],
                [
                    0.13737505,
                    1.64593182,
                    0.29915183,
                    -0.20763172,
                    -0.23499673,
                    -0.10164924,
                    0.53500223,
                    -0.01833192,
                ],
                [
                    0.11167172,
                    0.29915183,
                    1.01620936,
                    -0.18681151,
                    0.05238018,
                    -0.1234005,
                    -0.47255046,
                    0.04356687,
                ],
                [
                    0.13020491,
                    -0.20763172,
                    -0.18681151,
                    1.21293086,
                    -0.06106612,
                    0.39805763,
                    0.09196601,
                    -0.01658342,
                ],
                [
                    -0.30457039,
                    -0.23499673,
                    0.05238018,
                    -0.06106612,
                    1.10093884,
                    0.05853552,
                    -0.26730084,
                    -0.1346949,
                ],
                [
                    0.18098242,
                    -0.10164924,
                    -0.1234005,
                    0.39805763,
                    0.05853552,
                    0.98835951,
                    -0.09959777,
                    -0.19699414,
                ],
                [
                    -0.35667202,
                    0.53500223,
                    -0.47255046,
                    0.09196601,
                    -0.26730084,
                    -0.09959777,
                    2.01462995,
                    0.1084259,
                ],
                [
                    -0.07332335,
                    -0.01833192,
                    0.04356687,
                    -0.01658342,
                    -0.1346949,
                    -0.19699414,
                    0.1084259,
                    0.7096174,
                ],
            ]
        ),
        q=[
            1.39757126,
            0.28478329,
            0.98680784,
            -1.38068462,
            -3.9138135,
            -0.56235134,
            -3.08116395,
            2.56964996,
        ],
        A=[
            [
                0.27455741,
                -1.31265441,
                0.67138322,
                -0.53557927,
                -2.16009185,
                0.21959715,
                0.75181012,
                0.06577692,
            ],
            [
                -0.14992457,
                -1.51579861,
                -1.55818934,
                -1.26881489,
                0.620478,
                1.36664911,
                0.07276168,
                0.62707946,
            ],
            [
                0.88750348,
                1.02502831,
                -0.34023778,
                -0.01620754,
                -1.43532162,
                2.12914146,
                0.41165998,
                0.19726384,
            ],
            [
                0.97759953,
                -0.63119893,
                -0.4197342,
                0.90198326,
                -0.94731738,
                0.42536335,
                0.84576555,
                0.82645249,
            ],
        ],
        l=[1.31050273, 0.11780081, 1.07749752, -np.inf],
        u=[np.inf, 0.80902027, 2.28345814, 1.81171041],
        lb=[
            -np.inf,
            -1.65138666,
            -1.85940876,
            -1.89193562,
            -1.76508269,
            -1.40088003,
            -1.77664636,
            -1.21310487,
        ],
        ub=[np.inf, np.inf, np.inf, 1.36583048, np.inf, 1.6009469, 1.74513109, 1.93446389],
    ),
    "proxqp": QP(
        np.array(
            [[1.2347118956687977, -0.462956262176213], [-0.462956262176213, 1.5309718525228118]]
        ),
        q=[-11.453544288507112, 6.450149317542295],
        A=[
            [0.008862748789894707, 0.7825584337447195],
            [-0.7869475738809458, 1.8231241628516428],
            [0.2756898795120753, 0.453790417454438],
            [0.7608903826155325, 0.8853383825893477],
            [1.1206974719528018, -0.48473980825393065],
        ],
        l=[
            -0.24000125470159814,
            -0.9541062302366812,
            -0.2720905147633139,
            -0.9069618568182771,
            -0.30084043115727604,
        ],
        u=[
            -0.24000125470159814,
            -0.2647731703326037,
            -0.010828759905217561,
            -0.15732299202534406,
            0.30094770276763366,
        ],
        lb=[-1.1474327151859867, -np.inf],
        ub=[1.082730010433422, np.inf],
    ),
}
