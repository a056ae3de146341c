"""The comparison's figures: one line (or track) per backend, on shared axes.

Backends that agree draw on top of each other, so earlier ones are drawn
wider and every one still shows; the unconstrained analytic run is dashed.
Every function returns a :class:`matplotlib.figure.Figure` without touching
pyplot, so nothing is registered with a GUI backend.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from formctl.paper import TILT_LIMIT_DEG

from ..evaluation.formation import log_formation_errors
from ..evaluation.samples import valid_rows
from ..output.figures import DPI
from .results import BackendRun, ComparisonReport
from .tilt import DEFAULT_MARGIN_DEG, LINEARISATION_ALLOWANCE_DEG, tilt_series

__all__ = [
    "FIGURES",
    "formation_error_figure",
    "input_difference_figure",
    "png",
    "report_figures",
    "solve_time_figure",
    "tilt_figure",
    "top_view_figure",
]


def _color(i: int) -> str:
    return f"C{i % 10}"


def _width(i: int, n: int) -> float:
    # Backends that agree draw on top of each other: earlier ones wider, so
    # every one still shows as a band around the next.
    return 1.0 + 2.4 * (n - 1 - i) / max(n - 1, 1)


def _dash(run: BackendRun) -> str:
    return "-" if run.constrained else "--"


def _finish(fig: Figure, ax: Any, title: str) -> Figure:
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="small")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def solve_time_figure(runs: Sequence[BackendRun]) -> Figure:
    """Empirical CDF of the per-solve time of every horizontal QP, one line per backend.

    Parameters
    ----------
    runs : sequence of BackendRun
        The flown backends, in the report's order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9.0, 5.0))
    ax = fig.add_subplot()
    for i, r in enumerate(runs):
        us = np.sort(np.asarray(r.log.solver_stats.solve_times_s, dtype=float) * 1e6)
        us = us[np.isfinite(us) & (us > 0)]
        if us.size:
            frac = np.arange(1, us.size + 1) / us.size
            label = f"{r.backend} (median {np.median(us):.1f} us)"
            ax.step(us, frac, where="post", color=_color(i), label=label, linewidth=1.4)
    ax.set_xscale("log")
    ax.set_xlabel("time per horizontal QP solve [us] (log scale)")
    ax.set_ylabel("fraction of solves")
    ax.set_ylim(0.0, 1.02)
    return _finish(fig, ax, "Solve-time distribution (every vehicle, every step)")


def tilt_figure(
    runs: Sequence[BackendRun],
    tilt_limit_deg: float = TILT_LIMIT_DEG,
    margin_deg: float = DEFAULT_MARGIN_DEG,
) -> Figure:
    """The largest tilt over the vehicles against time, per backend, with the limit.

    Parameters
    ----------
    runs : sequence of BackendRun
        The flown backends, in the report's order.
    tilt_limit_deg : float, default :data:`formctl.paper.TILT_LIMIT_DEG`
        The limit drawn [deg].
    margin_deg : float, default :data:`~sims.compare.tilt.DEFAULT_MARGIN_DEG`
        Taken off the limit in the MPC [deg]; the MPC's bound is drawn when > 0.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9.0, 5.0))
    ax = fig.add_subplot()
    for i, r in enumerate(runs):
        t, tilt = tilt_series(r.log)
        width = _width(i, len(runs))
        ax.plot(t, tilt, _dash(r), color=_color(i), linewidth=width, label=r.backend)
    ax.axhline(
        tilt_limit_deg, color="tab:red", linestyle=":", label=f"limit {tilt_limit_deg:g} deg"
    )
    top = tilt_limit_deg + LINEARISATION_ALLOWANCE_DEG
    ax.axhline(top, color="tab:red", linestyle="-", linewidth=0.5, alpha=0.5, label=f"{top:g} deg")
    if margin_deg > 0:
        bound = tilt_limit_deg - margin_deg
        ax.axhline(
            bound, color="grey", linestyle="-.", linewidth=0.8, label=f"MPC bound {bound:g}"
        )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max over vehicles of max(|roll|, |pitch|) [deg]")
    ax.set_ylim(bottom=0.0)
    return _finish(fig, ax, "Tilt against the limit")


def top_view_figure(runs: Sequence[BackendRun]) -> Figure:
    """Top view (x north across, y east up) of every vehicle, one colour per backend.

    Parameters
    ----------
    runs : sequence of BackendRun
        The flown backends, in the report's order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(10.0, 7.0))
    ax = fig.add_subplot()
    if runs:
        wp = np.asarray(runs[0].log.waypoints, dtype=float)
        ax.plot(wp[:, 0], wp[:, 1], "x", color="grey", markersize=6, label="waypoints")
    for i, r in enumerate(runs):
        ok = valid_rows(r.log)
        s = np.asarray(r.log.states, dtype=float)[ok]
        for v in range(s.shape[1]):
            lead = v == 0
            ax.plot(
                s[:, v, 0],
                s[:, v, 1],
                color=_color(i),
                linewidth=_width(i, len(runs)) * (1.0 if lead else 0.5),
                alpha=1.0 if lead else 0.7,
                linestyle=_dash(r),
                label=r.backend if lead else None,
            )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (north) [m]")
    ax.set_ylabel("y (east) [m]")
    ax.grid(True, alpha=0.3)
    # Outside the axes: the route fills the plot, a legend inside hides part of it.
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="small")
    fig.suptitle("Top view: leader (bold) and followers (thin), per backend")
    fig.tight_layout()
    return fig


