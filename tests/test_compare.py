"""The solver comparison report (``sims/compare/``, ``formctl compare``).

The report's numbers are checked against the files of the same runs
(``metrics.json``, ``timeseries.csv``), recomputed here from those files; the
per-step differences against the closed form against the mathematics of the
QP (no active constraint -> the unconstrained minimiser); and on the full
``aggressive`` scenario, the requirement the comparison exists for: the
analytic MPC exceeds the 25 deg tilt limit, every constrained backend holds
it within the 0.5 deg linearisation allowance.
"""

from __future__ import annotations

import base64
import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from tolerances import TOL

from formctl.follower import FollowerStrategy
from formctl.paper import TILT_LIMIT_DEG
from sims.cli import main
from sims.compare import (
    DEFAULT_BACKENDS,
    FIGURES,
    ComparisonReport,
    compare,
    input_difference,
)
from sims.log import ExitStatus, SimulationLog, SolverStats
from sims.runner import build
from sims.scenario import load_scenario

#: Short enough to be fast, long enough for the start (max tilt at ~1.5 s) and
#: the 135 deg turn (~7 s), where the analytic MPC exceeds the limit.
SHORT_S = 12.0
BACKENDS = ["analytic", "daqp", "osqp", "qpsolvers:nosuch"]


def _slug(name: str) -> str:
    return name.replace(":", "-")


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> ComparisonReport:
    scenario = load_scenario("aggressive").with_overrides(duration=SHORT_S)
    return compare(scenario, BACKENDS, out_dir=tmp_path_factory.mktemp("compare"))


# --------------------------------------------------------------------------- parsing
def _sections(md: str) -> dict[str, str]:
    """``## heading`` -> the text below it."""
    parts = re.split(r"^## (.+)$", md, flags=re.MULTILINE)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts), 2)}


def _table(text: str) -> list[dict[str, str]]:
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    head = [c.strip() for c in lines[0].strip("|").split(" | ")]
    return [
        dict(zip(head, (c.strip() for c in ln.strip("|").split(" | ")), strict=True))
        for ln in lines[2:]
    ]


def _printed_equal(cell: str, value: float | None) -> bool:
    """``cell`` is ``value`` printed with the cell's decimals (half a unit in the last place)."""
    if value is None:
        return cell == "n/a"
    decimals = len(cell.split(".")[1]) if "." in cell else 0
    # A value half-way between two printed ones rounds either way: the round-off
    # of the value and of float(cell) is allowed on top of the half unit.
    return abs(float(cell) - value) <= 0.5 * 10.0**-decimals + TOL["roundoff_abs"]


def _rows_by_backend(table: list[dict[str, str]]) -> dict[str, dict[str, str]]:
    return {row["backend"].strip("`"): row for row in table}


