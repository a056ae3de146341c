"""Campaigns (`formctl campaign`): the file, runs and ids, Dask, resuming, a lost worker.

The flown campaigns are tiny (the straight leg, 3 s, a few tenths of a
second per run) so that the Dask machinery, not the flying, is what is tested:
the same 8 runs give the same table serially, on two local workers and on a
real ``dask scheduler`` with two ``dask worker`` processes; killing one of
those workers mid-campaign loses no run and counts none twice.
"""

from __future__ import annotations

import dataclasses
import io
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sims.campaign import (
    CampaignError,
    CampaignSpec,
    Engine,
    load_campaign,
    resolve,
    run_campaign,
    run_id,
)
from sims.campaign.results import is_timing
from sims.cli import main
from sims.cli.common import ProgressBar

#: Every test here is the campaign tier (-m campaign): the module needs Dask and
#: pyarrow to be collected at all (below), and its flights are campaigns on Dask.
pytestmark = pytest.mark.campaign

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")
pacsv = pytest.importorskip("pyarrow.csv")

#: 2 losses x 2 solvers (one not installed: those runs fail) x 1 wind sample x 2 seeds = 8.
CAMPAIGN = """\
scenario = "straight"
seeds = [0, 1]

[overrides]
duration = 3.0
"plant.drag" = [0.1, 0.1, 0.2]

[grid]
"network.loss" = [0.0, 0.3]
"controller.solver" = ["analytic", "nosuch"]

[random]
samples = 1
"wind.mean" = { uniform_speed = [0.0, 4.0] }
"""


def _write(tmp: Path, text: str, name: str = "camp.toml") -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def _spec(**data) -> CampaignSpec:
    return CampaignSpec.from_dict({"scenario": "hover", **data}, source="camp.toml")


def _table(folder: Path) -> list[dict]:
    return pq.read_table(folder / "results.parquet").to_pylist()


def _flight(rows: list[dict]) -> dict[str, dict]:
    """The rows by id, without the columns that measure the execution (time, host)."""
    return {r["run_id"]: {k: v for k, v in r.items() if not is_timing(k)} for r in rows}


# --- the campaign file -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("data", "where", "says"),
    [
        ({"seedz": [0]}, "seedz", "did you mean 'seeds'"),
        ({"grid": {"network.loss": []}}, 'grid."network.loss"', "non-empty array"),
        ({"grid": {"network.loss": [0.1, 0.1]}}, 'grid."network.loss"[1]', "repeats"),
        ({"grid": {"network.loss": [0.1, "x"]}}, 'grid."network.loss"', "one type"),
        ({"grid": {"seed": [1, 2]}}, "grid.seed", "comes from seeds"),
        ({"seeds": []}, "seeds", "non-empty"),
        ({"seeds": [0, -1]}, "seeds[1]", ">= 0"),
        (
            {"random": {"plant.mass_scale": {"unifrom": [1, 0.1]}}},
            'random."plant.mass_scale".unifrom',
            "did you mean 'uniform'",
        ),
        (
            {"random": {"plant.mass_scale": {"uniform": [1.2, 0.8]}}},
            'random."plant.mass_scale".uniform',
            "low <= high",
        ),
        (
            {"random": {"plant.mass_scale": {"normal": [1.0, -0.1]}}},
            'random."plant.mass_scale".normal',
            "sigma >= 0",
        ),
        (
            {"random": {"plant.mass_scale": {"uniform": [0.8, 1.2], "normal": [1, 1]}}},
            'random."plant.mass_scale"',
            "exactly one",
        ),
        ({"random": {"plant.mass_scale": 1.0}}, 'random."plant.mass_scale"', "a table"),
        ({"random": {"samples": -1}}, "random.samples", ">= 0"),
        (
            {"overrides": {"duration": 5.0}, "grid": {"duration": [1.0]}},
            "grid.duration",
            "already set in [overrides]",
        ),
    ],
)
def test_a_bad_campaign_file_is_refused_at_its_key(data, where, says):
    with pytest.raises(CampaignError) as info:
        _spec(**data)
    assert info.value.location == where
    assert says in info.value.problem
    assert str(info.value).startswith(f"camp.toml: {where} ")


