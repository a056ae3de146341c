"""formctl: quadrotor formation control by distributed consensus and MPC.

The public API gathers the building blocks of the paper (``docs/paper-notes.md``
maps every equation to its function, ``docs/architecture.md`` the layers and
the closed loop):

- the vehicle: :class:`QuadrotorParams`, :mod:`formctl.paper` (Table 4,
  eqs. 45-49), :mod:`formctl.models` and :mod:`formctl.dynamics` (eqs. 3-14,
  38, 43-44), :func:`discretize`
- the optimal controls: :func:`terminal_weight` (DARE, Ref. [18]),
  :class:`LQT` (eq. 19), :class:`CondensedMPC` (eqs. 21-29) solved as
  :class:`MPCSettings` say, :class:`Plan`; constraints (:func:`tilt_limit`,
  :func:`speed_limit`, :class:`InputBox`, :class:`InputRateBox`,
  :class:`StateConstraint`, :class:`HorizontalLimits`); any linear MPC
  problem (:class:`LinearMPCProblem`)
- the formation: :class:`Topology`, :class:`ConsensusGains`,
  :class:`ConsensusRollout` (eq. 15), :mod:`formctl.fdm` (eq. 40),
  :class:`FormationPattern` (eqs. 30-36), :class:`FormationHeading`,
  references (:class:`WaypointReference`, :class:`VerticalReference`,
  :class:`AltitudeCommand`: Table 3, eq. 39)
- the strategies of Figs. 3 and 5: :class:`LeaderStrategy`; every follower of
  one design stepped together, :class:`FollowerFleet` of a
  :class:`FollowerDesign` (one follower: :class:`FollowerStrategy`), fed what
  the network delivered (:class:`Received`); the settings a vehicle's
  controllers are built from (:class:`ControllerSettings`, :class:`Weights`,
  :class:`YawPISettings`, :class:`ObserverSettings`, :class:`StaleMessages`)
- the blocks inside them: :class:`YawPI` and :class:`YawReference`, the
  offset-free observers (:class:`OffsetFree`, :class:`DisturbanceObserver`),
  :mod:`formctl.yawframe` (where the linear models hold)

``import formctl`` stays light: CasADi is imported only when a CasADi
function or backend is asked for.
"""

import logging

from . import consensus, dynamics, fdm, formation, heading, models, paper, references, yawframe
from .consensus import ConsensusGains, Topology
from .constraints import (
    HorizontalLimits,
    InputBox,
    InputRateBox,
    StateConstraint,
    speed_limit,
    tilt_limit,
)
from .discretization import discretize
from .exceptions import (
    DefinitenessError,
    DimensionError,
    FormctlError,
    NonFiniteError,
    SolverError,
    TopologyError,
)
from .follower import FleetOutput, FollowerFleet, FollowerOutput, FollowerStrategy
from .follower_design import FollowerDesign
from .formation import FormationPattern
from .heading import FormationHeading, HeadingTracker
from .leader import LeaderOutput, LeaderStrategy
from .linear_problem import LinearMPCProblem
from .lqt import LQT
from .messages import Received
from .mpc import CondensedMPC, MPCSettings
from .offset_free import DisturbanceObserver, ObserverSettings, OffsetFree
from .params import QuadrotorParams
from .plan import Plan
from .references import AltitudeCommand, VerticalReference, WaypointReference
from .rollout import ConsensusRollout
from .stale import StaleMessages
from .strategy import ControllerSettings, Weights
from .terminal import terminal_weight
from .yaw import YawPI, YawPISettings, YawReference

__all__ = [
    "LQT",
    "AltitudeCommand",
    "CondensedMPC",
    "ConsensusGains",
    "ConsensusRollout",
    "ControllerSettings",
    "DefinitenessError",
    "DimensionError",
    "DisturbanceObserver",
    "FleetOutput",
    "FollowerDesign",
    "FollowerFleet",
    "FollowerOutput",
    "FollowerStrategy",
    "FormationHeading",
    "FormationPattern",
    "FormctlError",
    "HeadingTracker",
    "HorizontalLimits",
    "InputBox",
    "InputRateBox",
    "LeaderOutput",
    "LeaderStrategy",
    "LinearMPCProblem",
    "MPCSettings",
    "NonFiniteError",
    "ObserverSettings",
    "OffsetFree",
    "Plan",
    "QuadrotorParams",
    "Received",
    "SolverError",
    "StaleMessages",
    "StateConstraint",
    "Topology",
    "TopologyError",
    "VerticalReference",
    "WaypointReference",
    "Weights",
    "YawPI",
    "YawPISettings",
    "YawReference",
    "consensus",
    "discretize",
    "dynamics",
    "fdm",
    "formation",
    "heading",
    "models",
    "paper",
    "references",
    "speed_limit",
    "terminal_weight",
    "tilt_limit",
    "yawframe",
]
# The library logs under "formctl" and never configures logging: without a
# handler of the application's, its messages go nowhere (not to stderr).
logging.getLogger("formctl").addHandler(logging.NullHandler())

__version__ = "0.1.0.dev0"
