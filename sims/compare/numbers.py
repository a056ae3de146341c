"""What the comparison measures on one run: the printed numbers and the differences to eq. (29).

:func:`backend_numbers` takes everything but the time above the limit from
the run's ``metrics.json`` (so the report's numbers are the files' numbers);
:func:`input_difference` compares the backend's first controls with the
closed form recorded at the same state and reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from formctl.paper import TILT_LIMIT_DEG

from ..log import SimulationLog
from .tilt import tilt_series

__all__ = ["INPUTS", "InputDifference", "backend_numbers", "input_difference"]

#: Names of the two inputs of the horizontal MPC, eq. (43).
INPUTS = ("M~theta", "M~phi")


@dataclass(frozen=True)
class InputDifference:
    """A backend's first controls against the closed form at the same state and reference.

    Parameters
    ----------
    max_abs : float
        ``max |u - u_analytic|`` over steps, vehicles and both inputs
        [m/s^4] (normalised moments of eq. 43).
    t_s : float or None
        When it happened [s] (None for a run without steps).
    vehicle : str or None
        For whom.
    input : str or None
        On which input (``"M~theta"``, ``"M~phi"``).
    max_abs_inactive : float or None
        The same maximum over the (step, vehicle) pairs whose QP had no
        active constraint: zero up to the solver's accuracy, since a QP whose
        constraints are all inactive has the unconstrained minimiser.  None
        when every pair had one.
    steps_active : int
        Control steps at which at least one vehicle's QP had an active
        constraint row.
    n_steps : int
        Control steps compared.
    active_by_vehicle : dict of str to int
        Vehicle name -> steps with an active constraint.
    """

    max_abs: float
    t_s: float | None
    vehicle: str | None
    input: str | None
    max_abs_inactive: float | None
    steps_active: int
    n_steps: int
    active_by_vehicle: dict[str, int]


def _max_of(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return max(present) if present else None


def backend_numbers(
    metrics: dict[str, Any], log: SimulationLog, tilt_limit_deg: float = TILT_LIMIT_DEG
) -> dict[str, Any]:
    """The numbers the report prints for one run.

    Everything but ``time_above_limit_s`` comes from ``metrics`` (the dict
    written to the run's ``metrics.json``); that one counts the control steps
    of ``log`` at which :func:`~sims.compare.tilt.tilt_series` exceeds
    ``tilt_limit_deg``.

    Parameters
    ----------
    metrics : dict
        The run's :func:`~sims.evaluation.metrics.compute_metrics`.
    log : SimulationLog
        The run.
    tilt_limit_deg : float, default :data:`formctl.paper.TILT_LIMIT_DEG`
        The limit [deg] of ``time_above_limit_s``.

    Returns
    -------
    dict
        ``exit_status``, ``exit_message``, ``sim_time_s``, ``wall_time_s``,
        ``max_tilt_deg`` and ``max_tilt_vehicle`` (largest ``max_abs_roll_deg``
        / ``max_abs_pitch_deg``), ``time_above_limit_s``, the worst follower's
        ``formation_rms_straight_m``, ``formation_max_straight_m``,
        ``formation_max_turn_m``, ``formation_max_m``, ``altitude_error_max_m``,
        ``min_separation_m``, and from ``solver_stats``: ``n_solves``,
        ``median_us``, ``p90_us``, ``max_us``, ``iterations_median``,
        ``iterations_max``, ``status_counts``, ``fallbacks``.
    """
    vehicles = metrics["vehicles"]
    tilts = {
        name: _max_of([v["max_abs_roll_deg"], v["max_abs_pitch_deg"]])
        for name, v in vehicles.items()
    }
    known = {n: x for n, x in tilts.items() if x is not None}
    worst = max(known, key=known.__getitem__) if known else None
    follower = [v for v in vehicles.values() if "formation_error_m" in v]

    def worst_follower(key: str, block: str = "formation_error_m") -> float | None:
        return _max_of([v[block][key] for v in follower])

    _, tilt = tilt_series(log)
    st = metrics["solver_stats"]
    return {
        "exit_status": metrics["exit_status"],
        "exit_message": metrics["exit_message"],
        "sim_time_s": metrics["sim_time_s"],
        "wall_time_s": metrics["wall_time_s"],
        "max_tilt_deg": known[worst] if worst else None,
        "max_tilt_vehicle": worst,
        "time_above_limit_s": float(np.sum(tilt > tilt_limit_deg) * log.control_period),
        "formation_rms_straight_m": worst_follower("rms_straight"),
        "formation_max_straight_m": worst_follower("max_straight"),
        "formation_max_turn_m": worst_follower("max_turn"),
        "formation_max_m": worst_follower("max"),
        "altitude_error_max_m": worst_follower("max", "altitude_error_m"),
        "min_separation_m": metrics["min_separation_m"],
        "n_solves": st["n_solves"],
        "median_us": st["median_us"],
        "p90_us": st["p90_us"],
        "max_us": st["max_us"],
        "iterations_median": st["iterations"]["median"],
        "iterations_max": st["iterations"]["max"],
        "status_counts": dict(st["status_counts"]),
        "fallbacks": st["fallbacks"]["count"],
    }


def input_difference(log: SimulationLog) -> InputDifference:
    """Per-step ``|u - u_analytic|`` of a run recorded with ``record_analytic``.

    Parameters
    ----------
    log : SimulationLog
        The run, with ``moments``, ``analytic_moments`` and ``active_constraints``.

    Returns
    -------
    InputDifference

    Raises
    ------
    ValueError
        If the log holds no ``moments`` / ``analytic_moments`` (recorded by
        :func:`sims.runner.build` with ``record_analytic=True``).
    """
    if log.moments is None or log.analytic_moments is None or log.active_constraints is None:
        raise ValueError(
            "log must hold moments, analytic_moments and active_constraints; "
            "build the run with record_analytic=True, got a log without them"
        )
    du = np.abs(np.asarray(log.moments) - np.asarray(log.analytic_moments))
    active = np.asarray(log.active_constraints) > 0
    names = [str(n) for n in log.vehicle_names]
    by_vehicle = {n: int(active[:, v].sum()) for v, n in enumerate(names)}
    if du.size == 0:
        return InputDifference(0.0, None, None, None, None, 0, 0, by_vehicle)
    k, v, i = np.unravel_index(int(np.nanargmax(du)), du.shape)
    inactive = du.max(axis=2)[~active]
    return InputDifference(
        max_abs=float(du[k, v, i]),
        t_s=float(log.t[k]),
        vehicle=names[v],
        input=INPUTS[i],
        max_abs_inactive=float(inactive.max()) if inactive.size else None,
        steps_active=int(active.any(axis=1).sum()),
        n_steps=int(du.shape[0]),
        active_by_vehicle=by_vehicle,
    )
