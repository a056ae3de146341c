"""formctl: quadrotor formation control by distributed consensus and MPC.

The public API gathers the building blocks of the paper (see
``docs/paper-notes.md`` for the equation-to-function map):

- :class:`QuadrotorParams`, :mod:`formctl.paper` (Table 4, eqs. 45-49)
- :mod:`formctl.models` (eqs. 3-14, 38, 43-44), :func:`discretize`
- :func:`terminal_weight` (DARE, Ref. [18]), :class:`LQT` (eq. 19),
  :class:`CondensedMPC` (eqs. 21-29)
- :mod:`formctl.fdm` (eq. 40), :mod:`formctl.consensus` (eqs. 15, 41-42)
- :mod:`formctl.formation` (eqs. 30-36), :mod:`formctl.references`
  (Table 3, eq. 39, waypoints), :class:`YawPI`

``import formctl`` stays light: CasADi is imported only when a CasADi
function or backend is asked for.
"""

from . import consensus, fdm, formation, models, paper, references
from .consensus import ConsensusGains, ConsensusRollout, Topology
from .discretization import discretize
from .exceptions import (
    DefinitenessError,
    DimensionError,
    NonFiniteError,
    SolverError,
    TopologyError,
)
from .formation import FormationPattern, HeadingTracker
from .lqt import LQT
from .mpc import CondensedMPC
from .params import QuadrotorParams
from .plan import Plan
from .references import AltitudeCommand, VerticalReference, WaypointReference
from .terminal import terminal_weight
from .yaw import YawPI, YawPISettings

__all__ = [
    "LQT",
    "AltitudeCommand",
    "CondensedMPC",
    "ConsensusGains",
    "ConsensusRollout",
    "DefinitenessError",
    "DimensionError",
    "FormationPattern",
    "HeadingTracker",
    "NonFiniteError",
    "Plan",
    "QuadrotorParams",
    "SolverError",
    "Topology",
    "TopologyError",
    "VerticalReference",
    "WaypointReference",
    "YawPI",
    "YawPISettings",
    "consensus",
    "discretize",
    "fdm",
    "formation",
    "models",
    "paper",
    "references",
    "terminal_weight",
]
__version__ = "0.1.0.dev0"
