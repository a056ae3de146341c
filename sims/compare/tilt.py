"""The tilt limit a comparison is judged by: how tilt is measured, the margin, the allowance.

The limit itself is the paper's 25 deg of Section 8
(:data:`formctl.paper.TILT_LIMIT_DEG`).  The constrained MPC bounds the tilt
of its linear model at ``limit - margin``; the nonlinear plant may exceed
that bound, and counts as holding the limit up to ``limit + allowance``.
"""

from __future__ import annotations

import numpy as np

from ..evaluation.samples import valid_rows
from ..log import SimulationLog

__all__ = ["DEFAULT_MARGIN_DEG", "LINEARISATION_ALLOWANCE_DEG", "tilt_series"]

#: Tilt margin [deg] taken off the limit of the linear model.  On the plant
#: the tilt exceeded the linear bound ``limit - margin`` by at most 0.43 deg
#: on ``aggressive`` and 1.47 deg on setpoint legs of 25 m (docs/compare.md);
#: 1 deg keeps both within the 0.5 deg allowance.
DEFAULT_MARGIN_DEG = 1.0
#: What the plant may exceed the limit by and still count as holding it [deg]:
#: the linear model of eq. (44) does not see the coupling of the plant's
#: Euler-angle kinematics (eq. 9), so a constrained run must stay within
#: 25 + 0.5 deg, not within 25 deg.
LINEARISATION_ALLOWANCE_DEG = 0.5


def tilt_series(log: SimulationLog) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and the largest ``max(|phi|, |theta|)`` over the vehicles [deg] per step.

    The tilt of Section 8 ("acceptable angles ... 25 deg"), per axis as in
    ``within_tilt_limit`` of :func:`sims.evaluation.metrics.compute_metrics`; only rows
    with every state finite.

    Parameters
    ----------
    log : SimulationLog
        The run.

    Returns
    -------
    t : numpy.ndarray, shape (R,)
        Times [s] of the valid steps.
    tilt : numpy.ndarray, shape (R,)
        The largest ``max(|phi|, |theta|)`` over the vehicles [deg] at each.
    """
    ok = valid_rows(log)
    t = np.asarray(log.t, dtype=float)[ok]
    if not t.size:
        return t, np.zeros(0)
    angles = np.asarray(log.states, dtype=float)[ok][:, :, 6:8]
    return t, np.degrees(np.abs(angles).max(axis=2)).max(axis=1)
