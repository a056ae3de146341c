"""The campaign's report: failure rates by axis and each summary metric against each axis.

``report.md`` (PNGs beside it) and ``report.html`` (self-contained) are one
:class:`sims.output.report.Document`, made from the same rows as ``results.parquet``,
so the report and the data never disagree.  A grid axis (or a random
``choice``) is categorical: a box plot per value (median, quartiles,
whiskers at 1.5 IQR) with every run as a jittered point.  A random number is
continuous: every run as a point, and the median and quartiles of the runs
in equal-count bins.  The failure table counts the exit codes (0 good, 1
ended early, 2 could not run, 3 broke a limit) per axis value (per bin for a
continuous axis).
"""

from __future__ import annotations

import itertools
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..output.report import (
    BulletList,
    Document,
    Heading,
    Image,
    Paragraph,
    Table,
    to_html,
    to_markdown,
)
from .spec import CampaignSpec

__all__ = ["PLOTTED", "plot_axes", "write_report"]

#: Metrics plotted against every axis, with their labels.
PLOTTED = {
    "formation_rms_m": "formation error RMS [m]",
    "formation_max_m": "formation error max [m]",
    "max_tilt_deg": "max tilt [deg]",
    "metrics.min_separation_m": "min separation [m]",
}
#: Bins of a continuous axis in the failure table and the median line.
BINS = 5


def plot_axes(spec: CampaignSpec) -> list[tuple[str, bool]]:
    """The table columns to plot against.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    list of (str, bool)
        Each column (the grid's keys, then the random ones; ``<key>.speed``
        for ``uniform_speed``) with whether it is categorical.
    """
    out = [(key, True) for key, _ in spec.grid]
    if spec.samples:
        for key, dist in spec.random:
            if dist.kind == "uniform_speed":
                out.append((f"{key}.speed", False))
            else:
                out.append((key, dist.kind == "choice"))
    return out


