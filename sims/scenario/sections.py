"""The sections of a scenario file: one frozen dataclass per TOML table.

Each section's fields are the keys of its table (``docs/scenarios.md``).
Where a section's keys are the settings of a library object, the section
*builds* that object and the object's own validation is the check:
``[controller]`` builds :class:`formctl.MPCSettings`,
:class:`formctl.constraints.HorizontalLimits` and a
:class:`formctl.strategy.ControllerSettings`; ``[leader]`` and ``[followers]``
build :class:`formctl.strategy.Weights`; ``[followers]`` builds the
:class:`formctl.FormationPattern` and :class:`formctl.ConsensusGains`;
``[topology]`` the :class:`formctl.Topology`; ``[timing]`` checks with the
plant's own :func:`sims.plants.integrator.substeps`.  Their errors are re-raised as
:class:`~sims.scenario.ScenarioError` located at the key.  Defaults are the
library's, read from its classes, so each is written once.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from formctl import paper
from formctl.consensus import GAIN_SCALINGS, ConsensusGains, Topology
from formctl.constraints import Constraint, HorizontalLimits
from formctl.fdm import BOUNDARIES, DEFAULT_BOUNDARY, MIN_SAMPLES
from formctl.formation import DEFAULT_SPACING, FormationPattern
from formctl.heading import DEFAULT_TURN_ACCEL
from formctl.leader import DEFAULT_FORMATION_MODE, FORMATION_MODES
from formctl.mpc import MPCSettings
from formctl.params import QuadrotorParams
from formctl.references import (
    DEFAULT_ACCELERATION,
    DEFAULT_ARRIVAL_RADIUS,
    DEFAULT_CLIMB_RATE,
    DEFAULT_MAX_LEAD,
    DEFAULT_SWITCH_RADIUS,
    REFERENCE_MODES,
    AltitudeCommand,
)
from formctl.strategy import DEFAULT_HORIZON, ControllerSettings, Weights
from formctl.yaw import DEFAULT_YAW_RATE

from ..evaluation.verdict import Limits
from ..plants.integrator import DEFAULT_INTEGRATION_STEP, substeps
from .schema import (
    ScenarioError,
    build_from_table,
    check_choice,
    check_flag,
    check_integer,
    check_number,
    check_optional_positive,
    check_positive,
    check_rows,
    check_string,
    check_unused,
    describe_value,
    located,
    located_at_keys,
    set_frozen,
)

__all__ = [
    "DEFAULT_CRUISE_SPEED",
    "DEFAULT_TURN_RADIUS",
    "PATTERNS",
    "TOPOLOGY_KINDS",
    "AltitudeEvent",
    "ControllerSection",
    "FollowersSection",
    "LeaderSection",
    "LimitsSection",
    "Timing",
    "TopologySection",
    "Waypoint",
]

#: Leader cruise speed [m/s] (not in the paper).  The carrot reference at 5 m/s
#: demands ~22-23 deg of tilt at 90 deg corners, close to the 25 deg of Section 8;
#: 4 m/s leaves a margin for the followers, which must catch up.
DEFAULT_CRUISE_SPEED = 4.0
#: Corner radius of the leader's route in the improved formation mode [m] (not in
#: the paper).  The formation turns rigidly with the leader, so a slot rho from the
#: arc's centre needs (v/R)^2 rho of extra acceleration: at 4 m/s and R = 15 m the
#: outer slot of the 5 m triangle (~20 m from the centre) needs 1.4 m/s^2 (~8 deg).
DEFAULT_TURN_RADIUS = 15.0
#: ``followers.pattern``, see :class:`formctl.formation.FormationPattern`.
PATTERNS = ("triangle", "line", "v", "diamond", "custom")
#: ``topology.kind``: Fig. 1b, or every follower hearing only the leader.
TOPOLOGY_KINDS = ("paper", "star")

#: The keys of ``[controller]`` that are settings of the library's objects.
_MPC_KEYS = ("solver", "solver_settings", "fallback", "formulation")
_LIMIT_KEYS = tuple(f.name for f in dataclasses.fields(HorizontalLimits))
_WEIGHT_KEYS = tuple(f.name for f in dataclasses.fields(Weights))
_CONTROLLER_KEYS = ("horizon", "tilt_compensation", "velocity", "yaw_mode", "offset_free")
#: ``controller.input_limit``'s value that derives the bounds from ``plant.rotor_limits``.
ROTOR_INPUT_LIMIT = "rotor"


def _default(cls: type, name: str) -> Any:
    """The library's default of field ``name`` of dataclass ``cls`` (one place)."""
    f: Any = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def _weights(section: Any, defaults: Weights) -> Weights:
    """The section's weight keys as a :class:`formctl.strategy.Weights` (its checks)."""
    with located_at_keys(_WEIGHT_KEYS):
        w = Weights(**{k: getattr(section, k) for k in _WEIGHT_KEYS})
    set_frozen(section, **{k: getattr(w, k) for k in _WEIGHT_KEYS})
    return w


