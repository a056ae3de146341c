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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import fdm
from .consensus import GAIN_SCALINGS, ConsensusGains, ConsensusRollout, Topology
from .dynamics import inertial_velocity
from .models import physical_moments
from .params import QuadrotorParams
from .plan import Plan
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
    topology : Topology
        Communication graph (eq. 15); the follower uses its known nodes.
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
    """

    def __init__(
        self,
        index: int,
        topology: Topology,
        params: QuadrotorParams | None = None,
        settings: ControllerSettings | None = None,
        *,
        gains: ConsensusGains | None = None,
        fdm_boundary: str = fdm.DEFAULT_BOUNDARY,
        gain_scaling: str = "paper",
        initial_yaw: float | None = None,
        record_analytic: bool = False,
    ) -> None:
        if not isinstance(topology, Topology):
            raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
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
        self.topology = topology
        self.known = topology.known_nodes(index)
        self.fdm_boundary = fdm_boundary
        self.rollout = ConsensusRollout(
            topology,
            self.settings.horizontal_model(self.params),
            gains or ConsensusGains(),
            self.settings.horizon,
            followers=[index],
            scaling=gain_scaling,
        )
        self.mpc = self.settings.build_mpc(self.params)
        self.lqt = self.settings.build_lqt(self.params)
        self.yaw = self.settings.build_yaw()
        self.yaw_reference = self.settings.build_yaw_reference(initial_yaw)
        n = len(self.known)
        self._states = np.zeros((n, 8))
        self._desired = np.zeros((n, self.settings.horizon + 1, 8))

    def step(
        self,
        state: np.ndarray,
        formation: np.ndarray,
        altitude: np.ndarray,
        neighbour_states: np.ndarray,
        *,
        measured: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> FollowerOutput:
        """One control period.

        Parameters
        ----------
        state : (12,)
            The follower's measured state.
        formation : (n, N+1, 2)
            Desired formation positions from the leader for this follower's
            known nodes (:meth:`Topology.known_nodes`: itself first, then its
            follower in-neighbours).
        altitude : (N+1,)
            Desired altitude over the horizon (the leader's prediction).
        neighbour_states : (n - 1, 8)
            Normalised horizontal states (eq. 43) of the follower in-neighbours,
            in the same order.
        measured : (xh (8,), xv (2,)), optional
            This follower's controller states of ``state``
            (:meth:`ControllerSettings.measure`), when the caller has already
            computed them (e.g. to publish them on the network).
        """
        p, s = self.params, self.settings
        xh, xv = s.measure(state, p) if measured is None else measured
        dt, boundary = s.dt, self.fdm_boundary
        # All known nodes' trajectories through eq. (40) in one product.
        self._desired[:] = fdm.horizontal_desired_states(formation, dt, boundary=boundary)
        self._states[0] = xh
        self._states[1:] = neighbour_states
        path = self.rollout.flight_path(self.index, self._states, self._desired)
        psi = float(state[8])
        hs = solve_horizontal(self.mpc, xh, path, psi, analytic=self.record_analytic)
        ref_v = fdm.vertical_desired_states(altitude, dt, boundary=boundary)
        plan_v = self.lqt.solve(xv, ref_v)
        m_theta, m_phi = physical_moments(hs.plan.first, p)
        thrust = s.thrust(state, p, float(plan_v.first[0]))
        velocity = xh[2:4] if s.velocity == "inertial" else inertial_velocity(state)[:2]
        psi_ref = self.yaw_reference.step(psi, velocity)
        m_psi = self.yaw.step(psi, float(state[11]), psi_ref)
        return FollowerOutput(
            controls=np.array([thrust, float(m_phi), float(m_theta), m_psi]),
            flight_path=path,
            desired=self._desired[0].copy(),
            horizontal=hs.plan,
            vertical=plan_v,
            solve_time=hs.solve_time,
            analytic=hs.analytic,
        )
