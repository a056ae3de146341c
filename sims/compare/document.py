"""The comparison report as a document, and its two files: ``report.md`` and ``report.html``.

:func:`report_document` lays the report out (setup, outcome, the three
tables, skipped backends, figures, run folders) as one
:class:`sims.output.report.Document`; :func:`write_report` renders it twice, so the
Markdown and the HTML hold the same text and numbers by construction.
``docs/compare.md`` describes the sections.
"""

from __future__ import annotations

from pathlib import Path

from ..output.report import (
    Block,
    BulletList,
    Document,
    Heading,
    Image,
    Paragraph,
    Table,
    fixed,
    to_html,
    to_markdown,
)
from .figures import FIGURES, png, report_figures
from .results import ComparisonReport

__all__ = ["report_document", "write_report"]


def write_report(report: ComparisonReport) -> dict[str, Path]:
    """Write the figures' PNGs, ``report.md`` and ``report.html`` into ``report.out_dir``.

    Parameters
    ----------
    report : ComparisonReport
        The comparison.

    Returns
    -------
    dict
        One entry per figure (its file stem), ``"report_md"`` and
        ``"report_html"`` -> path.  No figure is drawn when no backend flew.
    """
    out = report.out_dir
    pngs = {stem: png(fig) for stem, fig in report_figures(report).items()} if report.runs else {}
    document = report_document(report, pngs)
    files: dict[str, Path] = {}
    for stem, data in pngs.items():
        files[stem] = out / f"{stem}.png"
        files[stem].write_bytes(data)
    files["report_md"] = out / "report.md"
    files["report_md"].write_text(to_markdown(document))
    files["report_html"] = out / "report.html"
    files["report_html"].write_text(to_html(document))
    return files


def report_document(report: ComparisonReport, pngs: dict[str, bytes]) -> Document:
    """The report of a comparison as a document.

    Parameters
    ----------
    report : ComparisonReport
        The comparison.
    pngs : dict of str to bytes
        Its figures: file stem to PNG bytes (:func:`~sims.compare.figures.report_figures`).

    Returns
    -------
    sims.output.report.Document
    """
    blocks: list[Block] = [
        Heading(f"Solver comparison: {report.scenario.name}"),
        Paragraph(_setup_text(report)),
        Heading("Outcome", 2),
        Paragraph(report.outcome),
        Heading("Closed loop", 2),
        Paragraph(
            "Max tilt: the largest max(|roll|, |pitch|) of any vehicle at any control step; "
            "time above: steps above the limit. Formation and altitude errors: the worst "
            "follower (docs/metrics.md). From each run's `metrics.json`."
        ),
        _or_none(_closed_loop_table(report)),
        Heading("Solver", 2),
        Paragraph(
            "Per horizontal QP solve, every vehicle and step: wall time of the backend's solve "
            "(of the closed-form product for `analytic`), iterations, statuses, fallbacks."
        ),
        _or_none(_solver_table(report)),
        Heading("Differences against the analytic solution", 2),
        Paragraph(
            "Along each backend's own closed loop, every vehicle's first control u (normalised "
            "moments of eq. (43), m/s^4) against the closed form u_analytic of eq. (29) at the "
            "same state and reference. Where no constraint is active the QP has the "
            "unconstrained minimiser, so the last column is the solver's own accuracy."
        ),
        _or_none(_difference_table(report)),
        Heading("Skipped backends", 2),
    ]
    if report.skipped:
        blocks.append(BulletList([f"`{s.backend}`: {s.reason}" for s in report.skipped]))
    else:
        blocks.append(Paragraph("None: every requested backend flew."))
    blocks.append(Heading("Figures", 2))
    for stem, title in FIGURES.items():
        if stem in pngs:
            blocks += [Heading(title, 3), Image(f"{stem}.png", title, pngs[stem])]
    if not pngs:
        blocks.append(_NONE_FLEW)
    folders = [
        f"`{r.backend}`: `{r.folder.relative_to(report.out_dir).as_posix()}/` "
        "(metrics.json, timeseries.csv, summary.md)"
        for r in report.runs
    ]
    blocks += [Heading("Run folders", 2), BulletList(folders) if folders else _NONE_FLEW]
    return Document(blocks)


# Said where a section would be empty, so a report without runs does not read as truncated.
_NONE_FLEW = Paragraph("None: no backend flew.")