_LEADER = Weights.leader()
_FOLLOWER = Weights.follower()


@dataclass(frozen=True, kw_only=True)
class Timing:
    """``[timing]``: the controller's and the plant's clocks.

    Attributes
    ----------
    control_period : float, default 0.1
        Control period and discretisation step of every model [s]
        (Section 6.1).  Controls are held (ZOH) over each period.
    integration_step : float, default :data:`sims.plants.integrator.DEFAULT_INTEGRATION_STEP`
        Fixed RK4 step of the 6DOF plant [s]; must divide ``control_period``
        into a whole number of steps.
    """

    control_period: float = paper.SAMPLE_TIME
    integration_step: float = DEFAULT_INTEGRATION_STEP

    def __post_init__(self) -> None:
        with located_at_keys(("control_period", "integration_step")):
            period, _ = substeps(self.control_period, self.integration_step)
        set_frozen(self, control_period=period, integration_step=float(self.integration_step))

    @property
    def substeps(self) -> int:
        """RK4 steps per control period."""
        return substeps(self.control_period, self.integration_step)[1]


@dataclass(frozen=True, kw_only=True)
class ControllerSection:
    """``[controller]``: how every vehicle's controllers are built (shared by all).

    The keys are the settings of :class:`formctl.MPCSettings` (``solver``,
    ``solver_settings``, ``fallback``, ``formulation``),
    :class:`formctl.constraints.HorizontalLimits` (``tilt_limit_deg``,
    ``tilt_margin_deg``, ``tilt_soft``, ``max_speed``, ``input_limit``,
    ``input_rate_limit``) and :class:`formctl.strategy.ControllerSettings`
    (``horizon``, ``tilt_compensation``, ``velocity``, ``yaw_mode``,
    ``offset_free``; ``yaw_rate_limit_deg`` in deg/s; ``input_limit =
    "rotor"`` derives the input bounds from ``[plant] rotor_limits``), plus
    the strategies' ``formation_mode``
    (:class:`formctl.leader.LeaderStrategy`) and ``fdm_boundary``
    (:class:`formctl.follower.FollowerStrategy`).  The defaults and meanings
    are theirs; ``docs/scenarios.md`` lists them.
    """

    horizon: int = DEFAULT_HORIZON
    solver: str = _default(MPCSettings, "solver")
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    fallback: str = _default(MPCSettings, "fallback")
    formulation: str = _default(MPCSettings, "formulation")
    formation_mode: str = DEFAULT_FORMATION_MODE
    fdm_boundary: str = DEFAULT_BOUNDARY
    tilt_limit_deg: float | None = None
    tilt_margin_deg: float | None = None
    tilt_soft: bool | None = None
    max_speed: float | None = None
    input_limit: float | str | None = None
    input_rate_limit: float | None = None
    tilt_compensation: bool = _default(ControllerSettings, "tilt_compensation")
    offset_free: bool = _default(ControllerSettings, "offset_free")
    velocity: str = _default(ControllerSettings, "velocity")
    yaw_mode: str = _default(ControllerSettings, "yaw_mode")
    yaw_rate_limit_deg: float | None = None
    _settings: ControllerSettings = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.solver_settings, Mapping):
            raise ScenarioError(
                f"must be a table, got {describe_value(self.solver_settings)}", "solver_settings"
            )
        set_frozen(
            self,
            solver_settings=MappingProxyType(copy.deepcopy(dict(self.solver_settings))),
            formation_mode=check_choice("formation_mode", self.formation_mode, FORMATION_MODES),
        )
        with located_at_keys(_MPC_KEYS):
            mpc = MPCSettings(**{k: getattr(self, k) for k in _MPC_KEYS})
        rotor = self.input_limit == ROTOR_INPUT_LIMIT
        if isinstance(self.input_limit, str) and not rotor:
            raise ScenarioError(
                f'must be a number [m/s^4] or "{ROTOR_INPUT_LIMIT}", '
                f"got {describe_value(self.input_limit)}",
                "input_limit",
            )
        with located_at_keys(_LIMIT_KEYS):
            limits = HorizontalLimits(
                **{k: getattr(self, k) for k in _LIMIT_KEYS if not (rotor and k == "input_limit")}
            )
        rate = DEFAULT_YAW_RATE
        if self.yaw_mode == "course":
            deg = check_optional_positive("yaw_rate_limit_deg", self.yaw_rate_limit_deg)
            set_frozen(self, yaw_rate_limit_deg=deg)
            rate = DEFAULT_YAW_RATE if deg is None else math.radians(deg)
        else:
            check_unused(
                "yaw_rate_limit_deg", self.yaw_rate_limit_deg, "without yaw_mode 'course'"
            )
        with located_at_keys(_CONTROLLER_KEYS):
            settings = ControllerSettings(
                _FOLLOWER,
                horizon=self.horizon,
                mpc=mpc,
                limits=limits,
                tilt_compensation=self.tilt_compensation,
                velocity=self.velocity,
                yaw_mode=self.yaw_mode,
                yaw_rate_limit=rate,
                offset_free=self.offset_free,
            )
        boundary = check_choice("fdm_boundary", self.fdm_boundary, BOUNDARIES)
        need = MIN_SAMPLES[boundary] - 1
        if settings.horizon < need:
            raise ScenarioError(
                f"must be >= {need} with fdm_boundary {boundary!r} (eq. (40) needs "
                f"{need + 1} points of the desired trajectory), got {settings.horizon}",
                "horizon",
            )
        set_frozen(
            self,
            solver_settings=mpc.solver_settings,
            tilt_limit_deg=limits.tilt_limit_deg,
            tilt_margin_deg=limits.tilt_margin_deg,
            max_speed=limits.max_speed,
            input_limit=ROTOR_INPUT_LIMIT if rotor else limits.input_limit,
            input_rate_limit=limits.input_rate_limit,
            _settings=settings,
        )

    @property
    def mpc(self) -> MPCSettings:
        """The horizontal MPCs' solver settings."""
        return self._settings.mpc

    @property
    def limits(self) -> HorizontalLimits:
        """The horizontal MPCs' limits."""
        return self._settings.limits

    @property
    def has_constraints(self) -> bool:
        """True when any limit is set (the analytic backend cannot honour them)."""
        return self.limits.has_constraints or self.input_limit == ROTOR_INPUT_LIMIT

    @property
    def yaw_rate_limit(self) -> float:
        """The course reference's largest rate [rad/s] (default 30 deg/s)."""
        return self._settings.yaw_rate_limit

    def constraints(self, params: QuadrotorParams | None = None) -> tuple[Constraint, ...]:
        """The constraints of the horizontal MPCs (:meth:`HorizontalLimits.constraints`)."""
        return self.limits.constraints(params)

    def settings(
        self, weights: Weights, dt: float, rotor_limits: tuple[float, float] | None = None
    ) -> ControllerSettings:
        """A vehicle's :class:`formctl.strategy.ControllerSettings` with ``weights``.

        ``rotor_limits`` (``[plant]``) bound the commands when ``input_limit``
        is ``"rotor"``; a missing pair is an error located at ``input_limit``.
        """
        if self.input_limit != ROTOR_INPUT_LIMIT:
            return dataclasses.replace(self._settings, weights=weights, dt=dt)
        if rotor_limits is None:
            raise ScenarioError(
                f'is "{ROTOR_INPUT_LIMIT}" but [plant] sets no rotor_limits to derive it from',
                "input_limit",
            )
        return dataclasses.replace(
            self._settings, weights=weights, dt=dt, rotor_limits=rotor_limits
        )


