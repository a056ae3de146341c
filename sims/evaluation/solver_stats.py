"""Statistics of a run's horizontal QP solves: timings, statuses, fallbacks, iterations."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from ..log import SolverStats
from .stats import finite_or_none

__all__ = ["solver_summary"]


def solver_summary(stats: SolverStats) -> dict[str, Any]:
    """Per-solve timing and status statistics of a run's horizontal QPs.

    Percentiles interpolate linearly between order statistics (NumPy's default,
    Hyndman-Fan type 7).

    Parameters
    ----------
    stats : SolverStats
        The run's per-solve record.

    Returns
    -------
    dict
        ``backend``, ``n_solves``, ``median_us``, ``p90_us``, ``max_us``,
        ``mean_us`` (``None`` without solves), ``status_counts`` {status: n},
        ``fallbacks`` {``count``, ``by_kind`` {kind: n}}, ``iterations``
        {``median``, ``max``}.

    Raises
    ------
    TypeError
        If ``stats`` is not a :class:`~sims.log.SolverStats`.

    Examples
    --------
    >>> s = SolverStats("analytic", [1e-6, 2e-6, 3e-6], ["optimal"] * 3, [None] * 3, [0] * 3)
    >>> round(solver_summary(s)["median_us"], 9)
    2.0
    """
    if not isinstance(stats, SolverStats):
        raise TypeError(f"stats must be a SolverStats, got {type(stats).__name__}")
    us = np.asarray(stats.solve_times_s, dtype=float) * 1e6
    us = us[np.isfinite(us)]
    have = us.size > 0
    kinds = Counter(f for f in stats.fallbacks if f is not None)
    iters = np.asarray(stats.iterations, dtype=float)
    return {
        "backend": str(stats.backend),
        "n_solves": len(stats.solve_times_s),
        "median_us": finite_or_none(np.median(us)) if have else None,
        "p90_us": finite_or_none(np.percentile(us, 90)) if have else None,
        "max_us": finite_or_none(us.max()) if have else None,
        "mean_us": finite_or_none(us.mean()) if have else None,
        "status_counts": {str(k): int(v) for k, v in sorted(Counter(stats.statuses).items())},
        "fallbacks": {
            "count": int(sum(kinds.values())),
            "by_kind": {str(k): int(v) for k, v in sorted(kinds.items())},
        },
        "fallback_share": (
            finite_or_none(sum(kinds.values()) / len(stats.fallbacks)) if stats.fallbacks else None
        ),
        "iterations": {
            "median": finite_or_none(np.median(iters)) if iters.size else None,
            "max": int(iters.max()) if iters.size else None,
        },
    }
