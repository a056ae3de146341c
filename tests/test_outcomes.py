"""Honest outcomes and safe outputs (issue 10): every bad run says so, no run loses files.

Each case the issue lists has a test here: the run's verdict (``violations``
and the exit code of the contract), or a one-line error with exit code 2
decided before anything flies, and the output folder a previous run left is
never half replaced.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sims.cli import main
from sims.cli.simulate import summary_lines
from sims.evaluation.metrics import compute_metrics
from sims.evaluation.verdict import (
    EXIT_BAD_INPUT,
    EXIT_EARLY,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_VIOLATIONS,
    Limits,
    describe,
    exit_code,
    violations,
)
from sims.output import outputs
from sims.output.outdir import OutputFolder, OutputFolderError, default_folder, safe_name
from sims.plants.plant import Plant
from sims.runner import build, run, simulate
from sims.scenario import dumps, load_scenario
from sims.scenario.work import WorkTooLargeError, estimate_work

SCENARIOS = Path(__file__).resolve().parents[1] / "sims" / "scenarios"


def _doc(name: str) -> dict:
    return tomllib.loads((SCENARIOS / f"{name}.toml").read_text(encoding="utf-8"))


def _write(tmp_path: Path, doc: dict, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(dumps(doc), encoding="utf-8")
    return path


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("formctl: error: "), err
    assert "Traceback" not in err
    return lines[0]


def _kinds(metrics_file: Path) -> list[str]:
    return [v["kind"] for v in json.loads(metrics_file.read_text())["violations"]]


# --- bad runs that used to report "completed" ---------------------------------------------


@pytest.mark.slow
def test_every_solve_falling_back_breaks_the_tilt_and_fallback_limits(tmp_path, capsys):
    doc = _doc("aggressive")
    doc["controller"].update(
        solver="osqp", tilt_limit_deg=25.0, fallback="analytic", solver_settings={"max_iter": 1}
    )
    code, out, _ = _cli(
        capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--out",
        str(tmp_path / "out"), "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == EXIT_VIOLATIONS
    kinds = _kinds(tmp_path / "out" / "metrics.json")
    assert "fallback" in kinds
    assert "tilt" in kinds
    # The summary says it first, in words.
    assert out.startswith("NOT A GOOD RUN")
    assert "fell back" in out.splitlines()[1] or "tilted to" in out.splitlines()[1]


def test_followers_one_centimetre_apart_break_the_separation_limit(tmp_path, capsys):
    doc = _doc("hover")
    doc["duration"] = doc["hold_time"] = 2.0
    doc["followers"]["spacing"] = 0.01
    code, out, _ = _cli(
        capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--out",
        str(tmp_path / "out"), "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == EXIT_VIOLATIONS
    found = json.loads((tmp_path / "out" / "metrics.json").read_text())["violations"]
    sep = [v for v in found if v["kind"] == "separation"]
    assert sep
    assert sep[0]["value"] < 0.02  # the 1 cm spacing, give or take the start-up motion
    assert sep[0]["limit"] == 1.0
    assert "came within" in out


@pytest.mark.parametrize(
    "change",
    [
        pytest.param(lambda d: d.update(duration=5.0), id="duration-shorter-than-mission"),
        pytest.param(
            lambda d: (d.update(duration=5.0), d["waypoints"][-1].update(x=1e9)),
            id="waypoint-1e9-m-away",
        ),
    ],
)
def test_a_mission_cut_short_is_incomplete(tmp_path, capsys, change):
    doc = _doc("straight")
    change(doc)
    code, out, _ = _cli(
        capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--out",
        str(tmp_path / "out"), "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == EXIT_VIOLATIONS
    assert _kinds(tmp_path / "out" / "metrics.json") == ["incomplete"]
    assert "the mission was not finished" in out


def test_an_unreachable_altitude_event_is_incomplete(tmp_path, capsys):
    doc = _doc("straight")
    doc["duration"] = 20.0
    doc["waypoints"][0]["x"] = 30.0
    doc["waypoints"][0]["altitude_event"] = {"altitude": 1e5}
    doc["waypoints"].append({"label": "on", "x": 60.0, "y": 0.0})
    doc["hold_time"] = 1.0
    code, _out, _ = _cli(
        capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--out",
        str(tmp_path / "out"), "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == EXIT_VIOLATIONS
    found = json.loads((tmp_path / "out" / "metrics.json").read_text())["violations"]
    assert [v["kind"] for v in found] == ["incomplete"]
    assert found[0]["value"] > 1e4  # metres from the target altitude


def test_a_heavier_plant_than_the_model_is_an_altitude_tracking_violation():
    # The paper's controller (no offset-free tracking).  The formation follows
    # its leader, so the follower-vs-leader errors stay small; the leader
    # against its own reference shows the failure.
    scenario = load_scenario("straight").with_overrides(controller={"offset_free": False})
    vehicles = build(scenario)
    heavy = dataclasses.replace(vehicles.params, m=1.2 * vehicles.params.m)
    t = scenario.timing
    vehicles.plant = Plant(
        heavy,
        scenario.n_followers + 1,
        integration_step=t.integration_step,
        control_period=t.control_period,
        vehicle_names=scenario.vehicle_names,
    )
    log = run(vehicles)
    metrics = compute_metrics(log, limits=scenario.verdict_limits())
    assert metrics["exit_status"] == "completed"
    (found,) = [v for v in metrics["violations"] if v["kind"] == "altitude_tracking"]
    assert found["vehicle"] == "leader"
    assert found["value"] > found["limit"] == 1.0
    # The leader settles about 1.8 m low: a steady offset, not a transient.
    final = -log.states[-1, 0, 2]
    assert final < scenario.leader.altitude - 1.0
    assert exit_code(log.exit_status, metrics["violations"]) == EXIT_VIOLATIONS


def test_a_run_within_every_limit_exits_0_with_the_summary_it_always_had(tmp_path, capsys):
    code, out, err = _cli(
        capsys, "simulate", "--scenario", "hover", "--out", str(tmp_path / "h"), "--no-figures",
        "--quiet",
    )  # fmt: skip
    assert code == EXIT_OK
    assert err == ""
    metrics = json.loads((tmp_path / "h" / "metrics.json").read_text())
    assert metrics["violations"] == []
    before = {k: v for k, v in metrics.items() if k not in ("violations", "limits")}
    # Without violations the summaries are those of a run with no verdict at all.
    assert summary_lines(metrics, None) == summary_lines(before, None)
    assert outputs.summary_markdown(metrics) == outputs.summary_markdown(before)
    assert out.startswith("scenario hover")


# --- the verdict itself -----------------------------------------------------------------


def _metrics(**changes):
    m = {
        "exit_status": "completed",
        "sim_time_s": 10.0,
        "vehicles": {
            "leader": {
                "max_abs_roll_deg": 3.0,
                "max_abs_pitch_deg": 4.0,
                "t_max_tilt_s": 1.0,
                "tracking_error_m": {
                    "altitude": {"rms": 0.1, "max": 0.2, "t_max_s": 2.0},
                    "horizontal": {"rms": 0.3, "max": 0.5, "t_max_s": 3.0},
                },
            }
        },
        "min_separation_m": 4.0,
        "min_separation_at": {"vehicles": ["leader", "follower1"], "t_s": 1.0},
        "solver_stats": {"fallback_share": 0.0},
        "mission": {"done": True, "last_waypoint_distance_m": 0.0, "altitude_target_gap_m": 0.1},
    }
    m.update(changes)
    return m


def test_no_violation_within_the_limits_and_each_kind_at_its_limit():
    limits = Limits(max_tilt_deg=25.0)
    assert violations(_metrics(), limits) == []
    assert violations(_metrics(min_separation_m=1.0), limits) == []  # at the limit: held
    assert [v["kind"] for v in violations(_metrics(min_separation_m=0.99), limits)] == [
        "separation"
    ]
    assert [
        v["kind"] for v in violations(_metrics(solver_stats={"fallback_share": 0.06}), limits)
    ] == ["fallback"]
    m = _metrics()
    m["vehicles"]["leader"]["max_abs_pitch_deg"] = 25.5
    (tilt,) = violations(m, limits)
    assert (tilt["kind"], tilt["vehicle"], tilt["value"], tilt["limit"], tilt["t"]) == (
        "tilt",
        "leader",
        25.5,
        25.0,
        1.0,
    )
    assert violations(m, Limits()) == []  # no tilt limit, no tilt check


def test_incomplete_is_only_judged_on_a_run_that_went_to_its_end():
    undone = {"done": False, "last_waypoint_distance_m": 50.0, "altitude_target_gap_m": 0.0}
    assert [v["kind"] for v in violations(_metrics(mission=undone), Limits())] == ["incomplete"]
    # A run that ended early is exit 1 already; its mission is not judged again.
    assert violations(_metrics(mission=undone, exit_status="runaway"), Limits()) == []


def test_exit_codes_follow_the_contract():
    assert exit_code("completed", []) == EXIT_OK == 0
    assert exit_code("completed", [{"kind": "tilt"}]) == EXIT_VIOLATIONS == 3
    for status in ("runaway", "non_finite", "solver_failure"):
        assert exit_code(status, []) == EXIT_EARLY == 1
    assert exit_code("interrupted", [{"kind": "tilt"}]) == EXIT_INTERRUPTED == 130
    assert EXIT_BAD_INPUT == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_tilt_deg": 90.0}, "max_tilt_deg must be < 90"),
        ({"min_separation_m": -1.0}, "min_separation_m must be >= 0"),
        ({"max_fallback_share": 1.5}, r"max_fallback_share must be a share in \[0, 1\]"),
        ({"max_altitude_rms_m": 0.0}, "max_altitude_rms_m must be > 0"),
    ],
)
def test_limits_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Limits(**kwargs)


def test_limits_come_from_the_scenario(tmp_path):
    doc = _doc("hover")
    doc["limits"] = {"min_separation_m": 6.0, "max_tilt_deg": 10.0}
    scenario = load_scenario(_write(tmp_path, doc))
    assert scenario.verdict_limits() == Limits(max_tilt_deg=10.0, min_separation_m=6.0)
    doc["limits"] = {"min_separation": 6.0}
    with pytest.raises(ValueError, match=r"limits\.min_separation is not a known key"):
        load_scenario(_write(tmp_path, doc))


def test_every_violation_reads_as_a_sentence():
    for v in (
        {"kind": "tilt", "vehicle": "follower2", "value": 42.2, "limit": 25.0, "t": 12.3},
        {"kind": "separation", "vehicle": "a/b", "value": 3e-4, "limit": 1.0, "t": 1.0},
        {"kind": "fallback", "vehicle": None, "value": 1.0, "limit": 0.05, "t": None},
        {"kind": "altitude_tracking", "vehicle": "leader", "value": 9.0, "limit": 2.0, "t": 5.0},
        {"kind": "track", "vehicle": "leader", "value": 9.0, "limit": 5.0, "t": None},
        {"kind": "incomplete", "vehicle": "leader", "value": 68.0, "limit": 0.0, "t": 9.9},
        {"kind": "incomplete", "vehicle": "leader", "value": 5.0, "limit": 1.0, "t": 9.9},
    ):
        text = describe(v)
        assert "\n" not in text
        assert "None" not in text
        assert len(text) < 160


# --- errors: one line, exit 2, decided before anything flies ------------------------------


def _moving_case(tmp_path, **controller):
    doc = _doc("straight")
    doc["duration"] = 3.0
    doc.setdefault("controller", {}).update(controller)
    return str(_write(tmp_path, doc))


def _controller_case(tmp_path, **controller):
    doc = _doc("hover")
    doc.setdefault("controller", {}).update(controller)
    return str(_write(tmp_path, doc))


@pytest.mark.parametrize(
    ("controller", "expected"),
    [
        (
            {"solver": "osqp", "solver_settings": {"max_iter": "abc"}},
            "controller.solver_settings.max_iter must be an integer for backend 'osqp', got str",
        ),
        (
            {"solver": "osqp", "solver_settings": {"max_itr": 10}},
            "controller.solver_settings has unknown setting(s) for backend 'osqp': max_itr",
        ),
        (
            {"solver": "osqp", "solver_settings": {"eps_abs": -1.0}},
            "OSQP rejected the settings: eps_abs must be nonnegative",
        ),
        (
            {"solver": "daqp", "solver_settings": {"iter_limit": 2.5}},
            "controller.solver_settings.iter_limit must be an integer",
        ),
    ],
)
def test_solver_settings_are_checked_at_load(tmp_path, capsys, controller, expected):
    code, out, err = _cli(
        capsys, "simulate", "--scenario", _controller_case(tmp_path, **controller), "--out",
        str(tmp_path / "out"), "--quiet",
    )  # fmt: skip
    assert code == EXIT_BAD_INPUT
    assert expected in _one_line_error(err)
    assert out == ""
    assert not (tmp_path / "out").exists()


def test_a_solver_failure_with_fallback_raise_ends_early_with_a_readable_summary(tmp_path, capsys):
    code, out, err = _cli(
        capsys, "simulate", "--scenario",
        _moving_case(tmp_path, solver="osqp", solver_settings={"max_iter": 1}),
        "--out", str(tmp_path / "out"), "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == EXIT_EARLY
    assert "exit solver_failure" in out
    assert "median - us" in out
    assert "run ended early" in err
    assert "max_iterations" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("kind", ["directory", "unreadable", "missing", "binary"])
def test_a_scenario_path_that_cannot_be_read_is_one_line(tmp_path, capsys, monkeypatch, kind):
    path = tmp_path / "scenario.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "binary":
        path.write_bytes(b"\xff\xfe\x00\x01")
    elif kind == "unreadable":
        path.write_text('name = "x"\n')
        real = Path.read_text

        def refuse(self, *args, **kwargs):
            if self == path:
                raise PermissionError(13, "Permission denied", str(self))
            return real(self, *args, **kwargs)

        monkeypatch.setattr(Path, "read_text", refuse)  # root reads any mode
    code, _, err = _cli(capsys, "simulate", "--scenario", str(path), "--quiet")
    assert code == EXIT_BAD_INPUT
    assert str(path) in _one_line_error(err)


@pytest.mark.parametrize(
    "change",
    [
        pytest.param(lambda d: d.update(duration=1e12), id="duration-1e12"),
        pytest.param(
            lambda d: d.update(timing={"control_period": 1e-6, "integration_step": 1e-6}),
            id="steps-1e-6",
        ),
    ],
)
def test_an_absurd_run_is_refused_before_allocating(tmp_path, capsys, change):
    doc = _doc("hover")
    change(doc)
    path = _write(tmp_path, doc)
    t0 = time.perf_counter()
    code, _, err = _cli(capsys, "simulate", "--scenario", str(path), "--out", str(tmp_path / "o"))
    assert time.perf_counter() - t0 < 30.0  # refused, not attempted (it would take hours)
    assert code == EXIT_BAD_INPUT
    line = _one_line_error(err)
    assert "too large to run" in line
    assert "--force" in line
    assert not (tmp_path / "o").exists()
    with pytest.raises(WorkTooLargeError):
        simulate(path)


def test_the_work_estimate_counts_vehicles_and_steps():
    w = estimate_work(load_scenario("hover"))
    assert (w.control_steps, w.vehicles, w.integration_steps) == (100, 4, 1000)
    assert w.too_large is None
    big = estimate_work(load_scenario("hover").with_overrides(duration=1e7))
    assert "vehicle steps" in big.too_large


@pytest.mark.parametrize("section", ["leader", "followers"])
def test_weights_without_a_stabilising_terminal_weight_are_one_line(tmp_path, capsys, section):
    doc = _doc("hover")
    doc.setdefault(section, {})["horizontal_q"] = [0.0] * 8
    code, _, err = _cli(capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--quiet")
    assert code == EXIT_BAD_INPUT
    line = _one_line_error(err)
    assert "cannot build the controllers" in line
    assert "DARE" in line


def test_compare_with_no_installed_backend_exits_2(tmp_path, capsys):
    code, _, err = _cli(
        capsys, "compare", "--scenario", "hover", "--solvers", "bogus", "--out",
        str(tmp_path / "c"), "--quiet",
    )  # fmt: skip
    assert code == EXIT_BAD_INPUT
    assert "bogus" in _one_line_error(err)
    assert not (tmp_path / "c").exists()


def test_an_unexpected_error_is_one_line_and_debug_shows_the_traceback(capsys, monkeypatch):
    import sims.scenario

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(sims.scenario, "load_scenario", broken)
    code, _, err = _cli(capsys, "simulate", "--quiet")
    assert code == EXIT_EARLY
    assert err.strip() == (
        "formctl: internal error: ZeroDivisionError: boom "
        "(run with --debug for the traceback, and please report it)"
    )
    with pytest.raises(ZeroDivisionError):
        main(["simulate", "--quiet", "--debug"])


# --- output folders -----------------------------------------------------------------------


def test_out_is_an_existing_file(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("mine")
    code, out, err = _cli(capsys, "simulate", "--scenario", "hover", "--out", str(target))
    assert code == EXIT_BAD_INPUT
    assert "exists and is not a folder" in _one_line_error(err)
    assert target.read_text() == "mine"
    assert out == ""


def test_out_under_a_file_or_too_long(tmp_path, capsys):
    (tmp_path / "f").write_text("")
    code, _, err = _cli(capsys, "simulate", "--scenario", "hover", "--out", str(tmp_path / "f/x"))
    assert code == EXIT_BAD_INPUT
    assert "cannot write the output folder" in _one_line_error(err)
    code, _, err = _cli(capsys, "simulate", "--scenario", "hover", "--out", "x" * 5000)
    assert code == EXIT_BAD_INPUT
    assert "characters long" in _one_line_error(err)


def test_out_in_a_read_only_folder(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    if os.geteuid() == 0:  # root writes anywhere: make the OS's refusal happen
        import tempfile

        def refuse(*args, **kwargs):
            raise PermissionError(13, "Permission denied", str(locked))

        monkeypatch.setattr(tempfile, "mkdtemp", refuse)
    else:
        locked.chmod(0o555)
    try:
        code, _, err = _cli(
            capsys, "simulate", "--scenario", "hover", "--out", str(locked / "run")
        )
    finally:
        locked.chmod(0o755)
    assert code == EXIT_BAD_INPUT
    assert "Permission denied" in _one_line_error(err)
    assert list(locked.iterdir()) == []


def test_a_long_scenario_name_gets_a_bounded_default_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    doc = _doc("hover")
    doc["name"] = "n" * 5000
    doc["duration"] = doc["hold_time"] = 1.0
    code, _out, _ = _cli(
        capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--no-figures", "--quiet"
    )
    assert code == EXIT_OK
    (folder,) = (tmp_path / "runs").iterdir()
    assert len(folder.name) <= 80
    assert (folder / "metrics.json").is_file()


@pytest.mark.parametrize("name", ["../../x", "/abs/olute", "..", "a/../../b", "", " ."])
def test_the_default_folder_stays_under_runs(name):
    folder = default_folder(name)
    assert folder.parent == Path("runs")
    assert folder.name not in ("", ".", "..")
    assert "/" not in folder.name
    assert not folder.name.startswith(".")


def test_a_scenario_named_dot_dot_writes_under_runs(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    doc = _doc("hover")
    doc["name"] = "../../x"
    doc["duration"] = doc["hold_time"] = 1.0
    code, _, _ = _cli(
        capsys, "simulate", "--scenario", str(_write(tmp_path, doc)), "--no-figures", "--quiet"
    )
    assert code == EXIT_OK
    assert (tmp_path / "runs" / safe_name("../../x") / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml", "runs"]


def _short(tmp_path: Path, name: str = "short.toml") -> str:
    doc = _doc("hover")
    doc["duration"] = doc["hold_time"] = 1.0
    return str(_write(tmp_path, doc, name))


def test_an_existing_run_folder_is_refused_then_replaced_whole(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    for name in ("metrics.json", "summary.md", "old_figure.png"):
        (out / name).write_text("previous")
    code, _, err = _cli(capsys, "simulate", "--scenario", _short(tmp_path), "--out", str(out))
    assert code == EXIT_BAD_INPUT
    assert "holds a previous run" in _one_line_error(err)
    assert "--overwrite" in err
    assert (out / "metrics.json").read_text() == "previous"
    code, _, _ = _cli(
        capsys, "simulate", "--scenario", _short(tmp_path), "--out", str(out), "--overwrite",
        "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == EXIT_OK
    names = sorted(p.name for p in out.iterdir())
    assert "old_figure.png" not in names
    assert "run.log" in names
    assert json.loads((out / "metrics.json").read_text())["exit_status"] == "completed"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_overwrite_never_replaces_a_folder_that_holds_no_run(tmp_path, capsys):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("precious")
    code, _, err = _cli(
        capsys, "simulate", "--scenario", "hover", "--out", str(mine), "--overwrite"
    )
    assert code == EXIT_BAD_INPUT
    assert "holds no run" in _one_line_error(err)
    assert (mine / "chapter1.tex").read_text() == "precious"
    with pytest.raises(OutputFolderError, match="holds the current directory"):
        OutputFolder(Path.cwd().parent, overwrite=True)


@pytest.mark.slow
def test_ctrl_c_while_writing_leaves_the_previous_run_intact(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", _short(tmp_path), "--out", str(out), "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    real = outputs.write_outputs

    def interrupted(log, out_dir, **kwargs):
        real(log, out_dir, figures=False, metrics=kwargs.get("metrics"))  # some files exist
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs, "write_outputs", interrupted)
    code, _, err = _cli(
        capsys, "simulate", "--scenario", _short(tmp_path), "--out", str(out), "--overwrite",
        "--quiet",
    )  # fmt: skip
    assert code == EXIT_INTERRUPTED
    assert "interrupted" in err
    assert "Traceback" not in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "short.toml"]  # no half folder


def test_ctrl_c_during_start_up_is_one_line(capsys, monkeypatch):
    import sims.scenario

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sims.scenario, "load_scenario", interrupted)
    code, out, err = _cli(capsys, "simulate", "--quiet")
    assert code == EXIT_INTERRUPTED
    assert out == ""
    assert err.strip() == "formctl: interrupted; no output folder was written or changed"


@pytest.mark.slow
def test_sigint_mid_flight_keeps_the_partial_run(tmp_path):
    # The real signal, in a real process: exit 130, the run so far written.
    out = tmp_path / "partial"
    proc = subprocess.Popen(
        [sys.executable, "-m", "formctl", "simulate", "--scenario", "comprehensive",
         "--out", str(out), "--no-figures"],
        stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert proc.stderr is not None
    line = proc.stderr.readline()  # the first progress line: the run is flying
    assert "step" in line, line
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == EXIT_INTERRUPTED, stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["exit_status"] == "interrupted"
    assert "exit interrupted" in stdout


# --- fuzzing: mutated shipped scenarios -----------------------------------------------------

SHIPPED = ("hover", "straight", "turn", "aggressive", "comprehensive")

#: Values a mutation puts in place of another: every TOML type, and the edges.
_VALUES = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([0, 1, -1, 2, 3, 10**6]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e9, 0.5, 1e-6]),
    st.text(max_size=12),
    st.sampled_from(["", "paper", "star", "osqp", "nosuch", "../../x", "carrot", "triangle"]),
    st.booleans(),
    st.lists(st.floats(-1e3, 1e3), max_size=10),
    st.lists(st.lists(st.floats(-100, 100), max_size=4), max_size=4),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=3),
    st.just([]),
    st.just({}),
)


def _paths(node, prefix=()):
    """Every (container path, key) of a parsed TOML document."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _mutate(data, doc: dict) -> dict:
    """One to three random mutations: replace a value, delete a key, add a key, wrap, empty."""
    import copy

    doc = copy.deepcopy(doc)
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        paths = list(_paths(doc))
        if not paths:
            break
        path = data.draw(st.sampled_from(paths), label="path")
        parent = doc
        for step in path[:-1]:
            parent = parent[step]
        key = path[-1]
        how = data.draw(
            st.sampled_from(["replace", "delete", "add", "wrap", "unwrap"]), label="how"
        )
        if how == "replace":
            parent[key] = data.draw(_VALUES, label="value")
        elif how == "delete":
            del parent[key]
        elif how == "add":
            if isinstance(parent, dict):
                parent[data.draw(st.text(min_size=1, max_size=10), label="key")] = data.draw(
                    _VALUES
                )
            else:
                parent.append(data.draw(_VALUES, label="item"))
        elif how == "wrap":
            parent[key] = [parent[key]]
        elif isinstance(parent[key], (list, dict)) and parent[key]:
            inner = parent[key]
            parent[key] = inner[0] if isinstance(inner, list) else next(iter(inner.values()))
    return doc


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), name=st.sampled_from(SHIPPED))
def test_the_loader_accepts_or_names_the_problem(data, name):
    from sims.scenario import Scenario, ScenarioError

    doc = _mutate(data, _doc(name))
    try:
        scenario = Scenario.from_dict(doc, source=f"{name}.toml")
    except ScenarioError as exc:
        text = str(exc)
        assert "\n" not in text
        assert text.startswith(f"{name}.toml: ")
    else:
        # What loads is usable: the work estimate and the limits are defined.
        estimate_work(scenario)
        scenario.verdict_limits()


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), name=st.sampled_from(("hover", "straight", "turn")))
def test_the_cli_on_mutated_scenarios_exits_by_the_contract(tmp_path_factory, data, name):
    import contextlib
    import io

    doc = _mutate(data, _doc(name))
    # Keep a run that loads short (the loader's own fuzz covers durations).
    if isinstance(doc.get("duration"), (int, float)) and not isinstance(doc["duration"], bool):
        doc["duration"] = min(abs(doc["duration"]), 3.0) or 3.0
    folder = tmp_path_factory.mktemp("fuzz")
    path = folder / "case.toml"
    try:
        path.write_text(dumps(doc), encoding="utf-8")
    except (TypeError, ValueError):  # not expressible in TOML
        return
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(
            ["simulate", "--scenario", str(path), "--out", str(folder / "out"), "--no-figures",
             "--quiet"]
        )  # fmt: skip
    text = err.getvalue()
    assert code in (EXIT_OK, EXIT_EARLY, EXIT_BAD_INPUT, EXIT_VIOLATIONS), text
    assert "internal error" not in text
    if code == EXIT_BAD_INPUT:
        lines = text.strip().splitlines()
        assert len(lines) == 1
        assert lines[0].startswith("formctl: error: ")
        assert not (folder / "out").exists()
    else:
        assert (folder / "out" / "metrics.json").is_file()


def test_a_start_whose_squares_overflow_ends_as_a_runaway_with_metrics(tmp_path, capsys):
    """Found by the fuzz above: a follower starting 1.34e154 m away (squares beyond
    float range) ended in an overflow warning instead of the runaway exit."""
    doc = _doc("straight")
    doc["followers"]["initial_positions"][0][0] = 1.3407807929942597e154
    path = tmp_path / "far.toml"
    path.write_text(dumps(doc), encoding="utf-8")
    out = tmp_path / "out"
    code = main(
        ["simulate", "--scenario", str(path), "--out", str(out), "--no-figures", "--quiet"]
    )
    assert code == EXIT_EARLY
    assert "distance from the origin 1.34e+154 m exceeds max_distance" in capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["exit_status"] == "runaway"


def test_the_help_states_the_exit_codes(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for code in ("0 ", "1 ", "2 ", "3 ", "130 "):
        assert f"\n  {code}" in text
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    assert "exit codes:" in capsys.readouterr().out