@dataclass(frozen=True, kw_only=True)
class LeaderSection:
    """``[leader]``: the leader's route following, initial state and weights.

    Attributes
    ----------
    cruise_speed : float, default :data:`DEFAULT_CRUISE_SPEED`
        Speed [m/s] of the legs until a waypoint sets another, > 0.
    reference_mode : {"carrot", "setpoint"}, default "carrot"
        See :class:`formctl.references.WaypointReference`.
    switch_radius : float, default 2.0
        ``d2`` [m] (Section 6.2), > 0.
    arrival_radius : float, default 0.5
        ``d1`` [m] (Section 6.2), > 0.
    max_lead : float, default 5.0
        Largest carrot-to-vehicle distance [m], > 0.
    turn_radius : float, optional
        Radius [m] of the arcs that replace the route's corners (carrot mode,
        :class:`formctl.path.Route`), >= 0.  Unset: 0 (the paper's sharp
        corners) with ``formation_mode = "paper"``, :data:`DEFAULT_TURN_RADIUS`
        with ``"improved"``.
    acceleration : float, default :data:`formctl.references.DEFAULT_ACCELERATION`
        Rate [m/s^2] at which the carrot's speed changes along the route
        (starting from rest, between legs, stopping at the last waypoint and
        at reversals), >= 0; 0: the legs' speeds at once.
    default_climb_rate : float, default 1.0
        ``RC_default`` of eq. (39) [m/s], > 0.
    x, y : float, default 0.0
        Initial position [m], NED north and east.
    altitude : float, default 0.0
        Initial altitude [m], up positive (``h = -z``).
    psi : float, default 0.0
        Initial yaw of every vehicle [rad] and initial heading of the
        formation (0 = facing north); the formation then turns toward the
        leader's course at a bounded rate, and the yaw is held here (or
        follows the course, ``controller.yaw_mode``).
    formation_turn_accel : float, default :data:`formctl.heading.DEFAULT_TURN_ACCEL`
        Acceleration [m/s^2] the formation's rotation may ask of its farthest
        slot, > 0 (:class:`formctl.heading.FormationHeading`).
    horizontal_q, horizontal_r, vertical_q, vertical_r, vertical_p
        :class:`formctl.strategy.Weights`, default eqs. (45)-(46).
    """

    cruise_speed: float = DEFAULT_CRUISE_SPEED
    reference_mode: str = "carrot"
    switch_radius: float = DEFAULT_SWITCH_RADIUS
    arrival_radius: float = DEFAULT_ARRIVAL_RADIUS
    max_lead: float = DEFAULT_MAX_LEAD
    turn_radius: float | None = None
    acceleration: float = DEFAULT_ACCELERATION
    default_climb_rate: float = DEFAULT_CLIMB_RATE
    x: float = 0.0
    y: float = 0.0
    altitude: float = 0.0
    psi: float = 0.0
    formation_turn_accel: float = DEFAULT_TURN_ACCEL
    horizontal_q: tuple[float, ...] = _LEADER.horizontal_q
    horizontal_r: tuple[float, ...] = _LEADER.horizontal_r
    vertical_q: tuple[float, ...] = _LEADER.vertical_q
    vertical_r: float = _LEADER.vertical_r
    vertical_p: tuple[float, ...] = _LEADER.vertical_p
    _weights: Weights = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_frozen(
            self,
            cruise_speed=check_positive("cruise_speed", self.cruise_speed),
            reference_mode=check_choice("reference_mode", self.reference_mode, REFERENCE_MODES),
            switch_radius=check_positive("switch_radius", self.switch_radius),
            arrival_radius=check_positive("arrival_radius", self.arrival_radius),
            max_lead=check_positive("max_lead", self.max_lead),
            turn_radius=(
                None
                if self.turn_radius is None
                else check_positive("turn_radius", self.turn_radius, allow_zero=True)
            ),
            acceleration=check_positive("acceleration", self.acceleration, allow_zero=True),
            default_climb_rate=check_positive("default_climb_rate", self.default_climb_rate),
            x=check_number("x", self.x),
            y=check_number("y", self.y),
            altitude=check_number("altitude", self.altitude),
            psi=check_number("psi", self.psi),
            formation_turn_accel=check_positive("formation_turn_accel", self.formation_turn_accel),
        )
        set_frozen(self, _weights=_weights(self, _LEADER))

    @property
    def position(self) -> np.ndarray:
        """Initial ``[x, y, altitude]`` [m] as a new array."""
        return np.array([self.x, self.y, self.altitude])

    @property
    def weights(self) -> Weights:
        """The leader's :class:`formctl.strategy.Weights`."""
        return self._weights

    def horizontal_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, R)`` of the horizontal QP as new arrays (P comes from the DARE)."""
        return self._weights.horizontal()

    def vertical_weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Q, R, P)`` of the vertical LQT as new arrays, ``R`` of shape (1, 1)."""
        return self._weights.vertical()


