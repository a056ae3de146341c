"""A follower's formation strategy: Fig. 5 / Fig. 11, Section 5.2.

Each control period follower ``i``

1. rebuilds the complete desired normalised states (velocity, attitude,
   rates) of itself and of its follower in-neighbours from the desired
   formation positions the leader sent, by finite differences (eq. 40);
2. rolls the consensus law of eq. (15) forward over the horizon from its own
   and its neighbours' current states to get its flight path;
3. tracks the flight path with the condensed MPC (eq. 29, weights of eq. 48);
4. vertically, differentiates the desired altitude (eq. 40) and tracks it
   with the LQT (eq. 19, weights of eq. 49);
5. holds its yaw with the dual-loop PI.

Messages that arrive late, or not at all, are handled before step 1 by
:mod:`formctl.stale` (shift and extrapolate the trajectories, predict the
neighbours' states, degrade past the ages of :class:`~formctl.stale.StaleMessages`);
the topology may switch in flight among graphs whose rollouts were all built,
and checked, at construction (:meth:`FollowerStrategy.switch_topology`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import fdm
from .consensus import GAIN_SCALINGS, ConsensusGains, ConsensusRollout, Topology
from .dynamics import inertial_velocity
from .lqt import LQT
from .models import physical_moments
from .mpc import CondensedMPC
from .offset_free import OffsetFree
from .params import QuadrotorParams
from .plan import Plan
from .stale import StaleMessages, TrajectoryAger, hold_path, shift_profile
from .strategy import ControllerSettings, solve_horizontal

__all__ = ["FollowerOutput", "FollowerStrategy"]


@dataclass(frozen=True)
class FollowerOutput:
    """What one follower step produces.

    Attributes
    ----------
    controls : (4,) ``[T_total, M_phi, M_theta, M_psi]`` [N, N m]
    flight_path : (N+1, 8) the consensus flight path the MPC tracked
    desired : (N+1, 8) the follower's own complete desired trajectory (FDM)
    horizontal, vertical : the MPC and LQT plans
    solve_time : wall time of the horizontal MPC solve [s]
    analytic : (2,) or None, the unconstrained closed-form first control of
        eq. (29) at the same state and flight path (``record_analytic``)
    """

    controls: np.ndarray
    flight_path: np.ndarray
    desired: np.ndarray
    horizontal: Plan
    vertical: Plan
    solve_time: float = float("nan")
    analytic: np.ndarray | None = None


class FollowerStrategy:
    """Follower ``index`` of Fig. 5: FDM, consensus flight path, MPC; FDM + LQT.

    Parameters
    ----------
    index : int
        Zero-based follower index (node of ``topology``).
    topology : Topology or sequence of Topology
        Communication graph (eq. 15); the follower uses its known nodes.  A
        sequence: the graphs the network may switch among, the first active
        (:meth:`switch_topology`); every rollout is built and checked here.
    params : QuadrotorParams, optional
        The follower's parameters (Table 4 by default).
    settings : ControllerSettings, optional
        Default: :meth:`ControllerSettings.follower` (eqs. 48-49).
    gains : ConsensusGains, optional
        Eq. (47) by default.
    fdm_boundary : str, default "cubic"
        Boundary treatment of eq. (40) (:func:`formctl.fdm.derivatives`).
    gain_scaling : {"paper", "normalised"}, default "paper"
        Link weights of eq. (15) (:func:`formctl.consensus.coupling_matrix`).
        The rollout's stability is checked here: an unstable one raises
        :class:`formctl.TopologyError` naming the follower and its radius.
    initial_yaw : float, optional
        The yaw reference at the start [rad] (default: the yaw measured at the
        first step); see ``settings.yaw_mode``.
    record_analytic : bool, default False
        Also return the closed-form first control of eq. (29) at the same
        state and flight path (:attr:`FollowerOutput.analytic`): one extra
        matrix-vector product per step, outside the timed solve.
    stale : StaleMessages, optional
        What to make of aged and missing messages (default: ``"shift"``
        compensation, :class:`formctl.stale.StaleMessages`).
    template : FollowerStrategy, optional
        Another follower built with the same ``settings`` and ``params``
        objects: its designs that hold no per-vehicle state are shared (the
        closed-form MPC, the LQT, the observers' filters) instead of built
        again; a follower of a hundred costs one design, not a hundred.
    """

    def __init__(
        self,
        index: int,
        topology: Topology | Sequence[Topology],
        params: QuadrotorParams | None = None,
        settings: ControllerSettings | None = None,
        *,
        gains: ConsensusGains | None = None,
        fdm_boundary: str = fdm.DEFAULT_BOUNDARY,
        gain_scaling: str = "paper",
        initial_yaw: float | None = None,
        record_analytic: bool = False,
        stale: StaleMessages | None = None,
        template: FollowerStrategy | None = None,
    ) -> None:
        graphs = (topology,) if isinstance(topology, Topology) else tuple(topology)
        if not graphs or not all(isinstance(g, Topology) for g in graphs):
            raise TypeError(
                "topology must be a Topology or a non-empty sequence of Topology, "
                f"got {type(topology).__name__}"
            )
        stale_settings = StaleMessages() if stale is None else stale
        if not isinstance(stale_settings, StaleMessages):
            raise TypeError(f"stale must be a StaleMessages, got {type(stale).__name__}")
        self.stale = stale_settings
        if gain_scaling not in GAIN_SCALINGS:
            raise ValueError(f"gain_scaling must be one of {GAIN_SCALINGS}, got {gain_scaling!r}")
        if fdm_boundary not in fdm.BOUNDARIES:
            raise ValueError(f"fdm_boundary must be one of {fdm.BOUNDARIES}, got {fdm_boundary!r}")
        if not isinstance(record_analytic, bool):
            raise TypeError(
                f"record_analytic must be a bool, got {type(record_analytic).__name__}"
            )
        self.record_analytic = record_analytic
        self.params = params or QuadrotorParams()
        self.settings = settings or ControllerSettings.follower()
        self.index = index
        self.fdm_boundary = fdm_boundary
        model = self.settings.horizontal_model(self.params)
        self.rollouts = tuple(
            ConsensusRollout(
                g,
                model,
                gains or ConsensusGains(),
                self.settings.horizon,
                followers=[index],
                scaling=gain_scaling,
            )
            for g in graphs
        )
        self.topologies = graphs
        self.mpc: CondensedMPC
        self.lqt: LQT
        self.offset_free: OffsetFree | None
        if (
            template is not None
            and template.settings is self.settings
            and template.params is self.params
        ):
            # The same design: the stateless closed forms are shared, the observers
            # copied without their estimates (a QP backend keeps per-vehicle warm starts).
            closed = template.mpc.backend is None
            self.mpc = template.mpc if closed else self.settings.build_mpc(self.params)
            self.lqt = template.lqt
            of = template.offset_free
            self.offset_free = None if of is None else of.fresh()
        else:
            self.mpc = self.settings.build_mpc(self.params)
            self.lqt = self.settings.build_lqt(self.params)
            self.offset_free = self.settings.build_offset_free(self.params)
        self._estimated: tuple[int, np.ndarray, np.ndarray] | None = None
        self.yaw = self.settings.build_yaw()
        self.yaw_reference = self.settings.build_yaw_reference(initial_yaw)
        dt = self.settings.dt
        self._state_steps = stale_settings.state_steps(dt)
        self._trajectory_steps = stale_settings.trajectory_steps(dt)
        # A^a for the prediction of a neighbour's state of age a <= max_state_age.
        A = self.rollouts[0].A
        powers = [np.eye(A.shape[0])]
        for _ in range(self._state_steps):
            powers.append(A @ powers[-1])
        self._powers = np.array(powers)
        self._hold: np.ndarray | None = None
        self._step = 0  # steps taken: the clock of the trajectory messages' ages
        self._ager = TrajectoryAger(A, dt, stale_settings)
        self.switch_topology(0)

    def switch_topology(self, which: int) -> None:
        """Make ``topologies[which]`` the active graph (its rollout was built at construction)."""
        if not isinstance(which, (int, np.integer)) or not 0 <= which < len(self.topologies):
            raise ValueError(
                f"which must be a topology index in 0..{len(self.topologies) - 1}, got {which!r}"
            )
        self.active_topology = int(which)
        self.topology = self.topologies[which]
        self.rollout = self.rollouts[which]
        self.known = self.topology.known_nodes(self.index)
        n = len(self.known)
        self._states = np.zeros((n, 8))
        self._desired = np.zeros((n, self.settings.horizon + 1, 8))
        self._ager.reset()

    def step(
        self,
        state: np.ndarray,
        formation: np.ndarray | None,
        altitude: np.ndarray | None,
        neighbour_states: np.ndarray,
        *,
        measured: tuple[np.ndarray, np.ndarray] | None = None,
        trajectory_age: int | None = 0,
        state_ages: Sequence[int | None] | None = None,
    ) -> FollowerOutput:
        """One control period.

        Parameters
        ----------
        state : (12,)
            The follower's measured state.
        formation : (n, N+1, 2) or None
            Desired formation positions from the leader for this follower's
            known nodes (:meth:`Topology.known_nodes`: itself first, then its
            follower in-neighbours); ``None`` before the first message (the
            follower holds the position of its first step).
        altitude : (N+1,) or None
            Desired altitude over the horizon (the leader's prediction), sent
            with ``formation``.
        neighbour_states : (n - 1, 8)
            Normalised horizontal states (eq. 43) of the follower in-neighbours,
            in the same order; a row of NaN where none was received.
        measured : (xh (8,), xv (2,)), optional
            This follower's controller states of ``state``
            (:meth:`ControllerSettings.measure`), when the caller has already
            computed them (e.g. to publish them on the network).
        trajectory_age : int or None, default 0
            Control steps since ``formation`` and ``altitude`` were sent.
        state_ages : sequence of (int or None), optional
            Steps since each neighbour state was sent (``None``: never
            received); default all fresh.
        """
        p, s, of = self.params, self.settings, self.offset_free
        xh, xv = self.estimate(state, measured)
        dt, boundary = s.dt, self.fdm_boundary
        if self._hold is None:
            self._hold = np.array([xh[0], xh[1], xv[0]])
        age = 0
        alone = formation is None or altitude is None
        if alone:
            formation = hold_path(self._hold[:2], len(self.known), s.horizon + 1)
            altitude = np.full(s.horizon + 1, self._hold[2])
        elif trajectory_age and self.stale.shifts:
            age = trajectory_age
            altitude = shift_profile(altitude, age, hold_after=self._trajectory_steps)
        # All known nodes' trajectories through eq. (40) in one product.
        desired = fdm.horizontal_desired_states(formation, dt, boundary=boundary)
        if not alone and self.stale.shifts:
            sent = self._step - (trajectory_age or 0)
            desired = self._ager.desired(desired, sent, trajectory_age or 0)
        self._step += 1
        self._desired[:] = desired
        if alone:  # nothing to agree on yet: the hold itself is the flight path
            path = self._desired[0].copy()
            path[0] = xh
        else:
            self._states[0] = xh if of is None else of.compensated(xh)
            self._states[1:] = neighbour_states
            if state_ages is not None or not np.isfinite(neighbour_states).all():
                self._neighbours(state_ages)
            path = self.rollout.flight_path(self.index, self._states, self._desired)
        psi = float(state[8])
        target = path if of is None else of.reference(path)
        hs = solve_horizontal(self.mpc, xh, target, psi, analytic=self.record_analytic)
        ref_v = fdm.vertical_desired_states(altitude, dt, boundary=boundary)
        plan_v = self.lqt.solve(xv, ref_v)
        m_theta, m_phi = physical_moments(hs.plan.first, p)
        dT = float(plan_v.first[0])
        tilt = s.tilt_factor(state)  # once for the thrust and its inverse
        thrust = s.thrust(state, p, dT if of is None else of.thrust(dT), tilt)
        velocity = xh[2:4] if s.velocity == "inertial" else inertial_velocity(state)[:2]
        psi_ref = self.yaw_reference.step(psi, velocity)
        m_psi = s.yaw_moment(p, self.yaw.step(psi, float(state[11]), psi_ref))
        if of is not None:
            of.applied(hs.plan.first, psi, s.applied_dT(state, p, thrust, tilt))
        return FollowerOutput(
            controls=np.array([thrust, float(m_phi), float(m_theta), m_psi]),
            flight_path=path,
            desired=self._desired[0].copy(),
            horizontal=hs.plan,
            vertical=plan_v,
            solve_time=hs.solve_time,
            analytic=hs.analytic,
        )

    def estimate(
        self, state: np.ndarray, measured: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """This step's controller states ``(xh (8,), xv (2,))`` of the measured ``state``.

        With ``settings.offset_free`` they are the Kalman filter's estimates
        (:class:`formctl.offset_free.OffsetFree`), computed once per step: a
        caller may ask first (e.g. to publish them to the neighbours) and
        :meth:`step` then uses the same.  ``measured`` are the controller
        states of ``state`` when the caller already has them.
        """
        if self._estimated is not None and self._estimated[0] == self._step:
            return self._estimated[1], self._estimated[2]
        s = self.settings
        xh, xv = s.measure(state, self.params) if measured is None else measured
        if self.offset_free is not None:
            xh, xv = self.offset_free.estimate(xh, xv)
        self._estimated = (self._step, xh, xv)
        return xh, xv

    def published_state(
        self, state: np.ndarray, measured: tuple[np.ndarray, np.ndarray] | None = None
    ) -> np.ndarray:
        """What this follower tells its neighbours of its horizontal state (8,) this step.

        Its normalised horizontal state (eq. 43) of the measured ``state``;
        with ``offset_free``, the estimate (:meth:`estimate`) with the tilt
        pair replaced by the net acceleration
        (:meth:`formctl.offset_free.OffsetFree.compensated`), the state the
        neighbours' consensus rollouts (design model) predict right.
        """
        xh, _ = self.estimate(state, measured)
        return xh if self.offset_free is None else self.offset_free.compensated(xh)

    def _neighbours(self, ages: Sequence[int | None] | None) -> None:
        """Predict aged neighbour states, and put missing or too old ones on their slots."""
        rows = self._states[1:]
        n = len(rows)
        if ages is not None and len(ages) != n:
            raise ValueError(f"state_ages must hold {n} ages, got {len(ages)}")
        for k in range(n):
            age = None if ages is None else ages[k]
            missing = not np.isfinite(rows[k]).all()
            if ages is not None and age is None:
                missing = True
            if not missing and age and self.stale.shifts:
                if age > self._state_steps:
                    missing = True  # too old: dropped from the consensus
                else:
                    rows[k] = self._powers[age] @ rows[k]
            if missing:
                rows[k] = self._desired[k + 1, 0]  # on its slot: its error term vanishes