def _label(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _bins(values: np.ndarray) -> np.ndarray:
    """Equal-count bin edges of ``values`` (fewer bins when few distinct values)."""
    edges = np.unique(np.quantile(values, np.linspace(0, 1, BINS + 1)))
    return edges if edges.size >= 2 else np.array([values.min(), values.max() + 1e-12])


def _groups(
    rows: Sequence[Mapping[str, Any]], column: str, categorical: bool
) -> list[tuple[str, list[Mapping[str, Any]]]]:
    """Rows grouped by the axis: per value, or per equal-count bin."""
    if categorical:
        by: dict[Any, list[Mapping[str, Any]]] = defaultdict(list)
        for r in rows:
            by[r.get(column)].append(r)
        return [(_label(k), v) for k, v in by.items()]
    x = np.array([float(r[column]) for r in rows if r.get(column) is not None])
    if x.size == 0:
        return []
    distinct = sorted(set(x.tolist()))
    if len(distinct) <= BINS:  # few samples: one group per value says more than bins
        return [(f"{v:.3g}", [r for r in rows if r.get(column) == v]) for v in distinct]
    edges = _bins(x)
    out = []
    for i in range(edges.size - 1):
        lo, hi = edges[i], edges[i + 1]
        last = i == edges.size - 2
        members = [
            r
            for r in rows
            if r.get(column) is not None
            and lo <= r[column]
            and (r[column] < hi or (last and r[column] <= hi))
        ]
        out.append((f"{lo:.3g}-{hi:.3g}", members))
    return out


def _failure_table(rows: Sequence[Mapping[str, Any]], column: str, categorical: bool) -> Table:
    body = []
    for label, members in _groups(rows, column, categorical):
        codes = Counter(int(r["exit_code"]) for r in members)
        n = len(members)
        failed = n - codes.get(0, 0)
        body.append((label, str(n), *(str(codes.get(c, 0)) for c in (0, 1, 2, 3)),
                     f"{100 * failed / n:.0f} %" if n else "-"))  # fmt: skip
    head = (column, "runs", "good (0)", "ended early (1)", "could not run (2)",
            "broke a limit (3)", "failure rate")  # fmt: skip
    return Table(head, body)


def _figure(rows: Sequence[Mapping[str, Any]], column: str, categorical: bool) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = list(PLOTTED)
    fig, axes = plt.subplots(1, len(metrics), figsize=(4 * len(metrics), 3.6), squeeze=False)
    rng = np.random.default_rng(0)  # the jitter only; fixed so the figure is reproducible
    for ax, metric in zip(axes[0], metrics, strict=True):
        have = [r for r in rows if r.get(metric) is not None and r.get(column) is not None]
        if categorical:
            groups = _groups(have, column, True)
            data = [[float(r[metric]) for r in g] for _, g in groups]
            if data:
                ax.boxplot(data, showfliers=False, medianprops={"color": "black"})
                for i, ys in enumerate(data, start=1):
                    ax.plot(i + rng.uniform(-0.15, 0.15, len(ys)), ys, ".", alpha=0.5)
                ax.set_xticks(range(1, len(groups) + 1), [g for g, _ in groups],
                              rotation=30 if len(groups) > 4 else 0)  # fmt: skip
        elif have:
            x = np.array([float(r[column]) for r in have])
            y = np.array([float(r[metric]) for r in have])
            ax.plot(x, y, ".", alpha=0.5)
            distinct = np.unique(x)
            if len(distinct) <= BINS:  # few values: one cell per value, as in the table
                cells = [x == v for v in distinct]
            else:
                cells = [(x >= lo) & (x <= hi) for lo, hi in itertools.pairwise(_bins(x))]
            mids, med, q1, q3 = [], [], [], []
            for inside in cells:
                if inside.any():
                    mids.append(np.median(x[inside]))
                    q = np.percentile(y[inside], [25, 50, 75])
                    q1.append(q[0])
                    med.append(q[1])
                    q3.append(q[2])
            ax.plot(mids, med, "k-o", label="median")
            ax.fill_between(mids, q1, q3, color="gray", alpha=0.3, label="quartiles")
            ax.legend(fontsize="x-small")
        ax.set(xlabel=column, ylabel=PLOTTED[metric])
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _safe(column: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in column)


def write_report(
    spec: CampaignSpec,
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    *,
    lost: Mapping[str, str] | None = None,
    engine: str = "",
) -> dict[str, Path]:
    """Write ``report.md``, ``report.html`` and one ``figure_<axis>.png`` per axis.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    rows : sequence of mapping
        The table's rows (:func:`~sims.campaign.results.table_rows`).
    out_dir : str or pathlib.Path
        The campaign's folder.
    lost : mapping of str to str, optional
        Run id -> why it could not be completed.
    engine : str, default ""
        Where the runs flew, in words (:meth:`~sims.campaign.execute.Engine.describe`).

    Returns
    -------
    dict of str to pathlib.Path
        One entry per figure, ``report_md`` and ``report_html``.
    """
    from ..compare.figures import png

    out = Path(out_dir)
    files: dict[str, Path] = {}
    codes = Counter(int(r["exit_code"]) for r in rows)
    n = len(rows)
    blocks: list[Any] = [
        Heading(f"Campaign: {spec.name}"),
        Paragraph(
            f"Base scenario `{spec.scenario}`; {n} run{'s' if n != 1 else ''} in the table "
            f"({len(spec.seeds)} seed{'s' if len(spec.seeds) != 1 else ''} per combination"
            f"{f', {spec.samples} random samples' if spec.samples else ''}); "
            f"{codes.get(0, 0)} good, {codes.get(1, 0)} ended early, {codes.get(2, 0)} could "
            f"not run, {codes.get(3, 0)} broke a limit. One row per run in `results.parquet` "
            f"and `results.csv`{f'; the latest start flew on {engine}' if engine else ''}."
        ),
    ]
    if spec.description:
        blocks.insert(1, Paragraph(spec.description))
    axes = plot_axes(spec)
    blocks.append(Heading("Failure rate", 2))
    if not axes:
        blocks.append(_failure_table([{**r, "all": "all"} for r in rows], "all", True))
    for column, categorical in axes:
        blocks.append(_failure_table(rows, column, categorical))
    kinds = Counter(k for r in rows for k in (r.get("violation_kinds") or "").split(",") if k)
    if kinds:
        blocks += [
            Heading("Limits broken", 2),
            Paragraph("Runs that broke each limit (`docs/scenarios.md`, `[limits]`)."),
            Table(("limit", "runs"), [(k, str(n)) for k, n in kinds.most_common()]),
        ]
    errors = Counter(r["error"] for r in rows if r.get("error"))
    if errors:
        listed = [f"{count} x `{text}`" for text, count in errors.most_common(20)]
        blocks += [Heading("Errors", 2), BulletList(listed)]
    if lost:
        blocks += [Heading("Not finished (rerun the campaign to try them again)", 2),
                   BulletList([f"`{rid}`: {why}" for rid, why in lost.items()])]  # fmt: skip
    if rows and axes:
        import matplotlib.pyplot as plt

        blocks.append(Heading("Metrics against each axis", 2))
        blocks.append(Paragraph(
            "Good and bad runs alike (a run that could not fly has no metrics). Categorical "
            "axes: box (quartiles, median, whiskers at 1.5 IQR) and every run as a point; "
            f"continuous axes: every run, and the median and quartiles in {BINS} equal-count bins."
        ))  # fmt: skip
        for column, categorical in axes:
            fig = _figure(rows, column, categorical)
            data = png(fig)
            plt.close(fig)
            stem = f"figure_{_safe(column)}"
            files[stem] = out / f"{stem}.png"
            files[stem].write_bytes(data)
            blocks.append(Image(f"{stem}.png", f"metrics against {column}", data))
    doc = Document(blocks)
    files["report_md"] = out / "report.md"
    files["report_md"].write_text(to_markdown(doc), encoding="utf-8")
    files["report_html"] = out / "report.html"
    files["report_html"].write_text(to_html(doc), encoding="utf-8")
    return files
