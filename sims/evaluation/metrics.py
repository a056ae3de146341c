"""Numbers of a run: formation and altitude errors, attitude maxima, separation, solver timings.

Everything is computed from a :class:`sims.log.SimulationLog` and returned as
plain JSON types (``float``, ``int``, ``str``, ``bool``, ``None``, lists and
dicts), so ``json.dumps(metrics, allow_nan=False)`` always works.  A value that
is undefined for a run (no straight samples, no solves, a wall time that was
not measured) is ``None``, never NaN.

Definitions (also in ``docs/metrics.md``):

* **Formation error** of follower ``i`` at ``t_k``: the horizontal (2D)
  distance between the follower and its slot computed from the leader's
  *actual* position, ``|r_F,i - (r_L + R(psi_F) rho_i)|`` (Eqs. (30)-(36)),
  with ``psi_F`` the formation heading the leader laid the slots out with
  (``log.formation_heading``, :class:`formctl.heading.FormationHeading`).  A
  log without it uses ``theta_VL = atan2(y_dot, x_dot)`` of the leader's
  inertial velocity (Eq. (8)), held while the leader is slower than
  ``heading_min_speed``.
* **Altitude error**: follower altitude minus leader altitude, ``h_i - h_L``
  with ``h = -z`` (the followers keep the leader's altitude, Section 5.1.2).
* **Straight / turn / transient** samples: see :class:`SegmentRule`.
* **Minimum separation**: the smallest 3D distance between any two vehicles
  at any logged step.

Only rows where every vehicle's state is finite are used, so a run that ended
on a NaN (``ExitStatus.NON_FINITE``) still yields metrics over what it logged.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from formctl.dynamics import rotation_i2b
from formctl.exceptions import DimensionError
from formctl.formation import FormationPattern, desired_positions
from formctl.heading import HeadingTracker, wrap
from formctl.paper import TILT_LIMIT_DEG
from solvers.validation import as_array, as_positive_scalar

from ..log import SimulationLog, SolverStats
from .verdict import Limits, violations

__all__ = [
    "HEADING_MIN_SPEED",
    "ClimbRule",
    "Phase",
    "RecoveryRule",
    "SegmentRule",
    "altitude_errors",
    "check_log",
    "climb_segments",
    "compute_metrics",
    "corner_recoveries",
    "formation_errors",
    "formation_headings",
    "inertial_velocities",
    "intervals",
    "leader_headings",
    "log_formation_errors",
    "log_phases",
    "min_separation",
    "mission_status",
    "phases",
    "solver_summary",
    "valid_rows",
]

#: Leader speed [m/s] below which its velocity heading is held (the heading of
#: a near-hover velocity is noise).  The issue's value; well above the
#: centimetre-per-second velocity noise of a hovering vehicle and well below
#: the cruise speeds (2-5 m/s).
HEADING_MIN_SPEED = 0.5

#: Time tolerance [s] when a window edge falls on a sample: far below any
#: control period, far above the round-off of ``k * dt``.
_T_EPS = 1e-9


class Phase(enum.IntEnum):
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

    Attributes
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

    Attributes
    ----------
    rate_threshold : float, default 0.2
        Smoothed |climb rate| [m/s] that makes a segment, > 0.  Below the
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


# --------------------------------------------------------------------------- array helpers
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

    Attributes
    ----------
    threshold_m : float, default 1.0
        Formation error [m] below which the formation is back, > 0.
    hold_s : float, default 2.0
        How long [s] it must stay below, >= 0: a brief dip through the
        threshold is not a recovery.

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


def check_log(log: Any) -> SimulationLog:
    """Check that ``log`` is a :class:`~sims.log.SimulationLog` of consistent shapes.

    Returns
    -------
    SimulationLog
        ``log`` itself.

    Raises
    ------
    TypeError
        If ``log`` is not a :class:`~sims.log.SimulationLog`.
    DimensionError
        If an array field does not have the shape the log's docstring gives
        (``states`` (K, V, 12), ``t`` (K,), ``controls`` (K, V, 4),
        ``desired`` (K, V - 1, 3), ``offsets`` (V - 1, 2)) or ``vehicle_names``
        does not name V vehicles.
    NonFiniteError
        If ``offsets`` holds NaN or inf.
    """
    if not isinstance(log, SimulationLog):
        raise TypeError(f"log must be a SimulationLog, got {type(log).__name__}")
    states = as_array("log.states", log.states, shape=(None, None, 12), finite=False)
    k, v = states.shape[:2]
    if v < 1:
        raise DimensionError(f"log.states must hold at least the leader, got shape {states.shape}")
    as_array("log.t", log.t, shape=(k,), finite=False)
    as_array("log.controls", log.controls, shape=(k, v, 4), finite=False)
    as_array("log.desired", log.desired, shape=(k, v - 1, 3), finite=False)
    as_array("log.offsets", log.offsets, shape=(v - 1, 2))
    if len(log.vehicle_names) != v:
        raise DimensionError(
            f"log.vehicle_names must name the {v} vehicles of log.states, "
            f"got {len(log.vehicle_names)} names"
        )
    return log


def valid_rows(log: SimulationLog) -> np.ndarray:
    """Mask (K,) of the control steps where every vehicle's state is finite.

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a :class:`~sims.log.SimulationLog` with consistent shapes.
    """
    log = check_log(log)
    states = np.asarray(log.states, dtype=float)
    return np.isfinite(states).all(axis=(1, 2))


def inertial_velocities(states: Any) -> np.ndarray:
    r"""Inertial velocities ``[x_dot, y_dot, z_dot]`` from the 12-states, Eq. (8).

    .. math:: V_I = R_{B2I} V_B = R_{I2B}^T [u, v, w]^T

    Parameters
    ----------
    states : array_like, shape (..., 12)
        ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` (SI, radians).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        NED velocities [m/s]; NaN where the velocity or the angles are not finite.

    Raises
    ------
    DimensionError
        If the last axis is not of length 12.

    Examples
    --------
    >>> import numpy as np
    >>> s = np.zeros(12)
    >>> s[3], s[8] = 2.0, np.pi / 2  # 2 m/s along the body x axis, yawed east
    >>> inertial_velocities(s).round(12).tolist()
    [0.0, 2.0, 0.0]
    """
    x = as_array("states", states, finite=False)
    if x.ndim < 1 or x.shape[-1] != 12:
        raise DimensionError(f"states must have shape (..., 12), got shape {x.shape}")
    out = np.full((*x.shape[:-1], 3), np.nan)
    ok = np.isfinite(x[..., 3:9]).all(axis=-1)
    rows = x[ok]
    # V_I = R_I2B^T V_B, the transpose taken by the index order.
    out[ok] = np.einsum("nji,nj->ni", rotation_i2b(rows[:, 6:9]), rows[:, 3:6])
    return out


def leader_headings(
    leader_states: Any, *, min_speed: float = HEADING_MIN_SPEED, initial: float = 0.0
) -> np.ndarray:
    """The leader's velocity heading ``theta_VL`` at every step, Eqs. (33)-(34).

    ``atan2(y_dot, x_dot)`` of the inertial velocity (Eq. (8)); below
    ``min_speed`` the last heading is held (:class:`formctl.heading.HeadingTracker`),
    ``initial`` until the leader first moves faster.

    Parameters
    ----------
    leader_states : array_like, shape (K, 12)
        The leader's finite 12-states.
    min_speed : float, default :data:`HEADING_MIN_SPEED`
        Hold speed [m/s], > 0.
    initial : float, default 0.0
        Heading [rad] before the leader first moves (0 = north).

    Returns
    -------
    numpy.ndarray, shape (K,)
        Headings [rad] in ``(-pi, pi]``.

    Raises
    ------
    DimensionError, NonFiniteError
        If ``leader_states`` is not a finite (K, 12) array.
    ValueError, TypeError
        If ``min_speed`` or ``initial`` is invalid.
    """
    s = as_array("leader_states", leader_states, shape=(None, 12))
    tracker = HeadingTracker(min_speed=min_speed, initial=initial)
    return tracker.predict(inertial_velocities(s)[:, :2])


def formation_errors(
    states: Any,
    offsets: Any,
    *,
    headings: Any = None,
    min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
) -> np.ndarray:
    """Horizontal distance of each follower from its slot, Eqs. (30)-(36).

    The slot is laid out from the leader's *actual* position and the
    formation heading, not from the desired trajectory the leader sent (which
    starts from its prediction), so the error measures the formation as flown.

    Parameters
    ----------
    states : array_like, shape (K, V, 12)
        Finite states, the leader first.
    offsets : array_like, shape (V - 1, 2)
        Slots ``(rho_par, rho_perp)`` [m] of the followers.
    headings : array_like, shape (K,), optional
        The formation heading at each step [rad] (``log.formation_heading``);
        default: the leader's velocity heading (:func:`leader_headings`).
    min_speed, initial_heading : float
        See :func:`leader_headings` (without ``headings``).

    Returns
    -------
    numpy.ndarray, shape (K, V - 1)
        Errors [m].

    Raises
    ------
    DimensionError, NonFiniteError
        If the shapes do not match or an entry is not finite.
    ValueError
        If ``offsets`` is not a valid formation pattern.
    """
    s = as_array("states", states, shape=(None, None, 12))
    pattern = FormationPattern.custom(offsets)
    if pattern.n_followers != s.shape[1] - 1:
        raise DimensionError(
            f"offsets must have one row per follower ({s.shape[1] - 1}), "
            f"got {pattern.n_followers} rows"
        )
    if headings is None:
        th = leader_headings(s[:, 0], min_speed=min_speed, initial=initial_heading)
    else:
        th = as_array("headings", headings, shape=(s.shape[0],))
    slots = desired_positions(s[:, 0, :2], th, pattern)  # (N_F, K, 2)
    return np.linalg.norm(s[:, 1:, :2] - slots.transpose(1, 0, 2), axis=-1)


def altitude_errors(states: Any) -> np.ndarray:
    """Follower altitude minus leader altitude, ``h_i - h_L`` with ``h = -z`` [m].

    Parameters
    ----------
    states : array_like, shape (K, V, 12)
        States, the leader first.

    Returns
    -------
    numpy.ndarray, shape (K, V - 1)

    Raises
    ------
    DimensionError
        If ``states`` is not (K, V, 12).
    """
    s = as_array("states", states, shape=(None, None, 12), finite=False)
    return -(s[:, 1:, 2] - s[:, :1, 2])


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
    rule = _check_rule(rule, SegmentRule, "rule")
    tt = as_array("t", t, ndim=1)
    th = as_array("headings", headings, shape=(tt.size,))
    labels = np.full(tt.size, int(Phase.STRAIGHT))
    if tt.size == 0:
        return labels
    unwrapped = np.unwrap(th)
    lo = np.searchsorted(tt, tt - rule.after_s - _T_EPS, side="left")
    hi = np.searchsorted(tt, tt + rule.before_s + _T_EPS, side="right")
    spread = _window_max(unwrapped, lo, hi) + _window_max(-unwrapped, lo, hi)
    labels[spread > math.radians(rule.turn_threshold_deg)] = int(Phase.TURN)
    labels[tt < tt[0] + rule.transient_s - _T_EPS] = int(Phase.TRANSIENT)
    return labels


def _window_max(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``max(a[lo[k]:hi[k]])`` for every ``k`` (non-empty windows), in one C loop."""
    # reduceat over the interleaved bounds reduces a[lo:hi] at even positions;
    # one padding element keeps hi == len(a) a valid index.
    padded = np.append(a, a[-1])
    bounds = np.column_stack([lo, hi]).ravel()
    return np.maximum.reduceat(padded, bounds)[::2]


def intervals(t: Any, mask: Any) -> list[tuple[float, float]]:
    """Runs of ``True`` in ``mask`` as ``(t_first, t_last)`` pairs [s].

    Examples
    --------
    >>> intervals([0.0, 1.0, 2.0, 3.0], [True, False, True, True])
    [(0.0, 0.0), (2.0, 3.0)]
    """
    tt = as_array("t", t, ndim=1)
    m = np.asarray(mask, dtype=bool)
    if m.shape != tt.shape:
        raise DimensionError(f"mask must have shape {tt.shape} to match t, got {m.shape}")
    return [(float(tt[a]), float(tt[b])) for a, b in _index_runs(m)]


@np.errstate(over="ignore")  # as compute_metrics: far-apart pairs are inf apart
def min_separation(states: Any) -> tuple[float, int, int, int]:
    """Smallest 3D distance between two vehicles over all steps.

    Parameters
    ----------
    states : array_like, shape (K, V, 12)
        Finite states, V >= 2.

    Returns
    -------
    (distance, k, i, j)
        The distance [m], the step and the two vehicle indices (``i < j``).

    Raises
    ------
    DimensionError, NonFiniteError
        If ``states`` is not a finite (K, V, 12) array with K >= 1, V >= 2.
    """
    s = as_array("states", states, shape=(None, None, 12))
    if s.shape[0] < 1 or s.shape[1] < 2:
        raise DimensionError(
            f"states must hold at least one step of two vehicles, got shape {s.shape}"
        )
    i, j = np.triu_indices(s.shape[1], k=1)
    d = np.linalg.norm(s[:, i, :3] - s[:, j, :3], axis=-1)  # (K, pairs)
    k, p = np.unravel_index(np.argmin(d), d.shape)
    return float(d[k, p]), int(k), int(i[p]), int(j[p])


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
    rule = _check_rule(rule, ClimbRule, "rule")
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
        for a, b in _index_runs(sign == direction)
        if abs(h[b] - h[a]) >= rule.min_change_m
    )
    merged: list[tuple[int, int, int]] = []
    for a, b, direction in raw:
        # A dip of the oscillating rate below the threshold does not end a climb.
        gap = tt[a] - tt[merged[-1][1]] if merged else math.inf
        if merged and merged[-1][2] == direction and gap <= rule.merge_gap_s + _T_EPS:
            merged[-1] = (merged[-1][0], b, direction)
        else:
            merged.append((a, b, direction))
    runs = [
        (a, b, d) for a, b, d in merged if b > a and tt[b] - tt[a] >= rule.min_duration_s - _T_EPS
    ]
    out = []
    for n, (a, b, direction) in enumerate(runs):
        stop = runs[n + 1][0] if n + 1 < len(runs) else tt.size
        after = (tt > tt[b] + _T_EPS) & (tt <= tt[b] + rule.settle_s + _T_EPS)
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


def _index_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of ``True`` as ``(first, last)`` index pairs."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _check_rule(rule: Any, cls: type, name: str) -> Any:
    if rule is None:
        return cls()
    if not isinstance(rule, cls):
        raise TypeError(f"{name} must be a {cls.__name__} or None, got {type(rule).__name__}")
    return rule


def formation_headings(
    log: SimulationLog,
    rows: np.ndarray | None = None,
    *,
    min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
) -> np.ndarray:
    """The formation heading of each step: the logged one, else the leader's velocity heading.

    Parameters
    ----------
    log : SimulationLog
    rows : numpy.ndarray of bool, optional
        Which steps (default :func:`valid_rows`).
    min_speed, initial_heading : float
        For a log without ``formation_heading`` (:func:`leader_headings`).
    """
    ok = valid_rows(log) if rows is None else rows
    if log.formation_heading is not None:
        return np.asarray(log.formation_heading, dtype=float)[ok]
    states = np.asarray(log.states, dtype=float)[ok]
    return leader_headings(states[:, 0], min_speed=min_speed, initial=initial_heading)


def log_phases(
    log: SimulationLog,
    rows: np.ndarray | None = None,
    rule: SegmentRule | None = None,
    *,
    min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
) -> np.ndarray:
    """:func:`phases` of a run: a turn of the leader's course or of the formation heading."""
    ok = valid_rows(log) if rows is None else rows
    t = np.asarray(log.t, dtype=float)[ok]
    lead = np.asarray(log.states, dtype=float)[ok][:, 0]
    th = leader_headings(lead, min_speed=min_speed, initial=initial_heading)
    th_f = formation_headings(log, ok, min_speed=min_speed, initial_heading=initial_heading)
    return np.maximum(phases(t, th, rule), phases(t, th_f, rule))


def log_formation_errors(
    log: SimulationLog,
    rows: np.ndarray | None = None,
    *,
    min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
) -> np.ndarray:
    """:func:`formation_errors` of a run's valid steps against its formation heading, (K, N_F)."""
    ok = valid_rows(log) if rows is None else rows
    states = np.asarray(log.states, dtype=float)[ok]
    if not states.shape[0] or states.shape[1] < 2:
        return np.zeros((states.shape[0], max(states.shape[1] - 1, 0)))
    th_f = formation_headings(log, ok, min_speed=min_speed, initial_heading=initial_heading)
    return formation_errors(states, log.offsets, headings=th_f)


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
    rule = _check_rule(recovery, RecoveryRule, "recovery")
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
        first_turn = abs(wrap(float(courses[0]) - initial_heading))
        events.append((None, math.degrees(first_turn), float(t[0])))
    for leg in range(1, len(courses)):
        i = leg - offset  # the waypoint at the corner between legs leg-1 and leg
        passed = np.flatnonzero(active > i)
        if passed.size == 0:
            break
        angle = abs(wrap(float(courses[leg] - courses[leg - 1])))
        events.append((i, math.degrees(angle), float(t[passed[0]])))
    out = []
    for n, (wp, angle, t0) in enumerate(events):
        t_end = events[n + 1][2] if n + 1 < len(events) else float(t[-1])
        # The leg's first half belongs to this corner, its second to the next.
        t_max = 0.5 * (t0 + t_end) if n + 1 < len(events) else t_end
        window = (t >= t0 - before_s - _T_EPS) & (t <= t_max + _T_EPS)
        after = np.flatnonzero((t >= t0 - _T_EPS) & (t <= t_end + _T_EPS))
        rec: float | None = None
        if after.size:
            bad = worst[after] >= rule.threshold_m
            # The first sample after which the error stays below the threshold
            # for hold_s (or to the window's end).
            for k in range(after.size):
                if bad[k]:
                    continue
                stop = min(t[after[k]] + rule.hold_s, t[after[-1]])
                span = after[k:][t[after[k:]] <= stop + _T_EPS]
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
                "max_error_m": _max(worst[window]),
                "recovery_s": rec,
            }
        )
    return out


def _label(log: SimulationLog, i: int) -> str:
    labels = log.meta.get("waypoint_labels") if isinstance(log.meta, dict) else None
    if labels and i < len(labels) and labels[i]:
        return str(labels[i])
    return f"waypoint {i}"


# --------------------------------------------------------------------------- statistics
def _num(x: Any) -> float | None:
    """A plain float, or ``None`` for NaN/inf (strict JSON has no NaN)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _rms(a: np.ndarray) -> float | None:
    return _num(np.sqrt(np.mean(np.square(a)))) if a.size else None


def _max(a: np.ndarray) -> float | None:
    return _num(np.max(a)) if a.size else None


def _deg_max_abs(a: np.ndarray) -> float | None:
    return _num(np.degrees(np.max(np.abs(a)))) if a.size else None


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
        "median_us": _num(np.median(us)) if have else None,
        "p90_us": _num(np.percentile(us, 90)) if have else None,
        "max_us": _num(us.max()) if have else None,
        "mean_us": _num(us.mean()) if have else None,
        "status_counts": {str(k): int(v) for k, v in sorted(Counter(stats.statuses).items())},
        "fallbacks": {
            "count": int(sum(kinds.values())),
            "by_kind": {str(k): int(v) for k, v in sorted(kinds.items())},
        },
        "fallback_share": (
            _num(sum(kinds.values()) / len(stats.fallbacks)) if stats.fallbacks else None
        ),
        "iterations": {
            "median": _num(np.median(iters)) if iters.size else None,
            "max": int(iters.max()) if iters.size else None,
        },
    }


def _error_stats(err: np.ndarray, t: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    straight, turn = labels == Phase.STRAIGHT, labels == Phase.TURN
    k_max = int(np.argmax(err)) if err.size else None
    return {
        "rms": _rms(err),
        "max": _max(err),
        "t_max_s": float(t[k_max]) if k_max is not None else None,
        "rms_straight": _rms(err[straight]),
        "max_straight": _max(err[straight]),
        "rms_turn": _rms(err[turn]),
        "max_turn": _max(err[turn]),
    }


def _vehicle_metrics(s: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    """Attitude maxima of one vehicle's (K, 12) states, and when the tilt was largest."""
    yaw = np.angle(np.exp(1j * s[:, 8]))  # wrapped to (-pi, pi]: |yaw| is about 0
    roll, pitch = _deg_max_abs(s[:, 6]), _deg_max_abs(s[:, 7])
    within = None
    t_tilt = None
    if roll is not None and pitch is not None:
        within = bool(max(roll, pitch) <= TILT_LIMIT_DEG)
        t_tilt = float(t[int(np.argmax(np.max(np.abs(s[:, 6:8]), axis=1)))])
    return {
        "max_abs_roll_deg": roll,
        "max_abs_pitch_deg": pitch,
        "max_abs_yaw_deg": _deg_max_abs(yaw),
        "within_tilt_limit": within,
        "t_max_tilt_s": t_tilt,
    }


def _tracking(log: SimulationLog, rows: np.ndarray, t: np.ndarray) -> dict[str, Any] | None:
    """The leader's errors against its own commanded reference (``log.leader_reference``)."""
    if log.leader_reference is None:
        return None
    ref = np.asarray(log.leader_reference, dtype=float)[rows]
    lead = np.asarray(log.states, dtype=float)[rows][:, 0]
    ok = np.isfinite(ref).all(axis=1)
    out = {}
    for key, err in (
        ("altitude", np.abs(-lead[:, 2] - ref[:, 2])),
        ("horizontal", np.hypot(lead[:, 0] - ref[:, 0], lead[:, 1] - ref[:, 1])),
    ):
        e = err[ok]
        k = int(np.argmax(e)) if e.size else None
        out[key] = {
            "rms": _rms(e),
            "max": _max(e),
            "t_max_s": float(t[ok][k]) if k is not None else None,
        }
    return out


def network_summary(log: SimulationLog) -> dict[str, Any]:
    """What the network did: message counts, trajectory ages, outages, switches.

    Returns
    -------
    dict
        ``ideal`` (nothing lost or late), ``channel``, ``compensation``,
        ``messages`` {``sent``, ``lost``, ``delivered``, ``late``,
        ``dropped_by_switch``}, ``loss_share``, ``late_share``,
        ``trajectory_age_s`` {follower: {``max``, ``mean``}} (the age of the
        trajectory each follower used [s]; ``None`` while it had none),
        ``no_trajectory_s`` {follower: time [s] flown before its first},
        ``outages`` [{``sender``, ``receiver``, ``start_s``, ``end_s``}] and
        ``switches`` [{``t_s``, ``topology``, ``edges``}].
    """
    rec = dict(log.network or {})
    msgs = dict(rec.get("messages", {}))
    sent = msgs.get("sent", 0)
    out: dict[str, Any] = {
        "ideal": msgs.get("lost", 0) == 0 and msgs.get("late", 0) == 0,
        "channel": rec.get("channel"),
        "compensation": rec.get("compensation"),
        "messages": msgs,
        "loss_share": _num(msgs.get("lost", 0) / sent) if sent else None,
        "late_share": _num(msgs.get("late", 0) / sent) if sent else None,
        "trajectory_age_s": {},
        "no_trajectory_s": {},
        "outages": list(rec.get("outages", [])),
        "switches": _jsonable(rec.get("switches", [])),
    }
    if log.trajectory_age is not None:
        ages = np.asarray(log.trajectory_age)
        dt = log.control_period
        for i, name in enumerate(log.vehicle_names[1:]):
            col = ages[:, i] if ages.ndim == 2 and ages.shape[1] > i else np.empty(0)
            got = col[col >= 0]
            out["trajectory_age_s"][name] = {
                "max": _num(got.max() * dt) if got.size else None,
                "mean": _num(got.mean() * dt) if got.size else None,
            }
            out["no_trajectory_s"][name] = float(np.sum(col < 0) * dt)
    return out


def mission_status(log: SimulationLog, rows: np.ndarray) -> dict[str, Any]:
    """Whether the leader finished its route and its last altitude command.

    Returns
    -------
    dict
        ``done`` (the leader finished: its last waypoint and its last
        altitude target reached), ``done_at_s``, ``route_done`` (its last
        waypoint reached),
        ``last_waypoint_distance_m`` (the leader's last logged horizontal
        distance to its last waypoint), ``altitude_target_m`` (the target of
        its last altitude command, ``None`` if it had none),
        ``final_altitude_m`` and ``altitude_target_gap_m``.
    """
    states = np.asarray(log.states, dtype=float)[rows]
    if not states.shape[0]:
        return {"done": False, "done_at_s": None}
    last = states[-1, 0]
    wp = np.asarray(log.waypoints, dtype=float)
    target = None
    if log.altitude_target is not None:
        targets = np.asarray(log.altitude_target, dtype=float)[rows]
        target = _num(targets[-1]) if targets.size and np.isfinite(targets[-1]) else None
    final = float(-last[2])
    return {
        "done": log.mission_done_s is not None,
        "done_at_s": log.mission_done_s,
        "route_done": log.route_done_s is not None,
        "last_waypoint_distance_m": float(np.hypot(*(last[:2] - wp[-1]))) if wp.size else None,
        "altitude_target_m": target,
        "final_altitude_m": final,
        "altitude_target_gap_m": None if target is None else abs(final - target),
    }


def _jsonable(value: Any) -> Any:
    """Free-form metadata as JSON types (numpy scalars and arrays unwrapped)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _num(value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, enum.Enum):
        return _jsonable(value.value)
    return str(value)


# Coordinates near 1e154 (a start far off; runs end at once as a runaway)
# square to inf in the norms: such a distance or error is inf, written as
# null, not an overflow warning.
@np.errstate(over="ignore")
def compute_metrics(
    log: SimulationLog,
    *,
    straight_rule: SegmentRule | None = None,
    climb_rule: ClimbRule | None = None,
    recovery_rule: RecoveryRule | None = None,
    heading_min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
    limits: Limits | None = None,
) -> dict[str, Any]:
    """All the numbers of a run, as a JSON-ready dict (see the module docstring).

    Parameters
    ----------
    log : SimulationLog
        The run (may have ended early; only finite rows are used).
    straight_rule : SegmentRule, optional
        Straight / turn / transient classification (default ``SegmentRule()``).
    climb_rule : ClimbRule, optional
        Detection of the leader's climbs (default ``ClimbRule()``).
    heading_min_speed : float, default :data:`HEADING_MIN_SPEED`
        Leader speed [m/s] below which ``theta_VL`` is held.
    initial_heading : float, default 0.0
        ``theta_VL`` [rad] before the leader first moves.
    limits : sims.evaluation.verdict.Limits, optional
        What the run must hold (default ``Limits()``); the broken ones are
        ``violations``.

    Returns
    -------
    dict
        ``scenario``, ``solver``, ``exit_status``, ``exit_message``,
        ``sim_time_s``, ``wall_time_s``, ``real_time_factor``,
        ``control_period_s``, ``n_steps``, ``n_valid_steps``,
        ``min_separation_m`` (+ ``min_separation_at`` {``t_s``, ``vehicles``}),
        ``vehicles`` {name: {``role``, ``max_abs_roll_deg``,
        ``max_abs_pitch_deg``, ``max_abs_yaw_deg``, ``within_tilt_limit``;
        followers also ``formation_error_m`` {``rms``, ``max``, ``t_max_s``,
        ``rms_straight``, ``max_straight``, ``rms_turn``, ``max_turn``} and
        ``altitude_error_m`` {``rms``, ``max``} (``max`` of ``|h_i - h_L|``)}},
        ``segments`` (the rule, time in each phase, the turn intervals),
        ``leader_climb`` (:func:`climb_segments`), ``solver_stats``
        (:func:`solver_summary`), ``mission`` (:func:`mission_status`),
        ``meta``, ``limits`` and ``violations``
        (:func:`sims.evaluation.verdict.violations`); the leader has
        ``tracking_error_m`` {``altitude``, ``horizontal``: {``rms``, ``max``,
        ``t_max_s``}} against its own commanded reference.

    Raises
    ------
    TypeError, DimensionError
        If ``log`` is not a :class:`~sims.log.SimulationLog` with consistent
        shapes, or a rule has the wrong type.
    ValueError
        If ``heading_min_speed`` is not > 0 or ``log.offsets`` is not a valid pattern.
    """
    log = check_log(log)
    rule = _check_rule(straight_rule, SegmentRule, "straight_rule")
    climb = _check_rule(climb_rule, ClimbRule, "climb_rule")
    min_speed = as_positive_scalar("heading_min_speed", heading_min_speed)
    ok = valid_rows(log)
    t = np.asarray(log.t, dtype=float)[ok]
    states = np.asarray(log.states, dtype=float)[ok]
    names = [str(n) for n in log.vehicle_names]
    wall = _num(log.wall_time_s)
    out: dict[str, Any] = {
        "scenario": str(log.scenario),
        "solver": str(log.solver),
        "exit_status": log.exit_status.value,
        "exit_message": str(log.exit_message),
        "sim_time_s": float(log.sim_time_s),
        "wall_time_s": wall,
        "real_time_factor": _num(log.sim_time_s / wall) if wall else None,
        "control_period_s": float(log.control_period),
        "n_steps": int(ok.size),
        "n_valid_steps": int(ok.sum()),
        "min_separation_m": None,
        "min_separation_at": None,
    }
    if len(names) >= 2 and t.size:
        d, k, i, j = min_separation(states)
        out["min_separation_m"] = d
        out["min_separation_at"] = {"t_s": float(t[k]), "vehicles": [names[i], names[j]]}

    # A turn of the leader's course or of the formation: either opens the formation.
    heading = {"min_speed": min_speed, "initial_heading": initial_heading}
    labels = log_phases(log, ok, rule, **heading)
    form = log_formation_errors(log, ok, **heading)
    alt = altitude_errors(states)

    vehicles: dict[str, Any] = {}
    for v, name in enumerate(names):
        entry = {"role": "leader" if v == 0 else "follower", **_vehicle_metrics(states[:, v], t)}
        if v == 0 and (tracking := _tracking(log, ok, t)) is not None:
            entry["tracking_error_m"] = tracking
        if v > 0:
            entry["formation_error_m"] = _error_stats(form[:, v - 1], t, labels)
            entry["altitude_error_m"] = {
                "rms": _rms(alt[:, v - 1]),
                "max": _max(np.abs(alt[:, v - 1])),
            }
        vehicles[name] = entry
    out["vehicles"] = vehicles
    out["segments"] = {
        "rule": asdict(rule),
        "heading_min_speed": min_speed,
        "straight_s": float(np.sum(labels == Phase.STRAIGHT) * log.control_period),
        "turn_s": float(np.sum(labels == Phase.TURN) * log.control_period),
        "transient_s": float(np.sum(labels == Phase.TRANSIENT) * log.control_period),
        "turns": [list(p) for p in intervals(t, labels == Phase.TURN)],
    }
    out["corners"] = corner_recoveries(
        log,
        form,
        t,
        ok,
        recovery=recovery_rule,
        before_s=rule.before_s,
        initial_heading=initial_heading,
    )
    out["leader_climb"] = climb_segments(t, states[:, 0], climb) if t.size else []
    out["solver_stats"] = solver_summary(log.solver_stats)
    out["mission"] = mission_status(log, ok)
    if log.network is not None:
        out["network"] = network_summary(log)
    out["meta"] = _jsonable(log.meta)
    checked = Limits() if limits is None else limits
    out["limits"] = asdict(checked)
    out["violations"] = violations(out, checked)
    return out
