"""Attitude and separation: each vehicle's largest angles, the closest two vehicles came."""

from __future__ import annotations

from typing import Any

import numpy as np

from formctl.exceptions import DimensionError
from formctl.paper import TILT_LIMIT_DEG
from solvers.validation import as_array

from .stats import deg_max_abs, first_peak

__all__ = ["attitude_maxima", "min_separation"]


def attitude_maxima(s: np.ndarray, t: np.ndarray) -> dict[str, Any]:
    """Attitude maxima of one vehicle's states.

    Parameters
    ----------
    s : numpy.ndarray, shape (K, 12)
        The vehicle's 12-states (angles [rad] in columns 6-8).
    t : numpy.ndarray, shape (K,)
        Their times [s].

    Returns
    -------
    dict
        ``max_abs_roll_deg``, ``max_abs_pitch_deg``, ``max_abs_yaw_deg`` (yaw
        wrapped to ``(-180, 180]``), ``within_tilt_limit`` (against the
        paper's 25 deg, :data:`formctl.paper.TILT_LIMIT_DEG`) and
        ``t_max_tilt_s`` (when the tilt was largest); ``None`` entries without samples.
    """
    yaw = np.angle(np.exp(1j * s[:, 8]))  # wrapped to (-pi, pi]: |yaw| is about 0
    roll, pitch = deg_max_abs(s[:, 6]), deg_max_abs(s[:, 7])
    within = None
    t_tilt = None
    if roll is not None and pitch is not None:
        within = bool(max(roll, pitch) <= TILT_LIMIT_DEG)
        t_tilt = float(t[first_peak(np.max(np.abs(s[:, 6:8]), axis=1))])
    return {
        "max_abs_roll_deg": roll,
        "max_abs_pitch_deg": pitch,
        "max_abs_yaw_deg": deg_max_abs(yaw),
        "within_tilt_limit": within,
        "t_max_tilt_s": t_tilt,
    }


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
        The step is the first at which a pair is tied with the smallest
        distance (:func:`~sims.evaluation.stats.first_peak`): a separation held
        constant (a hover, a rigid formation) is reported where it was first
        reached, not at the step whose round-off happens to be the smallest.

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
    k, p = np.unravel_index(first_peak(-d.ravel()), d.shape)  # the first closest pair
    return float(d.min()), int(k), int(i[p]), int(j[p])
