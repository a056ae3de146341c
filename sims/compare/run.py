"""Flying the comparison: one closed loop per backend, then the report.

:func:`compare` validates its arguments, flies the scenario once per backend
(``"analytic"`` unconstrained, every other backend with the tilt limit),
writes each run's folder, and hands the runs to
:func:`~sims.compare.document.write_report`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import solvers
from formctl.exceptions import SolverError
from formctl.paper import TILT_LIMIT_DEG
from formctl.params import QuadrotorParams
from solvers.validation import as_positive_scalar

from ..evaluation.metrics import compute_metrics
from ..output.outdir import ensure_folder
from ..output.report import fixed
from ..runner import SimulationResult, build, run
from ..scenario import Scenario, load_scenario
from .document import write_report
from .numbers import backend_numbers, input_difference
from .outcome import outcome_text
from .results import BackendRun, ComparisonReport, SkippedBackend
from .tilt import DEFAULT_MARGIN_DEG

__all__ = ["DEFAULT_BACKENDS", "DEFAULT_SCENARIO", "compare"]

#: The backends of ``formctl compare`` without ``--solvers``: the paper's closed
#: form, the two direct wrappers, one qpsolvers and one CasADi backend.
#: quadprog rather than clarabel: on the aggressive scenario it is 12x faster
#: (155 us vs 1.9 ms median) with the same closed loop.
DEFAULT_BACKENDS = ("analytic", "osqp", "daqp", "qpsolvers:quadprog", "casadi:qpoases")
#: Scenario of ``formctl compare`` without ``--scenario``.
DEFAULT_SCENARIO = "aggressive"

#: Constraint keys of ``[controller]`` that the analytic run clears.
_CONSTRAINT_KEYS = (
    "tilt_limit_deg",
    "tilt_margin_deg",
    "tilt_soft",
    "max_speed",
    "input_limit",
    "input_rate_limit",
)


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
    probe = solvers.QP(np.eye(1), np.zeros(1), np.eye(1), -np.ones(1), np.ones(1))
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


def _fly(
    scenario: Scenario, backend: str, folder: Path, limit: float, params: QuadrotorParams | None
) -> BackendRun:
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
        f"max tilt {fixed(m['max_tilt_deg'])} deg, median solve {fixed(m['median_us'], 1)} us"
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
    params: QuadrotorParams | None = None,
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
    ScenarioError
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
    out = ensure_folder(out_dir)

    report = ComparisonReport(scenario, limit, margin, soft, [], [], out_dir=out)
    taken: set[str] = set()
    for i, name in enumerate(names, start=1):
        item = _one(scenario, name, settings.get(name, {}), report, taken, params)
        report.add(item)
        if progress is not None:
            progress(_progress_line(i, len(names), item))
    report.outcome = outcome_text(report)
    report.files = write_report(report)
    return report


def _one(
    scenario: Scenario,
    name: str,
    settings: dict[str, Any],
    report: ComparisonReport,
    taken: set[str],
    params: QuadrotorParams | None,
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
