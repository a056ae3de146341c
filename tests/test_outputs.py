"""The output folder (sims.output.outputs), the figures (sims.output.figures) on short
synthetic logs, and the document renderer both ``summary.md`` and the comparison report use
(sims.output.report)."""

from __future__ import annotations

import base64
import csv
import io
import json
import re

import numpy as np
import pytest
from matplotlib.figure import Figure
from test_metrics import make_log, turn_flight

from formctl.exceptions import DimensionError
from sims.evaluation.metrics import compute_metrics
from sims.log import ExitStatus, SolverStats
from sims.output.figures import FIGURES, default_windows, make_figures, top_view
from sims.output.outputs import (
    CSV_COLUMNS,
    summary_document,
    summary_markdown,
    write_outputs,
    write_timeseries,
)
from sims.output.report import (
    BulletList,
    Document,
    Heading,
    Image,
    Paragraph,
    Table,
    to_html,
    to_markdown,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def log(rng):
    """50 s: north, a 90 deg turn at 20 s, a 2 m/s climb; noisy attitude and controls."""
    states = turn_flight(k=500)
    k, v = states.shape[:2]
    t = np.arange(k) * 0.1
    rate = np.where((t >= 5.0) & (t < 10.0), 2.0, 0.0)
    states[:, :, 2] -= np.cumsum(rate * 0.1)[:, None]
    states[:, :, 5] = -rate[:, None]
    # Roll and pitch noise; yaw stays 0 so that the velocity heading is the
    # flown one (a noisy yaw would rotate the body velocities into false turns).
    states[:, :, 6:8] = rng.normal(0.0, 0.05, (k, v, 2))
    states[:, 1:, :2] += rng.normal(0.0, 0.3, (k, v - 1, 2))
    stats = SolverStats("analytic")
    for _ in range(3 * k):
        stats.record(float(rng.uniform(1e-6, 1e-4)), "optimal", None, 0)
    out = make_log(states, stats=stats)
    out.controls = rng.normal(0.0, 1.0, (k, v, 4))
    out.desired = rng.normal(0.0, 10.0, (k, v - 1, 3))
    return out


@pytest.fixture
def early_log(log):
    log.states[-1, 3, 6:9] = np.nan
    log.exit_status = ExitStatus.NON_FINITE
    log.exit_message = "follower_3: state not finite at t = 49.9 s"
    return log


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


# --------------------------------------------------------------------------- the folder
@pytest.mark.slow
def test_write_outputs_writes_every_file(log, tmp_path):
    paths = write_outputs(log, tmp_path / "run")
    assert set(paths) == {"metrics", "timeseries", "summary", *FIGURES}
    for key, path in paths.items():
        assert path.parent == tmp_path / "run", key
        assert path.is_file(), key
    for stem in FIGURES:
        assert paths[stem].name == f"{stem}.png"
        assert paths[stem].read_bytes()[:8] == PNG_MAGIC
    metrics = json.loads(paths["metrics"].read_text())
    assert metrics == json.loads(json.dumps(compute_metrics(log)))
    # summary.md links exactly the figures, by paths relative to its folder.
    summary = paths["summary"].read_text()
    links = re.findall(r"\]\(([^)]+\.png)\)", summary)
    assert sorted(links) == sorted(f"{stem}.png" for stem in FIGURES)
    assert all((tmp_path / "run" / link).is_file() for link in links)
    assert "synthetic" in summary
    assert "completed" in summary


def test_write_outputs_without_figures(early_log, tmp_path):
    paths = write_outputs(early_log, tmp_path, figures=False)
    assert set(paths) == {"metrics", "timeseries", "summary"}
    assert not list(tmp_path.glob("*.png"))
    summary = paths["summary"].read_text()
    assert "No figures were written." in summary
    assert ".png" not in summary
    assert "non_finite" in summary
    assert "follower_3: state not finite" in summary
    metrics = json.loads(paths["metrics"].read_text())
    assert metrics["n_valid_steps"] == len(early_log.t) - 1


def test_metrics_passed_in_are_written_as_given(log, tmp_path):
    metrics = compute_metrics(log)
    metrics["note"] = "precomputed"
    paths = write_outputs(log, tmp_path, figures=False, metrics=metrics)
    assert json.loads(paths["metrics"].read_text())["note"] == "precomputed"


# --------------------------------------------------------------------------- timeseries.csv
def test_timeseries_columns_rows_and_exact_numbers(log, tmp_path):
    header, rows = read_csv(write_timeseries(log, tmp_path / "ts.csv"))
    assert tuple(header) == CSV_COLUMNS
    assert header[:2] == ["t", "vehicle"]
    assert header[18:21] == ["x_des", "y_des", "h_des"]
    k, v = log.states.shape[:2]
    assert len(rows) == k * v
    names = [r[1] for r in rows]
    assert names == list(log.vehicle_names) * k  # step-major, leader first
    num = np.array([[float(x) for x in [r[0], *r[2:18]]] for r in rows]).reshape(k, v, 17)
    # Shortest round-trip repr: the numbers come back bit for bit.
    np.testing.assert_array_equal(num[:, :, 0], np.repeat(log.t[:, None], v, axis=1))
    np.testing.assert_array_equal(num[:, :, 1:13], log.states)
    np.testing.assert_array_equal(num[:, :, 13:17], log.controls)
    des = [r[18:21] for r in rows]
    assert all(d == ["", "", ""] for d in des[::v])  # the leader has no desired point
    follower_des = np.array([[float(x) for x in d] for n, d in enumerate(des) if n % v])
    np.testing.assert_array_equal(follower_des.reshape(k, v - 1, 3), log.desired)
    extra = np.array([[float(x) if x else np.nan for x in r[21:27]] for r in rows]).reshape(
        k, v, 6
    )
    if log.wind is None:
        assert np.isnan(extra[:, :, :3]).all()
    else:
        np.testing.assert_array_equal(extra[:, :, :3], np.repeat(log.wind[:, None], v, axis=1))
    if log.disturbance is None:
        assert np.isnan(extra[:, :, 3:]).all()
    else:
        np.testing.assert_array_equal(extra[:, :, 3:], log.disturbance)


def test_timeseries_has_the_wind_and_the_disturbance_estimates(tmp_path):
    from sims.runner import simulate
    from sims.scenario import load_scenario

    s = load_scenario("hover").with_overrides(
        duration=2.0, plant={"drag": [0.1, 0.1, 0.2]}, wind={"mean": [1.0, 2.0, 0.0]}
    )
    log = simulate(s).log
    test_timeseries_columns_rows_and_exact_numbers(log, tmp_path)
    assert log.wind is not None
    assert log.disturbance is not None


def test_timeseries_keeps_nan_rows_of_an_early_exit(early_log, tmp_path):
    _, rows = read_csv(write_timeseries(early_log, tmp_path / "ts.csv"))
    last = rows[-1]
    assert last[1] == "follower_3"
    assert [float(x) for x in last[8:11]] == pytest.approx([np.nan] * 3, nan_ok=True)


def test_timeseries_quotes_awkward_vehicle_names(log, tmp_path):
    log.vehicle_names = ("lead,er", 'say "hi"', "100%", "f3")
    _, rows = read_csv(write_timeseries(log, tmp_path / "ts.csv"))
    assert [r[1] for r in rows[:4]] == ["lead,er", 'say "hi"', "100%", "f3"]
    assert all(len(r) == len(CSV_COLUMNS) for r in rows)


# --------------------------------------------------------------------------- figures
@pytest.mark.parametrize("stem", list(FIGURES))
def test_every_figure_renders_an_early_exit_log(stem, early_log):
    fig = FIGURES[stem](early_log)
    assert isinstance(fig, Figure)
    assert fig.axes
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=40)
    assert buf.getvalue()[:8] == PNG_MAGIC


