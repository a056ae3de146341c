"""The follower of Fig. 5 written for one vehicle: the oracle the batched law is compared with.

:class:`formctl.follower.FollowerFleet` steps every follower of a formation
on stacked arrays.  This is the same law as the paper describes it, one
vehicle at a time, in the order of Section 5.2 and built from the library's
one-vehicle pieces (FDM, the consensus rollout of one follower, the MPC and
LQT solved for one state, one observer, one yaw PI), each message handled as
it comes: shift and innovation of the trajectory (:class:`_Ager`, one
follower's), the prediction or dropping of each neighbour state in a loop.
Readable, slow, and independent of the fleet's grouping, gathering and
row bookkeeping, which is what a comparison with it tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from formctl import fdm
from formctl.dynamics import inertial_velocity
from formctl.models import physical_moments
from formctl.rollout import ConsensusRollout
from formctl.stale import StaleMessages, hold_path, shift_profile, shift_states
from formctl.yawframe import to_yaw_frame


@dataclass(frozen=True)
class OracleOutput:
    controls: np.ndarray  # (4,)
    flight_path: np.ndarray  # (N+1, 8)
    moments: np.ndarray  # (2,) the MPC's first control
    analytic: np.ndarray  # (2,) the closed form's first control at the same data
    plan: object  # the horizontal Plan


class _Ager:
    """One follower's view of the leader's trajectory messages, aged to now."""

    def __init__(self, A: np.ndarray, dt: float, stale: StaleMessages) -> None:
        self.A, self.dt, self.stale = A, dt, stale
        self.brake = stale.trajectory_steps(dt)
        self.reset()

    def reset(self) -> None:
        self.sent: int | None = None
        self.states: np.ndarray | None = None
        self.before: int | None = None
        self.old: np.ndarray | None = None

    def shift(self, states: np.ndarray, age: int) -> np.ndarray:
        return shift_states(
            states,
            age,
            self.A,
            self.dt,
            brake_after=self.brake,
            brake_accel=self.stale.brake_accel,
        )

    def desired(self, states: np.ndarray, sent: int, age: int) -> np.ndarray:
        if sent != self.sent:  # a new message: the one held so far becomes the previous
            self.before, self.old = self.sent, self.states
            self.sent, self.states = sent, states
        if age == 0:
            return states
        out = self.shift(states, age)
        gain = self.stale.innovation_gain
        if not gain or self.before is None or age >= states.shape[1]:
            return out
        gap = sent - self.before
        if not 0 < gap <= max(1, self.stale.state_steps(self.dt)):
            return out
        innovation = (states - self.shift(self.old, gap)) / gap
        moved = np.concatenate(
            [innovation[:, age:], np.repeat(innovation[:, -1:], age, axis=1)], axis=1
        )
        return out + (gain * age) * moved


class OracleFollower:
    """Follower ``index`` of a design's graphs, stepped on its own."""

    def __init__(
        self,
        index: int,
        topologies: Sequence,
        params,
        settings,
        gains,
        *,
        fdm_boundary: str,
        gain_scaling: str,
        stale: StaleMessages,
        initial_yaw: float | None,
    ) -> None:
        self.index, self.params, self.settings = index, params, settings
        self.topologies = tuple(topologies)
        self.boundary, self.stale = fdm_boundary, stale
        model = settings.horizontal_model(params)
        self.rollouts = [
            ConsensusRollout(
                g, model, gains, settings.horizon, followers=[index], scaling=gain_scaling
            )
            for g in self.topologies
        ]
        self.mpc = settings.build_mpc(params)
        self.lqt = settings.build_lqt(params)
        self.of = settings.build_offset_free(params)
        self.yaw = settings.build_yaw(params)
        self.yaw_reference = settings.build_yaw_reference(initial_yaw)
        A = self.rollouts[0].A
        self.A = A
        self.powers = [
            np.linalg.matrix_power(A, a) for a in range(stale.state_steps(settings.dt) + 1)
        ]
        self.ager = _Ager(A, settings.dt, stale)
        self.hold: np.ndarray | None = None
        self.step_count = 0
        self.switch_topology(0)

    def switch_topology(self, which: int) -> None:
        self.rollout = self.rollouts[which]
        self.known = self.topologies[which].known_nodes(self.index)
        self.ager.reset()

    def estimate(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(xh, xv, published) of this step, from the measured 12-state."""
        xh, xv = self.settings.measure(state, self.params)
        if self.of is not None:
            xh, xv = self.of.estimate(xh, xv)
        self.xh, self.xv = xh, xv
        self.published = xh if self.of is None else self.of.compensated(xh)
        return xh, xv, self.published

    def step(
        self,
        state: np.ndarray,
        formation: np.ndarray | None,
        altitude: np.ndarray | None,
        neighbour_states: np.ndarray,
        trajectory_age: int | None,
        state_ages: Sequence[int | None],
    ) -> OracleOutput:
        s, p, of = self.settings, self.params, self.of
        xh, xv = self.xh, self.xv
        dt, N = s.dt, s.horizon
        if self.hold is None:
            self.hold = np.array([xh[0], xh[1], xv[0]])
        alone = formation is None or altitude is None
        age = 0
        if alone:
            formation = hold_path(self.hold[:2], len(self.known), N + 1)
            altitude = np.full(N + 1, self.hold[2])
        elif trajectory_age and self.stale.shifts:
            age = trajectory_age
            altitude = shift_profile(altitude, age, hold_after=self.stale.trajectory_steps(dt))
        # 1. FDM, eq. (40), of every known node's trajectory; aged as a message of its age.
        desired = fdm.horizontal_desired_states(formation, dt, boundary=self.boundary)
        if not alone and self.stale.shifts:
            desired = self.ager.desired(desired, self.step_count - age, age)
        self.step_count += 1
        # 2. The consensus flight path, eq. (15), from its own and its neighbours' states.
        if alone:
            path = desired[0].copy()
            path[0] = xh
        else:
            states = np.empty((len(self.known), 8))
            states[0] = self.published
            for k, (row, a) in enumerate(zip(neighbour_states, state_ages, strict=True)):
                missing = a is None or not np.isfinite(row).all()
                if not missing and a and self.stale.shifts:
                    if a > self.stale.state_steps(dt):
                        missing = True  # too old: dropped from the consensus
                    else:
                        row = self.powers[a] @ row
                states[k + 1] = desired[k + 1, 0] if missing else row
            path = self.rollout.flight_path(self.index, states, desired)
        # 3. The MPC in the yaw frame, eq. (29).
        psi = float(state[8])
        target = path if of is None else of.reference(path)
        x_yaw, r_yaw = to_yaw_frame(xh, psi), to_yaw_frame(target, psi)
        plan = self.mpc.solve(x_yaw, r_yaw)
        closed = self.mpc.first_controls(np.concatenate([x_yaw, r_yaw.ravel()])[None])[0]
        # 4. The LQT, eq. (19), on the desired altitude differentiated by eq. (40).
        ref_v = fdm.vertical_desired_states(altitude, dt, boundary=self.boundary)
        dT = float(self.lqt.solve(xv, ref_v).first[0])
        m_theta, m_phi = physical_moments(plan.first, p)
        tilt = s.tilt_factor(state)
        thrust = s.thrust(state, p, dT if of is None else of.thrust(dT), tilt)
        # 5. The yaw PI.
        velocity = xh[2:4] if s.velocity == "inertial" else inertial_velocity(state)[:2]
        psi_ref = self.yaw_reference.step(psi, velocity)
        m_psi = s.yaw_moment(p, self.yaw.step(psi, float(state[11]), psi_ref))
        if of is not None:
            of.applied(plan.first, psi, s.applied_dT(state, p, thrust, tilt))
        return OracleOutput(
            controls=np.array([thrust, float(m_phi), float(m_theta), float(m_psi)]),
            flight_path=path,
            moments=np.array(plan.first),
            analytic=closed,
            plan=plan,
        )
