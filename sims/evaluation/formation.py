"""Formation and tracking errors: headings, slots, and each vehicle's distance from its own.

See the definitions in :mod:`sims.evaluation.metrics` (and ``docs/metrics.md``):
the formation error of a follower is its horizontal distance from its slot
laid out from the leader's *actual* position and the formation heading
(Eqs. (30)-(36)); the altitude error is ``h_i - h_L``; the leader's tracking
error is against its own commanded reference.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from formctl.dynamics import rotation_i2b
from formctl.exceptions import DimensionError
from formctl.formation import FormationPattern, desired_positions
from formctl.heading import HeadingTracker
from solvers.validation import as_array

from ..log import SimulationLog
from .samples import valid_rows
from .stats import first_peak, max_or_none, rms_or_none

__all__ = [
    "HEADING_MIN_SPEED",
    "altitude_errors",
    "formation_errors",
    "formation_headings",
    "inertial_velocities",
    "leader_headings",
    "log_formation_errors",
    "tracking_errors",
]

#: Leader speed [m/s] below which its velocity heading is held (the heading of
#: a near-hover velocity is noise).  The issue's value; well above the
#: centimetre-per-second velocity noise of a hovering vehicle and well below
#: the cruise speeds (2-5 m/s).
HEADING_MIN_SPEED = 0.5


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
    min_speed : float, default :data:`HEADING_MIN_SPEED`
        For a log without ``formation_heading``: leader speed [m/s] below
        which its velocity heading is held (:func:`leader_headings`).
    initial_heading : float, default 0.0
        For a log without ``formation_heading``: the heading [rad] before the
        leader first moves.

    Returns
    -------
    numpy.ndarray, shape (R,)
        The heading [rad] of each selected step.
    """
    ok = valid_rows(log) if rows is None else rows
    if log.formation_heading is not None:
        return np.asarray(log.formation_heading, dtype=float)[ok]
    states = np.asarray(log.states, dtype=float)[ok]
    return leader_headings(states[:, 0], min_speed=min_speed, initial=initial_heading)


def log_formation_errors(
    log: SimulationLog,
    rows: np.ndarray | None = None,
    *,
    min_speed: float = HEADING_MIN_SPEED,
    initial_heading: float = 0.0,
) -> np.ndarray:
    """:func:`formation_errors` of a run's steps against its formation heading.

    Parameters
    ----------
    log : SimulationLog
        The run.
    rows : numpy.ndarray of bool, shape (K,), optional
        Which steps (default :func:`~sims.evaluation.samples.valid_rows`).
    min_speed : float, default :data:`HEADING_MIN_SPEED`
        For a log without ``formation_heading``: leader speed [m/s] below
        which its velocity heading is held.
    initial_heading : float, default 0.0
        For a log without ``formation_heading``: the heading [rad] before the
        leader first moves.

    Returns
    -------
    numpy.ndarray, shape (R, N_F)
        Each follower's distance [m] from its slot at each selected step.
    """
    ok = valid_rows(log) if rows is None else rows
    states = np.asarray(log.states, dtype=float)[ok]
    if not states.shape[0] or states.shape[1] < 2:
        return np.zeros((states.shape[0], max(states.shape[1] - 1, 0)))
    th_f = formation_headings(log, ok, min_speed=min_speed, initial_heading=initial_heading)
    return formation_errors(states, log.offsets, headings=th_f)


def tracking_errors(log: SimulationLog, rows: np.ndarray, t: np.ndarray) -> dict[str, Any] | None:
    """The leader's errors against its own commanded reference (``log.leader_reference``).

    Parameters
    ----------
    log : SimulationLog
        The run.
    rows : numpy.ndarray of bool, shape (K,)
        Which steps (the valid ones).
    t : numpy.ndarray, shape (R,)
        The times [s] of the selected steps.

    Returns
    -------
    dict or None
        ``altitude`` and ``horizontal``, each {``rms``, ``max`` [m],
        ``t_max_s``}, over the valid ``rows`` (times ``t``) where the
        reference is finite; ``None`` for a log without a reference.
    """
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
        k = first_peak(e) if e.size else None
        out[key] = {
            "rms": rms_or_none(e),
            "max": max_or_none(e),
            "t_max_s": float(t[ok][k]) if k is not None else None,
        }
    return out