def test_default_windows_follow_the_log(log):
    w = default_windows(log)
    # The turn at 20 s is a turn from 17.0 s to 27.9 s (SegmentRule defaults).
    assert w["attitude_zoom_start"] == pytest.approx((0.0, 49.9))  # 55 s clipped to the log
    assert w["circle_zoom"] == pytest.approx((22.45 - 10.0, 22.45 + 10.0))
    assert w["attitude_zoom_end"] == pytest.approx((12.0, 37.0))
    # Centred on the climb (5-10 s), then shifted to start at 0 s, width kept.
    assert w["altitude_zoom"] == pytest.approx((0.0, 20.0))


def test_zoom_windows_can_be_given(log):
    fig = FIGURES["fig22_circle_zoom"](log, window=(10.0, 12.0))
    assert fig.axes[-1].get_xlim() == pytest.approx((10.0, 12.0))
    assert len(fig.axes) == 3  # roll, pitch, yaw


def test_top_view_has_one_formation_snapshot_line_per_interval(log):
    fig = top_view(log, every_s=10.0)
    grey = [
        ln for ln in fig.axes[0].lines if ln.get_color() == "grey" and ln.get_linestyle() == "-"
    ]
    assert len(grey) == 1
    # 5 snapshots (0, 10, .., 40 s) x 3 followers, each leader, follower, NaN.
    assert len(grey[0].get_xdata()) == 5 * 3 * 3


@pytest.mark.slow
def test_make_figures_writes_the_registry(log, tmp_path):
    log.states = log.states[:50]  # 5 s are enough to render everything
    for name in ("t", "active_waypoint"):
        setattr(log, name, getattr(log, name)[:50])
    log.controls, log.desired = log.controls[:50], log.desired[:50]
    paths = make_figures(log, tmp_path / "figs")
    assert [p.stem for p in paths] == list(FIGURES)
    assert all(p.read_bytes()[:8] == PNG_MAGIC for p in paths)


def test_figures_leave_pyplot_and_the_backend_alone(log):
    import matplotlib
    import matplotlib.pyplot as plt  # already imported by python-control

    backend = matplotlib.get_backend()
    figures_before = plt.get_fignums()
    FIGURES["fig16_roll"](log).savefig(io.BytesIO(), format="png", dpi=20)
    assert matplotlib.get_backend() == backend
    assert plt.get_fignums() == figures_before  # no figure registered with pyplot


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("window", [(5.0, 5.0), (6.0, 5.0)])
def test_zoom_window_must_increase(log, window):
    with pytest.raises(
        ValueError, match=r"window must be \(start_s, end_s\) with start_s < end_s"
    ):
        FIGURES["fig19_altitude_zoom"](log, window=window)


