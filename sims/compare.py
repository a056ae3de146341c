"""Solver comparison: one closed loop per QP backend, and a report of what the constraint buys.

:func:`compare` flies the same scenario (same seed, horizon, weights, plant)
once per backend:

* ``"analytic"`` without constraints: the paper's closed form, eq. (29);
* every other backend with the hard tilt limit
  ``|theta|, |phi| <= tilt_limit_deg - margin_deg`` on the predicted states of
  the linear model (eq. 44, :func:`formctl.constraints.tilt_limit`), soft on
  request.

Along each backend's own closed loop the runner also records, for every
vehicle and step, the closed-form first control at the *same* state and
reference (``record_analytic``), so the report says how far each constrained
backend's first control is from the paper's, when, for whom, and whether a
constraint was active there.  Every run's folder
(``<out>/runs/<backend>/metrics.json``, ``timeseries.csv``, ``summary.md``) is
written, and ``report.md`` (PNGs beside it) and a self-contained
``report.html`` (the same content, figures as base64 data URIs) are made from
one list of blocks, so the two never disagree.  ``docs/compare.md`` describes
the report and how the margin was chosen.

Examples
--------
>>> import tempfile
>>> from sims.scenario import load_scenario
>>> short = load_scenario("aggressive").with_overrides(duration=2.0)
>>> with tempfile.TemporaryDirectory() as out:
...     report = compare(short, ["analytic", "daqp", "nosuch"], out_dir=out)
>>> [r.backend for r in report.runs], [s.backend for s in report.skipped]
(['analytic', 'daqp'], ['nosuch'])
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

import solvers
from formctl.exceptions import SolverError
from formctl.paper import TILT_LIMIT_DEG
from solvers.validation import as_positive_scalar

from .figures import DPI, _out_dir
from .log import SimulationLog
from .metrics import compute_metrics, log_formation_errors, valid_rows
from .runner import SimulationResult, build, run
from .scenario import Scenario, load_scenario

__all__ = [
    "DEFAULT_BACKENDS",
    "DEFAULT_MARGIN_DEG",
    "DEFAULT_SCENARIO",
    "FIGURES",
    "LINEARISATION_ALLOWANCE_DEG",
    "BackendRun",
    "ComparisonReport",
    "InputDifference",
    "SkippedBackend",
    "backend_numbers",
    "compare",
    "formation_error_figure",
    "input_difference",
    "input_difference_figure",
    "outcome_text",
    "solve_time_figure",
    "tilt_figure",
    "tilt_series",
    "to_html",
    "to_markdown",
    "top_view_figure",
]

#: The backends of ``formctl compare`` without ``--solvers``: the paper's closed
#: form, the two direct wrappers, one qpsolvers and one CasADi backend.
#: quadprog rather than clarabel: on the aggressive scenario it is 12x faster
#: (155 us vs 1.9 ms median) with the same closed loop.
DEFAULT_BACKENDS = ("analytic", "osqp", "daqp", "qpsolvers:quadprog", "casadi:qpoases")
#: Scenario of ``formctl compare`` without ``--scenario``.
DEFAULT_SCENARIO = "aggressive"
#: Tilt margin [deg] taken off the limit of the linear model.  On the plant
#: the tilt exceeded the linear bound ``limit - margin`` by at most 0.43 deg
#: on ``aggressive`` and 1.47 deg on setpoint legs of 25 m (docs/compare.md);
#: 1 deg keeps both within the 0.5 deg allowance.
DEFAULT_MARGIN_DEG = 1.0
#: What the plant may exceed the limit by and still count as holding it [deg]
#: (issue 5's acceptance: 25 deg + 0.5 deg).
LINEARISATION_ALLOWANCE_DEG = 0.5

#: Names of the two inputs of the horizontal MPC, eq. (43).
_INPUTS = ("M~theta", "M~phi")
#: Constraint keys of ``[controller]`` that the analytic run clears.
_CONSTRAINT_KEYS = (
    "tilt_limit_deg",
    "tilt_margin_deg",
    "tilt_soft",
    "max_speed",
    "input_limit",
    "input_rate_limit",
)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class InputDifference:
    """A backend's first controls against the closed form at the same state and reference.

    Attributes
    ----------
    max_abs : float
        ``max |u - u_analytic|`` over steps, vehicles and both inputs
        [m/s^4] (normalised moments of eq. 43).
    t_s : float or None
        When it happened [s] (None for a run without steps).
    vehicle, input : str or None
        For whom and on which input (``"M~theta"``, ``"M~phi"``).
    max_abs_inactive : float or None
        The same maximum over the (step, vehicle) pairs whose QP had no
        active constraint: zero up to the solver's accuracy, since a QP whose
        constraints are all inactive has the unconstrained minimiser.  None
        when every pair had one.
    steps_active : int
        Control steps at which at least one vehicle's QP had an active
        constraint row.
    n_steps : int
        Control steps compared.
    active_by_vehicle : dict
        Vehicle name -> steps with an active constraint.
    """

    max_abs: float
    t_s: float | None
    vehicle: str | None
    input: str | None
    max_abs_inactive: float | None
    steps_active: int
    n_steps: int
    active_by_vehicle: dict[str, int]


@dataclass(frozen=True)
class BackendRun:
    """One backend's closed loop.

    Attributes
    ----------
    backend : str
        Registry name.
    constrained : bool
        False for ``"analytic"`` (the paper's unconstrained solution).
    log : SimulationLog
        The run, with ``moments``, ``analytic_moments`` and ``active_constraints``.
    metrics : dict
        :func:`sims.metrics.compute_metrics` of the run, as in its ``metrics.json``.
    folder : pathlib.Path
        The run's output folder.
    numbers : dict
        What the report prints for it (:func:`backend_numbers`).
    difference : InputDifference
        Per-step differences against the closed form.
    """

    backend: str
    constrained: bool
    log: SimulationLog
    metrics: dict[str, Any]
    folder: Path
    numbers: dict[str, Any]
    difference: InputDifference

    @property
    def completed(self) -> bool:
        """True when the run ended normally (not on a runaway, NaN or solver failure)."""
        return self.log.exit_status.ok


@dataclass(frozen=True)
class SkippedBackend:
    """A requested backend that did not fly: not installed, failed to build or to run."""

    backend: str
    reason: str


@dataclass
class ComparisonReport:
    """What :func:`compare` produced.

    Attributes
    ----------
    scenario : Scenario
        The scenario as flown by every backend (before the per-backend
        controller overrides).
    tilt_limit_deg, margin_deg : float
        The limit [deg] and the margin [deg] taken off it in the linear model.
    soft : bool
        Whether the tilt constraint was slack-penalised.
    runs : list of BackendRun
        In the order requested.
    skipped : list of SkippedBackend
        With the reason.
    outcome : str
        The outcome paragraph of the report (:func:`outcome_text`).
    out_dir : pathlib.Path
        The report folder.
    files : dict
        ``"report_md"``, ``"report_html"`` and one entry per figure -> path.
    """

    scenario: Scenario
    tilt_limit_deg: float
    margin_deg: float
    soft: bool
    runs: list[BackendRun]
    skipped: list[SkippedBackend]
    outcome: str = ""
    out_dir: Path = Path(".")
    files: dict[str, Path] = field(default_factory=dict)

    def run(self, backend: str) -> BackendRun:
        """The run of ``backend``.

        Raises
        ------
        KeyError
            If ``backend`` did not fly (it is then in :attr:`skipped`).
        """
        for r in self.runs:
            if r.backend == backend:
                return r
        flown = ", ".join(r.backend for r in self.runs) or "none"
        raise KeyError(f"backend {backend!r} has no run in this report; flown: {flown}")

    @property
    def analytic(self) -> BackendRun | None:
        """The unconstrained analytic run, if it flew."""
        return next((r for r in self.runs if not r.constrained), None)

    @property
    def constrained(self) -> list[BackendRun]:
        """The runs with the tilt constraint."""
        return [r for r in self.runs if r.constrained]


# --------------------------------------------------------------------------- numbers
def tilt_series(log: SimulationLog) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and the largest ``max(|phi|, |theta|)`` over the vehicles [deg] per step.

    The tilt of Section 8 ("acceptable angles ... 25 deg"), per axis as in
    ``within_tilt_limit`` of :func:`sims.metrics.compute_metrics`; only rows
    with every state finite.
    """
    ok = valid_rows(log)
    t = np.asarray(log.t, dtype=float)[ok]
    angles = np.asarray(log.states, dtype=float)[ok][:, :, 6:8]
    tilt = np.degrees(np.abs(angles).max(axis=2)) if t.size else np.zeros((0, 1))
    return t, tilt.max(axis=1) if t.size else np.zeros(0)


def _max_of(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return max(present) if present else None


def backend_numbers(
    metrics: dict[str, Any], log: SimulationLog, tilt_limit_deg: float = TILT_LIMIT_DEG
) -> dict[str, Any]:
    """The numbers the report prints for one run.

    Everything but ``time_above_limit_s`` comes from ``metrics`` (the dict
    written to the run's ``metrics.json``); that one counts the control steps
    of ``log`` at which :func:`tilt_series` exceeds ``tilt_limit_deg``.

    Returns
    -------
    dict
        ``exit_status``, ``exit_message``, ``sim_time_s``, ``wall_time_s``,
        ``max_tilt_deg`` and ``max_tilt_vehicle`` (largest ``max_abs_roll_deg``
        / ``max_abs_pitch_deg``), ``time_above_limit_s``, the worst follower's
        ``formation_rms_straight_m``, ``formation_max_straight_m``,
        ``formation_max_turn_m``, ``formation_max_m``, ``altitude_error_max_m``,
        ``min_separation_m``, and from ``solver_stats``: ``n_solves``,
        ``median_us``, ``p90_us``, ``max_us``, ``iterations_median``,
        ``iterations_max``, ``status_counts``, ``fallbacks``.
    """
    vehicles = metrics["vehicles"]
    tilts = {
        name: _max_of([v["max_abs_roll_deg"], v["max_abs_pitch_deg"]])
        for name, v in vehicles.items()
    }
    known = {n: x for n, x in tilts.items() if x is not None}
    worst = max(known, key=known.__getitem__) if known else None
    follower = [v for v in vehicles.values() if "formation_error_m" in v]

    def worst_follower(key: str, block: str = "formation_error_m") -> float | None:
        return _max_of([v[block][key] for v in follower])

    _, tilt = tilt_series(log)
    st = metrics["solver_stats"]
    return {
        "exit_status": metrics["exit_status"],
        "exit_message": metrics["exit_message"],
        "sim_time_s": metrics["sim_time_s"],
        "wall_time_s": metrics["wall_time_s"],
        "max_tilt_deg": known[worst] if worst else None,
        "max_tilt_vehicle": worst,
        "time_above_limit_s": float(np.sum(tilt > tilt_limit_deg) * log.control_period),
        "formation_rms_straight_m": worst_follower("rms_straight"),
        "formation_max_straight_m": worst_follower("max_straight"),
        "formation_max_turn_m": worst_follower("max_turn"),
        "formation_max_m": worst_follower("max"),
        "altitude_error_max_m": worst_follower("max", "altitude_error_m"),
        "min_separation_m": metrics["min_separation_m"],
        "n_solves": st["n_solves"],
        "median_us": st["median_us"],
        "p90_us": st["p90_us"],
        "max_us": st["max_us"],
        "iterations_median": st["iterations"]["median"],
        "iterations_max": st["iterations"]["max"],
        "status_counts": dict(st["status_counts"]),
        "fallbacks": st["fallbacks"]["count"],
    }


def input_difference(log: SimulationLog) -> InputDifference:
    """Per-step ``|u - u_analytic|`` of a run recorded with ``record_analytic``.

    Raises
    ------
    ValueError
        If the log holds no ``moments`` / ``analytic_moments`` (recorded by
        :func:`sims.runner.build` with ``record_analytic=True``).
    """
    if log.moments is None or log.analytic_moments is None or log.active_constraints is None:
        raise ValueError(
            "log must hold moments, analytic_moments and active_constraints; "
            "build the run with record_analytic=True, got a log without them"
        )
    du = np.abs(np.asarray(log.moments) - np.asarray(log.analytic_moments))
    active = np.asarray(log.active_constraints) > 0
    names = [str(n) for n in log.vehicle_names]
    by_vehicle = {n: int(active[:, v].sum()) for v, n in enumerate(names)}
    if du.size == 0:
        return InputDifference(0.0, None, None, None, None, 0, 0, by_vehicle)
    k, v, i = np.unravel_index(int(np.nanargmax(du)), du.shape)
    inactive = du.max(axis=2)[~active]
    return InputDifference(
        max_abs=float(du[k, v, i]),
        t_s=float(log.t[k]),
        vehicle=names[v],
        input=_INPUTS[i],
        max_abs_inactive=float(inactive.max()) if inactive.size else None,
        steps_active=int(active.any(axis=1).sum()),
        n_steps=int(du.shape[0]),
        active_by_vehicle=by_vehicle,
    )


# --------------------------------------------------------------------------- figures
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
    """Empirical CDF of the per-solve time of every horizontal QP, one line per backend."""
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
    """The largest tilt over the vehicles against time, per backend, with the limit."""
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
    """Top view (x north across, y east up) of every vehicle, one colour per backend."""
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
    """The worst follower's formation error against time, per backend (docs/metrics.md)."""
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
    """``max_v |u - u_analytic|`` against time for every constrained backend."""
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


def _figures(report: ComparisonReport) -> dict[str, Figure]:
    runs = report.runs
    return {
        "tilt": tilt_figure(runs, report.tilt_limit_deg, report.margin_deg),
        "formation_error": formation_error_figure(runs, report.scenario.leader.psi),
        "top_view": top_view_figure(runs),
        "solve_times": solve_time_figure(runs),
        "input_difference": input_difference_figure(runs),
    }


# --------------------------------------------------------------------------- text
def _f(x: Any, digits: int = 2) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _range(values: list[float], digits: int, unit: str) -> str:
    lo, hi = min(values), max(values)
    if f"{lo:.{digits}f}" == f"{hi:.{digits}f}":
        return f"{lo:.{digits}f} {unit}"
    return f"{lo:.{digits}f}-{hi:.{digits}f} {unit}"


def outcome_text(report: ComparisonReport) -> str:
    """The report's outcome paragraph, in words, from the measured numbers.

    States the analytic run's largest tilt and its time above the limit;
    whether every constrained backend that completed its run stayed within
    ``limit +`` :data:`LINEARISATION_ALLOWANCE_DEG`, and what that cost in
    worst-follower formation error and median solve time (against the
    analytic run when it completed); then the runs that ended early and the
    skipped backends.
    """
    a = report.analytic
    done = [r for r in report.constrained if r.completed]
    out = [_analytic_sentence(a, report.tilt_limit_deg)]
    if done:
        base = a if a is not None and a.completed else None
        costs = _costs(done, base)
        held = _held(done, len(report.constrained), report.tilt_limit_deg)
        out.append(held + (", at a cost of " + " and ".join(costs) if costs else "") + ".")
    else:
        out.append("No constrained backend completed its run.")
    for r in report.runs:
        if not r.completed:
            n = r.numbers
            out.append(
                f"The {r.backend} run ended early ({n['exit_status']}): {n['exit_message']}."
            )
    if report.skipped:
        names = ", ".join(s.backend for s in report.skipped)
        out.append(f"Skipped ({len(report.skipped)}): {names}; the reasons are listed below.")
    return " ".join(out)


def _analytic_sentence(a: BackendRun | None, limit: float) -> str:
    if a is None:
        return "The analytic MPC was not run, so there is no unconstrained reference run."
    n = a.numbers
    above = n["time_above_limit_s"]
    where = (
        f"above the {limit:g} deg limit for {above:.1f} s of {n['sim_time_s']:.1f} s"
        if above > 0
        else f"within the {limit:g} deg limit, so the constraint had nothing to correct"
    )
    return (
        f"The analytic MPC (unconstrained, eq. (29)) reached {_f(n['max_tilt_deg'])} deg "
        f"of tilt ({n['max_tilt_vehicle']}), {where}."
    )


def _held(done: list[BackendRun], n_constrained: int, limit: float) -> str:
    top = limit + LINEARISATION_ALLOWANCE_DEG
    which = (
        f"Every constrained backend ({len(done)})"
        if len(done) == n_constrained
        else f"Every constrained backend that completed its run ({len(done)} of {n_constrained})"
    )
    over = [r for r in done if (r.numbers["max_tilt_deg"] or 0.0) > top]
    if over:
        names = ", ".join(f"{r.backend} ({_f(r.numbers['max_tilt_deg'])} deg)" for r in over)
        return (
            f"{len(done) - len(over)} of {len(done)} constrained backends that completed their "
            f"run stayed within {top:g} deg; {names} did not"
        )
    worst = max(r.numbers["max_tilt_deg"] or 0.0 for r in done)
    where = (
        f"under the {limit:g} deg limit"
        if worst <= limit
        else f"within the {LINEARISATION_ALLOWANCE_DEG:g} deg allowance over the "
        f"{limit:g} deg limit"
    )
    return f"{which} held the limit: at most {_f(worst)} deg of tilt, {where}"


def _costs(done: list[BackendRun], base: BackendRun | None) -> list[str]:
    costs = []
    fe = [r.numbers["formation_max_m"] for r in done if r.numbers["formation_max_m"] is not None]
    if base is not None and fe and base.numbers["formation_max_m"] is not None:
        fa = base.numbers["formation_max_m"]
        costs.append(
            f"{max(fe) - fa:+.2f} m of worst formation error ({fa:.2f} m analytic, "
            f"{_range(fe, 2, 'm')} constrained)"
        )
    med = [r.numbers["median_us"] for r in done if r.numbers["median_us"] is not None]
    if med:
        fastest = min(done, key=lambda r: r.numbers["median_us"] or math.inf).backend
        text = f"a median solve time of {_range(med, 1, 'us')} (fastest {fastest})"
        if base is not None and base.numbers["median_us"] is not None:
            text += f" instead of {base.numbers['median_us']:.1f} us"
        costs.append(text)
    return costs


# --------------------------------------------------------------------------- document
# The report is a list of blocks rendered twice (Markdown, HTML), so the two
# files hold the same text and numbers by construction.
Block = tuple[Any, ...]


def _blocks(report: ComparisonReport, figure_files: dict[str, str]) -> list[Block]:
    sc = report.scenario
    c = sc.controller
    kind = "soft (slack-penalised)" if report.soft else "hard"
    bound = report.tilt_limit_deg - report.margin_deg
    blocks: list[Block] = [
        ("h1", f"Solver comparison: {sc.name}"),
        (
            "p",
            f"Scenario `{sc.name}`: {sc.description.rstrip('.')}. Seed {sc.seed}, "
            f"horizon {c.horizon} steps "
            f"of {sc.timing.control_period:g} s, duration cap {sc.duration:g} s, "
            f"{sc.n_followers} followers. Every backend flies the same closed loop (6DOF plant, "
            f"network, weights of eqs. (45)-(49)). `analytic` runs unconstrained (the paper's "
            f"eq. (29)); every other backend runs the {kind} tilt constraint "
            f"|theta|, |phi| <= {report.tilt_limit_deg:g} - {report.margin_deg:g} = {bound:g} deg "
            f"on the predicted states of the linear model (eq. (44)); the margin covers what the "
            f"linear model does not see on the plant (docs/compare.md).",
        ),
        ("h2", "Outcome"),
        ("p", report.outcome),
        ("h2", "Closed loop"),
        (
            "p",
            "Max tilt: the largest max(|roll|, |pitch|) of any vehicle at any control step; "
            "time above: steps above the limit. Formation and altitude errors: the worst "
            "follower (docs/metrics.md). From each run's `metrics.json`.",
        ),
        ("table", *_closed_loop_table(report)),
        ("h2", "Solver"),
        (
            "p",
            "Per horizontal QP solve, every vehicle and step: wall time of the backend's solve "
            "(of the closed-form product for `analytic`), iterations, statuses, fallbacks.",
        ),
        ("table", *_solver_table(report)),
        ("h2", "Differences against the analytic solution"),
        (
            "p",
            "Along each backend's own closed loop, every vehicle's first control u (normalised "
            "moments of eq. (43), m/s^4) against the closed form u_analytic of eq. (29) at the "
            "same state and reference. Where no constraint is active the QP has the "
            "unconstrained minimiser, so the last column is the solver's own accuracy.",
        ),
        ("table", *_difference_table(report)),
        ("h2", "Skipped backends"),
    ]
    if report.skipped:
        blocks.append(("ul", [f"`{s.backend}`: {s.reason}" for s in report.skipped]))
    else:
        blocks.append(("p", "None: every requested backend flew."))
    blocks.append(("h2", "Figures"))
    for stem, title in FIGURES.items():
        if stem in figure_files:
            blocks += [("h3", title), ("img", figure_files[stem], title)]
    blocks += [
        ("h2", "Run folders"),
        (
            "ul",
            [
                f"`{r.backend}`: `{r.folder.relative_to(report.out_dir).as_posix()}/` "
                "(metrics.json, timeseries.csv, summary.md)"
                for r in report.runs
            ],
        ),
    ]
    return blocks


def _closed_loop_table(report: ComparisonReport) -> tuple[list[str], list[list[str]]]:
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
                _f(n["sim_time_s"], 1),
                _f(n["max_tilt_deg"]),
                str(n["max_tilt_vehicle"]),
                _f(n["time_above_limit_s"], 1),
                _f(n["formation_rms_straight_m"]),
                _f(n["formation_max_straight_m"]),
                _f(n["formation_max_turn_m"]),
                _f(n["formation_max_m"]),
                _f(n["altitude_error_max_m"], 3),
                _f(n["min_separation_m"]),
            ]
        )
    return head, rows