@pytest.mark.parametrize(
    ("grid", "where", "says"),
    [
        ({"network.loss": [0.0, 2.0]}, 'grid."network.loss"[1]', "loss"),
        ({"network.lose": [0.1]}, 'grid."network.lose"[0]', "did you mean 'loss'"),
        ({"duration.x": [1.0]}, 'grid."duration.x"[0]', "not a table"),
    ],
)
def test_a_value_the_scenario_refuses_is_located_in_the_campaign(grid, where, says):
    with pytest.raises(CampaignError) as info:
        resolve(_spec(grid=grid))
    assert info.value.location == where
    assert says in str(info.value)


def test_a_missing_base_scenario_is_a_campaign_error():
    with pytest.raises(CampaignError, match=r"camp.toml: scenario .*unknown scenario 'nosuch'"):
        resolve(_spec(scenario="nosuch"))


def test_a_relative_scenario_path_is_taken_from_the_campaign_folder(tmp_path):
    (tmp_path / "sc").mkdir()
    shutil.copy(Path(__file__).parents[1] / "sims/scenarios/hover.toml", tmp_path / "sc/h.toml")
    spec = load_campaign(_write(tmp_path, 'scenario = "sc/h.toml"\n'))
    assert Path(spec.scenario) == tmp_path / "sc/h.toml"
    assert len(resolve(spec).runs) == 1


@pytest.mark.parametrize(
    "path",
    sorted((Path(__file__).parents[1] / "examples" / "campaigns").glob("*.toml")),
    ids=lambda p: p.stem,
)
def test_every_shipped_campaign_resolves(path):
    spec = load_campaign(path)
    assert len(resolve(spec).runs) == spec.n_runs > 0


def test_the_runs_are_every_combination_of_grid_samples_and_seeds():
    spec = _spec(
        seeds=[0, 1, 2],
        grid={"network.loss": [0.0, 0.1], "plant.mass_scale": [0.9, 1.0, 1.1]},
        random={"samples": 2, "sensors.position_noise": {"uniform": [0.0, 0.1]}},
    )
    runs = resolve(spec).runs
    assert spec.n_runs == len(runs) == 2 * 3 * 2 * 3
    assert len({r.run_id for r in runs}) == len(runs)
    r = runs[-1]
    assert r.scenario["network"]["loss"] == 0.1
    assert r.scenario["plant"]["mass_scale"] == 1.1
    assert r.scenario["seed"] == r.seed == 2
    assert r.scenario["sensors"]["position_noise"] == r.params["sensors.position_noise"]


def test_a_run_id_is_its_resolved_scenario_and_the_code_version():
    spec = _spec(seeds=[0, 1], grid={"network.loss": [0.0, 0.1]})
    first, again = resolve(spec), resolve(spec)
    assert [r.run_id for r in first.runs] == [r.run_id for r in again.runs]
    r = first.runs[0]
    assert run_id(r.scenario, first.code_version) == r.run_id
    assert run_id(r.scenario, first.code_version + "-edited") != r.run_id
    # The same resolved scenario from another campaign has the same id.
    other = _spec(seeds=[0], overrides={"network.loss": 0.0})
    assert resolve(other).runs[0].run_id == r.run_id


def test_random_draws_stay_when_samples_or_keys_are_added():
    def draws(**random):
        return [r.params for r in resolve(_spec(random=random)).runs]

    mass = {"plant.mass_scale": {"uniform": [0.8, 1.2]}}
    two = draws(samples=2, **mass)
    assert draws(samples=3, **mass)[:2] == two
    wider = draws(samples=2, **mass, **{"sensors.position_noise": {"normal": [0.1, 0.01]}})
    assert [p["plant.mass_scale"] for p in wider] == [p["plant.mass_scale"] for p in two]
    assert all(0.8 <= p["plant.mass_scale"] < 1.2 for p in two)


