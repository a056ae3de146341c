"""What a simulation run records: the data contract between the closed loop,
the metrics, the figures and the output files.

One row per control step ``k`` (``t_k = k * control_period``), for every
vehicle ``v`` (``0`` is the leader, ``1..N_F`` the followers, in the order of
``vehicle_names``).  SI units, angles in radians, NED positions (``z`` down;
altitude ``h = -z``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["ExitStatus", "SimulationLog", "SolverStats"]


class ExitStatus(enum.Enum):
    """How a run ended; ``message`` is what a user reads."""

    COMPLETED = (
        "completed"  #: the leader reached the last waypoint and the hold time passed, or t_final
    )
    NON_FINITE = "non_finite"  #: a state or control became NaN or inf
    RUNAWAY = "runaway"  #: a vehicle exceeded the runaway limits (tilt, speed, distance)
    SOLVER_FAILURE = "solver_failure"  #: a QP failed with fallback="raise"
    INTERRUPTED = "interrupted"  #: stopped by the user (KeyboardInterrupt)
    CONTROLLER_ERROR = "controller_error"  #: a controller raised (the message names it)

    @property
    def ok(self) -> bool:
        return self is ExitStatus.COMPLETED


@dataclass
class SolverStats:
    """Per-solve record of the horizontal QPs of every vehicle."""

    backend: str
    solve_times_s: list[float] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    fallbacks: list[str | None] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)

    #: Fallbacks seen so far (the harness logs the first few).
    n_fallbacks: int = 0

    def record(self, time_s: float, status: str, fallback: str | None, iterations: int) -> None:
        self.solve_times_s.append(time_s)
        self.statuses.append(status)
        self.fallbacks.append(fallback)
        self.iterations.append(iterations)

    def record_many(self, n: int, time_s: float, status: str) -> None:
        """``n`` fallback-free solves of ``time_s`` each, in zero iterations (the
        closed form, batched over a fleet of followers)."""
        self.solve_times_s.extend([time_s] * n)
        self.statuses.extend([status] * n)
        self.fallbacks.extend([None] * n)
        self.iterations.extend([0] * n)


@dataclass
class SimulationLog:
    """Everything a run produced, kept up to the last completed control step.

    Attributes
    ----------
    t : (K,) control-step times [s]
    states : (K, V, 12) ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` at ``t_k``
    controls : (K, V, 4) ``[T_total, M_phi, M_theta, M_psi]`` applied over ``[t_k, t_k+1)``
    desired : (K, N_F, 3) each follower's desired ``[x_des, y_des, h_des]`` at ``t_k``
        (first point of the desired formation trajectory the leader sent)
    offsets : (N_F, 2) formation pattern ``(rho_par, rho_perp)`` [m]
    waypoints : (W, 2) the leader's waypoints [m]
    active_waypoint : (K,) index of the leader's active waypoint at ``t_k``
    vehicle_names : names, leader first
    exit_status, exit_message : how the run ended
    solver : backend name of the horizontal MPCs
    solver_stats : per-solve record
    scenario : scenario name; ``meta`` free-form run metadata (seed, horizon, mode, ...)
    wall_time_s : wall-clock duration of the run [s]
    moments : (K, V, 2) or None
        First control ``[M~theta, M~phi]`` (normalised moments of eq. (43))
        each horizontal MPC returned; recorded with ``record_analytic``
    analytic_moments : (K, V, 2) or None
        The unconstrained closed form of eq. (29) at the same state and
        reference (what the paper's analytic MPC would have applied there)
    active_constraints : (K, V) int or None
        Constraint rows and bounds active at each QP solution (0 without a
        QP backend)
    formation_heading : (K,) or None
        The formation's heading ``psi_F`` [rad] the leader laid the slots out
        with at ``t_k`` (:class:`formctl.heading.FormationHeading`); the
        formation error is measured against it
    leader_reference : (K, 3) or None
        The leader's own commanded ``[x_ref, y_ref, h_ref]`` [m] at ``t_k``
        (the first row of its horizontal and vertical references); the
        leader's tracking errors are measured against it
    altitude_target : (K,) or None
        Target altitude [m] of the leader's active altitude command at
        ``t_k`` (NaN while it holds or climbs at a rate with no target)
    mission_done_s : float or None
        When the leader finished its mission: on its last waypoint and at
        its last altitude target (``None``: it did not)
    route_done_s : float or None
        When the leader reached its last waypoint (``None``: it did not)
    trajectory_age : (K, N_F) or None
        Steps since the trajectory each follower used at ``t_k`` was sent
        (-1: none received yet)
    network : dict or None
        What the network did: message counts, outage windows, topology switches
    wind : (K, 3) or None
        Wind velocity [m/s, NED] over ``[t_k, t_k+1)`` (``None``: calm air)
    measured : (K, V, 12) or None
        The states the controllers saw (``None``: the true states, exact sensors)
    disturbance : (K, V, 3) or None
        Each vehicle's offset-free disturbance estimate at ``t_k``: horizontal
        acceleration bias ``[a_n, a_e]`` [m/s^2] and vertical force bias ``d``
        [N] (``None`` without ``offset_free``)
    """

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    desired: np.ndarray
    offsets: np.ndarray
    waypoints: np.ndarray
    active_waypoint: np.ndarray
    vehicle_names: tuple[str, ...]
    exit_status: ExitStatus
    exit_message: str
    solver: str
    solver_stats: SolverStats
    scenario: str
    control_period: float
    wall_time_s: float = float("nan")
    meta: dict[str, Any] = field(default_factory=dict)
    moments: np.ndarray | None = None
    analytic_moments: np.ndarray | None = None
    active_constraints: np.ndarray | None = None
    formation_heading: np.ndarray | None = None
    leader_reference: np.ndarray | None = None
    altitude_target: np.ndarray | None = None
    mission_done_s: float | None = None
    route_done_s: float | None = None
    trajectory_age: np.ndarray | None = None
    network: dict[str, Any] | None = None
    wind: np.ndarray | None = None
    measured: np.ndarray | None = None
    disturbance: np.ndarray | None = None

    @property
    def n_followers(self) -> int:
        return self.states.shape[1] - 1

    @property
    def sim_time_s(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0
