"""The rows of :func:`sims.qpbench.run.run_benchmark`: ``solves.csv`` and the summary numbers.

The aggregates follow qpbenchmark (github.com/qpsolvers/qpbenchmark):

* **success rate**: the share of solves whose answer the controller accepted
  (status ``optimal``; ``unconstrained`` closed-form solves of a constrained
  problem are not successes);
* **shifted geometric mean** of the total time per solve,
  ``sgm = (prod_i (t_i + sh))^(1/n) - sh``, a failed solve counted at the
  largest time of any backend at that horizon (qpbenchmark counts it at the
  time limit), reported as the slowdown against the fastest backend: 1.0 is
  the best.  The shift ``sh`` discounts differences far below the times that
  matter; qpbenchmark uses 10 s for solves of seconds, here it is 10 us for
  solves of tens of microseconds.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .run import COLUMNS

__all__ = [
    "SHIFT_S",
    "Aggregate",
    "aggregate",
    "read_solves",
    "shifted_geometric_mean",
    "write_solves",
]

#: Shift of the shifted geometric mean [s].
SHIFT_S = 10e-6


def shifted_geometric_mean(values: Iterable[float], shift: float = SHIFT_S) -> float:
    """``(prod (v_i + shift))^(1/n) - shift``, computed through logarithms.

    Parameters
    ----------
    values : iterable of float
        Times [s].
    shift : float, default :data:`SHIFT_S`
        The shift [s], which keeps tiny times from dominating the mean.

    Returns
    -------
    float
        [s]; NaN without values.

    Examples
    --------
    >>> round(shifted_geometric_mean([1.0, 4.0], shift=0.0), 12)
    2.0
    """
    v = np.asarray(list(values), dtype=float)
    if v.size == 0:
        return float("nan")
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def write_solves(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """``solves.csv``: one row per solve, the columns of :data:`sims.qpbench.run.COLUMNS`.

    Floats are written with Python's shortest round-trip repr (read back exactly);
    an empty cell is a value that does not exist (``iterations`` of a backend
    without a count, ``tolerance`` outside the sweep).

    Parameters
    ----------
    rows : sequence of dict
        The solves' rows, each with every column.
    path : str or pathlib.Path
        The file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    out = Path(path)
    with out.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow([repr(v) if isinstance(v, float) else v for v in (r[c] for c in COLUMNS)])
    return out


def read_solves(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``solves.csv`` with numbers as numbers.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    list of dict
        One per solve, keyed by column; an empty cell is ``""``.
    """
    ints = ("horizon", "repeat", "step", "iterations")
    floats = ("tolerance", "total_time_s", "solver_time_s", "setup_time_s", "objective",
              "primal_residual", "first_control_error")  # fmt: skip
    rows = []
    with Path(path).open(newline="", encoding="utf-8") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = dict(raw)
            for k in ints:
                row[k] = int(row[k]) if row[k] != "" else ""
            for k in floats:
                row[k] = float(row[k]) if row[k] != "" else ""
            rows.append(row)
    return rows


class Aggregate(dict):
    """One ``(backend, horizon, start)`` group's numbers (a dict, JSON-ready)."""


def aggregate(rows: Sequence[dict[str, Any]]) -> list[Aggregate]:
    """Per ``(backend, horizon, start)`` over the rows outside the tolerance sweep.

    Keys: ``backend, horizon, start, solves, success_rate, median_total_us,
    p10_total_us, p90_total_us, median_solver_us, median_overhead_us,
    median_setup_ms, max_first_control_error, sgm_slowdown``.  Timings are
    over the successful solves; ``sgm_slowdown`` over all (see the module
    docstring).

    Parameters
    ----------
    rows : sequence of dict
        The solves' rows (:data:`sims.qpbench.run.COLUMNS`).

    Returns
    -------
    list of Aggregate
        Sorted by backend, horizon, start.
    """
    groups: dict[tuple[str, int, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r["tolerance"] == "":
            groups[(r["backend"], int(r["horizon"]), r["start"])].append(r)
    worst: dict[tuple[int, str], float] = defaultdict(float)
    for (_, h, st), rs in groups.items():
        worst[(h, st)] = max(worst[(h, st)], max(float(r["total_time_s"]) for r in rs))
    out: list[Aggregate] = []
    for (backend, h, st), rs in sorted(groups.items()):
        ok = [r for r in rs if r["status"] == "optimal"]
        total = np.array([float(r["total_time_s"]) for r in ok])
        solver = np.array([float(r["solver_time_s"]) for r in ok])
        penalised = [float(r["total_time_s"]) if r["status"] == "optimal" else worst[(h, st)]
                     for r in rs]  # fmt: skip
        setups = {(r["repeat"], float(r["setup_time_s"])) for r in rs}
        a = Aggregate(
            backend=backend,
            horizon=h,
            start=st,
            solves=len(rs),
            success_rate=len(ok) / len(rs),
            median_total_us=_us(np.median(total)) if total.size else math.nan,
            p10_total_us=_us(np.percentile(total, 10)) if total.size else math.nan,
            p90_total_us=_us(np.percentile(total, 90)) if total.size else math.nan,
            median_solver_us=_us(np.median(solver)) if solver.size else math.nan,
            median_overhead_us=_us(np.median(total - solver)) if total.size else math.nan,
            median_setup_ms=1e3 * float(np.median([s for _, s in setups])),
            max_first_control_error=max(float(r["first_control_error"]) for r in rs),
            sgm_s=shifted_geometric_mean(penalised),
        )
        out.append(a)
    best: dict[tuple[int, str], float] = {}
    for a in out:
        key = (a["horizon"], a["start"])
        best[key] = min(best.get(key, math.inf), a["sgm_s"])
    for a in out:
        a["sgm_slowdown"] = (a["sgm_s"] + SHIFT_S) / (best[(a["horizon"], a["start"])] + SHIFT_S)
    return out


def _us(seconds: Any) -> float:
    return 1e6 * float(seconds)
