"""The output folder of a run: ``metrics.json``, ``timeseries.csv``, figures and ``summary.md``.

``timeseries.csv`` has one row per vehicle per control step, ordered by step
then vehicle (leader first), with the columns of :data:`CSV_COLUMNS`: SI
units, angles in radians, NED positions (``z`` down), ``T_total`` [N] and the
moments [N m] applied over ``[t_k, t_k+1)``, and for followers the first point
``[x_des, y_des, h_des]`` of the desired formation trajectory the leader sent
(empty for the leader), the wind ``wind_x, wind_y, wind_z`` [m/s, NED] over
the period (empty in calm air), and the vehicle's offset-free disturbance
estimates ``dist_ax, dist_ay`` [m/s^2] and ``dist_f`` [N] (empty without
offset-free tracking).  Numbers are written with Python's shortest
round-trip representation, so reading the file gives back the logged floats
exactly.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from formctl.models import CONTROLS, STATES

from ..evaluation.metrics import compute_metrics
from ..evaluation.samples import check_log
from ..evaluation.verdict import describe
from ..log import SimulationLog
from .figures import make_figures
from .outdir import ensure_folder
from .report import (
    MISSING,
    Block,
    BulletList,
    Document,
    Heading,
    Paragraph,
    Table,
    fixed,
    to_markdown,
)

__all__ = [
    "CSV_COLUMNS",
    "summary_document",
    "summary_markdown",
    "write_outputs",
    "write_timeseries",
]

#: Columns of ``timeseries.csv``, in order.
CSV_COLUMNS = (
    "t",
    "vehicle",
    *STATES,
    *CONTROLS,
    "x_des",
    "y_des",
    "h_des",
    "wind_x",
    "wind_y",
    "wind_z",
    "dist_ax",
    "dist_ay",
    "dist_f",
)

_FIGURE_TITLES = {
    "fig13_trajectories_3d": "3D trajectories (Fig. 13)",
    "fig14_top_view": "Top view with the formation (Fig. 14)",
    "fig15_altitude_climb_rate": "Altitude and climb rate (Fig. 15)",
    "fig16_roll": "Roll (Fig. 16)",
    "fig17_pitch": "Pitch (Fig. 17)",
    "fig18_yaw": "Yaw (Fig. 18)",
    "fig19_altitude_zoom": "Altitude and climb rate, zoom (Fig. 19)",
    "fig20_attitude_zoom_start": "Pitch and roll from the start (Fig. 20)",
    "fig21_attitude_zoom_end": "Pitch and roll around the last turn (Fig. 21)",
    "fig22_circle_zoom": "Attitude during the circle (Fig. 22)",
    "formation_error": "Formation error over time",
}


def _csv_field(text: str) -> str:
    """``text`` as one CSV field (RFC 4180 quoting), safe inside a %-format."""
    if any(c in text for c in ',"\n\r'):
        text = '"' + text.replace('"', '""') + '"'
    return text.replace("%", "%%")


def write_timeseries(log: SimulationLog, path: str | Path) -> Path:
    """Write ``timeseries.csv`` (see the module docstring) to ``path``.

    Rows are %-formatted from Python floats in one pass per vehicle and written
    with one call, so a 4000-step, 4-vehicle log takes a fraction of a second.

    Parameters
    ----------
    log : SimulationLog
        The run.
    path : str or pathlib.Path
        The file to write (overwritten).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`.
    """
    log = check_log(log)
    t = np.asarray(log.t, dtype=float)[:, None]
    states = np.asarray(log.states, dtype=float)
    controls = np.asarray(log.controls, dtype=float)
    desired = np.asarray(log.desired, dtype=float)
    numeric = len(STATES) + len(CONTROLS)
    wind = None if log.wind is None else np.asarray(log.wind, dtype=float)
    dist = None if log.disturbance is None else np.asarray(log.disturbance, dtype=float)
    per_vehicle = []
    for v, name in enumerate(log.vehicle_names):
        block = [t, states[:, v], controls[:, v]]
        tail = ",,,"
        if v > 0:
            block.append(desired[:, v - 1])
            tail = ",%r,%r,%r"
        for extra in (wind, None if dist is None else dist[:, v]):
            if extra is None:
                tail += ",,,"
            else:
                block.append(extra)
                tail += ",%r,%r,%r"
        fmt = "%r," + _csv_field(str(name)) + ",%r" * numeric + tail
        # tolist() gives Python floats, whose %r is the shortest exact repr.
        per_vehicle.append([fmt % tuple(row) for row in np.hstack(block).tolist()])
    rows = [row for step in zip(*per_vehicle, strict=True) for row in step]
    out = Path(path)
    out.write_text(",".join(CSV_COLUMNS) + "\n" + "".join(r + "\n" for r in rows))
    return out


def summary_document(metrics: dict[str, Any], figures: list[Path] | None = None) -> Document:
    """A short human summary of a run (:func:`summary_markdown` renders it).

    Parameters
    ----------
    metrics : dict
        Output of :func:`sims.evaluation.metrics.compute_metrics`.
    figures : list of pathlib.Path, optional
        Figure files, linked by their name (relative to the summary's folder).

    Returns
    -------
    sims.output.report.Document
    """
    m = metrics
    ss = m["solver_stats"]
    sep_at = m.get("min_separation_at") or {}
    blocks: list[Block] = [Heading(f"Run summary: {m['scenario']}")]
    found = m.get("violations") or []
    if found:
        blocks += [
            Paragraph(
                f"**Not a good run: {len(found)} limit{'s' if len(found) > 1 else ''} "
                "broken** (`[limits]`, `docs/scenarios.md`):"
            ),
            BulletList([describe(v) for v in found]),
        ]
    blocks += [
        BulletList(
            [
                f"exit status: **{m['exit_status']}**: {m['exit_message']}",
                f"solver: {m['solver']}; simulated {fixed(m['sim_time_s'], 1)} s in "
                f"{fixed(m['wall_time_s'])} s wall (real-time factor "
                f"{fixed(m['real_time_factor'], 1)})",
                f"minimum separation: {fixed(m['min_separation_m'])} m"
                + (
                    f" ({' / '.join(sep_at['vehicles'])} at {sep_at['t_s']:.1f} s)"
                    if sep_at
                    else ""
                ),
                f"QP solves: {ss['n_solves']}, median {fixed(ss['median_us'], 1)} us, "
                f"p90 {fixed(ss['p90_us'], 1)} us, max {fixed(ss['max_us'], 1)} us; "
                f"fallbacks {ss['fallbacks']['count']}",
            ]
        ),
        _vehicle_table(m["vehicles"]),
    ]
    net = m.get("network")
    if net and not (net["ideal"] and not net["outages"] and not net["switches"]):
        blocks += [Paragraph("Network:"), BulletList(network_lines(net))]
    climbs = m.get("leader_climb") or []
    if climbs:
        blocks += [Paragraph("Leader climbs and descents:"), _climb_table(climbs)]
    blocks.append(
        Paragraph("Definitions: `docs/metrics.md`. Data: `metrics.json`, `timeseries.csv`.")
    )
    if figures:
        links = [f"[{_FIGURE_TITLES.get(p.stem, p.stem)}]({p.name})" for p in figures]
        blocks += [Heading("Figures", 2), BulletList(links)]
    else:
        blocks.append(Paragraph("No figures were written."))
    return Document(blocks)


def network_lines(net: dict[str, Any]) -> list[str]:
    """The network block of a summary in words (a faulty network only)."""
    msgs = net["messages"]
    lines = [
        f"{net['channel']}, compensation {net['compensation']}: {msgs['sent']} messages, "
        f"{msgs['lost']} lost ({100 * (net['loss_share'] or 0):.1f} %), {msgs['late']} late"
        + (
            f", {msgs['dropped_by_switch']} dropped by switches"
            if msgs["dropped_by_switch"]
            else ""
        )
    ]
    ages = [f"{name} {a['max']:.1f} s" for name, a in net["trajectory_age_s"].items() if a["max"]]
    if ages:
        lines.append("worst trajectory age: " + ", ".join(ages))
    waits = [f"{n} {s:.1f} s" for n, s in net["no_trajectory_s"].items() if s > 0]
    if waits:
        lines.append("held before the first trajectory: " + ", ".join(waits))
    for o in net["outages"]:
        lines.append(f"outage {o['sender']} -> {o['receiver']}: {o['start_s']:g}-{o['end_s']:g} s")
    for sw in net["switches"]:
        lines.append(f"topology switch at {sw['t_s']:.1f} s to graph {sw['topology']}")
    return lines


def _vehicle_table(vehicles: dict[str, Any]) -> Table:
    head = [
        "vehicle",
        "max abs roll [deg]",
        "max abs pitch [deg]",
        "max abs yaw [deg]",
        "formation RMS / max [m]",
        "straight RMS / max [m]",
        "turn max [m]",
        "altitude error RMS / max [m]",
    ]
    rows = []
    for name, v in vehicles.items():
        f, a = v.get("formation_error_m"), v.get("altitude_error_m")
        rows.append(
            [
                str(name),
                fixed(v["max_abs_roll_deg"]),
                fixed(v["max_abs_pitch_deg"]),
                fixed(v["max_abs_yaw_deg"]),
                f"{fixed(f['rms'])} / {fixed(f['max'])}" if f else MISSING,
                f"{fixed(f['rms_straight'])} / {fixed(f['max_straight'])}" if f else MISSING,
                fixed(f["max_turn"]) if f else MISSING,
                f"{fixed(a['rms'], 3)} / {fixed(a['max'], 3)}" if a else MISSING,
            ]
        )
    return Table(head, rows)


def _climb_table(climbs: list[dict[str, Any]]) -> Table:
    head = ["start [s]", "end [s]", "cruise rate [m/s]", "start alt [m]", "final alt [m]"]
    rows = [
        [
            f"{c['start_s']:.1f}",
            f"{c['end_s']:.1f}",
            f"{c['cruise_rate']:.2f}",
            f"{c['start_alt']:.2f}",
            f"{c['final_alt']:.2f}",
        ]
        for c in climbs
    ]
    return Table(head, rows)


def summary_markdown(metrics: dict[str, Any], figures: list[Path] | None = None) -> str:
    """:func:`summary_document` as Markdown, the text of ``summary.md``.

    Parameters
    ----------
    metrics : dict
        The run's :func:`~sims.evaluation.metrics.compute_metrics`.
    figures : list of pathlib.Path, optional
        The figures to show, relative to the summary.

    Returns
    -------
    str
    """
    return to_markdown(summary_document(metrics, figures))


def write_outputs(
    log: SimulationLog,
    out_dir: str | Path,
    *,
    figures: bool = True,
    metrics: dict[str, Any] | None = None,
) -> dict[str, Path]:
    """Write the output folder of a run.

    Parameters
    ----------
    log : SimulationLog
        The run (an early-exit log is written as far as it goes).
    out_dir : str or pathlib.Path
        Folder, created if missing; existing files of the same names are replaced.
    figures : bool, default True
        Also write the PNG figures (:func:`sims.output.figures.make_figures`).
    metrics : dict, optional
        Metrics already computed by :func:`sims.evaluation.metrics.compute_metrics`
        (computed here with the defaults if omitted).

    Returns
    -------
    dict
        ``"metrics"``, ``"timeseries"``, ``"summary"`` and one entry per figure
        (its file stem) -> path.

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a consistent :class:`~sims.log.SimulationLog`,
        ``out_dir`` is not a path, ``figures`` is not a bool or ``metrics`` is
        not a dict.
    NotADirectoryError
        If ``out_dir`` exists and is not a folder.
    """
    log = check_log(log)
    if not isinstance(figures, bool):
        raise TypeError(f"figures must be a bool, got {type(figures).__name__}")
    if metrics is None:
        metrics = compute_metrics(log)
    elif not isinstance(metrics, dict):
        raise TypeError(f"metrics must be a dict or None, got {type(metrics).__name__}")
    out = ensure_folder(out_dir)
    paths = {"metrics": out / "metrics.json"}
    paths["metrics"].write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n")
    paths["timeseries"] = write_timeseries(log, out / "timeseries.csv")
    pngs = make_figures(log, out) if figures else []
    paths.update({p.stem: p for p in pngs})
    paths["summary"] = out / "summary.md"
    paths["summary"].write_text(summary_markdown(metrics, pngs))
    return paths
