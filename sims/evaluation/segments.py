"""Straight, turn and transient samples of a run (:class:`SegmentRule`).

A sample is a **turn** sample when the leader's velocity heading (or the
formation heading) changes by more than a threshold around it, a
**transient** one during the initial convergence, a **straight** one
otherwise; the formation error's straight/turn statistics of
:mod:`sims.evaluation.metrics` are taken over these labels.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from solvers.validation import as_array, as_positive_scalar

from ..log import SimulationLog
from .formation import HEADING_MIN_SPEED, formation_headings, leader_headings
from .samples import TIME_EPS, check_rule, valid_rows

__all__ = ["Phase", "SegmentRule", "log_phases", "phases"]


# An Enum's signature is Enum's functional API (value, names, module, ...), not parameters
# of ours; the members are documented where they are defined.
class Phase(enum.IntEnum):  # numpydoc ignore=PR01
    """Label of a sample for the straight/turn statistics."""

    TRANSIENT = 0  #: initial convergence, excluded from the straight statistics
    STRAIGHT = 1  #: the leader's heading is steady around this sample
    TURN = 2  #: the leader is turning, about to turn, or just turned


@dataclass(frozen=True)
class SegmentRule:
    """Which samples count as straight flight and which as a turn.

    A sample at ``t_k`` is a **turn** sample when the leader's (unwrapped)
    velocity heading varies by more than ``turn_threshold_deg`` over the window
    ``[t_k - after_s, t_k + before_s]``.  For a heading change at time ``T``
    this marks every sample from ``before_s`` before ``T`` (the leader's MPC
    starts turning early) to ``after_s`` after it (the followers' recovery).
    Samples with ``t_k < t_0 + transient_s`` are **transient**: the followers
    converging from off-slot starts, which is not a straight-leg error.  All
    other samples are **straight**.

    Parameters
    ----------
    turn_threshold_deg : float, default 15.0
        Heading variation [deg] that makes a turn, in (0, 360].
    before_s : float, default 3.0
        Time [s] before a heading change already counted as turn, >= 0.
    after_s : float, default 8.0
        Time [s] after a heading change still counted as turn, >= 0.
    transient_s : float, default 10.0
        Initial transient [s] excluded from the straight statistics, >= 0.

    Raises
    ------
    TypeError, ValueError, NonFiniteError
        If a field is not a finite number in its range.

    Examples
    --------
    >>> SegmentRule(after_s=5.0).after_s
    5.0
    """

    turn_threshold_deg: float = 15.0
    before_s: float = 3.0
    after_s: float = 8.0
    transient_s: float = 10.0

    def __post_init__(self) -> None:
        thr = as_positive_scalar("turn_threshold_deg", self.turn_threshold_deg)
        if thr > 360.0:
            raise ValueError(f"turn_threshold_deg must be <= 360, got {thr}")
        object.__setattr__(self, "turn_threshold_deg", thr)
        for name in ("before_s", "after_s", "transient_s"):
            value = as_positive_scalar(name, getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)


def phases(t: Any, headings: Any, rule: SegmentRule | None = None) -> np.ndarray:
    """Label every sample :class:`Phase` ``TRANSIENT``, ``STRAIGHT`` or ``TURN``.

    Parameters
    ----------
    t : array_like, shape (K,)
        Increasing sample times [s].
    headings : array_like, shape (K,)
        The leader's velocity heading [rad] (wrapped; unwrapped here).
    rule : SegmentRule, optional
        The classification rule (default ``SegmentRule()``).

    Returns
    -------
    numpy.ndarray of int, shape (K,)
        :class:`Phase` values.

    Raises
    ------
    DimensionError, NonFiniteError
        If the arrays are not finite, of the same length.
    TypeError
        If ``rule`` is not a :class:`SegmentRule`.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(40) * 1.0
    >>> th = np.where(t < 20, 0.0, np.pi / 2)  # a 90 deg turn at t = 20 s
    >>> lab = phases(t, th, SegmentRule(before_s=3, after_s=8, transient_s=5))
    >>> [int(t[lab == Phase.TURN].min()), int(t[lab == Phase.TURN].max())]
    [17, 27]
    """
    rule = check_rule(rule, SegmentRule, "rule")
    tt = as_array("t", t, ndim=1)
    th = as_array("headings", headings, shape=(tt.size,))
    labels = np.full(tt.size, int(Phase.STRAIGHT))
    if tt.size == 0:
        return labels
    unwrapped = np.unwrap(th)
    lo = np.searchsorted(tt, tt - rule.after_s - TIME_EPS, side="left")
    hi = np.searchsorted(tt, tt + rule.before_s + TIME_EPS, side="right")
    spread = _window_max(unwrapped, lo, hi) + _window_max(-unwrapped, lo, hi)
    labels[spread > math.radians(rule.turn_threshold_deg)] = int(Phase.TURN)
    labels[tt < tt[0] + rule.transient_s - TIME_EPS] = int(Phase.TRANSIENT)
    return labels


def _window_max(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``max(a[lo[k]:hi[k]])`` for every ``k`` (non-empty windows), in one C loop."""
    # reduceat over the interleaved bounds reduces a[lo:hi] at even positions;
    # one padding element keeps hi == len(a) a valid index.
    padded = np.append(a, a[-1])
    bounds = np.column_stack([lo, hi]).ravel()
    return np.maximum.reduceat(padded, bounds)[::2]


def log_phases(
    log: SimulationLog,
    rows: np.ndarray | None = None,
    rule: SegmentRule | None = None,
    *,
    min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
) -> np.ndarray:
    """:func:`phases` of a run: a turn of the leader's course or of the formation heading.

    Parameters
    ----------
    log : SimulationLog
        The run.
    rows : numpy.ndarray of bool, shape (K,), optional
        Which steps (default :func:`~sims.evaluation.samples.valid_rows`).
    rule : SegmentRule, optional
        The classification (default ``SegmentRule()``).
    min_speed : float, default :data:`~sims.evaluation.formation.HEADING_MIN_SPEED`
        Leader speed [m/s] below which its velocity heading is held.
    initial_heading : float, default 0.0
        The heading [rad] before the leader first moves.

    Returns
    -------
    numpy.ndarray of int, shape (R,)
        A :class:`Phase` per selected step: the larger of the leader's
        course's and the formation heading's labels.
    """
    ok = valid_rows(log) if rows is None else rows
    t = np.asarray(log.t, dtype=float)[ok]
    lead = np.asarray(log.states, dtype=float)[ok][:, 0]
    th = leader_headings(lead, min_speed=min_speed, initial=initial_heading)
    th_f = formation_headings(log, ok, min_speed=min_speed, initial_heading=initial_heading)
    return np.maximum(phases(t, th, rule), phases(t, th_f, rule))
