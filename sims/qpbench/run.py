"""Flying a linear MPC problem once per backend, horizon, repeat and start; one row per solve.

Every run is a closed loop of ``problem.steps`` steps on the linear plant
(``x+ = A x + B u``, plus the problem's state noise, drawn from the seed so
every backend sees the same noise).  Each solve is timed three ways:

``total_time_s``
    the whole :meth:`formctl.CondensedMPC.solve` (our per-step path);
``solver_time_s``
    the solver's own timer where it reports one (OSQP, DAQP), else the
    native call (:attr:`solvers.QPSolution.solver_time`);
``setup_time_s``
    building the controller (condensing, transcription, solver setup), once
    per run, repeated on every row of the run.

``first_control_error`` is ``|u_0 - u_0*|_inf`` against a reference solve of
the same state by an exact active-set solver (DAQP, else the tightest OSQP),
outside the timings.  ``start`` is ``"warm"`` (the previous solution shifted,
the solver's warm start on) or ``"cold"`` (no primal guess; OSQP's
``warm_starting`` off).  A ``tolerance`` sweep (OSQP's ``eps_abs = eps_rel``)
gives accuracy-against-time points.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import solvers
from formctl.exceptions import SolverError
from formctl.linear_problem import LinearMPCProblem
from solvers.validation import as_positive_int, as_positive_scalar

__all__ = [
    "COLUMNS",
    "DEFAULT_TOLERANCES",
    "BenchmarkResult",
    "BenchmarkSettings",
    "run_benchmark",
]

#: Columns of ``solves.csv``, in order.
COLUMNS = (
    "backend",
    "formulation",
    "horizon",
    "repeat",
    "start",
    "tolerance",
    "step",
    "status",
    "iterations",
    "total_time_s",
    "solver_time_s",
    "setup_time_s",
    "objective",
    "primal_residual",
    "first_control_error",
)
#: OSQP tolerances of the accuracy-against-time sweep.
DEFAULT_TOLERANCES = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
#: Backends whose "iterations" is not an iteration count (left empty in the table).
_NO_ITERATIONS = ("analytic", "qpsolvers:clarabel", "casadi:osqp")
_REFERENCE_ORDER = ("daqp", "qpsolvers:daqp", "osqp")


@dataclass(frozen=True)
class BenchmarkSettings:
    """What :func:`run_benchmark` flies.

    Parameters
    ----------
    backends : sequence of str, default ()
        Registry names; empty: every installed backend.
    horizons : sequence of int, default ()
        Horizons ``N``; empty: the problem's.
    repeat : int, default 1
        Runs of each configuration (timings: median and spread).
    starts : sequence of {"warm", "cold"}, default ("warm", "cold")
        Warm-started solves (from the previous plan) and cold ones.
    formulation : {"condensed", "sparse"}, default "condensed"
        QP transcription (:mod:`formctl.transcription`).
    tolerances : sequence of float, default :data:`DEFAULT_TOLERANCES`
        OSQP's tolerance sweep at the problem's horizon, warm; empty: none.
    seed : int, default 0
        Seed of the plant noise.
    time_budget_s : float, default 10.0
        Solving time [s] one closed-loop run may take; a backend past it is
        stopped there (its rows kept) and not flown at longer horizons, as
        qpbenchmark's time limit (casadi:proxqp takes ~2 s per solve on the
        cart-pole at N = 40).
    """

    backends: tuple[str, ...] = ()
    horizons: tuple[int, ...] = ()
    repeat: int = 1
    starts: tuple[str, ...] = ("warm", "cold")
    formulation: str = "condensed"
    tolerances: tuple[float, ...] = DEFAULT_TOLERANCES
    seed: int = 0
    time_budget_s: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "backends", tuple(self.backends))
        horizons = tuple(as_positive_int("horizons", h) for h in self.horizons)
        object.__setattr__(self, "horizons", horizons)
        object.__setattr__(self, "repeat", as_positive_int("repeat", self.repeat))
        bad = [s for s in self.starts if s not in ("warm", "cold")]
        if bad or not self.starts:
            raise ValueError(
                f"starts must be a non-empty subset of ('warm', 'cold'), got {self.starts}"
            )
        if self.formulation not in ("condensed", "sparse"):
            raise ValueError(
                f"formulation must be 'condensed' or 'sparse', got {self.formulation!r}"
            )
        object.__setattr__(self, "starts", tuple(self.starts))
        object.__setattr__(self, "tolerances", tuple(float(t) for t in self.tolerances))
        object.__setattr__(
            self, "time_budget_s", as_positive_scalar("time_budget_s", self.time_budget_s)
        )


@dataclass
class BenchmarkResult:
    """Every solve's row, the backends that could not be flown, and the environment.

    Parameters
    ----------
    problem : formctl.linear_problem.LinearMPCProblem
        The problem flown.
    settings : BenchmarkSettings
        How.
    rows : list of dict, default []
        One per solve, keyed by :data:`COLUMNS`.
    skipped : dict of str to str, default {}
        What could not be flown (a backend, or ``"N=<h>"``) -> the reason.
    environment : dict, default {}
        Machine, Python and backend versions.
    wall_time_s : float, default nan
        Wall time of the whole benchmark [s].
    """

    problem: LinearMPCProblem
    settings: BenchmarkSettings
    rows: list[dict[str, Any]] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    environment: dict[str, Any] = field(default_factory=dict)
    wall_time_s: float = float("nan")

    def column(self, name: str, **where: Any) -> np.ndarray:
        """Column ``name`` of the rows matching ``where``.

        Parameters
        ----------
        name : str
            A column of :data:`COLUMNS`.
        **where : object
            Column -> value the rows must have (``backend="daqp"``).

        Returns
        -------
        numpy.ndarray of object, shape (R,)
        """
        return np.array(
            [r[name] for r in self.rows if all(r[k] == v for k, v in where.items())], dtype=object
        )


def _reference_backend() -> str:
    installed = solvers.available()
    return next(b for b in _REFERENCE_ORDER if b in installed)


def _reference_settings(name: str) -> dict[str, Any]:
    if name == "osqp":
        return {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 200000, "polishing": True}
    return {}


def _fly(
    problem: LinearMPCProblem,
    backend: str,
    horizon: int,
    start: str,
    repeat: int,
    tolerance: float | None,
    formulation: str,
    reference: Any,
    seed: int,
    budget: float = float("inf"),
) -> list[dict[str, Any]]:
    """One closed loop; stops early (rows so far kept) once ``budget`` [s] of solving is spent."""
    settings: dict[str, Any] = {}
    if backend == "osqp":
        if tolerance is not None:
            settings |= {"eps_abs": tolerance, "eps_rel": tolerance}
        if start == "cold":
            settings["warm_starting"] = False
    t0 = time.perf_counter()
    mpc = problem.mpc(
        backend, horizon, formulation=formulation, solver_settings=settings, fallback="previous"
    )
    setup = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    ref = problem.reference_rows(horizon)
    x = problem.x0.copy()
    rows = []
    constrained = problem.has_constraints
    for step in range(problem.steps):
        if start == "cold":
            mpc.clear_warm_start()
        t1 = time.perf_counter()
        plan = mpc.solve(x, ref)
        total = time.perf_counter() - t1
        u = np.array(plan.first)
        sol = plan.solution
        exact = np.array(reference.solve(x, ref).first)
        if sol is None:  # the closed form of eq. (29)
            status = "unconstrained" if constrained else "optimal"
            row_iter: Any = ""
            solver_t, obj, res = total, float("nan"), float("nan")
        else:
            status = (
                sol.status.value if plan.fallback is None else f"fallback ({sol.status.value})"
            )
            row_iter = "" if backend in _NO_ITERATIONS else int(sol.iterations)
            solver_t, obj, res = sol.solver_time, sol.objective, sol.primal_residual
        rows.append(
            {
                "backend": backend,
                "formulation": formulation,
                "horizon": horizon,
                "repeat": repeat,
                "start": start,
                "tolerance": "" if tolerance is None else tolerance,
                "step": step,
                "status": status,
                "iterations": row_iter,
                "total_time_s": total,
                "solver_time_s": solver_t,
                "setup_time_s": setup,
                "objective": obj,
                "primal_residual": res,
                "first_control_error": float(np.max(np.abs(u - exact))),
            }
        )
        x = problem.step(x, u, rng)
        if not np.isfinite(x).all():
            break
        budget -= total
        if budget < 0.0:
            break
    return rows


def environment(backends: Sequence[str]) -> dict[str, Any]:
    """Versions, CPU and machine: what a reader needs to weigh the timings."""
    from ..output.runlog import versions

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "versions": versions(),
        "backends": list(backends),
        "reference_backend": _reference_backend(),
    }


def run_benchmark(
    problem: LinearMPCProblem,
    settings: BenchmarkSettings | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> BenchmarkResult:
    """Fly ``problem`` with every backend, horizon, start and repeat of ``settings``.

    A backend that cannot be built (not installed, a QP it refuses) is
    skipped with its one-line reason; a solve that fails is a row with its
    status (the closed loop goes on with the previous plan).

    Parameters
    ----------
    problem : formctl.linear_problem.LinearMPCProblem
        The problem.
    settings : BenchmarkSettings, optional
        What to fly (default ``BenchmarkSettings()``).
    progress : callable, optional
        Called with one line of text before each closed-loop run (backend,
        horizon, start, repeat).

    Returns
    -------
    BenchmarkResult
    """
    s = settings or BenchmarkSettings()
    backends = s.backends or tuple(solvers.available())
    horizons = s.horizons or (problem.horizon,)
    result = BenchmarkResult(problem, s, environment=environment(backends))
    ref_name = _reference_backend()
    references: dict[int, Any] = {}
    for h in horizons:
        try:
            references[h] = problem.mpc(
                ref_name,
                h,
                formulation=s.formulation,
                solver_settings=_reference_settings(ref_name),
                fallback="previous",
            )
        except (SolverError, ValueError) as exc:
            result.skipped[f"N={h}"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    wall = time.perf_counter()
    installed = set(solvers.available())
    for backend in backends:
        if backend not in installed:
            result.skipped[backend] = "not installed"
            continue
        configs: list[tuple[int, str, float | None]] = [
            (h, st, None) for h in horizons if h in references for st in s.starts
        ]
        if backend == "osqp" and configs:
            h0 = problem.horizon if problem.horizon in references else max(references)
            configs += [(h0, "warm", tol) for tol in s.tolerances]
        slow = False
        for horizon, start, tol in configs:
            for rep in range(s.repeat):
                if progress is not None:
                    progress(
                        f"{backend} N={horizon} {start} repeat {rep + 1}/{s.repeat}"
                        + ("" if tol is None else f" tol {tol:g}")
                    )
                if horizon not in references:
                    break
                try:
                    rows = _fly(
                        problem, backend, horizon, start, rep, tol, s.formulation,
                        references[horizon], s.seed, s.time_budget_s,
                    )  # fmt: skip
                except (SolverError, ValueError) as exc:
                    key = f"{backend} N={horizon}"
                    result.skipped[key] = f"{type(exc).__name__}: {exc}".splitlines()[0]
                    break
                result.rows.extend(rows)
                if len(rows) < problem.steps and np.isfinite(rows[-1]["total_time_s"]):
                    spent = sum(r["total_time_s"] for r in rows)
                    if spent > s.time_budget_s:
                        result.skipped[f"{backend} N={horizon} and longer"] = (
                            f"stopped after {len(rows)} solves: {spent:.1f} s of solving exceeds "
                            f"the time budget of {s.time_budget_s:g} s per run "
                            f"(median {1e3 * np.median([r['total_time_s'] for r in rows]):.1f} ms "
                            "per solve); its rows are kept"
                        )
                        slow = True
                        break
            if slow:
                break
    result.wall_time_s = time.perf_counter() - wall
    return result
