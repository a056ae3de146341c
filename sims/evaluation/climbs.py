"""The leader's climbs and descents, found in its climb rate (:class:`ClimbRule`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from solvers.validation import as_array, as_positive_scalar

from .formation import inertial_velocities
from .samples import TIME_EPS, check_rule, index_runs

__all__ = ["CRUISE_FRACTION", "ClimbRule", "climb_segments"]


@dataclass(frozen=True)
class ClimbRule:
    """How the leader's climbs and descents are found in its climb rate.

    The climb rate ``h_dot = -z_dot`` (Eq. (8)) is smoothed by a centred moving
    average over ``smooth_s`` (the horizontal/vertical coupling makes it
    oscillate, Section 8); a segment is a run of samples where the smoothed
    rate keeps one sign with magnitude above ``rate_threshold``.  Runs over
    which the altitude changes by less than ``min_change_m`` are dropped (an
    oscillation is never a climb), runs of the same sign at most
    ``merge_gap_s`` apart are joined, and what lasts at least
    ``min_duration_s`` is a segment.

    Parameters
    ----------
    rate_threshold : float, default 0.2
        Smoothed absolute climb rate [m/s] that makes a segment, > 0.  Below the
        slowest commanded rate of Section 7.2 (0.45 m/s).
    min_duration_s : float, default 2.0
        Shortest segment [s], > 0.
    smooth_s : float, default 1.0
        Moving-average width [s], >= 0 (0 = no smoothing).
    settle_s : float, default 5.0
        Time [s] after a segment over which ``settled_alt`` is averaged, >= 0.
    min_change_m : float, default 1.0
        Smallest altitude change [m] of a segment, >= 0.  Far below the
        smallest commanded change of Section 7.2 (20 m).
    merge_gap_s : float, default 3.0
        Runs of the same sign separated by at most this time [s] are one
        segment, >= 0 (the slow 0.45 m/s climb of Section 7.2 dips below the
        threshold when the coupling oscillation is strong).

    Raises
    ------
    TypeError, ValueError, NonFiniteError
        If a field is not a finite number in its range.
    """

    rate_threshold: float = 0.2
    min_duration_s: float = 2.0
    smooth_s: float = 1.0
    settle_s: float = 5.0
    min_change_m: float = 1.0
    merge_gap_s: float = 3.0

    def __post_init__(self) -> None:
        for name in ("rate_threshold", "min_duration_s"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))
        for name in ("smooth_s", "settle_s", "min_change_m", "merge_gap_s"):
            value = as_positive_scalar(name, getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)


#: Samples within this fraction of a segment's peak rate count as "at cruise".
CRUISE_FRACTION = 0.8


def _cruise_rate(rate: np.ndarray, direction: int) -> float:
    """Median rate over the samples within 20% of the peak (in the segment's direction)."""
    signed = rate * direction
    at_cruise = signed >= CRUISE_FRACTION * signed.max()
    return float(np.median(rate[at_cruise]))


def climb_segments(
    t: Any, leader_states: Any, rule: ClimbRule | None = None
) -> list[dict[str, Any]]:
    """The leader's climbs and descents (see :class:`ClimbRule`).

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times [s], uniformly spaced.
    leader_states : array_like, shape (K, 12)
        The leader's finite 12-states.
    rule : ClimbRule, optional
        Detection rule (default ``ClimbRule()``).

    Returns
    -------
    list of dict
        One dict per segment, in time order: ``start_s``, ``end_s`` [s],
        ``direction`` (``"climb"`` / ``"descent"``), ``start_alt``,
        ``final_alt`` [m] (altitude at ``start_s`` and ``end_s``),
        ``mean_rate`` = ``(final_alt - start_alt) / (end_s - start_s)``,
        ``cruise_rate`` (median of the unsmoothed climb rate over the samples
        within 20% of the segment's peak rate: the rate held on the ramp,
        without the acceleration at the start and the exponential approach to
        the target at the end), ``peak_rate``
        (the largest unsmoothed rate in the segment's direction) [m/s], and
        ``settled_alt`` [m], the mean altitude over ``settle_s`` after the
        segment (before the next one starts; ``None`` if no sample).

    Raises
    ------
    DimensionError, NonFiniteError, TypeError
        If the arrays are not finite and of matching length, or ``rule`` is
        not a :class:`ClimbRule`.
    """
    rule = check_rule(rule, ClimbRule, "rule")
    tt = as_array("t", t, ndim=1)
    s = as_array("leader_states", leader_states, shape=(tt.size, 12))
    if tt.size < 2:
        return []
    dt = float(np.median(np.diff(tt)))
    h = -s[:, 2]
    rate = -inertial_velocities(s)[:, 2]
    # An odd width keeps the average centred on its sample.
    width = 2 * round(rule.smooth_s / dt / 2) + 1
    smooth = uniform_filter1d(rate, size=width, mode="nearest") if width > 1 else rate
    sign = np.where(
        smooth > rule.rate_threshold, 1, np.where(smooth < -rule.rate_threshold, -1, 0)
    )
    # Runs that barely change the altitude are oscillation, dropped before the
    # merge so that they cannot glue themselves onto a real climb.
    raw = sorted(
        (a, b, direction)
        for direction in (1, -1)
        for a, b in index_runs(sign == direction)
        if abs(h[b] - h[a]) >= rule.min_change_m
    )
    merged: list[tuple[int, int, int]] = []
    for a, b, direction in raw:
        # A dip of the oscillating rate below the threshold does not end a climb.
        gap = tt[a] - tt[merged[-1][1]] if merged else math.inf
        if merged and merged[-1][2] == direction and gap <= rule.merge_gap_s + TIME_EPS:
            merged[-1] = (merged[-1][0], b, direction)
        else:
            merged.append((a, b, direction))
    runs = [
        (a, b, d)
        for a, b, d in merged
        if b > a and tt[b] - tt[a] >= rule.min_duration_s - TIME_EPS
    ]
    out = []
    for n, (a, b, direction) in enumerate(runs):
        stop = runs[n + 1][0] if n + 1 < len(runs) else tt.size
        after = (tt > tt[b] + TIME_EPS) & (tt <= tt[b] + rule.settle_s + TIME_EPS)
        after[stop:] = False
        seg = rate[a : b + 1]
        out.append(
            {
                "start_s": float(tt[a]),
                "end_s": float(tt[b]),
                "direction": "climb" if direction > 0 else "descent",
                "start_alt": float(h[a]),
                "final_alt": float(h[b]),
                "mean_rate": float((h[b] - h[a]) / (tt[b] - tt[a])),
                "cruise_rate": _cruise_rate(seg, direction),
                "peak_rate": float(seg.max() if direction > 0 else seg.min()),
                "settled_alt": float(h[after].mean()) if after.any() else None,
            }
        )
    return out
