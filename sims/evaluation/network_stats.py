"""What the network did during a run: message counts, trajectory ages, outages, switches."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..log import SimulationLog
from .stats import finite_or_none, jsonable

__all__ = ["network_summary"]


def network_summary(log: SimulationLog) -> dict[str, Any]:
    """What the network did: message counts, trajectory ages, outages, switches.

    Parameters
    ----------
    log : SimulationLog
        The run.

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
        "loss_share": finite_or_none(msgs.get("lost", 0) / sent) if sent else None,
        "late_share": finite_or_none(msgs.get("late", 0) / sent) if sent else None,
        "trajectory_age_s": {},
        "no_trajectory_s": {},
        "outages": list(rec.get("outages", [])),
        "switches": jsonable(rec.get("switches", [])),
    }
    if log.trajectory_age is not None:
        ages = np.asarray(log.trajectory_age)
        dt = log.control_period
        for i, name in enumerate(log.vehicle_names[1:]):
            col = ages[:, i] if ages.ndim == 2 and ages.shape[1] > i else np.empty(0)
            got = col[col >= 0]
            out["trajectory_age_s"][name] = {
                "max": finite_or_none(got.max() * dt) if got.size else None,
                "mean": finite_or_none(got.mean() * dt) if got.size else None,
            }
            out["no_trajectory_s"][name] = float(np.sum(col < 0) * dt)
    return out
