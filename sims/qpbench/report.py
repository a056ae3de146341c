"""The benchmark's report: ``solves.csv``, three figures, ``report.md`` and ``report.html``.

Figures: median time per solve against the horizon (log scale), first-control
error (90th percentile over the solves) against median solver time (the OSQP
tolerance sweep and every backend's default), and the distribution (CDF) of
the time per solve at the problem's horizon.  The tables are
:func:`sims.qpbench.aggregate.aggregate` of the rows in ``solves.csv``, so the
report and the data never disagree.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..compare.figures import png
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
from .aggregate import SHIFT_S, aggregate, write_solves
from .run import BenchmarkResult

__all__ = ["write_benchmark"]


def _figures(result: BenchmarkResult) -> dict[str, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in result.rows if r["tolerance"] == ""]
    by: dict[tuple[str, int], list[float]] = defaultdict(list)
    solver: dict[tuple[str, int], list[float]] = defaultdict(list)
    for r in rows:
        if r["start"] == "warm" and r["status"] in ("optimal", "unconstrained"):
            by[(r["backend"], r["horizon"])].append(r["total_time_s"])
            solver[(r["backend"], r["horizon"])].append(r["solver_time_s"])
    backends = sorted({b for b, _ in by})
    style = _styles(sorted({r["backend"] for r in rows}))
    figs: dict[str, Any] = {}

    fig, ax = plt.subplots(figsize=(8, 5))
    for b in backends:
        hs = sorted(h for bb, h in by if bb == b)
        ax.plot(hs, [1e6 * np.median(by[(b, h)]) for h in hs], "-", label=b, **style[b])
        ax.plot(hs, [1e6 * np.median(solver[(b, h)]) for h in hs], ":", color=style[b]["color"])
    ax.set(xscale="log", yscale="log", xlabel="horizon N", ylabel="median time per solve [us]",
           title="time per solve (solid: our solve; dotted: the solver's own)")  # fmt: skip
    _legend(ax)
    ax.grid(alpha=0.3, which="both")
    figs["time_vs_horizon"] = fig

    fig, ax = plt.subplots(figsize=(8, 5))
    flown = sorted({h for _, h in by})
    h0 = result.problem.horizon if result.problem.horizon in flown or not flown else flown[-1]
    sweep = defaultdict(list)
    for r in result.rows:
        if r["tolerance"] != "":
            sweep[r["tolerance"]].append(r)
    if sweep:
        tols = sorted(sweep)
        t = [1e6 * np.median([r["solver_time_s"] for r in sweep[tol]]) for tol in tols]
        e = [np.percentile([r["first_control_error"] for r in sweep[tol]], 90) for tol in tols]
        ax.plot(t, np.maximum(e, 1e-16), "s-", color="black", label="osqp, eps = 1e-2 .. 1e-8")
        for ti, ei, tol in zip(t, e, tols, strict=True):
            ax.annotate(f"{tol:g}", (ti, max(ei, 1e-16)), fontsize="x-small")
    for b in backends:
        rs = [r for r in rows if (r["backend"], r["horizon"], r["start"]) == (b, h0, "warm")]
        if rs:
            t_med = 1e6 * np.median([r["solver_time_s"] for r in rs])
            e_med = max(np.percentile([r["first_control_error"] for r in rs], 90), 1e-16)
            ax.plot(t_med, e_med, linestyle="none", label=b, **style[b])
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="median solver time [us]",
        ylabel="90th percentile of |u0 - u0*| (1e-16: exact)",
        title=f"accuracy against time, N = {h0}",
    )
    _legend(ax)
    ax.grid(alpha=0.3, which="both")
    figs["accuracy_vs_time"] = fig

    fig, ax = plt.subplots(figsize=(8, 5))
    for b in backends:
        times = np.sort(np.array(by.get((b, h0), []), dtype=float))
        if times.size:
            share = np.arange(1, times.size + 1) / times.size
            ax.step(1e6 * times, share, where="post", label=b, color=style[b]["color"])
    ax.set(xscale="log", xlabel="time per solve [us]", ylabel="share of solves",
           title=f"distribution of the time per solve, N = {h0}, warm")  # fmt: skip
    _legend(ax)
    ax.grid(alpha=0.3, which="both")
    figs["time_cdf"] = fig
    return figs


#: Markers cycled with the colours (7, prime to tab20's 20: 140 distinct pairs).
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def _styles(backends: list[str]) -> dict[str, dict[str, Any]]:
    """A colour (tab20: 20 distinct ones) and a marker for each backend, in sorted order.

    The default colour cycle has 10 colours: with every installed backend
    (17 here) two backends shared one.  Up to 20 backends have distinct
    colours, up to 140 distinct colour-marker pairs.
    """
    import matplotlib

    tab20 = matplotlib.colormaps["tab20"]
    colours = [tab20(i) for i in range(tab20.N)]  # its 20 colours
    return {
        b: {"color": colours[i % len(colours)], "marker": _MARKERS[i % len(_MARKERS)]}
        for i, b in enumerate(sorted(backends))
    }


def _legend(ax: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize="x-small", ncol=2)


def _cell(x: float, digits: int = 1) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}f}"


def write_benchmark(result: BenchmarkResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``solves.csv``, ``aggregates.json``, the figures and ``report.md``/``report.html``.

    Parameters
    ----------
    result : BenchmarkResult
        The benchmark.
    out_dir : str or pathlib.Path
        The folder, created if need be.

    Returns
    -------
    dict of str to pathlib.Path
        ``solves_csv``, ``aggregates_json``, one entry per figure,
        ``report_md`` and ``report_html``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"solves_csv": write_solves(result.rows, out / "solves.csv")}
    aggregates = aggregate(result.rows)
    files["aggregates_json"] = out / "aggregates.json"
    files["aggregates_json"].write_text(json.dumps(aggregates, indent=1))
    pngs = {}
    if result.rows:
        import matplotlib.pyplot as plt

        for stem, fig in _figures(result).items():
            pngs[stem] = png(fig)
            plt.close(fig)
            files[stem] = out / f"{stem}.png"
            files[stem].write_bytes(pngs[stem])
    p, s, env = result.problem, result.settings, result.environment
    blocks: list[Any] = [
        Heading(f"QP backends on a linear MPC: {p.name}"),
        Paragraph(
            f"{p.n_states} states, {p.n_inputs} inputs, dt = {p.dt:g} s, {p.steps} closed-loop "
            f"steps from x0 = {p.x0.tolist()}, horizons {list(s.horizons or (p.horizon,))}, "
            f"{s.repeat} repeat(s), starts {list(s.starts)}, formulation {s.formulation}; "
            f"soft state bounds: {'yes' if p.soft else 'no'}. Wall time "
            f"{result.wall_time_s:.1f} s. One row per solve in `solves.csv`."
        ),
        Heading("Results", 2),
        Paragraph(
            "Success: the controller accepted the answer (`optimal`). Times over the "
            "successful solves: our whole solve (total), the solver's own timer or native call "
            "(solver), their difference (overhead, the wrapper's), the build (setup). SGM: "
            f"shifted geometric mean of the time per solve (shift {SHIFT_S * 1e6:g} us, a failed "
            "solve at the slowest time of the horizon, as qpbenchmark), as the slowdown against "
            "the fastest backend (1.0 = fastest). Error: largest |u0 - u0*| against "
            f"{env.get('reference_backend')} at the same state."
        ),
        Table(
            (
                "backend",
                "N",
                "start",
                "success",
                "median total [us]",
                "p10-p90 [us]",
                "solver [us]",
                "overhead [us]",
                "setup [ms]",
                "SGM",
                "max error",
            ),
            [
                (
                    a["backend"],
                    str(a["horizon"]),
                    a["start"],
                    f"{100 * a['success_rate']:.0f} %",
                    _cell(a["median_total_us"]),
                    f"{_cell(a['p10_total_us'])}-{_cell(a['p90_total_us'])}",
                    _cell(a["median_solver_us"]),
                    _cell(a["median_overhead_us"]),
                    _cell(a["median_setup_ms"], 2),
                    _cell(a["sgm_slowdown"], 2),
                    f"{a['max_first_control_error']:.1e}",
                )
                for a in aggregates
            ],
        ),
    ]
    if result.skipped:
        blocks += [Heading("Skipped", 2),
                   BulletList([f"`{k}`: {v}" for k, v in result.skipped.items()])]  # fmt: skip
    for stem, data in pngs.items():
        blocks.append(Image(f"{stem}.png", stem.replace("_", " "), data))
    blocks += [
        Heading("Environment", 2),
        BulletList(
            [f"{k}: {v}" for k, v in env.items() if k != "versions"]
            + [f"{k} {v}" for k, v in env.get("versions", {}).items()]
        ),
    ]
    doc = Document(blocks)
    files["report_md"] = out / "report.md"
    files["report_md"].write_text(to_markdown(doc))
    files["report_html"] = out / "report.html"
    files["report_html"].write_text(to_html(doc))
    return files