def test_zoom_window_must_be_a_pair(log):
    with pytest.raises(DimensionError, match=r"window must have shape \(2,\), got shape \(3,\)"):
        FIGURES["fig20_attitude_zoom_start"](log, window=(1.0, 2.0, 3.0))


def test_figure_options_are_validated(log):
    with pytest.raises(ValueError, match=r"every_s must be > 0, got 0.0"):
        top_view(log, every_s=0.0)
    with pytest.raises(ValueError, match=r"width_s must be > 0, got -1.0"):
        default_windows(log, width_s=-1.0)
    with pytest.raises(TypeError, match="rule must be a SegmentRule or None, got int"):
        FIGURES["formation_error"](log, rule=3)
    with pytest.raises(TypeError, match="log must be a SimulationLog, got str"):
        FIGURES["fig16_roll"]("log")


def test_write_outputs_validates_its_arguments(log, tmp_path):
    with pytest.raises(TypeError, match="log must be a SimulationLog, got dict"):
        write_outputs({}, tmp_path)
    with pytest.raises(TypeError, match="figures must be a bool, got str"):
        write_outputs(log, tmp_path, figures="yes")
    with pytest.raises(TypeError, match="metrics must be a dict or None, got list"):
        write_outputs(log, tmp_path, metrics=[])
    with pytest.raises(TypeError, match=r"out_dir must be a str or pathlib.Path, got int"):
        write_outputs(log, 3, figures=False)
    a_file = tmp_path / "taken"
    a_file.write_text("")
    with pytest.raises(NotADirectoryError, match="out_dir must be a folder, got the file"):
        write_outputs(log, a_file, figures=False)
    with pytest.raises(NotADirectoryError, match="out_dir must be a folder"):
        make_figures(log, a_file)


def test_summary_of_metrics_with_nulls():
    m = compute_metrics(make_log(turn_flight(k=30)))  # 3 s: no straight samples
    text = summary_markdown(m)
    assert "| follower_1 |" in text
    assert "n/a" in text


def test_summary_is_the_rendered_summary_document(log):
    m = compute_metrics(log)
    doc = summary_document(m)
    assert summary_markdown(m) == to_markdown(doc)
    page = to_html(doc)
    assert "<title>Run summary: synthetic</title>" in page
    assert "<strong>completed</strong>" in page


# --------------------------------------------------------------------------- the renderer
@pytest.fixture
def document():
    return Document(
        [
            Heading("Title <1>"),
            Paragraph("Uses `a|b` and **bold** & [a link](fig.png)."),
            Heading("Section", 2),
            BulletList(["one", "`two`"]),
            Table(["name", "x [m]"], [["`a|b`", "1.00"], ["c", "n/a"]]),
            Image("fig.png", "A figure", PNG_MAGIC + b"data"),
        ]
    )


def test_markdown_of_every_block(document):
    assert to_markdown(document) == (
        "# Title <1>\n\n"
        "Uses `a|b` and **bold** & [a link](fig.png).\n\n"
        "## Section\n\n"
        "- one\n- `two`\n\n"
        "| name | x [m] |\n|---|---|\n| `a\\|b` | 1.00 |\n| c | n/a |\n\n"
        "![A figure](fig.png)\n"
    )


def test_html_of_every_block_is_self_contained(document):
    page = to_html(document)
    assert "<title>Title &lt;1&gt;</title>" in page
    assert "<h1>Title &lt;1&gt;</h1>" in page
    assert (
        "<p>Uses <code>a|b</code> and <strong>bold</strong> &amp; "
        '<a href="fig.png">a link</a>.</p>'
    ) in page
    assert "<ul><li>one</li><li><code>two</code></li></ul>" in page
    assert "<tr><td><code>a|b</code></td><td>1.00</td></tr>" in page
    (src,) = re.findall(r'<img alt="A figure" src="data:image/png;base64,([^"]+)">', page)
    assert base64.b64decode(src) == PNG_MAGIC + b"data"
    assert re.search(r"https?://|<link|<script", page) is None


def test_document_blocks_are_validated():
    with pytest.raises(ValueError, match=r"rows\[1\] must have 2 cells \(one per column\), got 1"):
        Table(["a", "b"], [["1", "2"], ["3"]])
    with pytest.raises(TypeError, match=r"rows\[0\] must hold strings only, got float"):
        Table(["a"], [[1.0]])
    with pytest.raises(TypeError, match="items must be a sequence of strings, got str"):
        BulletList("abc")
    with pytest.raises(ValueError, match=r"level must be an integer in 1\.\.6, got 7"):
        Heading("deep", 7)
    with pytest.raises(TypeError, match=r"blocks\[0\] must be a Heading, .* got str"):
        Document(["# not a block"])