@dataclass(frozen=True, kw_only=True)
class FollowersSection:
    """``[followers]``: formation pattern, initial positions, consensus gains and weights.

    Attributes
    ----------
    pattern : {"triangle", "line", "v", "diamond", "custom"}, default "triangle"
        Slots of :class:`formctl.FormationPattern`; ``"line"`` is a trail
        behind the leader (``abreast = true``: a rank through the leader).
    spacing : float, optional
        Spacing of the named patterns [m], > 0 (default
        :data:`formctl.formation.DEFAULT_SPACING`); not with ``"custom"``.
    count : int, optional
        Number of followers of ``"line"`` and ``"v"`` (default 3); fixed at 3
        for ``"triangle"`` and ``"diamond"``, ``len(offsets)`` for ``"custom"``
        (if given it must agree).
    abreast : bool, optional
        ``"line"`` only: line abreast instead of a trail (default false).
    offsets : array of [rho_par, rho_perp], optional
        ``"custom"`` only (and required there): slots [m] in the leader's
        velocity frame, eq. (31); ``rho_par`` along the velocity (negative =
        behind), ``rho_perp`` positive to the right.
    initial_positions : array of [x, y, altitude], optional
        Initial positions [m] (NED north, east; altitude up), one row per
        follower.  Default: on their slots about the leader's initial
        position, for the heading ``leader.psi``, at the leader's altitude.
    gains : array of 4 floats, default eq. (47)
        ``(beta_1, beta_2, beta_3, beta_4)`` of eq. (15), >= 0
        (:class:`formctl.ConsensusGains`).
    gain_scaling : {"paper", "normalised"}, default "paper"
        Link weights of eq. (15) (:func:`formctl.consensus.coupling_matrix`).
        A topology whose rollout is unstable is refused when the controllers
        are built.
    horizontal_q, horizontal_r, vertical_q, vertical_r, vertical_p
        :class:`formctl.strategy.Weights`, default eqs. (48)-(49).
    """

    pattern: str = "triangle"
    spacing: float | None = None
    count: int | None = None
    abreast: bool | None = None
    offsets: tuple[tuple[float, ...], ...] | None = None
    initial_positions: tuple[tuple[float, ...], ...] | None = None
    gains: tuple[float, ...] = paper.CONSENSUS_GAINS
    gain_scaling: str = "paper"
    horizontal_q: tuple[float, ...] = _FOLLOWER.horizontal_q
    horizontal_r: tuple[float, ...] = _FOLLOWER.horizontal_r
    vertical_q: tuple[float, ...] = _FOLLOWER.vertical_q
    vertical_r: float = _FOLLOWER.vertical_r
    vertical_p: tuple[float, ...] = _FOLLOWER.vertical_p
    _pattern: FormationPattern = field(init=False, repr=False, compare=False)
    _gains: ConsensusGains = field(init=False, repr=False, compare=False)
    _weights: Weights = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        kind = check_choice("pattern", self.pattern, PATTERNS)
        if self.count is not None:
            set_frozen(self, count=check_integer("count", self.count, 1))
        pattern = self._custom() if kind == "custom" else self._named(kind)
        if self.count is not None and self.count != pattern.n_followers:
            raise ScenarioError(
                f"must be {pattern.n_followers} for pattern {kind!r}, got {self.count}", "count"
            )
        positions = self.initial_positions
        if positions is not None:
            positions = check_rows("initial_positions", positions, 3)
            if len(positions) != pattern.n_followers:
                raise ScenarioError(
                    f"must have {pattern.n_followers} rows (one [x, y, altitude] per "
                    f"follower), got {len(positions)}",
                    "initial_positions",
                )
        if isinstance(self.gains, (list, tuple)) and len(self.gains) != 4:
            raise ScenarioError(f"must be an array of 4 numbers, got {len(self.gains)}", "gains")
        if not isinstance(self.gains, (list, tuple)):
            raise ScenarioError(f"must be an array, got {describe_value(self.gains)}", "gains")
        with located_at_keys((), rename={"beta": "gains"}):
            gains = ConsensusGains(tuple(self.gains))
        set_frozen(
            self,
            initial_positions=positions,
            gains=gains.beta,
            gain_scaling=check_choice("gain_scaling", self.gain_scaling, GAIN_SCALINGS),
            _pattern=pattern,
            _gains=gains,
        )
        set_frozen(self, _weights=_weights(self, _FOLLOWER))

    def _named(self, kind: str) -> FormationPattern:
        check_unused("offsets", self.offsets, f"by pattern {kind!r} (only by 'custom')")
        if kind != "line":
            check_unused("abreast", self.abreast, f"by pattern {kind!r} (only by 'line')")
        spacing = DEFAULT_SPACING
        if self.spacing is not None:
            spacing = check_positive("spacing", self.spacing)
            set_frozen(self, spacing=spacing)
        n = self.count or paper.N_FOLLOWERS
        if kind == "triangle":
            return FormationPattern.triangle(spacing)
        if kind == "diamond":
            return FormationPattern.diamond(spacing)
        if kind == "v":
            return FormationPattern.v_shape(n, spacing)
        abreast = self.abreast is not None and check_flag("abreast", self.abreast)
        return FormationPattern.line(n, spacing, abreast=abreast)

    def _custom(self) -> FormationPattern:
        check_unused("spacing", self.spacing, "by pattern 'custom' (give offsets)")
        check_unused("abreast", self.abreast, "by pattern 'custom' (only by 'line')")
        if self.offsets is None:
            raise ScenarioError("is required with pattern 'custom'", "offsets")
        offsets = check_rows("offsets", self.offsets, 2)
        with located("offsets"):
            pattern = FormationPattern.custom(np.array(offsets, dtype=float).reshape(-1, 2))
        set_frozen(self, offsets=offsets)
        return pattern

    @property
    def n_followers(self) -> int:
        """Number of followers ``N_F`` (from the pattern)."""
        return self._pattern.n_followers

    @property
    def formation_pattern(self) -> FormationPattern:
        """The followers' slots."""
        return self._pattern

    @property
    def weights(self) -> Weights:
        """The followers' :class:`formctl.strategy.Weights`."""
        return self._weights

    def consensus_gains(self) -> ConsensusGains:
        """The gains of eq. (15) as a :class:`formctl.ConsensusGains`."""
        return self._gains

    def horizontal_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, R)`` of the horizontal QP as new arrays (P comes from the DARE)."""
        return self._weights.horizontal()

    def vertical_weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Q, R, P)`` of the vertical LQT as new arrays, ``R`` of shape (1, 1)."""
        return self._weights.vertical()


