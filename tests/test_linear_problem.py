"""Any linear MPC problem: the problem object, problem files, the benchmark's rows."""

from __future__ import annotations

import re
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg
from tolerances import TOL

import solvers
from formctl.exceptions import SolverError
from formctl.linear_problem import LinearMPCProblem
from sims.qpbench.problem_file import load_problem
from sims.qpbench.run import COLUMNS, BenchmarkSettings, run_benchmark
from sims.scenario import ScenarioError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_problem_loads_and_its_terminal_weight_is_the_dare(path):
    p = load_problem(path)
    # Independent of python-control's dare (which terminal_weight calls): SciPy's solver.
    P = scipy.linalg.solve_discrete_are(p.A, p.B, p.Q, p.R)
    # Two backward-stable DARE solvers agree to about cond * eps: 1e-8 leaves room
    # for the worst-conditioned shipped problem (measured identical here).
    np.testing.assert_allclose(p.P, P, rtol=1e-8, atol=1e-10 * np.abs(P).max())
    sysd = ct.c2d(ct.ss(*_continuous(path), np.eye(p.n_states), 0), p.dt)
    np.testing.assert_allclose(p.A, sysd.A, atol=TOL["repeat_abs"])


def _continuous(path: Path):
    import tomllib

    d = tomllib.loads(path.read_text())["system"]
    return np.array(d["A"], float), np.array(d["B"], float)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"R": [[-0.2]]}, r"R must be symmetric positive definite \(smallest eigenvalue -0.2\)"),
        ({"Q": [1.0, 1.0, 1.0]}, "Q must have 2 diagonal entries"),
        ({"u_min": [1.0], "u_max": [0.0]}, r"u_min\[0\] must be <= u_max\[0\]"),
        ({"terminal": "lqr"}, "terminal must be one of"),
    ],
)
def test_bad_problems_name_the_argument(kwargs, message):
    base = {"Q": [1.0, 1.0], "R": [[1.0]]}
    with pytest.raises(ValueError, match=message):
        LinearMPCProblem("p", np.eye(2), np.ones((2, 1)), 0.1, **(base | kwargs))