def _worst(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return max(present) if present else None


# --------------------------------------------------------------------------- report vs files
def test_closed_loop_table_matches_metrics_json(short):
    md = (short.out_dir / "report.md").read_text()
    rows = _rows_by_backend(_table(_sections(md)["Closed loop"]))
    assert set(rows) == {"analytic", "daqp", "osqp"}
    for backend, row in rows.items():
        m = json.loads((short.out_dir / "runs" / _slug(backend) / "metrics.json").read_text())
        vehicles = m["vehicles"].values()
        followers = [v for v in vehicles if "formation_error_m" in v]
        tilt = max(max(v["max_abs_roll_deg"], v["max_abs_pitch_deg"]) for v in vehicles)
        assert row["exit"] == m["exit_status"]
        assert _printed_equal(row["sim time [s]"], m["sim_time_s"])
        assert _printed_equal(row["max tilt [deg]"], tilt)
        fe = [f["formation_error_m"] for f in followers]
        expected = {
            "formation straight RMS [m]": _worst([f["rms_straight"] for f in fe]),
            "formation straight max [m]": _worst([f["max_straight"] for f in fe]),
            "formation turn max [m]": _worst([f["max_turn"] for f in fe]),
            "formation max [m]": _worst([f["max"] for f in fe]),
            "altitude error max [m]": _worst([f["altitude_error_m"]["max"] for f in followers]),
            "min separation [m]": m["min_separation_m"],
        }
        for column, value in expected.items():
            assert _printed_equal(row[column], value), (backend, column, row[column], value)


def test_solver_table_matches_metrics_json(short):
    md = (short.out_dir / "report.md").read_text()
    rows = _rows_by_backend(_table(_sections(md)["Solver"]))
    for backend, row in rows.items():
        m = json.loads((short.out_dir / "runs" / _slug(backend) / "metrics.json").read_text())
        st_ = m["solver_stats"]
        assert int(row["solves"]) == st_["n_solves"]
        for column, key in (("median [us]", "median_us"), ("p90 [us]", "p90_us")):
            assert _printed_equal(row[column], st_[key])
        assert _printed_equal(row["max [us]"], st_["max_us"])
        assert _printed_equal(row["iterations median"], st_["iterations"]["median"])
        assert int(row["iterations max"]) == st_["iterations"]["max"]
        assert int(row["fallbacks"]) == st_["fallbacks"]["count"]
        printed = dict(item.rsplit(" ", 1) for item in row["statuses"].split(", "))
        assert {k: int(v) for k, v in printed.items()} == st_["status_counts"]


def test_returned_numbers_are_the_json_numbers(short):
    for r in short.runs:
        m = json.loads((r.folder / "metrics.json").read_text())
        assert r.metrics == m
        assert r.numbers["median_us"] == m["solver_stats"]["median_us"]
        assert r.numbers["min_separation_m"] == m["min_separation_m"]


def _timeseries_tilt(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Times and max over vehicles of max(|phi|, |theta|) [deg], read back from the CSV."""
    with path.open() as f:
        rows = list(csv.DictReader(f))
    t = np.array(sorted({float(r["t"]) for r in rows}))
    tilt = np.zeros(t.size)
    index = {v: i for i, v in enumerate(t)}
    for r in rows:
        k = index[float(r["t"])]
        angle = math.degrees(max(abs(float(r["phi"])), abs(float(r["theta"]))))
        tilt[k] = max(tilt[k], angle)
    return t, tilt


def test_time_above_limit_is_counted_from_the_timeseries(short):
    for r in short.runs:
        t, tilt = _timeseries_tilt(r.folder / "timeseries.csv")
        above = np.sum(tilt > TILT_LIMIT_DEG) * (t[1] - t[0])
        # A count of samples times the 0.1 s period, summed two ways: round-off
        # only (~1e-14 s), where one sample more or fewer is 0.1 s.
        assert r.numbers["time_above_limit_s"] == pytest.approx(above, abs=TOL["time_grid_abs"])
        assert r.numbers["max_tilt_deg"] == pytest.approx(tilt.max(), rel=TOL["summary_stat_rel"])


# --------------------------------------------------------------------------- skipped, html
def test_a_missing_backend_is_listed_as_skipped_with_its_reason(short):
    assert [s.backend for s in short.skipped] == ["qpsolvers:nosuch"]
    reason = short.skipped[0].reason
    assert reason.startswith("not installed:")
    assert "'nosuch'" in reason
    assert "installed qpsolvers solvers" in reason
    md = (short.out_dir / "report.md").read_text()
    skipped = _sections(md)["Skipped backends"]
    assert f"- `qpsolvers:nosuch`: {reason}" in skipped
    assert not (short.out_dir / "runs" / "qpsolvers-nosuch").exists()
    with pytest.raises(KeyError, match="'qpsolvers:nosuch' has no run"):
        short.run("qpsolvers:nosuch")


def test_html_embeds_every_figure_and_loads_nothing(short):
    page = (short.out_dir / "report.html").read_text()
    sources = re.findall(r'src="([^"]*)"', page)
    assert len(sources) == len(FIGURES)
    prefix = "data:image/png;base64,"
    assert all(s.startswith(prefix) for s in sources)
    for stem, src in zip(FIGURES, sources, strict=True):
        png = (short.out_dir / f"{stem}.png").read_bytes()
        assert base64.b64decode(src[len(prefix) :]) == png  # the same figure as the PNG
    assert re.search(r"https?://|<link|<script|<iframe|href=", page) is None
    md = (short.out_dir / "report.md").read_text()
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert images == [f"{stem}.png" for stem in FIGURES]
    assert all((short.out_dir / name).is_file() for name in images)


def test_html_has_the_markdown_text(short):
    page = (short.out_dir / "report.html").read_text()
    assert f"<p>{short.outcome}</p>" in page.replace("&#x27;", "'")
    for r in short.runs:
        assert f"<td><code>{r.backend}</code></td>" in page


# --------------------------------------------------------------------------- outcome
def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match is not None, pattern
    return float(match.group(1))


def test_outcome_sentence_states_the_measured_numbers(short):
    text = short.outcome
    a = short.run("analytic").numbers
    cons = [short.run("daqp").numbers, short.run("osqp").numbers]
    assert _number(r"reached (\d+\.\d+) deg of tilt", text) == round(a["max_tilt_deg"], 2)
    assert f"({a['max_tilt_vehicle']})" in text
    assert _number(r"limit for (\d+\.\d+) s", text) == round(a["time_above_limit_s"], 1)
    assert _number(r"at most (\d+\.\d+) deg", text) == round(
        max(c["max_tilt_deg"] for c in cons), 2
    )
    fe_c = max(c["formation_max_m"] for c in cons)
    cost = _number(r"([+-]\d+\.\d+) m of worst formation error", text)
    # The sentence prints 2 decimals: half a unit in the last place, plus round-off.
    assert cost == pytest.approx(fe_c - a["formation_max_m"], abs=0.005 + TOL["roundoff_abs"])
    assert _number(r"\((\d+\.\d+) m analytic", text) == round(a["formation_max_m"], 2)
    assert _number(r"instead of (\d+\.\d+) us", text) == round(a["median_us"], 1)
    low = min(c["median_us"] for c in cons)
    assert _number(r"median solve time of (\d+\.\d+)", text) == round(low, 1)
    assert "Skipped (1): qpsolvers:nosuch" in text
    md = (short.out_dir / "report.md").read_text()
    assert text in _sections(md)["Outcome"]


def test_a_run_that_ends_early_is_reported_as_such(tmp_path):
    # Setpoint mode on 80 m legs: the analytic leader tilts past the plant's
    # 80 deg runaway limit within a second.
    scenario = load_scenario("aggressive").with_overrides(
        duration=3.0, leader={"reference_mode": "setpoint"}
    )
    report = compare(scenario, ["analytic"], out_dir=tmp_path)
    run = report.run("analytic")
    assert run.log.exit_status is ExitStatus.RUNAWAY
    assert not run.completed
    assert "The analytic run ended early (runaway)" in report.outcome
    assert "No constrained backend completed its run." in report.outcome
    row = _rows_by_backend(_table(_sections((tmp_path / "report.md").read_text())["Closed loop"]))
    assert row["analytic"]["exit"] == "runaway"


def test_a_backend_that_fails_to_build_is_skipped_with_the_error(tmp_path):
    scenario = load_scenario("aggressive").with_overrides(duration=0.5)
    report = compare(
        scenario, ["daqp"], out_dir=tmp_path, solver_settings={"daqp": {"no_such_key": 1}}
    )
    assert report.runs == []
    (skipped,) = report.skipped
    # The settings are checked when the scenario is made for the backend.
    assert skipped.reason.startswith("scenario overrides rejected:")
    assert "controller.solver_settings has unknown setting(s) for backend 'daqp': no_such_key" in (
        skipped.reason
    )
    assert "No constrained backend completed its run." in report.outcome
    assert (tmp_path / "report.html").is_file()
    sections = _sections((tmp_path / "report.md").read_text())
    for name in ("Closed loop", "Solver", "Figures", "Run folders"):
        assert "None: no backend flew." in sections[name], name


# --------------------------------------------------------------------------- differences
def test_the_analytic_run_is_its_own_closed_form(short):
    r = short.run("analytic")
    assert np.array_equal(r.log.moments, r.log.analytic_moments)
    assert r.difference.max_abs == 0.0
    assert r.difference.steps_active == 0


def test_without_active_constraints_a_qp_backend_is_the_closed_form(short):
    # A QP whose constraints are all inactive at its optimum has the
    # unconstrained minimiser: DAQP (exact active set) reproduces eq. (29).
    log = short.run("daqp").log
    du = np.abs(log.moments - log.analytic_moments).max(axis=2)
    inactive = log.active_constraints == 0
    scale = np.abs(log.analytic_moments).max()
    assert inactive.sum() > 0.5 * inactive.size
    assert du[inactive].max() <= TOL["shadow_inactive_rel"] * scale
    assert short.run("daqp").difference.max_abs_inactive == du[inactive].max()


def test_the_largest_difference_is_where_a_constraint_is_active(short):
    for backend in ("daqp", "osqp"):
        r = short.run(backend)
        d = r.difference
        log = r.log
        du = np.abs(log.moments - log.analytic_moments)
        assert d.max_abs == du.max() > 1.0  # the constraint changed the plan by O(1)
        k = int(np.flatnonzero(np.isclose(log.t, d.t_s))[0])
        v = list(log.vehicle_names).index(d.vehicle)
        assert log.active_constraints[k, v] > 0
        assert d.steps_active == int((log.active_constraints > 0).any(axis=1).sum())


@given(
    du=arrays(np.float64, (6, 3, 2), elements=st.floats(-5, 5)),
    active=arrays(np.int64, (6, 3), elements=st.integers(0, 3)),
)
def test_input_difference_is_the_largest_entry(du, active):
    log = _log(np.zeros((6, 3, 2)), du, active)
    d = input_difference(log)
    assert d.max_abs == np.abs(du).max()
    k = round(d.t_s / 0.1)
    v = list(log.vehicle_names).index(d.vehicle)
    i = ("M~theta", "M~phi").index(d.input)
    assert abs(du[k, v, i]) == d.max_abs
    free = np.abs(du).max(axis=2)[active == 0]
    assert d.max_abs_inactive == (free.max() if free.size else None)
    assert d.steps_active == int((active > 0).any(axis=1).sum())
    assert d.active_by_vehicle == {
        n: int((active[:, j] > 0).sum()) for j, n in enumerate(log.vehicle_names)
    }


def _log(moments, analytic, active, **kwargs) -> SimulationLog:
    k, v = active.shape
    base = {
        "t": np.arange(k) * 0.1,
        "states": np.zeros((k, v, 12)),
        "controls": np.zeros((k, v, 4)),
        "desired": np.zeros((k, v - 1, 3)),
        "offsets": np.array([[-5.0, 0.0], [-5.0, 5.0]])[: v - 1],
        "waypoints": np.array([[10.0, 0.0]]),
        "active_waypoint": np.zeros(k, dtype=int),
        "vehicle_names": ("leader", *(f"follower{i}" for i in range(1, v))),
        "exit_status": ExitStatus.COMPLETED,
        "exit_message": "",
        "solver": "daqp",
        "solver_stats": SolverStats("daqp"),
        "scenario": "test",
        "control_period": 0.1,
        "moments": moments,
        "analytic_moments": analytic,
        "active_constraints": active,
    }
    base.update(kwargs)
    return SimulationLog(**base)


# --------------------------------------------------------------------------- acceptance
@pytest.mark.slow
def test_aggressive_analytic_exceeds_the_limit_and_every_constrained_backend_holds_it(
    tmp_path,
):
    # On the full scenario with the default backends: without the constraint the tilt
    # exceeds 25 deg; with it every backend stays within 25 + 0.5 deg, without a fallback.
    report = compare("aggressive", out_dir=tmp_path)
    flown = {r.backend for r in report.runs}
    assert {"analytic", "osqp"} <= flown
    assert any(b.startswith("qpsolvers:") for b in flown)
    assert any(b.startswith("casadi:") for b in flown)
    assert len(report.runs) + len(report.skipped) == len(DEFAULT_BACKENDS)
    a = report.run("analytic")
    assert a.completed
    assert a.numbers["max_tilt_deg"] > TILT_LIMIT_DEG
    top = TILT_LIMIT_DEG + TOL["tilt_linearisation_deg"]
    for r in report.constrained:
        assert r.completed, (r.backend, r.log.exit_message)
        assert r.numbers["max_tilt_deg"] <= top, r.backend
        assert r.numbers["fallbacks"] == 0


# --------------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_compare_command_prints_a_summary_and_writes_the_report(tmp_path, capfd):
    scenario = tmp_path / "short.toml"
    scenario.write_text(load_scenario("aggressive").with_overrides(duration=2.0).to_toml())
    out = tmp_path / "report"
    code = main(
        ["compare", "--scenario", str(scenario), "--solvers", "analytic,osqp", "--out", str(out)]
    )
    assert code == 0
    captured = capfd.readouterr()
    assert "[1/2] analytic: completed" in captured.err
    assert "[2/2] osqp: completed" in captured.err
    assert "report:" in captured.out
    assert "The analytic MPC" in captured.out
    # OSQP's unconditional C print (osqp/osqp#785) is kept out of the output.
    assert "Polishing" not in captured.out + captured.err
    assert (out / "report.html").is_file()
    assert (out / "runs" / "osqp" / "metrics.json").is_file()


def test_compare_command_lists_a_skipped_backend(tmp_path, capsys):
    scenario = tmp_path / "short.toml"
    scenario.write_text(load_scenario("aggressive").with_overrides(duration=0.5).to_toml())
    code = main(
        [
            "compare",
            "--scenario",
            str(scenario),
            "--solvers",
            "analytic,gurobi",
            "--out",
            str(tmp_path / "r"),
            "--quiet",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert re.search(r"gurobi\s+skipped: not installed: unknown backend 'gurobi'", out)


# --------------------------------------------------------------------------- validation
@pytest.fixture(scope="module")
def tiny():
    return load_scenario("aggressive").with_overrides(duration=0.2)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"backends": "osqp"}, TypeError, "backends must be a sequence of backend names"),
        ({"backends": []}, ValueError, "backends must name at least one backend"),
        ({"backends": ["osqp", 3]}, TypeError, r"backends\[1\] must be a non-empty string"),
        ({"backends": ["osqp", "osqp"]}, ValueError, "must not repeat a name, got osqp"),
        ({"tilt_limit_deg": 0.0}, ValueError, "tilt_limit_deg"),
        ({"tilt_limit_deg": 95.0}, ValueError, "tilt_limit_deg must be < 90, got 95"),
        ({"margin_deg": -1.0}, ValueError, "margin_deg"),
        ({"margin_deg": 25.0}, ValueError, r"margin_deg must be < tilt_limit_deg \(25\)"),
        ({"soft": "yes"}, TypeError, "soft must be a bool, got str"),
        ({"solver_settings": [1]}, TypeError, "solver_settings must be a mapping"),
        ({"solver_settings": {"gurobi": {}}}, ValueError, "'gurobi', which is not among"),
        ({"solver_settings": {"osqp": 3}}, TypeError, r"solver_settings\['osqp'\] must be"),
        ({"progress": 3}, TypeError, "progress must be callable or None, got int"),
        ({"out_dir": 3}, TypeError, "out_dir must be a str or pathlib.Path, got int"),
    ],
)
def test_invalid_arguments_are_refused(tiny, tmp_path, kwargs, error, match):
    args = {"backends": ["analytic", "osqp"], "out_dir": tmp_path, **kwargs}
    with pytest.raises(error, match=match):
        compare(tiny, **args)
    assert not (tmp_path / "report.md").exists()


def test_a_scenario_of_the_wrong_type_is_refused(tmp_path):
    with pytest.raises(TypeError, match="scenario must be a Scenario, a scenario name or a path"):
        compare(3, out_dir=tmp_path)


def test_input_difference_needs_the_recorded_controls():
    log = _log(None, None, np.zeros((2, 2), dtype=int))
    with pytest.raises(ValueError, match="build the run with record_analytic=True"):
        input_difference(log)


def test_record_analytic_must_be_a_bool(tiny):
    with pytest.raises(TypeError, match="record_analytic must be a bool, got str"):
        build(tiny, record_analytic="yes")
    with pytest.raises(TypeError, match="record_analytic must be a bool, got int"):
        FollowerStrategy(0, tiny.graph(), record_analytic=1)


def test_an_unchanged_formation_error_costs_plus_zero_not_minus_zero():
    # The constrained run's worst error a round-off below the analytic one: the outcome
    # says "+0.00 m", as a user reads "no change" (it said "-0.00 m").
    from types import SimpleNamespace

    from sims.compare.outcome import _costs

    def run(error: float, name: str) -> SimpleNamespace:
        return SimpleNamespace(backend=name, numbers={"formation_max_m": error, "median_us": 10.0})

    text = _costs([run(0.37 - 1e-12, "daqp")], run(0.37, "analytic"))[0]
    assert text.startswith("+0.00 m of worst formation error")
    assert _costs([run(0.40, "daqp")], run(0.37, "analytic"))[0].startswith("+0.03 m")
    assert _costs([run(0.30, "daqp")], run(0.37, "analytic"))[0].startswith("-0.07 m")