@dataclass(frozen=True, kw_only=True)
class TopologySection:
    """``[topology]``: the directed network of eq. (15), by name or as a matrix.

    Attributes
    ----------
    kind : {"paper", "star"}, optional
        ``"paper"``: Fig. 1b (three followers; follower 1 hears followers 2
        and 3, they hear follower 1, all hear the leader); ``"star"``: every
        follower hears only the leader.  Default ``"paper"`` unless
        ``adjacency`` is given; not both.
    adjacency : array of arrays of 0/1, optional
        ``adjacency[i][j] = 1`` when node ``i`` receives from node ``j``;
        nodes ``0 .. N_F-1`` are the followers, node ``N_F`` (last) the
        leader (:class:`formctl.Topology`).
    """

    kind: str | None = None
    adjacency: tuple[tuple[int, ...], ...] | None = None
    _graph: Topology | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        if self.kind is not None and self.adjacency is not None:
            raise ScenarioError("must set kind or adjacency, not both")
        if self.kind is not None:
            check_choice("kind", self.kind, TOPOLOGY_KINDS)
        if self.adjacency is None:
            return
        if not isinstance(self.adjacency, (list, tuple)):
            raise ScenarioError(
                f"must be an array, got {describe_value(self.adjacency)}", "adjacency"
            )
        rows = check_rows("adjacency", self.adjacency, len(self.adjacency))
        with located("adjacency"):
            graph = Topology(np.array(rows, dtype=float))
        set_frozen(self, adjacency=tuple(tuple(int(v) for v in row) for row in rows), _graph=graph)

    def build(self, n_followers: int) -> Topology:
        """The :class:`formctl.Topology` for ``n_followers`` followers.

        Raises
        ------
        ScenarioError
            If the kind or matrix does not fit ``n_followers``.
        """
        if self._graph is not None:
            if self._graph.n_followers != n_followers:
                n = n_followers + 1
                raise ScenarioError(
                    f"must be {n} x {n} ({n_followers} followers, then the leader), got "
                    f"{self._graph.n_followers + 1} x {self._graph.n_followers + 1}",
                    "adjacency",
                )
            return self._graph
        if (self.kind or "paper") == "star":
            return Topology.star(n_followers)
        if n_followers != paper.N_FOLLOWERS:
            raise ScenarioError(
                f"'paper' (Fig. 1b) needs {paper.N_FOLLOWERS} followers, the formation has "
                f"{n_followers}; set kind = 'star' or give adjacency",
                "kind",
            )
        return Topology.paper()


