"""The scenario document: a mission and every setting of a closed-loop run.

:class:`Scenario` is the top level of a scenario file (``name``,
``description``, ``seed``, ``duration``, ``hold_time``) holding one section
of :mod:`sims.scenario.sections` (and :mod:`~sims.scenario.vehicles`,
:mod:`~sims.scenario.faults`) per table and the ``[[waypoints]]``
(:mod:`~sims.scenario.route`).  It builds what a run needs (the
controllers' settings, the pattern, the graph, the initial states) when it
is constructed, so an invalid scenario never reaches the runner.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import tomli_w

from formctl.consensus import ConsensusGains, Topology
from formctl.formation import COINCIDENCE_TOL, FormationPattern, formation_offsets
from formctl.references import AltitudeCommand
from formctl.stale import StaleMessages
from formctl.strategy import ControllerSettings

from ..environment.sensors import SensorSettings
from ..environment.wind import WindSettings
from ..evaluation.verdict import Limits
from ..network.channels import Channel
from ..plants.airframe import PlantSettings
from .faults import NetworkSection
from .route import Waypoint
from .schema import (
    ScenarioError,
    build_from_table,
    check_integer,
    check_positive,
    check_string,
    describe_value,
    located,
    located_at_keys,
    schema_of,
    set_frozen,
    to_plain,
)
from .sections import ControllerSection, LimitsSection, Timing, TopologySection
from .vehicles import FollowersSection, LeaderSection

__all__ = ["DEFAULT_HOLD_TIME", "Scenario"]

#: Simulated time kept after the leader reaches the last waypoint [s].
DEFAULT_HOLD_TIME = 5.0


_SECTIONS: dict[str, type] = {
    "timing": Timing,
    "controller": ControllerSection,
    "leader": LeaderSection,
    "followers": FollowersSection,
    "topology": TopologySection,
    "limits": LimitsSection,
    "network": NetworkSection,
    "plant": PlantSettings,
    "wind": WindSettings,
    "sensors": SensorSettings,
}


def _section(key: str, cls: type, table: Any) -> Any:
    """``table`` built as section ``cls``; a library class's ``"<key>.x ..."`` errors lose the key.

    (:mod:`sims.environment.wind` names its fields ``wind.mean`` etc.; :func:`located_at_keys` then
    locates the error at the field.)
    """
    try:
        return build_from_table(cls, table)
    except ScenarioError:
        raise
    except (TypeError, ValueError) as exc:
        text = str(exc)
        if text.startswith(key + "."):
            raise type(exc)(text[len(key) + 1 :]) from exc
        raise


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A mission and every setting of a closed-loop run (schema: ``docs/scenarios.md``).

    Every section may be given as its dataclass or as a table (a mapping of
    its keys), and defaults to its defaults.

    Parameters
    ----------
    name : str
        Scenario name (a file's stem if the file has none).
    description : str, default ""
        One line for humans.
    seed : int, default 0
        Seed of every random draw of the run, >= 0.
    duration : float
        Largest simulated time [s], > 0 and >= one control period.
    hold_time : float, default :data:`DEFAULT_HOLD_TIME`
        Time [s] simulated after the leader reaches the last waypoint, >= 0.
    timing : Timing or mapping, optional
        ``[timing]``: control period and integration step.
    controller : ControllerSection or mapping, optional
        ``[controller]``: how every vehicle's controllers are built.
    leader : LeaderSection or mapping, optional
        ``[leader]``: route following, initial state, weights.
    followers : FollowersSection or mapping, optional
        ``[followers]``: pattern, initial positions, consensus gains, weights.
    topology : TopologySection or mapping, optional
        ``[topology]``: the communication graph at the start.
    limits : LimitsSection or mapping, optional
        ``[limits]``: what a run must hold to be a good run.
    network : NetworkSection or mapping, optional
        ``[network]``: faults of the network and stale-message handling.
    plant : sims.plants.airframe.PlantSettings or mapping, optional
        ``[plant]``: the flown vehicle; default the design model.
    wind : sims.environment.wind.WindSettings or mapping, optional
        ``[wind]``; default calm air.
    sensors : sims.environment.sensors.SensorSettings or mapping, optional
        ``[sensors]``: what the controllers see; default exact states.
    waypoints : sequence of Waypoint or of mappings
        ``[[waypoints]]``: the leader's route, >= 1 waypoint; consecutive
        waypoints differ.
    source : str, default ""
        Where the scenario came from (for messages); not part of the schema.

    Raises
    ------
    ScenarioError
        On an unknown key or a bad value, naming its location.
    """

    # Keyword-only, so the order is free: it is the order of to_dict() and to_toml().
    name: str
    description: str = ""
    seed: int = 0
    duration: float
    hold_time: float = DEFAULT_HOLD_TIME
    timing: Timing = field(default_factory=Timing)
    controller: ControllerSection = field(default_factory=ControllerSection)
    leader: LeaderSection = field(default_factory=LeaderSection)
    followers: FollowersSection = field(default_factory=FollowersSection)
    topology: TopologySection = field(default_factory=TopologySection)
    limits: LimitsSection = field(default_factory=LimitsSection)
    network: NetworkSection = field(default_factory=NetworkSection)
    plant: PlantSettings = field(default_factory=PlantSettings)
    wind: WindSettings = field(default_factory=WindSettings)
    sensors: SensorSettings = field(default_factory=SensorSettings)
    waypoints: tuple[Waypoint, ...]
    source: str = field(default="", compare=False, repr=False, metadata={"internal": True})
    _graph: Topology = field(init=False, repr=False, compare=False)
    _initial: np.ndarray = field(init=False, repr=False, compare=False)
    _leader_settings: ControllerSettings = field(init=False, repr=False, compare=False)
    _follower_settings: ControllerSettings = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_frozen(
            self,
            name=check_string("name", self.name, nonempty=True),
            description=check_string("description", self.description),
            seed=check_integer("seed", self.seed, 0),
            duration=check_positive("duration", self.duration),
            hold_time=check_positive("hold_time", self.hold_time, allow_zero=True),
        )
        for key, cls in _SECTIONS.items():
            with located(key), located_at_keys(schema_of(cls)):
                set_frozen(self, **{key: _section(key, cls, getattr(self, key))})
        if self.duration < self.timing.control_period:
            raise ScenarioError(
                f"must be >= timing.control_period ({self.timing.control_period:g} s), "
                f"got {self.duration:g}",
                "duration",
            )
        set_frozen(self, waypoints=self._route())
        with located("topology"):
            graph = self.topology.build(self.followers.n_followers)
        dt = self.timing.control_period
        with located("network"):
            self.network.check(self.followers.n_followers, dt)
        set_frozen(
            self,
            _graph=graph,
            _initial=self._start(),
        )
        if not self.wind.is_calm and self.plant.model == "rotorpy" and not self.plant.aero:
            raise ScenarioError(
                "has no effect with plant.aero = false: the wind acts on RotorPy's "
                "vehicles through its aerodynamics",
                "wind",
            )
        if not self.wind.is_calm and self.plant.model == "formctl" and not any(self.plant.drag):
            raise ScenarioError(
                "has no effect without drag: the wind acts on the vehicles through "
                "[plant] drag; set plant.drag, e.g. [0.1, 0.1, 0.2] N s/m",
                "wind",
            )
        rotor = self.plant.rotor_limits
        with located("controller"):
            lead = self.controller.settings(self.leader.weights, dt, rotor)
            follow = self.controller.settings(self.followers.weights, dt, rotor)
        set_frozen(self, _leader_settings=lead, _follower_settings=follow)

    def _route(self) -> tuple[Waypoint, ...]:
        if not isinstance(self.waypoints, (list, tuple)):
            raise ScenarioError(
                "must be an array of tables ([[waypoints]]), got "
                f"{describe_value(self.waypoints)}",
                "waypoints",
            )
        if not self.waypoints:
            raise ScenarioError("must hold at least one waypoint, got none", "waypoints")
        route = []
        for i, wp in enumerate(self.waypoints):
            with located(f"waypoints[{i}]"):
                route.append(build_from_table(Waypoint, wp))
        for i in range(1, len(route)):
            gap = math.hypot(route[i].x - route[i - 1].x, route[i].y - route[i - 1].y)
            if gap < COINCIDENCE_TOL:
                raise ScenarioError(
                    f"must differ from waypoints[{i - 1}] (a leg needs a direction), "
                    f"got {gap:.3g} m apart",
                    f"waypoints[{i}]",
                )
        if route[-1].speed is not None:
            raise ScenarioError(
                "is not used on the last waypoint (no leg starts there); remove it",
                f"waypoints[{len(route) - 1}].speed",
            )
        return tuple(route)

    def _start(self) -> np.ndarray:
        """Initial ``[x, y, altitude]`` of every vehicle, leader first; distinct points."""
        f = self.followers
        lead = self.leader.position
        if f.initial_positions is None:
            xy = lead[:2] + formation_offsets(f.formation_pattern, self.leader.psi)
            follow = np.column_stack([xy, np.full(len(xy), lead[2])])
        else:
            follow = np.array(f.initial_positions, dtype=float)
        points = np.vstack([lead, follow])
        with np.errstate(over="ignore"):  # positions near 1e154 square to inf: far apart
            gaps = np.linalg.norm(points[:, None] - points[None, :], axis=-1)
        gaps[np.tril_indices(len(points))] = np.inf
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[i, j] < COINCIDENCE_TOL:
            who = "the leader" if i == 0 else f"follower {i}"
            raise ScenarioError(
                f"puts follower {j} and {who} {gaps[i, j]:.3g} m apart; every vehicle must "
                "start at its own point",
                "followers.initial_positions",
            )
        points.setflags(write=False)
        return points

    # --- construction ------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "") -> Scenario:
        """A scenario from a parsed TOML document (nested dicts and lists).

        Parameters
        ----------
        data : mapping
            The document; see ``docs/scenarios.md``.
        source : str, default ""
            Where it came from, prefixed to error messages.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            On an unknown key or a bad value.
        """
        try:
            return build_from_table(cls, data, source=source)
        except ScenarioError as exc:
            raise exc.from_source(source) from None

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain TOML-ready data; ``from_dict`` of it equals ``self``.

        Returns
        -------
        dict
            Tables as dicts, arrays as lists; unset optional keys are left
            out (TOML has no null).
        """
        return to_plain(self)

    def to_toml(self) -> str:
        """The scenario as a TOML document that :func:`load_scenario` reads back equal.

        Returns
        -------
        str
            Written by ``tomli-w``, as :func:`sims.scenario.dumps` does.
        """
        return tomli_w.dumps(self.to_dict())

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with top-level keys or section keys replaced, re-validated.

        A mapping given for a section is merged into it (one level: a table
        value such as ``solver_settings`` replaces the old one); a ``None``
        value removes the key (back to its default).  Anything else replaces
        the top-level key.

        Parameters
        ----------
        **overrides : object
            Top-level key (``seed``) or section name (``controller``) to its
            new value or to a mapping of the section's keys.

        Returns
        -------
        Scenario
            A new scenario; its ``source`` ends in ``" (overrides)"``.

        Raises
        ------
        ScenarioError
            If the result is invalid, located as in a file.

        Examples
        --------
        >>> from sims.scenario import load_scenario
        >>> s = load_scenario("hover").with_overrides(seed=7, controller={"solver": "osqp"})
        >>> s.seed, s.controller.solver
        (7, 'osqp')
        """
        data = self.to_dict()
        for key, value in overrides.items():
            if isinstance(value, Mapping) and isinstance(data.get(key), dict):
                merged = {**data[key], **value}
                data[key] = {k: v for k, v in merged.items() if v is not None}
            elif value is None:
                data.pop(key, None)
            else:
                data[key] = value
        source = self.source or self.name
        if not source.endswith(" (overrides)"):
            source += " (overrides)"
        return Scenario.from_dict(data, source=source)

    # --- what the runner needs ---------------------------------------------------------

    @property
    def n_followers(self) -> int:
        """Number of followers ``N_F``."""
        return self.followers.n_followers

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        """``("leader", "follower1", ...)``, leader first as in the run's log."""
        return ("leader", *(f"follower{i}" for i in range(1, self.n_followers + 1)))

    def waypoint_array(self) -> np.ndarray:
        """The route, north and east of every waypoint.

        Returns
        -------
        numpy.ndarray, shape (W, 2)
            ``[x, y]`` [m] of the ``W`` waypoints, a new array.
        """
        return np.array([[wp.x, wp.y] for wp in self.waypoints])

    def leg_speeds(self) -> np.ndarray:
        """Cruise speed [m/s] of each leg, shape (W,); leg ``i`` *ends* at waypoint ``i``.

        Leg 0 starts at the leader's initial position at ``leader.cruise_speed``;
        a waypoint's ``speed`` applies from the leg that starts there on.

        Returns
        -------
        numpy.ndarray, shape (W,)
            The ``cruise_speed`` of :class:`formctl.WaypointReference` [m/s].
        """
        speeds = np.empty(len(self.waypoints))
        current = self.leader.cruise_speed
        for i, wp in enumerate(self.waypoints):
            speeds[i] = current
            if wp.speed is not None:
                current = wp.speed
        return speeds

    def altitude_events(self) -> dict[int, AltitudeCommand]:
        """The altitude commands of the route (Table 3).

        Returns
        -------
        dict of int to formctl.AltitudeCommand
            Waypoint index (0-based) to its command, for the waypoints that
            carry an altitude event.
        """
        return {
            i: wp.altitude_event.command
            for i, wp in enumerate(self.waypoints)
            if wp.altitude_event is not None
        }

    def formation_pattern(self) -> FormationPattern:
        """The followers' slots, eq. (31).

        Returns
        -------
        formctl.FormationPattern
        """
        return self.followers.formation_pattern

    def graph(self) -> Topology:
        """The communication graph of eq. (15) at the start.

        Returns
        -------
        formctl.Topology
            Validated against the formation.
        """
        return self._graph

    def graphs(self) -> tuple[Topology, ...]:
        """Every graph of the run.

        Returns
        -------
        tuple of formctl.Topology
            The start graph, then the graph of each ``[[network.switches]]``
            entry, in order.
        """
        return (self._graph, *(s.build(self.n_followers) for s in self.network.switches))

    def channel(self, rng: np.random.Generator) -> Channel:
        """The run's network (``[network]``).

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the channel's loss and latency draws.

        Returns
        -------
        sims.network.channels.Channel
        """
        return self.network.channel(self.timing.control_period, self.n_followers, rng)

    def stale_messages(self) -> StaleMessages:
        """How the followers treat aged and missing messages (``[network]``).

        Returns
        -------
        formctl.stale.StaleMessages
        """
        return self.network.stale

    def consensus_gains(self) -> ConsensusGains:
        """The followers' consensus gains, eq. (47) by default.

        Returns
        -------
        formctl.ConsensusGains
        """
        return self.followers.consensus_gains()

    def leader_settings(self) -> ControllerSettings:
        """The leader's controller settings.

        Returns
        -------
        formctl.strategy.ControllerSettings
            From ``[controller]``, the weights of ``[leader]``,
            ``timing.control_period`` and ``[plant] rotor_limits``; built once,
            when the scenario is.
        """
        return self._leader_settings

    def follower_settings(self) -> ControllerSettings:
        """The followers' controller settings, shared by every follower.

        Returns
        -------
        formctl.strategy.ControllerSettings
            From ``[controller]``, the weights of ``[followers]``,
            ``timing.control_period`` and ``[plant] rotor_limits``; built once,
            when the scenario is.
        """
        return self._follower_settings

    def verdict_limits(self) -> Limits:
        """What a run of this scenario must hold.

        Returns
        -------
        sims.evaluation.verdict.Limits
            ``[limits]``, the tilt limit defaulting to ``controller.tilt_limit_deg``.
        """
        return self.limits.limits(self.controller.tilt_limit_deg)

    def rng(self, stream: str | None = None) -> np.random.Generator:
        """A new generator seeded with ``seed``: every random draw of a run comes from one.

        ``stream`` names an independent stream of the same seed (``"wind"``,
        ``"sensors"``); ``None`` is the network's, the seed itself.  Separate
        streams keep one source's draws unchanged when another is switched on.

        Parameters
        ----------
        stream : str, optional
            Name of the stream.

        Returns
        -------
        numpy.random.Generator
        """
        if stream is None:
            return np.random.default_rng(self.seed)
        return np.random.default_rng([self.seed, *stream.encode()])

    def initial_positions(self) -> np.ndarray:
        """Where every vehicle starts.

        Returns
        -------
        numpy.ndarray, shape (V, 3)
            Initial ``[x, y, altitude]`` [m] (NED north, east; altitude up) of
            the ``V`` vehicles, leader first; a new array.
        """
        return self._initial.copy()

    def initial_states(self) -> np.ndarray:
        """Initial 12-states ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]``, shape (V, 12).

        Every vehicle starts at rest, level, at yaw ``leader.psi``, with ``z = -altitude``.

        Returns
        -------
        numpy.ndarray, shape (V, 12)
            Positions [m], velocities [m/s], angles [rad], rates [rad/s] of the
            ``V`` vehicles, leader first; a new array.
        """
        x = np.zeros((self._initial.shape[0], 12))
        x[:, 0:2] = self._initial[:, 0:2]
        x[:, 2] = -self._initial[:, 2]
        x[:, 8] = self.leader.psi
        return x