def _solver_table(report: ComparisonReport) -> tuple[list[str], list[list[str]]]:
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
                _f(n["median_us"], 1),
                _f(n["p90_us"], 1),
                _f(n["max_us"], 1),
                _f(n["iterations_median"], 1),
                "n/a" if n["iterations_max"] is None else str(n["iterations_max"]),
                statuses,
                str(n["fallbacks"]),
                _f(n["wall_time_s"], 2),
            ]
        )
    return head, rows


def _difference_table(report: ComparisonReport) -> tuple[list[str], list[list[str]]]:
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
                _f(d.t_s, 1) if d.max_abs > 0 else "-",
                str(d.vehicle) if d.max_abs > 0 else "-",
                str(d.input) if d.max_abs > 0 else "-",
                f"{d.steps_active} of {d.n_steps}" + (f" ({active})" if active else ""),
                "n/a" if d.max_abs_inactive is None else f"{d.max_abs_inactive:.3g}",
            ]
        )
    return head, rows


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def to_markdown(blocks: Sequence[Block]) -> str:
    """Render report blocks as Markdown (images as relative links)."""
    lines: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            lines += ["#" * int(kind[1]) + " " + b[1], ""]
        elif kind == "p":
            lines += [b[1], ""]
        elif kind == "ul":
            lines += [f"- {item}" for item in b[1]] + [""]
        elif kind == "table":
            head, rows = b[1], b[2]
            lines.append("| " + " | ".join(_md_cell(h) for h in head) + " |")
            lines.append("|" + "---|" * len(head))
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
            lines.append("")
        elif kind == "img":
            lines += [f"![{b[2]}]({b[1]})", ""]
    return "\n".join(lines)