def _or_none(table: Table) -> Table | Paragraph:
    return table if table.rows else _NONE_FLEW


def _setup_text(report: ComparisonReport) -> str:
    sc = report.scenario
    kind = "soft (slack-penalised)" if report.soft else "hard"
    bound = report.tilt_limit_deg - report.margin_deg
    return (
        f"Scenario `{sc.name}`: {sc.description.rstrip('.')}. Seed {sc.seed}, "
        f"horizon {sc.controller.horizon} steps "
        f"of {sc.timing.control_period:g} s, duration cap {sc.duration:g} s, "
        f"{sc.n_followers} followers. Every backend flies the same closed loop (6DOF plant, "
        f"network, weights of eqs. (45)-(49)). `analytic` runs unconstrained (the paper's "
        f"eq. (29)); every other backend runs the {kind} tilt constraint "
        f"|theta|, |phi| <= {report.tilt_limit_deg:g} - {report.margin_deg:g} = {bound:g} deg "
        f"on the predicted states of the linear model (eq. (44)); the margin covers what the "
        f"linear model does not see on the plant (docs/compare.md)."
    )


def _closed_loop_table(report: ComparisonReport) -> Table:
    head = [
        "backend",
        "constraint",
        "exit",
        "sim time [s]",
        "max tilt [deg]",
        "vehicle",
        "time above limit [s]",
        "formation straight RMS [m]",
        "formation straight max [m]",
        "formation turn max [m]",
        "formation max [m]",
        "altitude error max [m]",
        "min separation [m]",
    ]
    rows = []
    for r in report.runs:
        n = r.numbers
        rows.append(
            [
                f"`{r.backend}`",
                ("soft tilt" if report.soft else "tilt") if r.constrained else "none",
                n["exit_status"],
                fixed(n["sim_time_s"], 1),
                fixed(n["max_tilt_deg"]),
                str(n["max_tilt_vehicle"]),
                fixed(n["time_above_limit_s"], 1),
                fixed(n["formation_rms_straight_m"]),
                fixed(n["formation_max_straight_m"]),
                fixed(n["formation_max_turn_m"]),
                fixed(n["formation_max_m"]),
                fixed(n["altitude_error_max_m"], 3),
                fixed(n["min_separation_m"]),
            ]
        )
    return Table(head, rows)


def _solver_table(report: ComparisonReport) -> Table:
    head = [
        "backend",
        "solves",
        "median [us]",
        "p90 [us]",
        "max [us]",
        "iterations median",
        "iterations max",
        "statuses",
        "fallbacks",
        "wall time [s]",
    ]
    rows = []
    for r in report.runs:
        n = r.numbers
        statuses = ", ".join(f"{k} {v}" for k, v in n["status_counts"].items()) or "none"
        rows.append(
            [
                f"`{r.backend}`",
                str(n["n_solves"]),
                fixed(n["median_us"], 1),
                fixed(n["p90_us"], 1),
                fixed(n["max_us"], 1),
                fixed(n["iterations_median"], 1),
                "n/a" if n["iterations_max"] is None else str(n["iterations_max"]),
                statuses,
                str(n["fallbacks"]),
                fixed(n["wall_time_s"], 2),
            ]
        )
    return Table(head, rows)


def _difference_table(report: ComparisonReport) -> Table:
    head = [
        "backend",
        "max abs(u - u_analytic) [m/s^4]",
        "at t [s]",
        "vehicle",
        "input",
        "steps with an active constraint",
        "max abs(u - u_analytic) where none is active [m/s^4]",
    ]
    rows = []
    for r in report.runs:
        d = r.difference
        active = ", ".join(f"{k} {v}" for k, v in d.active_by_vehicle.items() if v)
        rows.append(
            [
                f"`{r.backend}`",
                f"{d.max_abs:.4g}",
                fixed(d.t_s, 1) if d.max_abs > 0 else "-",
                str(d.vehicle) if d.max_abs > 0 else "-",
                str(d.input) if d.max_abs > 0 else "-",
                f"{d.steps_active} of {d.n_steps}" + (f" ({active})" if active else ""),
                "n/a" if d.max_abs_inactive is None else f"{d.max_abs_inactive:.3g}",
            ]
        )
    return Table(head, rows)