def formation_error_figure(runs: Sequence[BackendRun], initial_heading: float = 0.0) -> Figure:
    """The worst follower's formation error against time, per backend (docs/metrics.md).

    Parameters
    ----------
    runs : sequence of BackendRun
        The flown backends, in the report's order.
    initial_heading : float, default 0.0
        The formation heading [rad] before the leader first moves (``leader.psi``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9.0, 5.0))
    ax = fig.add_subplot()
    for i, r in enumerate(runs):
        ok = valid_rows(r.log)
        s = np.asarray(r.log.states, dtype=float)[ok]
        if s.shape[0] and s.shape[1] > 1:
            err = log_formation_errors(r.log, ok, initial_heading=initial_heading)
            width = _width(i, len(runs))
            ax.plot(
                r.log.t[ok],
                err.max(axis=1),
                _dash(r),
                color=_color(i),
                linewidth=width,
                label=r.backend,
            )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("worst follower's formation error [m]")
    ax.set_ylim(bottom=0.0)
    return _finish(fig, ax, "Formation error (distance to the slot from the leader's state)")


def input_difference_figure(runs: Sequence[BackendRun]) -> Figure:
    """``max_v |u - u_analytic|`` [m/s^4] against time for every constrained backend.

    Parameters
    ----------
    runs : sequence of BackendRun
        The flown backends, in the report's order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(9.0, 4.5))
    ax = fig.add_subplot()
    for i, r in enumerate(runs):
        if not r.constrained or r.log.moments is None:
            continue
        du = np.abs(r.log.moments - r.log.analytic_moments).max(axis=(1, 2))
        ax.plot(r.log.t, du, color=_color(i), linewidth=_width(i, len(runs)), label=r.backend)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max over vehicles |u - u_analytic| [m/s^4]")
    ax.set_ylim(bottom=0.0)
    return _finish(fig, ax, "First control against the analytic one at the same state")


#: File stem -> title of the report's figures, in the report's order.
FIGURES = {
    "tilt": "Tilt over time against the limit",
    "formation_error": "Formation error over time",
    "top_view": "Top view, every backend",
    "solve_times": "Solve-time distributions (CDF, log axis)",
    "input_difference": "First control against the analytic solution",
}


def report_figures(report: ComparisonReport) -> dict[str, Figure]:
    """The figures of :data:`FIGURES` for ``report``'s runs.

    Parameters
    ----------
    report : ComparisonReport
        The comparison.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        By file stem, in the order of :data:`FIGURES`.
    """
    runs = report.runs
    return {
        "tilt": tilt_figure(runs, report.tilt_limit_deg, report.margin_deg),
        "formation_error": formation_error_figure(runs, report.scenario.leader.psi),
        "top_view": top_view_figure(runs),
        "solve_times": solve_time_figure(runs),
        "input_difference": input_difference_figure(runs),
    }


def png(fig: Figure) -> bytes:
    """``fig`` as PNG bytes at the run figures' resolution (:data:`sims.output.figures.DPI`).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.

    Returns
    -------
    bytes
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()