def test_problem_file_errors_are_located(tmp_path):
    text = (EXAMPLES / "cartpole.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("R = [0.1]", "R = [-0.1]"))
    with pytest.raises(ScenarioError, match=r"bad\.toml: cost\.R must be symmetric positive"):
        load_problem(bad)
    bad.write_text(text + "\n[extra]\n")
    with pytest.raises(ScenarioError, match="extra is not a known key"):
        load_problem(bad)


def test_sparse_is_built_where_condensing_fails():
    # The unstable cart-pole at N = 80: A^80 ~ 1e17 makes the condensed H singular.
    p = load_problem(EXAMPLES / "cartpole.toml")
    with pytest.raises(SolverError, match="not numerically positive definite"):
        p.mpc("daqp", 80)
    mpc = p.mpc("daqp", 80, formulation="sparse", fallback="previous")
    assert mpc.condensing_error is not None
    plan = mpc.solve(p.x0, p.reference_rows(80))
    assert plan.status.found
    with pytest.raises(ValueError, match="fallback='analytic' needs the condensed closed form"):
        p.mpc("daqp", 80, formulation="sparse", fallback="analytic")


@pytest.mark.parametrize("backend", ["osqp", "daqp", "qpsolvers:quadprog"])
def test_solver_time_is_the_solvers_own_where_it_has_one(backend):
    if backend not in solvers.available():
        pytest.skip(f"{backend} not installed")
    qp = solvers.QP(np.eye(2), [1.0, -1.0], A=np.ones((1, 2)), l=[-1.0], u=[1.0])
    sol = solvers.make(backend, qp).solve()
    assert 0.0 < sol.native_time <= sol.solve_time
    if backend in ("osqp", "daqp"):
        assert sol.solver_time == sol.extras["solver_time"]
        assert sol.solver_time <= sol.native_time
        if backend == "osqp":  # run_time: every phase of the call, polishing included
            assert sol.solver_time == sol.extras["osqp_run_time"]
            assert sol.solver_time >= sol.extras["osqp_solve_time"]
    else:
        assert sol.solver_time == sol.native_time


def test_benchmark_rows_one_per_solve():
    p = load_problem(EXAMPLES / "cartpole.toml")
    p = LinearMPCProblem(
        p.name, p.A, p.B, p.dt, p.Q, p.R, u_min=p.u_min, u_max=p.u_max, x0=p.x0, steps=12,
        horizon=10,
    )  # fmt: skip
    s = BenchmarkSettings(backends=("analytic", "daqp", "nosuch"), horizons=(5, 10), repeat=2,
                          tolerances=())  # fmt: skip
    r = run_benchmark(p, s)
    assert r.skipped == {"nosuch": "not installed"}
    assert len(r.rows) == 2 * 2 * 2 * 2 * 12  # backends x horizons x starts x repeats x steps
    assert all(tuple(row) == COLUMNS for row in r.rows)
    daqp = [row for row in r.rows if row["backend"] == "daqp"]
    assert all(row["status"] == "optimal" for row in daqp)
    # The reference is daqp too: the same solves, so round-off at most.
    assert max(row["first_control_error"] for row in daqp) < 1e-9
    analytic = [row for row in r.rows if row["backend"] == "analytic"]
    assert {row["status"] for row in analytic} == {"unconstrained"}  # never read as optimal


def test_the_report_s_aggregates_are_those_of_solves_csv(tmp_path):
    import json

    from sims.qpbench.aggregate import aggregate, read_solves, shifted_geometric_mean
    from sims.qpbench.report import write_benchmark

    p = load_problem(EXAMPLES / "cartpole.toml")
    p = LinearMPCProblem(
        p.name, p.A, p.B, p.dt, p.Q, p.R, u_min=p.u_min, u_max=p.u_max, x_min=p.x_min,
        x_max=p.x_max, soft=True, x0=p.x0, steps=15, horizon=8,
    )  # fmt: skip
    s = BenchmarkSettings(
        backends=("analytic", "osqp", "daqp"), horizons=(4, 8), tolerances=(1e-3, 1e-6)
    )
    files = write_benchmark(run_benchmark(p, s), tmp_path)
    for name in ("solves_csv", "report_md", "report_html", "time_vs_horizon", "accuracy_vs_time",
                 "time_cdf"):  # fmt: skip
        assert files[name].stat().st_size > 0
    rows = read_solves(files["solves_csv"])
    assert len(rows) == 3 * 2 * 2 * 15 + 2 * 15  # + OSQP's two tolerances at N = 8, warm
    assert {r["status"] for r in rows if r["backend"] != "analytic"} == {"optimal"}
    written = json.loads(files["aggregates_json"].read_text())
    assert written == json.loads(json.dumps(aggregate(rows)))  # the CSV gives the report back
    # One group by hand: daqp, N = 8, warm.
    mine = [r for r in rows if (r["backend"], r["horizon"], r["start"], r["tolerance"])
            == ("daqp", 8, "warm", "")]  # fmt: skip
    (agg,) = [
        a for a in written if (a["backend"], a["horizon"], a["start"]) == ("daqp", 8, "warm")
    ]
    ok = [r["total_time_s"] for r in mine if r["status"] == "optimal"]
    assert agg["success_rate"] == len(ok) / len(mine)
    stat = TOL["summary_stat_rel"]
    assert agg["median_total_us"] == pytest.approx(1e6 * np.median(ok), rel=stat)
    report = files["report_md"].read_text()
    assert (
        f"| daqp | 8 | warm | {100 * agg['success_rate']:.0f} % | {agg['median_total_us']:.1f} |"
        in report
    )
    # The shifted geometric mean: (prod (t + sh))^(1/n) - sh.
    t = np.array([1e-6, 4e-6, 16e-6])
    assert shifted_geometric_mean(t, shift=0.0) == pytest.approx(4e-6, rel=stat)
    sh = 10e-6
    assert shifted_geometric_mean(t) == pytest.approx(np.prod(t + sh) ** (1 / 3) - sh, rel=stat)


def test_every_backend_has_its_own_look_in_the_figures():
    """With the default colour cycle (10) 17 installed backends shared colours."""
    from sims.qpbench.report import _styles

    names = [f"backend{i:03d}" for i in range(140)]
    style = _styles(names)
    assert len({style[b]["color"] for b in names[:20]}) == 20
    assert len({(style[b]["color"], style[b]["marker"]) for b in names}) == 140
    assert _styles(names[::-1]) == style  # by name, not by the order met


def test_formctl_compare_problem_writes_the_report(tmp_path, capsys):
    from sims.cli import main

    out = tmp_path / "bench"
    args = ["compare", "--problem", str(EXAMPLES / "aircraft_pitch.toml"), "--horizons", "5,10",
            "--solvers", "analytic,daqp,nosuch", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "skipped nosuch: not installed" in text
    assert {"solves.csv", "report.md", "report.html", "time_vs_horizon.png"} <= {
        f.name for f in out.iterdir()
    }
    assert main(["compare", "--problem", str(tmp_path / "none.toml"), "--quiet"]) == 2


def test_a_rejected_answer_names_the_bound_and_by_how_much():
    # A backend whose answer is "optimal" but off a hard bound by more than verify_tol.
    p = load_problem(EXAMPLES / "aircraft_pitch.toml")
    mpc = p.mpc("osqp", 10, solver_settings={"eps_abs": 1e-1, "eps_rel": 1e-1,
                                             "polishing": False})  # fmt: skip
    mpc.verify_tol = 1e-12

    def fly() -> None:  # ADMM at eps 0.1 ends up off the elevator limit within a few steps
        for _ in range(5):
            mpc.solve(p.x0, p.reference_rows(10))

    with pytest.raises(SolverError) as info:
        fly()
    assert re.search(
        r"returned status 'optimal' but its solution breaks a hard bound: "
        r"(variable|constraint row) \d+ is \S+ against its (upper|lower) bound \S+ "
        r"\(off by \S+, allowed 1e-12\)",
        str(info.value),
    )


def test_a_backend_past_the_time_budget_is_stopped_and_its_rows_kept():
    p = load_problem(EXAMPLES / "aircraft_pitch.toml")
    s = BenchmarkSettings(backends=("daqp",), horizons=(5, 10), repeat=2, tolerances=(),
                          time_budget_s=1e-9)  # fmt: skip
    r = run_benchmark(p, s)
    assert len(r.rows) == 1  # the first solve spends the budget: nothing more is flown
    (key,) = r.skipped
    assert key == "daqp N=5 and longer"
    assert "exceeds the time budget of 1e-09 s" in r.skipped[key]
    with pytest.raises(ValueError, match="time_budget_s must be > 0"):
        BenchmarkSettings(time_budget_s=0.0)


# --------------------------------------------------------------------------- soft bounds
def _soft(p: LinearMPCProblem) -> LinearMPCProblem:
    import dataclasses

    return dataclasses.replace(p, soft=True)


def test_default_soft_penalty_is_exact_where_the_hard_bound_is_feasible():
    """An exact penalty: the soft cart-pole flies the hard one's controls, slacks zero.

    The closed loop of the hard problem (DAQP) pushes the cart against its
    velocity bound; at each of its states the soft problem with the default
    penalty (10x the largest weight) must give the same first control, which
    it does only if the penalty exceeds every bound's multiplier.
    """
    hard = load_problem(EXAMPLES / "cartpole.toml")
    soft = _soft(hard)
    N = 20
    mh, ms = hard.mpc("daqp", N), soft.mpc("daqp", N)
    ref, x = hard.reference_rows(N), np.asarray(hard.x0, float)
    active = 0
    for _ in range(hard.steps):
        ph, ps = mh.solve(x, ref), ms.solve(x, ref)
        assert ph.status.value == ps.status.value == "optimal"
        # Two QPs with one minimiser, each solved by an exact active-set method:
        # round-off (measured 1e-15), and the slacks on their bound 0; a penalty
        # below a bound's multiplier moves the minimiser instead.
        np.testing.assert_allclose(ps.first, ph.first, atol=1e-7)
        slacks = ps.solution.z[mh.transcription.n_controls :]
        assert np.max(slacks, initial=0.0) <= 1e-9
        active += ph.solution.active_constraints > 0
        x = hard.step(x, ph.first)
    assert active > 0  # the bounds did bind: the test tests the penalty


def _worst_error(p: LinearMPCProblem, name: str, N: int, steps: int) -> float:
    """Largest first-control error of ``name`` against DAQP's exact one over a closed loop,
    every step accepted (no fallback)."""
    mpc, exact = p.mpc(name, N), p.mpc("daqp", N)
    ref, x = p.reference_rows(N), np.asarray(p.x0, float)
    worst = 0.0
    for k in range(steps):
        plan = mpc.solve(x, ref)
        assert plan.fallback is None, f"step {k}: {plan.status}"
        worst = max(worst, float(np.max(np.abs(plan.first - exact.solve(x, ref).first))))
        x = p.step(x, plan.first)
    return worst


@pytest.mark.parametrize("name", [n for n in solvers.available() if n != "analytic"])
def test_every_backend_solves_the_soft_cartpole_at_every_step(name):
    """Soft bounds with the default penalty break no backend: every step is accepted (no
    fallback) and its first control is within 1 % of the input range (|F| <= 2 N) of the
    exact one.  OSQP's ADMM reaches ~5e-3 N on this ill-conditioned problem, soft or hard;
    the active-set and interior-point solvers ~1e-8."""
    p = _soft(load_problem(EXAMPLES / "cartpole.toml"))
    assert _worst_error(p, name, 20, 40) <= 0.01 * float(p.u_max[0] - p.u_min[0])
