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

:func:`compute_metrics` assembles the numbers of one module per job:
:mod:`~sims.evaluation.samples` (the valid steps),
:mod:`~sims.evaluation.formation` (formation, altitude and tracking errors),
:mod:`~sims.evaluation.segments` (straight / turn / transient),
:mod:`~sims.evaluation.climbs`, :mod:`~sims.evaluation.corners`,
:mod:`~sims.evaluation.attitude` (attitude maxima, separation),
:mod:`~sims.evaluation.solver_stats`, :mod:`~sims.evaluation.network_stats`,
with :mod:`~sims.evaluation.stats` for the JSON numbers.  Their public names
are re-exported here: ``sims.evaluation.metrics`` is the metrics API.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from solvers.validation import as_positive_scalar

from ..log import SimulationLog
from .attitude import attitude_maxima, min_separation
from .climbs import ClimbRule, climb_segments
from .corners import RecoveryRule, corner_recoveries
from .formation import (
    HEADING_MIN_SPEED,
    altitude_errors,
    formation_errors,
    formation_headings,
    inertial_velocities,
    leader_headings,
    log_formation_errors,
    tracking_errors,
)
from .network_stats import network_summary
from .samples import check_log, check_rule, intervals, valid_rows
from .segments import Phase, SegmentRule, log_phases, phases
from .solver_stats import solver_summary
from .stats import finite_or_none, first_peak, jsonable, max_or_none, rms_or_none
from .verdict import Limits, violations

# compute_metrics, mission_status and, re-exported, the pieces they are made of:
# the metrics API (docs/metrics.md names them sims.evaluation.metrics.*).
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
    "network_summary",
    "phases",
    "solver_summary",
    "valid_rows",
]


def _error_stats(err: np.ndarray, t: np.ndarray, labels: np.ndarray) -> dict[str, Any]:
    straight, turn = labels == Phase.STRAIGHT, labels == Phase.TURN
    k_max = first_peak(err) if err.size else None
    return {
        "rms": rms_or_none(err),
        "max": max_or_none(err),
        "t_max_s": float(t[k_max]) if k_max is not None else None,
        "rms_straight": rms_or_none(err[straight]),
        "max_straight": max_or_none(err[straight]),
        "rms_turn": rms_or_none(err[turn]),
        "max_turn": max_or_none(err[turn]),
    }


def mission_status(log: SimulationLog, rows: np.ndarray) -> dict[str, Any]:
    """Whether the leader finished its route and its last altitude command.

    Parameters
    ----------
    log : SimulationLog
        The run.
    rows : numpy.ndarray of bool, shape (K,)
        Which steps (the valid ones).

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
        target = finite_or_none(targets[-1]) if targets.size and np.isfinite(targets[-1]) else None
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
    recovery_rule : RecoveryRule, optional
        When the formation counts as recovered after a corner (default
        ``RecoveryRule()``).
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
    rule = check_rule(straight_rule, SegmentRule, "straight_rule")
    climb = check_rule(climb_rule, ClimbRule, "climb_rule")
    min_speed = as_positive_scalar("heading_min_speed", heading_min_speed)
    ok = valid_rows(log)
    t = np.asarray(log.t, dtype=float)[ok]
    states = np.asarray(log.states, dtype=float)[ok]
    names = [str(n) for n in log.vehicle_names]
    wall = finite_or_none(log.wall_time_s)
    out: dict[str, Any] = {
        "scenario": str(log.scenario),
        "solver": str(log.solver),
        "exit_status": log.exit_status.value,
        "exit_message": str(log.exit_message),
        "sim_time_s": float(log.sim_time_s),
        "wall_time_s": wall,
        "real_time_factor": finite_or_none(log.sim_time_s / wall) if wall else None,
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
        entry = {"role": "leader" if v == 0 else "follower", **attitude_maxima(states[:, v], t)}
        if v == 0 and (tracking := tracking_errors(log, ok, t)) is not None:
            entry["tracking_error_m"] = tracking
        if v > 0:
            entry["formation_error_m"] = _error_stats(form[:, v - 1], t, labels)
            entry["altitude_error_m"] = {
                "rms": rms_or_none(alt[:, v - 1]),
                "max": max_or_none(np.abs(alt[:, v - 1])),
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
    out["meta"] = jsonable(log.meta)
    checked = Limits() if limits is None else limits
    out["limits"] = asdict(checked)
    out["violations"] = violations(out, checked)
    return out
