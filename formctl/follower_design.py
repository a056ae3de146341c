"""What the followers of one design share: the stateless part of Fig. 5.

:class:`FollowerDesign` holds every map the followers' step applies and no
state: the consensus rollouts of every graph the network may switch among
(built and checked here, eq. 15), the MPC and LQT gains (eqs. 29, 19), the
offset-free observers' design (:mod:`formctl.offset_free`), the yaw PI's
gains for the vehicles' inertia and the predictions of aged neighbour states.
The per-follower state is :class:`formctl.follower.FollowerFleet`'s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import fdm
from .consensus import GAIN_SCALINGS, ConsensusGains
from .lqt import LQT
from .mpc import CondensedMPC
from .offset_free import OffsetFree
from .params import QuadrotorParams
from .rollout import ConsensusRollout
from .stale import StaleMessages
from .strategy import ControllerSettings
from .topology import Topology

__all__ = ["FollowerDesign"]


class FollowerDesign:
    """What the followers of one design share: the stateless part of Fig. 5.

    The consensus rollouts of every graph (built and checked here), the MPC
    and LQT gains, the offset-free observers' design, the predictions of aged
    neighbour states; :class:`FollowerFleet` holds the per-follower state.

    Parameters
    ----------
    topology : Topology or sequence of Topology
        Communication graph (eq. 15).  A sequence: the graphs the network may
        switch among, the first active (:meth:`FollowerFleet.switch_topology`).
    params : QuadrotorParams, optional
        The followers' parameters (Table 4 by default).
    settings : ControllerSettings, optional
        Default: :meth:`ControllerSettings.follower` (eqs. 48-49).
    gains : ConsensusGains, optional
        Eq. (47) by default.
    followers : sequence of int, optional
        The followers this design serves (default all of the graph); the
        rollouts are prepared for them only.
    fdm_boundary : str, default "cubic"
        Boundary treatment of eq. (40) (:func:`formctl.fdm.derivatives`).
    gain_scaling : {"paper", "normalised"}, default "paper"
        Link weights of eq. (15) (:func:`formctl.consensus.coupling_matrix`).
    stale : StaleMessages, optional
        What to make of aged and missing messages (default: ``"shift"``
        compensation, :class:`formctl.stale.StaleMessages`).

    Raises
    ------
    TypeError, ValueError
        On an argument of the wrong type or value.
    formctl.TopologyError
        If a prepared follower's rollout is unstable in any of the graphs
        (the message names the follower and its spectral radius).
    SolverError
        If the MPC or LQT cannot be built (e.g. no stabilising DARE).
    """

    def __init__(
        self,
        topology: Topology | Sequence[Topology],
        params: QuadrotorParams | None = None,
        settings: ControllerSettings | None = None,
        *,
        gains: ConsensusGains | None = None,
        followers: Sequence[int] | None = None,
        fdm_boundary: str = fdm.DEFAULT_BOUNDARY,
        gain_scaling: str = "paper",
        stale: StaleMessages | None = None,
    ) -> None:
        graphs = (topology,) if isinstance(topology, Topology) else tuple(topology)
        if not graphs or not all(isinstance(g, Topology) for g in graphs):
            raise TypeError(
                "topology must be a Topology or a non-empty sequence of Topology, "
                f"got {type(topology).__name__}"
            )
        if any(g.n_followers != graphs[0].n_followers for g in graphs):
            raise ValueError("every topology must have the same followers")
        self.stale = StaleMessages() if stale is None else stale
        if not isinstance(self.stale, StaleMessages):
            raise TypeError(f"stale must be a StaleMessages, got {type(stale).__name__}")
        if gain_scaling not in GAIN_SCALINGS:
            raise ValueError(f"gain_scaling must be one of {GAIN_SCALINGS}, got {gain_scaling!r}")
        if fdm_boundary not in fdm.BOUNDARIES:
            raise ValueError(f"fdm_boundary must be one of {fdm.BOUNDARIES}, got {fdm_boundary!r}")
        self.params = params or QuadrotorParams()
        self.settings = settings or ControllerSettings.follower()
        if not isinstance(self.settings, ControllerSettings):
            raise TypeError(
                f"settings must be a ControllerSettings, got {type(self.settings).__name__}"
            )
        self.fdm_boundary = fdm_boundary
        self.topologies = graphs
        self.followers = graphs[0].followers(followers, "followers")
        s, p = self.settings, self.params
        #: Eq. (40) on the leader's trajectories (N + 1 samples), its operators built once.
        self.desired_states = fdm.DesiredStates(s.horizon + 1, s.dt, boundary=fdm_boundary)
        model = s.horizontal_model(p)
        #: The consensus rollout of every graph, prepared for :attr:`followers`.
        self.rollouts = tuple(
            ConsensusRollout(
                g,
                model,
                gains or ConsensusGains(),
                s.horizon,
                followers=self.followers,
                scaling=gain_scaling,
            )
            for g in graphs
        )
        #: The horizontal MPC: the closed form, shared by every follower; with a
        #: QP backend each follower of a fleet has its own (its warm start), and
        #: this one serves for the design's closed form (``record_analytic``).
        self.mpc: CondensedMPC = s.build_mpc(p)
        self.lqt: LQT = s.build_lqt(p)
        #: The observers' design (its estimates are the fleet's), or ``None``.
        self.offset_free: OffsetFree | None = s.build_offset_free(p)
        self.yaw = s.yaw_settings(p)
        dt = s.dt
        #: ``A^a`` (a = 0 .. max state age in steps): aged neighbour states predicted.
        A = self.rollouts[0].A
        powers = [np.eye(A.shape[0])]
        for _ in range(self.stale.state_steps(dt)):
            powers.append(A @ powers[-1])
        self.powers = np.array(powers)
        self.powers.setflags(write=False)

    @property
    def closed_form(self) -> bool:
        """True when the horizontal MPC is the paper's closed form (no QP backend)."""
        return self.mpc.backend is None
