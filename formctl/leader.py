"""The leader's formation strategy: Fig. 3, Section 5.1.

Each control period the leader

1. tracks its waypoints horizontally with the condensed MPC of eq. (29) on
   the normalised model of eq. (44), and its altitude / climb-rate command
   (Table 3) vertically with the LQT of eq. (19) on the model of eq. (38);
2. turns its predicted horizontal trajectory and the formation pattern into
   each follower's desired formation trajectory (eqs. 30-36), and its
   predicted altitude into the followers' desired altitude (Section 5.1.2);
3. holds its yaw with the dual-loop PI (Section 6.2).

The formation's heading (eqs. 33-34) is a state that follows the leader's
course at a bounded rate (:class:`formctl.heading.FormationHeading`), so a
start facing away from the first leg, a sharp corner or a reversal is flown
as a turn of the whole formation.  The horizontal MPC works in the yaw frame
(:mod:`formctl.yawframe`), so any yaw is flown alike.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .dynamics import inertial_velocity
from .formation import FormationPattern, desired_positions
from .heading import DEFAULT_MIN_SPEED, DEFAULT_TURN_ACCEL, FormationHeading
from .horizontal_mpc import solve_horizontal
from .models import physical_moments
from .params import QuadrotorParams
from .plan import Plan
from .references import AltitudeCommand, VerticalReference, WaypointReference
from .strategy import ControllerSettings

__all__ = ["DEFAULT_FORMATION_MODE", "FORMATION_MODES", "LeaderOutput", "LeaderStrategy"]

#: How the leader orients the formation over the horizon.
FORMATION_MODES = ("paper", "improved")
#: The formation mode unless told otherwise (the paper's lets the followers fall
#: several metres off their slots in a 90 deg turn, docs/paper-notes.md).
DEFAULT_FORMATION_MODE = "improved"


@dataclass(frozen=True)
class LeaderOutput:
    """What one leader step produces (:meth:`LeaderStrategy.step`).

    Parameters
    ----------
    controls : numpy.ndarray, shape (4,)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m, N m, N m], the controls
        of eq. (12) (:data:`formctl.dynamics.CONTROLS`) to hold over the next
        period.
    formation : numpy.ndarray, shape (N_F, N+1, 2)
        Each follower's desired formation position ``[x, y]`` [m] over the
        horizon, inertial (eqs. 30-36, :func:`formctl.formation.desired_positions`),
        what the leader sends the followers.
    altitude : numpy.ndarray, shape (N+1,)
        The followers' desired altitude ``h`` [m] over the horizon: the
        leader's predicted altitude of its LQT (Section 5.1.2).
    horizontal : Plan
        The horizontal MPC's plan of eq. (29), in the leader's yaw frame
        (:mod:`formctl.yawframe`); its first control is ``[M~theta, M~phi]``.
    vertical : Plan
        The LQT's plan of eq. (19) on ``[h, w]``; its first control is the
        thrust deviation ``dT`` [N].
    active_waypoint : int
        Index of the waypoint the leader is heading to (the last one at the end).
    done : bool
        True once the leader has come within the arrival radius of its last
        waypoint.
    formation_heading : float, default 0.0
        The formation's heading ``psi_F`` [rad] at this step (eqs. 33-34,
        :class:`formctl.heading.FormationHeading`).
    reference : numpy.ndarray, shape (3,), optional
        The leader's own commanded reference at this step,
        ``[x_ref, y_ref, h_ref]`` [m] (row 0 of its horizontal and vertical
        references).
    altitude_target : float, default NaN
        The target altitude [m] of the active altitude command (Table 3); NaN
        when it has none (holding, or climbing at a rate).
    solve_time : float, default NaN
        Wall time of the horizontal MPC solve [s].
    analytic : numpy.ndarray, shape (2,), optional
        The unconstrained closed-form first control ``[M~theta, M~phi]`` of
        eq. (29) at the same state and reference (``record_analytic``), for
        comparing a constrained backend with the paper's solution; ``None``
        otherwise.
    """

    controls: NDArray[np.float64]
    formation: NDArray[np.float64]
    altitude: NDArray[np.float64]
    horizontal: Plan
    vertical: Plan
    active_waypoint: int
    done: bool
    formation_heading: float = 0.0
    reference: NDArray[np.float64] | None = None
    altitude_target: float = float("nan")
    solve_time: float = float("nan")
    analytic: NDArray[np.float64] | None = None


class LeaderStrategy:
    """The leader of Fig. 3: waypoint MPC, altitude LQT, formation trajectories.

    Parameters
    ----------
    waypoints : WaypointReference
        Horizontal reference (Section 6.2); its horizon and ``dt`` must be the
        controller's.
    pattern : FormationPattern
        Slots ``(rho_par, rho_perp)`` of the followers.
    params : QuadrotorParams, optional
        The leader's parameters (Table 4 by default).
    settings : ControllerSettings, optional
        Default: :meth:`ControllerSettings.leader` (eqs. 45-46).
    altitude_events : mapping of int to AltitudeCommand, optional
        Vertical command that takes effect when waypoint ``i`` is passed
        (Section 7.2: "climb ... at Waypoint #5").
    initial_command : AltitudeCommand, optional
        Command before any event (default case I: hold the altitude).
    default_climb_rate : float, default 1.0
        Table 3 case II rate [m/s] (not in the paper).
    formation_mode : {"paper", "improved"}, default "improved"
        ``"paper"``: the formation heading follows the heading of eq. (33) of
        the leader's *current* velocity and orients the pattern over the whole
        horizon, as the paper does.  ``"improved"``: it follows the headings
        of the leader's *predicted* velocities along the horizon, so through a
        turn the slots rotate along the horizon as the leader will, and the
        followers' MPCs see the turn coming.  In both the heading turns at a
        bounded rate (:class:`formctl.heading.FormationHeading`).
    min_speed : float, default 0.5
        Below this horizontal speed [m/s] (the leader's, or its reference's)
        the formation heading's target is held.
    initial_heading : float, default 0.0
        The formation's heading at the start [rad] (a scenario's ``leader.psi``).
    turn_accel : float, default :data:`formctl.heading.DEFAULT_TURN_ACCEL`
        Acceleration [m/s^2] the formation's rotation may ask of its farthest
        slot; sets the heading's largest rate and angular acceleration.
    initial_yaw : float, optional
        The yaw reference at the start [rad] (default: the yaw measured at the
        first step); see ``settings.yaw_mode``.
    record_analytic : bool, default False
        Also return the closed-form first control of eq. (29) at the same
        state and reference (:attr:`LeaderOutput.analytic`): one extra
        matrix-vector product per step, outside the timed solve.
    """

    def __init__(
        self,
        waypoints: WaypointReference,
        pattern: FormationPattern,
        params: QuadrotorParams | None = None,
        settings: ControllerSettings | None = None,
        *,
        altitude_events: Mapping[int, AltitudeCommand] | None = None,
        initial_command: AltitudeCommand | None = None,
        default_climb_rate: float = 1.0,
        formation_mode: str = DEFAULT_FORMATION_MODE,
        min_speed: float = DEFAULT_MIN_SPEED,
        initial_heading: float = 0.0,
        turn_accel: float = DEFAULT_TURN_ACCEL,
        initial_yaw: float | None = None,
        record_analytic: bool = False,
    ) -> None:
        if not isinstance(waypoints, WaypointReference):
            raise TypeError(
                f"waypoints must be a WaypointReference, got {type(waypoints).__name__}"
            )
        if not isinstance(pattern, FormationPattern):
            raise TypeError(f"pattern must be a FormationPattern, got {type(pattern).__name__}")
        if formation_mode not in FORMATION_MODES:
            raise ValueError(
                f"formation_mode must be one of {FORMATION_MODES}, got {formation_mode!r}"
            )
        if not isinstance(record_analytic, bool):
            raise TypeError(
                f"record_analytic must be a bool, got {type(record_analytic).__name__}"
            )
        self.record_analytic = record_analytic
        self.params = params or QuadrotorParams()
        self.settings = settings or ControllerSettings.leader()
        if waypoints.horizon != self.settings.horizon:
            raise ValueError(
                f"waypoints.horizon ({waypoints.horizon}) must equal the controller horizon "
                f"({self.settings.horizon})"
            )
        self.waypoints, self.pattern, self.formation_mode = waypoints, pattern, formation_mode
        events = dict(altitude_events or {})
        for i, cmd in events.items():
            if not isinstance(cmd, AltitudeCommand):
                raise TypeError(
                    f"altitude_events[{i}] must be an AltitudeCommand, got {type(cmd).__name__}"
                )
        self.altitude_events = events
        self.command = initial_command or AltitudeCommand()
        self.mpc = self.settings.build_mpc(self.params)
        self.lqt = self.settings.build_lqt(self.params)
        self.offset_free = self.settings.build_offset_free(self.params)
        self.yaw = self.settings.build_yaw(self.params)
        self.vertical_reference = VerticalReference(
            self.settings.horizon, self.settings.dt, default_rate=default_climb_rate
        )
        self.heading = FormationHeading(
            pattern.radius,
            self.settings.dt,
            initial=initial_heading,
            turn_accel=turn_accel,
            min_speed=min_speed,
        )
        self.yaw_reference = self.settings.build_yaw_reference(initial_yaw)

    def step(self, state: NDArray[np.float64]) -> LeaderOutput:
        """One control period from the leader's measured 12-state (Fig. 3).

        The measurement becomes the controller states of eqs. (43) and (38)
        (filtered by the offset-free layer when there is one); the waypoint
        reference advances (and an altitude event of a waypoint just passed
        takes effect); the MPC of eq. (29) solves in the yaw frame and the LQT
        of eq. (19) gives ``dT``; the thrust is ``m g + dT`` (Section 6.2, with
        tilt compensation divided by ``cos phi cos theta``) and the yaw PI's
        moment follows; finally the predicted trajectory and the formation
        heading give every follower's desired trajectory (eqs. 33-36).

        Parameters
        ----------
        state : numpy.ndarray, shape (12,)
            The leader's measured state ``[x, y, z, u, v, w, phi, theta, psi,
            p, q, r]`` [m, m/s, rad, rad/s] (:data:`formctl.dynamics.STATES`).

        Returns
        -------
        LeaderOutput
            The controls to apply and the trajectories to send.

        Raises
        ------
        SolverError
            If a QP backend's solution is not accepted and the MPC's fallback
            is ``"raise"``.
        NonFiniteError
            If the state (or the reference built from it) is not finite.
        """
        p, s, of = self.params, self.settings, self.offset_free
        psi = float(state[8])
        xh, xv = s.measure(state, p)
        if of is not None:
            xh, xv = of.estimate(xh, xv)
        ref_h = self.waypoints.step(xh[:2])
        # An event tied to a waypoint takes effect when the waypoint is passed.
        for i in self.waypoints.newly_passed:
            if i in self.altitude_events:
                self.command = self.altitude_events[i]
        target_h = ref_h if of is None else of.reference(ref_h)
        mpc = self.mpc if self.mpc.backend is None else [self.mpc]
        hs = solve_horizontal(
            mpc, xh[None], target_h[None], state[8:9], analytic=self.record_analytic, plans=True
        )
        assert hs.plans is not None  # asked for
        plan_h = hs.plans[0]
        ref_v = self.vertical_reference.reference(float(xv[0]), self.command)
        plan_v = self.lqt.solve(xv, ref_v)
        first = plan_h.first
        m_theta, m_phi = physical_moments(first, p)
        dT = float(plan_v.first[0])
        tilt = s.tilt_factor(state)  # once for the thrust and its inverse
        thrust = s.thrust(state, p, dT if of is None else of.thrust(dT), tilt)
        # Eq. (34): the inertial velocity of eq. (8); the measurement already has it
        # unless the models are fed body velocities.
        velocity = xh[2:4] if s.velocity == "inertial" else inertial_velocity(state)[:2]
        psi_ref = self.yaw_reference.step(psi, velocity)
        m_psi = s.yaw_moment(p, self.yaw.step(psi, float(state[11]), psi_ref))
        controls = np.array([thrust, float(m_phi), float(m_theta), m_psi])

        predicted = hs.inertial_states()
        if of is not None:
            of.applied(first, psi, s.applied_dT(state, p, thrust, tilt))
            predicted = of.predicted(predicted)
        if self.formation_mode == "paper":
            # Eqs. (33)-(36): the current velocity's heading for the whole horizon.
            headings = self.heading.step(velocity[None, :], ref_h[:1, 2:4])[0]
        else:
            velocities = predicted[:, 2:4].copy()
            velocities[0] = velocity
            headings = self.heading.step(velocities, ref_h[:, 2:4])
        formation = desired_positions(predicted[:, :2], headings, self.pattern)
        return LeaderOutput(
            controls=controls,
            formation=formation,
            altitude=plan_v.states[:, 0].copy(),
            horizontal=plan_h,
            vertical=plan_v,
            active_waypoint=self.waypoints.active,
            done=self.waypoints.done,
            formation_heading=float(headings[0] if np.ndim(headings) else headings),
            reference=np.array([ref_h[0, 0], ref_h[0, 1], ref_v[0, 0]]),
            altitude_target=(
                float("nan") if self.command.target is None else float(self.command.target)
            ),
            solve_time=hs.solve_time,
            analytic=None if hs.analytic is None else hs.analytic[0],
        )
