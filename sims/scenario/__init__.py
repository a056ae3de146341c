"""Scenarios: a mission and every setting of a closed-loop run, read from a TOML file.

A scenario is a tree of frozen dataclasses, validated on construction:

* :class:`Scenario` (top level: ``name``, ``description``, ``seed``, ``duration``,
  ``hold_time``) holding
* :class:`Timing` (``[timing]``), :class:`ControllerSection` (``[controller]``),
  :class:`LeaderSection` (``[leader]``), :class:`FollowersSection`
  (``[followers]``), :class:`TopologySection` (``[topology]``),
  :class:`LimitsSection` (``[limits]``), :class:`NetworkSection`
  (``[network]``, :mod:`~sims.scenario.faults`) and a tuple of
  :class:`Waypoint` (``[[waypoints]]``, each with an optional
  :class:`AltitudeEvent`).

The package has one module per job: :mod:`~sims.scenario.schema` (the engine:
errors, tables to dataclasses and back), :mod:`~sims.scenario.sections` (the
run's tables: timing, controller, topology, limits),
:mod:`~sims.scenario.vehicles` (``[leader]``, ``[followers]``),
:mod:`~sims.scenario.route` (``[[waypoints]]``),
:mod:`~sims.scenario.faults` (the network's faults),
:mod:`~sims.scenario.document` (the scenario) and
:mod:`~sims.scenario.files` (reading and writing files).  The schema, with
every key's type, unit, default and source, is in ``docs/scenarios.md``.
Unknown keys and bad values raise :class:`ScenarioError`, whose message says
what is wrong and where, e.g.
``comprehensive.toml: waypoints[3].speed must be > 0, got -1.0``.  Indices in
locations are 0-based (``waypoints[3]`` is the paper's WP4).

The solver name is *not* checked against the installed backends: which
backends exist depends on the machine (CasADi, DAQP are optional), so a
scenario file must load everywhere; the runner checks it when it builds the
MPCs.

Examples
--------
>>> s = load_scenario("straight")
>>> s.n_followers, s.waypoint_array().tolist()
(3, [[100.0, 0.0]])
>>> s.with_overrides(controller={"horizon": 30}).controller.horizon
30
"""

from formctl.leader import FORMATION_MODES
from formctl.references import REFERENCE_MODES
from formctl.strategy import DEFAULT_HORIZON

from ..plants.integrator import DEFAULT_INTEGRATION_STEP
from .document import DEFAULT_HOLD_TIME, Scenario
from .faults import NetworkLink, NetworkOutage, NetworkSection, TopologySwitch
from .files import available_scenarios, dumps, load_scenario
from .route import AltitudeEvent, Waypoint
from .schema import ScenarioError
from .sections import TOPOLOGY_KINDS, ControllerSection, LimitsSection, Timing, TopologySection
from .vehicles import (
    DEFAULT_CRUISE_SPEED,
    DEFAULT_TURN_RADIUS,
    PATTERNS,
    FollowersSection,
    LeaderSection,
)

__all__ = [
    "DEFAULT_CRUISE_SPEED",
    "DEFAULT_HOLD_TIME",
    "DEFAULT_HORIZON",
    "DEFAULT_INTEGRATION_STEP",
    "DEFAULT_TURN_RADIUS",
    "FORMATION_MODES",
    "PATTERNS",
    "REFERENCE_MODES",
    "TOPOLOGY_KINDS",
    "AltitudeEvent",
    "ControllerSection",
    "FollowersSection",
    "LeaderSection",
    "LimitsSection",
    "NetworkLink",
    "NetworkOutage",
    "NetworkSection",
    "Scenario",
    "ScenarioError",
    "Timing",
    "TopologySection",
    "TopologySwitch",
    "Waypoint",
    "available_scenarios",
    "dumps",
    "load_scenario",
]
