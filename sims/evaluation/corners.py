"""Each corner of the route: how far the formation opened there, how fast it closed.

See :class:`RecoveryRule` and :func:`corner_recoveries`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from formctl.angles import wrap_angle
from solvers.validation import as_positive_scalar

from ..log import SimulationLog
from .samples import TIME_EPS, check_rule
from .segments import SegmentRule
from .stats import max_or_none

__all__ = ["RecoveryRule", "corner_recoveries"]


@dataclass(frozen=True)
class RecoveryRule:
    """When the formation counts as recovered after a corner of the route.

    For every corner (and the start, when the formation starts facing away
    from the first leg) the worst follower's formation error is watched from
    the moment the leader's carrot passes the corner's waypoint until it
    passes the next one (or the log ends).  The formation has **recovered**
    ``recovery_s`` after the corner when that error has dropped below
    ``threshold_m`` and stays below it for ``hold_s``, or to the next corner if
    that comes first.

    Parameters
    ----------
    threshold_m : float, default 1.0
        Formation error [m] below which the formation is back, > 0.
    hold_s : float, default 2.0
        How long [s] it must stay below, >= 0: a brief dip through the
        threshold is not a recovery.

    Raises
    ------
    TypeError, ValueError, NonFiniteError
        If a field is not a finite number in its range.

    Examples
    --------
    >>> RecoveryRule().threshold_m
    1.0
    """

    threshold_m: float = 1.0
    hold_s: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "threshold_m", as_positive_scalar("threshold_m", self.threshold_m)
        )
        object.__setattr__(
            self, "hold_s", as_positive_scalar("hold_s", self.hold_s, allow_zero=True)
        )


def _route_vertices(log: SimulationLog, start: np.ndarray) -> np.ndarray:
    """The route as the leader flies it: its start, then the waypoints."""
    wp = np.asarray(log.waypoints, dtype=float)
    if wp.size == 0 or np.linalg.norm(wp[0] - start) < 1e-6:
        return wp
    return np.vstack([start, wp])


def corner_recoveries(
    log: SimulationLog,
    errors: np.ndarray,
    t: np.ndarray,
    rows: np.ndarray,
    *,
    recovery: RecoveryRule | None = None,
    before_s: float = SegmentRule.before_s,
    initial_heading: float = 0.0,
) -> list[dict[str, Any]]:
    """Each corner of the route, how far the formation opened there and how fast it closed.

    Parameters
    ----------
    log : SimulationLog
    errors : numpy.ndarray, shape (K, N_F)
        Formation errors [m] of the valid steps (:func:`formation_errors`).
    t : numpy.ndarray, shape (K,)
        Their times [s].
    rows : numpy.ndarray of bool
        Which logged steps they are (:func:`valid_rows`).
    recovery : RecoveryRule, optional
    before_s : float
        Time [s] before a corner's waypoint that its turn begins.
    initial_heading : float
        The formation's heading at the start [rad].

    Returns
    -------
    list of dict
        One per corner passed in the log, in order: ``waypoint`` (its index,
        ``None`` for the start), ``label``, ``angle_deg`` (the change of
        course there, 0-180), ``t_s`` (when the leader's carrot passed it; 0
        for the start), ``max_error_m`` (worst follower, from ``before_s``
        before it to half-way to the next corner) and ``recovery_s``
        (:class:`RecoveryRule`; ``None`` if the formation did not recover
        before the next corner or the end of the log).
    """
    rule = check_rule(recovery, RecoveryRule, "recovery")
    if errors.size == 0 or t.size == 0:
        return []
    worst = errors.max(axis=1)
    start = np.asarray(log.states, dtype=float)[0, 0, :2]
    verts = _route_vertices(log, start)
    offset = len(verts) - len(log.waypoints)  # 1 when the start is its own vertex
    legs = np.diff(verts, axis=0)
    courses = np.arctan2(legs[:, 1], legs[:, 0])
    active = np.asarray(log.active_waypoint)[rows]
    events: list[tuple[int | None, float, float]] = []
    if courses.size:
        first_turn = abs(wrap_angle(float(courses[0]) - initial_heading))
        events.append((None, math.degrees(first_turn), float(t[0])))
    for leg in range(1, len(courses)):
        i = leg - offset  # the waypoint at the corner between legs leg-1 and leg
        passed = np.flatnonzero(active > i)
        if passed.size == 0:
            break
        angle = abs(wrap_angle(float(courses[leg] - courses[leg - 1])))
        events.append((i, math.degrees(angle), float(t[passed[0]])))
    out = []
    for n, (wp, angle, t0) in enumerate(events):
        t_end = events[n + 1][2] if n + 1 < len(events) else float(t[-1])
        # The leg's first half belongs to this corner, its second to the next.
        t_max = 0.5 * (t0 + t_end) if n + 1 < len(events) else t_end
        window = (t >= t0 - before_s - TIME_EPS) & (t <= t_max + TIME_EPS)
        after = np.flatnonzero((t >= t0 - TIME_EPS) & (t <= t_end + TIME_EPS))
        rec: float | None = None
        if after.size:
            bad = worst[after] >= rule.threshold_m
            # The first sample after which the error stays below the threshold
            # for hold_s (or to the window's end).
            for k in range(after.size):
                if bad[k]:
                    continue
                stop = min(t[after[k]] + rule.hold_s, t[after[-1]])
                span = after[k:][t[after[k:]] <= stop + TIME_EPS]
                if not (worst[span] >= rule.threshold_m).any():
                    rec = float(t[after[k]] - t0)
                    break
        label = "start" if wp is None else _label(log, wp)
        out.append(
            {
                "waypoint": wp,
                "label": label,
                "angle_deg": angle,
                "t_s": t0,
                "max_error_m": max_or_none(worst[window]),
                "recovery_s": rec,
            }
        )
    return out


def _label(log: SimulationLog, i: int) -> str:
    labels = log.meta.get("waypoint_labels") if isinstance(log.meta, dict) else None
    if labels and i < len(labels) and labels[i]:
        return str(labels[i])
    return f"waypoint {i}"
