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


# An Enum's signature is Enum's functional API (value, names, module, ...), not parameters
# of ours; the members are documented where they are defined.
class ExitStatus(enum.Enum):  # numpydoc ignore=PR01
    """How a run ended; the value is the ``exit_status`` of ``metrics.json``."""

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
        """True for :attr:`COMPLETED`."""
        return self is ExitStatus.COMPLETED


@dataclass
class SolverStats:
    """Per-solve record of the horizontal QPs of every vehicle.

    The four lists hold one entry per solve, in the order of the solves.

    Parameters
    ----------
    backend : str
        QP backend name of the horizontal MPCs.
    solve_times_s : list of float, default []
        Wall time of each solve [s].
    statuses : list of str, default []
        Each solve's :class:`solvers.Status` value.
    fallbacks : list of str or None, default []
        The fallback each solve's controls came from (``None``: the solver's own).
    iterations : list of int, default []
        The backend's iterations per solve (0 for the closed form).
    n_fallbacks : int, default 0
        Fallbacks seen so far (the harness logs the first few).
    """

    backend: str
    solve_times_s: list[float] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)
    fallbacks: list[str | None] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)

    #: Fallbacks seen so far (the harness logs the first few).
    n_fallbacks: int = 0

    def record(self, time_s: float, status: str, fallback: str | None, iterations: int) -> None:
        """Append one solve.

        Parameters
        ----------
        time_s : float
            Its wall time [s].
        status : str
            Its :class:`solvers.Status` value.
        fallback : str or None
            The fallback its controls came from (``None``: the solver's own).
        iterations : int
            The backend's iterations.
        """
        self.solve_times_s.append(time_s)
        self.statuses.append(status)
        self.fallbacks.append(fallback)
        self.iterations.append(iterations)

    def record_many(self, n: int, time_s: float, status: str) -> None:
        """Append ``n`` fallback-free solves in zero iterations.

        The closed form, batched over a fleet of followers.

        Parameters
        ----------
        n : int
            Number of solves.
        time_s : float
            Wall time of each [s].
        status : str
            Their :class:`solvers.Status` value.
        """
        self.solve_times_s.extend([time_s] * n)
        self.statuses.extend([status] * n)
        self.fallbacks.extend([None] * n)
        self.iterations.extend([0] * n)


@dataclass
class SimulationLog:
    """Everything a run produced, kept up to the last completed control step.

    ``K`` control steps, ``V`` vehicles (leader first), ``N_F = V - 1``
    followers, ``W`` waypoints.

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Control-step times [s].
    states : numpy.ndarray, shape (K, V, 12)
        ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` at ``t_k`` [m, m/s,
        rad, rad/s].
    controls : numpy.ndarray, shape (K, V, 4)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m] applied over ``[t_k, t_k+1)``.
    desired : numpy.ndarray, shape (K, N_F, 3)
        Each follower's desired ``[x_des, y_des, h_des]`` [m] at ``t_k`` (first
        point of the desired formation trajectory the leader sent).
    offsets : numpy.ndarray, shape (N_F, 2)
        Formation pattern ``(rho_par, rho_perp)`` [m].
    waypoints : numpy.ndarray, shape (W, 2)
        The leader's waypoints ``[x, y]`` [m].
    active_waypoint : numpy.ndarray, shape (K,)
        Index of the leader's active waypoint at ``t_k``.
    vehicle_names : tuple of str
        Names, leader first.
    exit_status : ExitStatus
        How the run ended.
    exit_message : str
        The same in words, for a user.
    solver : str
        Backend name of the horizontal MPCs.
    solver_stats : SolverStats
        Per-solve record.
    scenario : str
        Scenario name.
    control_period : float
        Control period [s].
    wall_time_s : float, default nan
        Wall-clock duration of the run [s].
    meta : dict, default {}
        Free-form run metadata (seed, horizon, mode, ...).
    moments : numpy.ndarray, shape (K, V, 2), optional
        First control ``[M~theta, M~phi]`` (normalised moments of eq. (43))
        each horizontal MPC returned; recorded with ``record_analytic``.
    analytic_moments : numpy.ndarray, shape (K, V, 2), optional
        The unconstrained closed form of eq. (29) at the same state and
        reference (what the paper's analytic MPC would have applied there).
    active_constraints : numpy.ndarray of int, shape (K, V), optional
        Constraint rows and bounds active at each QP solution (0 without a
        QP backend).
    formation_heading : numpy.ndarray, shape (K,), optional
        The formation's heading ``psi_F`` [rad] the leader laid the slots out
        with at ``t_k`` (:class:`formctl.heading.FormationHeading`); the
        formation error is measured against it.
    leader_reference : numpy.ndarray, shape (K, 3), optional
        The leader's own commanded ``[x_ref, y_ref, h_ref]`` [m] at ``t_k``
        (the first row of its horizontal and vertical references); the
        leader's tracking errors are measured against it.
    altitude_target : numpy.ndarray, shape (K,), optional
        Target altitude [m] of the leader's active altitude command at
        ``t_k`` (NaN while it holds or climbs at a rate with no target).
    mission_done_s : float, optional
        When the leader finished its mission [s]: on its last waypoint and at
        its last altitude target (``None``: it did not).
    route_done_s : float, optional
        When the leader reached its last waypoint [s] (``None``: it did not).
    trajectory_age : numpy.ndarray, shape (K, N_F), optional
        Steps since the trajectory each follower used at ``t_k`` was sent
        (-1: none received yet).
    network : dict, optional
        What the network did: message counts, outage windows, topology switches.
    wind : numpy.ndarray, shape (K, 3), optional
        Wind velocity [m/s, NED] over ``[t_k, t_k+1)`` (``None``: calm air).
    measured : numpy.ndarray, shape (K, V, 12), optional
        The states the controllers saw (``None``: the true states, exact sensors).
    disturbance : numpy.ndarray, shape (K, V, 3), optional
        Each vehicle's offset-free disturbance estimate at ``t_k``: horizontal
        acceleration bias ``[a_n, a_e]`` [m/s^2] and vertical force bias ``d``
        [N] (``None`` without ``offset_free``).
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
        """Number of followers ``N_F``."""
        return self.states.shape[1] - 1

    @property
    def sim_time_s(self) -> float:
        """Simulated time [s]: the last step's ``t`` (0 for an empty log)."""
        return float(self.t[-1]) if self.t.size else 0.0
