"""formctl: quadrotor formation control by distributed consensus and MPC.

The public API gathers the building blocks of the paper (see
``docs/paper-notes.md`` for the equation-to-function map):

- :class:`QuadrotorParams`, :mod:`formctl.paper` (Table 4, eqs. 45-49)
- :mod:`formctl.models` (eqs. 3-14, 38, 43-44), :func:`discretize`
- :func:`terminal_weight` (DARE, Ref. [18]), :class:`LQT` (eq. 19),
  :class:`CondensedMPC` (eqs. 21-29) and how its QP is solved,
  :class:`MPCSettings`
- the settings a vehicle's controllers are built from: :class:`ControllerSettings`,
  :class:`Weights`, :class:`HorizontalLimits`
- :mod:`formctl.fdm` (eq. 40), :mod:`formctl.consensus` (eqs. 15, 41-42)
- :mod:`formctl.formation` (eqs. 30-36) and :mod:`formctl.heading` (the
  formation's bounded-rate heading, eqs. 33-34), :mod:`formctl.references`
  (Table 3, eq. 39, waypoints), :class:`YawPI` and :class:`YawReference`,
  :mod:`formctl.yawframe` (where the linear models hold)

``import formctl`` stays light: CasADi is imported only when a CasADi
function or backend is asked for.
"""

import logging

from . import consensus, fdm, formation, heading, models, paper, references, yawframe
from .consensus import ConsensusGains, Topology
from .constraints import HorizontalLimits
from .discretization import discretize
from .exceptions import (
    DefinitenessError,
    DimensionError,
    FormctlError,
    NonFiniteError,
    SolverError,
    TopologyError,
)
from .formation import FormationPattern
from .heading import FormationHeading, HeadingTracker
from .lqt import LQT
from .mpc import CondensedMPC, MPCSettings
from .params import QuadrotorParams
from .plan import Plan
from .references import AltitudeCommand, VerticalReference, WaypointReference
from .rollout import ConsensusRollout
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
    "FormationHeading",
    "FormationPattern",
    "FormctlError",
    "HeadingTracker",
    "HorizontalLimits",
    "MPCSettings",
    "NonFiniteError",
    "Plan",
    "QuadrotorParams",
    "SolverError",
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
    "fdm",
    "formation",
    "heading",
    "models",
    "paper",
    "references",
    "terminal_weight",
    "yawframe",
]
# The library logs under "formctl" and never configures logging: without a
# handler of the application's, its messages go nowhere (not to stderr).
logging.getLogger("formctl").addHandler(logging.NullHandler())

__version__ = "0.1.0.dev0"