_CODE = re.compile(r"`([^`]+)`")
_CSS = """
body { font-family: sans-serif; max-width: 1150px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.5em; text-align: right; }
th { background: #eee; } td:first-child, th:first-child { text-align: left; }
code { background: #f3f3f3; padding: 0 0.2em; }
img { max-width: 100%; border: 1px solid #ddd; }
"""


def _inline_html(text: str) -> str:
    return _CODE.sub(r"<code>\1</code>", html.escape(text, quote=False))


def to_html(blocks: Sequence[Block], images: Mapping[str, bytes]) -> str:
    """Render report blocks as one self-contained HTML page.

    Figures are embedded as ``data:image/png;base64`` URIs from ``images``
    (file name -> PNG bytes); nothing is loaded from elsewhere.
    """
    title = next((b[1] for b in blocks if b[0] == "h1"), "Solver comparison")
    body: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            body.append(f"<{kind}>{_inline_html(b[1])}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_inline_html(b[1])}</p>")
        elif kind == "ul":
            body.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{_inline_html(h)}</th>" for h in b[1])
            rows = "".join(
                "<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in row) + "</tr>"
                for row in b[2]
            )
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode(images[b[1]]).decode("ascii")
            alt = html.escape(b[2])
            body.append(f'<p><img alt="{alt}" src="data:image/png;base64,{data}"></p>')
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )


# --------------------------------------------------------------------------- running
def _slug(name: str, taken: set[str]) -> str:
    base = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-") or "backend"
    slug, i = base, 2
    while slug in taken:
        slug, i = f"{base}-{i}", i + 1
    taken.add(slug)
    return slug


def _not_installed(name: str) -> str | None:
    """Why ``name`` is not usable here, or None when it is installed."""
    if name in solvers.available():
        return None
    probe = solvers.QP(np.eye(1), [0.0], np.eye(1), [-1.0], [1.0])
    try:
        solvers.make(name, probe)
    except ImportError as exc:
        return f"not installed: {exc}"
    except Exception as exc:  # any failure of the probe is the reason given
        return f"not usable: {type(exc).__name__}: {exc}"
    return f"not listed by solvers.available() (installed: {', '.join(solvers.available())})"


def _controller(
    backend: str, settings: Mapping[str, Any], limit: float, margin: float, soft: bool
) -> dict[str, Any]:
    ctl: dict[str, Any] = {"solver": backend, "solver_settings": dict(settings)}
    if backend == "analytic":
        ctl.update(dict.fromkeys(_CONSTRAINT_KEYS))
    else:
        ctl.update(tilt_limit_deg=limit, tilt_margin_deg=margin, tilt_soft=True if soft else None)
    return ctl