@dataclass(frozen=True, kw_only=True)
class LimitsSection:
    """``[limits]``: what a run must hold to be a good run.

    The keys are :class:`sims.evaluation.verdict.Limits`' fields, with its defaults;
    ``max_tilt_deg`` unset takes the controller's ``tilt_limit_deg``
    (:meth:`sims.scenario.Scenario.limits`).
    """

    max_tilt_deg: float | None = None
    min_separation_m: float = _default(Limits, "min_separation_m")
    max_fallback_share: float = _default(Limits, "max_fallback_share")
    max_altitude_rms_m: float = _default(Limits, "max_altitude_rms_m")
    max_track_rms_m: float = _default(Limits, "max_track_rms_m")
    altitude_tolerance_m: float = _default(Limits, "altitude_tolerance_m")
    _limits: Limits = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        keys = tuple(f.name for f in dataclasses.fields(Limits))
        with located_at_keys(keys):
            limits = Limits(**{k: getattr(self, k) for k in keys})
        set_frozen(self, **{k: getattr(limits, k) for k in keys}, _limits=limits)

    def limits(self, tilt_limit_deg: float | None) -> Limits:
        """The run's limits, the tilt limit defaulting to ``tilt_limit_deg``.

        A :class:`sims.evaluation.verdict.Limits`; ``tilt_limit_deg`` is the
        controller's (``None``: none), used where ``max_tilt_deg`` is unset.
        """
        if self.max_tilt_deg is not None or tilt_limit_deg is None:
            return self._limits
        return dataclasses.replace(self._limits, max_tilt_deg=tilt_limit_deg)