def test_a_wind_speed_sample_is_a_horizontal_vector_with_its_speed_and_direction():
    spec = _spec(
        overrides={"plant.drag": [0.1, 0.1, 0.2]},
        random={
            "samples": 5,
            "wind.mean": {"uniform_speed": [2.0, 8.0], "direction_deg": [90.0, 180.0]},
        },
    )
    for r in resolve(spec).runs:
        n, e, d = r.scenario["wind"]["mean"]
        assert d == 0.0
        assert 2.0 <= r.params["wind.mean.speed"] < 8.0
        assert 90.0 <= r.params["wind.mean.direction_deg"] < 180.0
        assert (n**2 + e**2) ** 0.5 == pytest.approx(r.params["wind.mean.speed"])


def test_importing_sims_does_not_import_dask_or_pyarrow():
    code = (
        "import sys, formctl, sims, sims.campaign, sims.cli; "
        "bad = [m for m in ('dask', 'distributed', 'pyarrow') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout + run.stderr


# --- flying: serial (one local worker), local workers, a real cluster --------------------


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The 8-run campaign through the command line, one local worker process."""
    tmp = tmp_path_factory.mktemp("serial")
    path = _write(tmp, CAMPAIGN)
    code = main(["campaign", str(path), "--out", str(tmp / "out"), "--workers", "1", "--quiet"])
    assert code == 0
    return path, tmp / "out"


def test_the_table_has_one_row_per_run_and_failed_runs_are_rows(serial):
    path, out = serial
    rows = _table(out)
    runs = resolve(load_campaign(path)).runs
    assert [r["run_id"] for r in rows] == [r.run_id for r in runs]
    assert len(list((out / "runs").glob("*.json"))) == 8
    bad = [r for r in rows if r["controller.solver"] == "nosuch"]
    good = [r for r in rows if r["controller.solver"] == "analytic"]
    assert len(bad) == len(good) == 4
    for r in bad:
        assert r["exit_code"] == 2
        assert r["status"] == "error"
        assert r["error"].startswith("BackendNotAvailableError: ")
        assert "nosuch" in r["error"]
        assert "\n" not in r["error"]
        assert r["formation_rms_m"] is None
    for r in good:
        assert r["status"] == "completed"
        assert r["exit_code"] in (0, 3)  # 3 s is too short to finish the leg: 'incomplete'
        assert r["violations"] == len(r["violation_kinds"].split(","))
        assert r["formation_rms_m"] > 0
        assert r["metrics.network.messages.sent"] > 0
        assert r["wall_time_s"] > 0
        assert r["host"] == socket.gethostname()
    # The lossy runs lost messages, and their seeds drew different losses.
    lossy = [r for r in good if r["network.loss"] == 0.3]
    assert all(r["metrics.network.messages.lost"] > 0 for r in lossy)
    assert lossy[0]["metrics.network.messages.lost"] != lossy[1]["metrics.network.messages.lost"]
    for name in ("report.md", "report.html", "figure_network_loss.png"):
        assert (out / name).stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "| nosuch | 4 | 0 | 0 | 4 | 0 | 100 % |" in report


def test_the_csv_and_the_parquet_hold_the_same_table(serial):
    _, out = serial
    parquet = pq.read_table(out / "results.parquet")
    csv = pacsv.read_csv(out / "results.csv")
    assert csv.column_names == parquet.column_names
    for name in parquet.column_names:
        a, b = parquet[name].to_pylist(), csv[name].to_pylist()
        if name == "run_id":  # hex digits that happen to be all digits read back as numbers
            b = [str(v) for v in b]
        for x, y in zip(a, b, strict=True):
            # The CSV holds each double as pyarrow prints it: the same number, or
            # an ulp or so off it (rel 1e-15 is ~4.5 ulp).
            same = x == pytest.approx(y, rel=1e-15) if isinstance(x, float) else x == y
            assert same, (name, x, y)


def test_a_rerun_flies_nothing_and_more_seeds_fly_only_the_new_runs(serial, tmp_path, capsys):
    path, out = serial
    folder = tmp_path / "out"
    shutil.copytree(out, folder)
    before = {p.name: p.stat().st_mtime_ns for p in (folder / "runs").iterdir()}
    t0 = time.perf_counter()
    assert main(["campaign", str(path), "--out", str(folder), "--workers", "2", "--quiet"]) == 0
    assert time.perf_counter() - t0 < 3.0
    assert "8 runs: 8 already done, 0 flown now" in capsys.readouterr().out
    grown = tmp_path / "grown.toml"
    grown.write_text(CAMPAIGN.replace("seeds = [0, 1]", "seeds = [0, 1, 2, 3]"))
    spec = load_campaign(grown)
    outcome = run_campaign(spec, folder, Engine(workers=1))
    assert (outcome.total, outcome.skipped, outcome.flown, outcome.lost) == (16, 8, 8, {})
    after = {p.name: p.stat().st_mtime_ns for p in (folder / "runs").iterdir()}
    assert {k: after[k] for k in before} == before  # the finished runs were not flown again
    rows = _table(folder)
    assert len(rows) == len({r["run_id"] for r in rows}) == 16
    assert sorted({r["seed"] for r in rows}) == [0, 1, 2, 3]


def test_a_bad_campaign_file_exits_2_with_its_location(tmp_path, capsys):
    path = _write(tmp_path, CAMPAIGN.replace("[0.0, 0.3]", "[0.0, 3.0]"))
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f'{path}: grid."network.loss"[1] ' in err
    assert not (tmp_path / "out").exists()


def test_a_folder_that_holds_something_else_is_refused(tmp_path, capsys):
    path = _write(tmp_path, CAMPAIGN)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    assert main(["campaign", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "holds no campaign" in capsys.readouterr().err


def test_two_local_workers_give_the_serial_table(serial, tmp_path):
    path, out = serial
    outcome = run_campaign(load_campaign(path), tmp_path / "out", Engine(workers=2))
    assert outcome.flown == 8
    assert _flight(_table(tmp_path / "out")) == _flight(_table(out))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A real ``dask scheduler`` and two ``dask worker`` processes on localhost."""
    from distributed import Client

    logs = tmp_path_factory.mktemp("cluster")
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    dask = [sys.executable, "-m", "dask"]
    started = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(logs / f"{name}.log", "w")  # noqa: SIM115 - open for the process's life
        # Own session: the test stops (or kills) the worker and its nanny together.
        proc = subprocess.Popen(
            [*dask, *args], stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )
        started.append(proc)
        return proc

    try:
        start(
            "scheduler",
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            address.rsplit(":")[-1],
            "--no-dashboard",
            "--dashboard-address",  # its HTTP routes still bind one: any free port
            "127.0.0.1:0",
        )
        workers = [
            start(
                f"worker{i}",
                "worker",
                address,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--name",
                f"w{i}",
            )
            for i in range(2)
        ]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for proc in reversed(started):
            _stop(proc)


def test_a_real_dask_cluster_gives_the_serial_table(serial, cluster, tmp_path):
    path, out = serial
    address, _ = cluster
    outcome = run_campaign(load_campaign(path), tmp_path / "out", Engine(scheduler=address))
    assert outcome.flown == 8
    rows = _table(tmp_path / "out")
    assert _flight(rows) == _flight(_table(out))


def test_a_worker_killed_mid_campaign_loses_no_run_and_counts_none_twice(cluster, tmp_path):
    address, workers = cluster
    text = CAMPAIGN.replace('["analytic", "nosuch"]', '["analytic", "osqp", "daqp"]')
    spec = load_campaign(_write(tmp_path, text))  # 12 runs that all fly
    killed_at = []

    def kill_one(k: int, n: int) -> None:
        if not killed_at:
            os.killpg(workers[0].pid, signal.SIGKILL)  # the worker and its nanny, no goodbye
            killed_at.append(k)

    outcome = run_campaign(spec, tmp_path / "out", Engine(scheduler=address), progress=kill_one)
    assert killed_at == [1]
    assert outcome.lost == {}
    assert (outcome.total, outcome.flown) == (12, 12)
    rows = _table(tmp_path / "out")
    ids = [r.run_id for r in resolve(spec).runs]
    assert [r["run_id"] for r in rows] == ids  # each run once, in campaign order
    assert sorted(p.stem for p in (tmp_path / "out" / "runs").glob("*.json")) == sorted(ids)
    assert all(r["status"] == "completed" for r in rows)


def test_a_task_that_raises_is_retried_then_reported_not_finished_and_not_stored(
    tmp_path, monkeypatch
):
    import sims.campaign.run as campaign_run

    def other_code(spec):  # as if the workers ran another version of formctl
        resolved = resolve(spec)
        return dataclasses.replace(resolved, code_version=resolved.code_version + "-other")

    monkeypatch.setattr(campaign_run, "resolve", other_code)
    spec = _spec(seeds=[0, 1], overrides={"duration": 1.0})
    outcome = run_campaign(spec, tmp_path / "out", Engine(workers=1, retries=1))
    assert (outcome.total, outcome.flown) == (2, 0)
    assert len(outcome.lost) == 2
    assert all(why.startswith("CodeVersionError: worker ") for why in outcome.lost.values())
    assert list((tmp_path / "out" / "runs").iterdir()) == []
    assert _table(tmp_path / "out") == []
    assert "Not finished" in (tmp_path / "out" / "report.md").read_text()


def test_an_unreachable_scheduler_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    import sims.campaign.execute as execute

    monkeypatch.setattr(execute, "CONNECT_TIMEOUT_S", 1)
    path = _write(tmp_path, CAMPAIGN)
    address = f"tcp://127.0.0.1:{_free_port()}"
    assert (
        main(["campaign", str(path), "--out", str(tmp_path / "out"), "--scheduler", address]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"formctl: error: cannot reach the scheduler at {address} within 1 s")
    assert "\n" not in err


def test_workers_and_scheduler_exclude_each_other(tmp_path):
    with pytest.raises(SystemExit) as info:
        main(["campaign", "c.toml", "--out", "o", "--workers", "2", "--scheduler", "tcp://h:1"])
    assert info.value.code == 2


def test_the_progress_bar_gives_an_eta_from_the_pace_after_the_first_run():
    bar = ProgressBar(io.StringIO(), unit="run", eta=True)
    bar._first = (1, 10.0)  # the first run came after 10 s of start-up
    assert bar._eta(3, 10, 14.0) == "  ETA    14 s"  # 2 s per run since, 7 runs to go


def test_a_run_found_from_another_campaign_takes_this_campaigns_parameters(tmp_path):
    first = _spec(seeds=[0], overrides={"duration": 1.0, "network.loss": 0.2})
    again = _spec(seeds=[0], overrides={"duration": 1.0}, grid={"network.loss": [0.2]})
    assert run_campaign(first, tmp_path / "out", Engine(workers=1)).flown == 1
    outcome = run_campaign(again, tmp_path / "out", Engine(workers=1))
    assert (outcome.skipped, outcome.flown) == (1, 0)  # the same scenario: already flown
    [row] = _table(tmp_path / "out")
    assert row["network.loss"] == 0.2


def test_without_dask_the_command_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    path = _write(tmp_path, CAMPAIGN)
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "formctl campaign needs distributed" in err
    assert "pip install 'formctl[campaign]'" in err