def _fly(scenario: Scenario, backend: str, folder: Path, limit: float, params: Any) -> BackendRun:
    vehicles = build(scenario, params, record_analytic=True)
    log = run(vehicles)
    metrics = compute_metrics(log, initial_heading=scenario.leader.psi)
    SimulationResult(log, metrics).write(folder, figures=False)
    return BackendRun(
        backend=backend,
        constrained=backend != "analytic",
        log=log,
        metrics=metrics,
        folder=folder,
        numbers=backend_numbers(metrics, log, limit),
        difference=input_difference(log),
    )


def _progress_line(i: int, n: int, item: BackendRun | SkippedBackend) -> str:
    head = f"[{i}/{n}] {item.backend}: "
    if isinstance(item, SkippedBackend):
        return head + f"skipped ({item.reason})"
    m = item.numbers
    text = (
        f"{m['exit_status']}, {m['sim_time_s']:.1f} s simulated in {m['wall_time_s']:.1f} s, "
        f"max tilt {_f(m['max_tilt_deg'])} deg, median solve {_f(m['median_us'], 1)} us"
    )
    return head + text


def _check_backends(backends: Any) -> list[str]:
    if backends is None:
        return list(DEFAULT_BACKENDS)
    if isinstance(backends, str) or not isinstance(backends, Sequence):
        raise TypeError(
            "backends must be a sequence of backend names (e.g. ['analytic', 'osqp']), "
            f"got {type(backends).__name__}"
        )
    names = list(backends)
    if not names:
        raise ValueError("backends must name at least one backend, got an empty sequence")
    for i, b in enumerate(names):
        if not isinstance(b, str) or not b.strip():
            raise TypeError(f"backends[{i}] must be a non-empty string, got {b!r}")
    dup = sorted({b for b in names if names.count(b) > 1})
    if dup:
        raise ValueError(f"backends must not repeat a name, got {', '.join(dup)} more than once")
    return names