@dataclass(frozen=True, kw_only=True)
class AltitudeEvent:
    """What the leader does vertically from a waypoint on: Table 3, cases II-IV.

    Attributes
    ----------
    altitude : float, optional
        Target altitude [m], up positive.
    climb_rate : float, optional
        Climb rate [m/s], up positive, nonzero.  With ``altitude`` (case IV)
        only its magnitude matters: the leader moves toward the target.

    At least one must be given (case I, hold, is what the leader does
    without any event).
    """

    altitude: float | None = None
    climb_rate: float | None = None

    def __post_init__(self) -> None:
        if self.altitude is None and self.climb_rate is None:
            raise ScenarioError(
                "must give altitude and/or climb_rate (Table 3 cases II-IV), got neither"
            )
        altitude = None if self.altitude is None else check_number("altitude", self.altitude)
        rate = None if self.climb_rate is None else check_number("climb_rate", self.climb_rate)
        if rate == 0.0:
            raise ScenarioError(
                "must be nonzero (give only altitude to climb at leader.default_climb_rate), "
                "got 0.0",
                "climb_rate",
            )
        set_frozen(self, altitude=altitude, climb_rate=rate)

    @property
    def command(self) -> AltitudeCommand:
        """The event as a :class:`formctl.AltitudeCommand`."""
        return AltitudeCommand(target=self.altitude, rate=self.climb_rate)


@dataclass(frozen=True)
class Waypoint:
    """``[[waypoints]]``: one waypoint of the leader's route.

    Attributes
    ----------
    x, y : float
        Position [m], NED north and east.
    speed : float, optional
        Cruise speed [m/s] > 0 of the leg that starts here and of the legs
        after it, until a later waypoint sets another.  Not on the last
        waypoint (no leg starts there).
    altitude_event : AltitudeEvent, optional
        Vertical command taking effect when the leader passes this waypoint.
    label : str, default ""
        A name for plots and reports (e.g. ``"WP5"``).

    Examples
    --------
    >>> Waypoint(10.0, 0.0, speed=3.0).speed
    3.0
    """

    x: float
    y: float
    speed: float | None = None
    altitude_event: AltitudeEvent | None = None
    label: str = ""

    def __post_init__(self) -> None:
        event = self.altitude_event
        if event is not None:
            with located("altitude_event"):
                event = build_from_table(AltitudeEvent, event)
        set_frozen(
            self,
            x=check_number("x", self.x),
            y=check_number("y", self.y),
            speed=check_optional_positive("speed", self.speed),
            altitude_event=event,
            label=check_string("label", self.label),
        )
