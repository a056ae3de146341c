"""The vehicles' sections of a scenario: ``[leader]`` and ``[followers]``.

``[leader]`` holds the leader's route following, its initial state and its
weights; ``[followers]`` the formation pattern, the followers' initial
positions, the consensus gains and their weights.  Both build
:class:`formctl.strategy.Weights` (its checks are theirs), ``[followers]``
also the :class:`formctl.FormationPattern` and :class:`formctl.ConsensusGains`;
errors are located at the key (:mod:`sims.scenario.schema`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formctl import paper
from formctl.consensus import GAIN_SCALINGS, ConsensusGains
from formctl.formation import DEFAULT_SPACING, FormationPattern
from formctl.heading import DEFAULT_TURN_ACCEL
from formctl.references import (
    DEFAULT_ACCELERATION,
    DEFAULT_ARRIVAL_RADIUS,
    DEFAULT_CLIMB_RATE,
    DEFAULT_MAX_LEAD,
    DEFAULT_SWITCH_RADIUS,
    REFERENCE_MODES,
)
from formctl.strategy import Weights

from .schema import (
    ScenarioError,
    check_choice,
    check_flag,
    check_integer,
    check_number,
    check_positive,
    check_rows,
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
    "FollowersSection",
    "LeaderSection",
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

#: The keys of ``[leader]`` and ``[followers]`` that are :class:`formctl.strategy.Weights`.
_WEIGHT_KEYS = tuple(f.name for f in dataclasses.fields(Weights))


def _weights(section: Any, defaults: Weights) -> Weights:
    """The section's weight keys as a :class:`formctl.strategy.Weights` (its checks)."""
    with located_at_keys(_WEIGHT_KEYS):
        w = Weights(**{k: getattr(section, k) for k in _WEIGHT_KEYS})
    set_frozen(section, **{k: getattr(w, k) for k in _WEIGHT_KEYS})
    return w


_LEADER = Weights.leader()
_FOLLOWER = Weights.follower()


@dataclass(frozen=True, kw_only=True)
class LeaderSection:
    """``[leader]``: the leader's route following, initial state and weights.

    Parameters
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
    horizontal_q : array of 8 floats, default eq. (45)
        Diagonal of Q on the normalised horizontal state (eq. 43), >= 0.
    horizontal_r : array of 2 floats, default eq. (45)
        Diagonal of R on ``[M~theta, M~phi]``, > 0.
    vertical_q : array of 2 floats, default eq. (46)
        Diagonal of Q on ``[h, w]``, >= 0.
    vertical_r : float, default eq. (46)
        R on the thrust deviation ``dT`` [1/N^2], > 0.
    vertical_p : array of 2 floats, default eq. (46)
        Diagonal of the terminal weight P on ``[h, w]``, >= 0.

    Raises
    ------
    ScenarioError
        On a bad value, located at its key (the weights' checks are
        :class:`formctl.strategy.Weights`').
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


@dataclass(frozen=True, kw_only=True)
class FollowersSection:
    """``[followers]``: formation pattern, initial positions, consensus gains and weights.

    Parameters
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
    horizontal_q : array of 8 floats, default eq. (48)
        Diagonal of Q on the normalised horizontal state (eq. 43), >= 0.
    horizontal_r : array of 2 floats, default eq. (48)
        Diagonal of R on ``[M~theta, M~phi]``, > 0.
    vertical_q : array of 2 floats, default eq. (49)
        Diagonal of Q on ``[h, w]``, >= 0.
    vertical_r : float, default eq. (49)
        R on the thrust deviation ``dT`` [1/N^2], > 0.
    vertical_p : array of 2 floats, default eq. (49)
        Diagonal of the terminal weight P on ``[h, w]``, >= 0.

    Raises
    ------
    ScenarioError
        On a bad value or a key that does not apply to the pattern, located
        at its key.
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
        """The gains of eq. (15).

        Returns
        -------
        formctl.ConsensusGains
            ``beta_1 .. beta_4`` (``gains``).
        """
        return self._gains