def _check_settings(settings: Any, names: list[str]) -> dict[str, dict[str, Any]]:
    if settings is None:
        return {}
    if not isinstance(settings, Mapping):
        raise TypeError(
            f"solver_settings must be a mapping of backend name -> settings dict, "
            f"got {type(settings).__name__}"
        )
    out = {}
    for key, value in settings.items():
        if key not in names:
            raise ValueError(
                f"solver_settings has settings for {key!r}, which is not among the backends "
                f"compared ({', '.join(names)})"
            )
        if not isinstance(value, Mapping):
            raise TypeError(
                f"solver_settings[{key!r}] must be a dict of settings, got {type(value).__name__}"
            )
        out[key] = dict(value)
    return out


def compare(
    scenario: Scenario | str | Path = DEFAULT_SCENARIO,
    backends: Sequence[str] | None = None,
    *,
    out_dir: str | Path,
    tilt_limit_deg: float = TILT_LIMIT_DEG,
    margin_deg: float = DEFAULT_MARGIN_DEG,
    soft: bool = False,
    solver_settings: Mapping[str, Mapping[str, Any]] | None = None,
    progress: Callable[[str], None] | None = None,
    params: Any = None,
) -> ComparisonReport:
    """Fly ``scenario`` once per backend and write the comparison report.

    Parameters
    ----------
    scenario : Scenario, str or pathlib.Path, default "aggressive"
        A scenario, a shipped name or a TOML path (:func:`sims.scenario.load_scenario`).
    backends : sequence of str, optional
        Registry names (:func:`solvers.available`), default
        :data:`DEFAULT_BACKENDS`.  ``"analytic"`` always flies unconstrained
        (every constraint key of the scenario cleared); the others with the
        tilt limit added to the scenario's own constraints.
    out_dir : str or pathlib.Path
        Report folder (created): ``report.md``, ``report.html``, the PNGs,
        ``runs/<backend>/`` (``:`` in names becomes ``-``).
    tilt_limit_deg : float, default 25.0
        The limit [deg] of Section 8, in (0, 90).
    margin_deg : float, default :data:`DEFAULT_MARGIN_DEG`
        Taken off the limit in the linear model [deg], in [0, tilt_limit_deg).
    soft : bool, default False
        Slack-penalised tilt constraint instead of a hard one.
    solver_settings : mapping, optional
        Backend name -> settings dict passed to that backend (default: none,
        the backends' defaults; the scenario's own ``solver_settings`` are
        dropped because they belong to one backend).
    progress : callable, optional
        Called with one line of text per backend when it has flown or was skipped.
    params : QuadrotorParams, optional
        Vehicle parameters (Table 4 by default).

    Returns
    -------
    ComparisonReport

    Raises
    ------
    TypeError, ValueError
        On an invalid argument (the message names it).
    ScenarioError, FileNotFoundError
        If the scenario cannot be loaded.

    Notes
    -----
    A backend that is not installed, or fails to build, or raises during its
    run, is listed in :attr:`ComparisonReport.skipped` with the reason; a run
    that ends early (runaway, NaN, solver failure with ``fallback="raise"``)
    is kept and reported as such.
    """
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    elif not isinstance(scenario, Scenario):
        raise TypeError(
            "scenario must be a Scenario, a scenario name or a path, "
            f"got {type(scenario).__name__}"
        )
    names = _check_backends(backends)
    limit = as_positive_scalar("tilt_limit_deg", tilt_limit_deg)
    if limit >= 90.0:
        raise ValueError(f"tilt_limit_deg must be < 90, got {limit}")
    margin = as_positive_scalar("margin_deg", margin_deg, allow_zero=True)
    if margin >= limit:
        raise ValueError(f"margin_deg must be < tilt_limit_deg ({limit:g}), got {margin}")
    if not isinstance(soft, bool):
        raise TypeError(f"soft must be a bool, got {type(soft).__name__}")
    settings = _check_settings(solver_settings, names)
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable or None, got {type(progress).__name__}")
    out = _out_dir(out_dir)

    report = ComparisonReport(scenario, limit, margin, soft, [], [], out_dir=out)
    taken: set[str] = set()
    for i, name in enumerate(names, start=1):
        item = _one(scenario, name, settings.get(name, {}), report, taken, params)
        (report.runs if isinstance(item, BackendRun) else report.skipped).append(item)
        if progress is not None:
            progress(_progress_line(i, len(names), item))
    report.outcome = outcome_text(report)
    _write(report)
    return report


