"""The command line: ``formctl check`` recomputes the paper's numbers."""

from __future__ import annotations

import subprocess
import sys

import pytest

from sims.cli import main
from sims.evaluation.paper_check import Check, run_checks


def test_every_paper_check_holds():
    failed = [c.name for c in run_checks() if not c.ok]
    assert failed == []


def test_a_check_with_nan_fails():
    assert not Check("x", "eq. 0", float("nan"), 1.0).ok
    assert not Check("x", "eq. 0", 2.0, 1.0).ok


def test_check_command_prints_a_table(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    assert "eq. 48" in out
    assert "paper checks hold" in out


def test_unknown_command_exits_with_usage():
    with pytest.raises(SystemExit) as info:
        main(["fly-to-the-moon"])
    assert info.value.code == 2


@pytest.mark.slow
def test_python_dash_m_formctl_runs():
    res = subprocess.run(
        [sys.executable, "-m", "formctl", "check"], capture_output=True, text=True, check=False
    )
    assert res.returncode == 0, res.stderr
    assert "7 of 7 paper checks hold" in res.stdout


def test_only_the_entry_point_sets_openblas_threads():
    """Importing the library (what a campaign worker imports) leaves the environment alone;
    importing the command line loads no NumPy, so its main still sets the BLAS threads in time.
    """
    import os

    code = (
        "import os, sys\n"
        "import sims.campaign.task, sims.campaign.execute, sims.evaluation.verdict, sims.runner\n"
        "assert 'OPENBLAS_NUM_THREADS' not in os.environ, 'set by importing the library'\n"
        "import sims.cli\n"
        "assert 'OPENBLAS_NUM_THREADS' not in os.environ, 'set by importing sims.cli'\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    cli = "import sys, sims.cli; sys.exit(1 if 'numpy' in sys.modules else 0)"
    run = subprocess.run([sys.executable, "-c", cli], env=env, capture_output=True, text=True)
    assert run.returncode == 0, "importing sims.cli imported numpy"


def test_simulate_command_writes_the_folder_and_a_summary(tmp_path, capsys):
    out = tmp_path / "hover"
    assert main(["simulate", "--scenario", "hover", "--out", str(out), "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert "scenario hover" in printed
    assert "exit completed" in printed
    for name in ("metrics.json", "timeseries.csv", "summary.md"):
        assert (out / name).is_file()


def test_simulate_command_rejects_an_unknown_scenario(capsys):
    assert main(["simulate", "--scenario", "nosuch", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("formctl: error:")
    assert "nosuch" in err


def test_list_commands(capsys):
    assert main(["scenarios"]) == 0
    assert "comprehensive" in capsys.readouterr().out
    assert main(["solvers"]) == 0
    assert "analytic" in capsys.readouterr().out


def test_progress_bar_writes_plain_lines_to_a_file():
    import io

    from sims.cli.common import ProgressBar

    stream = io.StringIO()
    bar = ProgressBar(stream)
    for k in range(0, 101, 5):
        bar(k, 100)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert len(lines) == 11  # 0 %, 10 %, ..., 100 %
    assert lines[-1].strip().startswith("100.0%")


def test_tilt_limit_option_sets_the_controller_bound(tmp_path):
    out = tmp_path / "run"
    argv = ["simulate", "--scenario", "hover", "--solver", "daqp", "--tilt-limit", "20"]
    assert main([*argv, "--out", str(out), "--no-figures", "--quiet"]) == 0
    assert "tilt_limit_deg = 20.0" in (out / "run.log").read_text(encoding="utf-8")