def _one(
    scenario: Scenario,
    name: str,
    settings: dict[str, Any],
    report: ComparisonReport,
    taken: set[str],
    params: Any,
) -> BackendRun | SkippedBackend:
    why = _not_installed(name)
    if why is not None:
        return SkippedBackend(name, why)
    ctl = _controller(name, settings, report.tilt_limit_deg, report.margin_deg, report.soft)
    try:
        flown = scenario.with_overrides(controller=ctl)
    except ValueError as exc:
        return SkippedBackend(name, f"scenario overrides rejected: {exc}")
    folder = report.out_dir / "runs" / _slug(name, taken)
    try:
        # The backends keep their solvers quiet themselves (solvers/osqp_.py,
        # solvers/casadi_.py), so nothing is silenced here.
        return _fly(flown, name, folder, report.tilt_limit_deg, params)
    except (SolverError, ValueError, TypeError, ImportError, RuntimeError, ArithmeticError) as exc:
        # build() refusing a backend/constraint pair, or a backend raising
        # mid-run: reported, so one broken backend does not hide the others.
        return SkippedBackend(name, f"failed: {type(exc).__name__}: {exc}")


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _write(report: ComparisonReport) -> None:
    out = report.out_dir
    images: dict[str, bytes] = {}
    files: dict[str, Path] = {}
    if report.runs:
        for stem, fig in _figures(report).items():
            name = f"{stem}.png"
            images[name] = _png(fig)
            files[stem] = out / name
            files[stem].write_bytes(images[name])
    blocks = _blocks(report, {stem: f"{stem}.png" for stem in files})
    files["report_md"] = out / "report.md"
    files["report_md"].write_text(to_markdown(blocks))
    files["report_html"] = out / "report.html"
    files["report_html"].write_text(to_html(blocks, images))
    report.files = files
