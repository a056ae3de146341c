"""Scenarios: a mission and every setting of a closed-loop run, read from a TOML file.

A scenario is a tree of frozen dataclasses, validated on construction:

* :class:`Scenario` (top level: ``name``, ``description``, ``seed``, ``duration``,
  ``hold_time``) holding
* :class:`Timing` (``[timing]``), :class:`ControllerSettings` (``[controller]``),
  :class:`LeaderSettings` (``[leader]``), :class:`FollowerSettings`
  (``[followers]``), :class:`TopologySettings` (``[topology]``) and a tuple of
  :class:`Waypoint` (``[[waypoints]]``, each with an optional
  :class:`AltitudeEvent`).

The schema, with every key's type, unit, default and source, is in
``docs/scenarios.md``.  Unknown keys and bad values raise
:class:`ScenarioError`, whose message says what is wrong and where, e.g.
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

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import numbers
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import MISSING, dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from formctl import paper
from formctl.consensus import GAIN_SCALINGS, ConsensusGains, Topology
from formctl.constraints import Constraint, InputBox, InputRateBox, speed_limit, tilt_limit
from formctl.fdm import BOUNDARIES, MIN_SAMPLES
from formctl.formation import COINCIDENCE_TOL, FormationPattern, formation_offsets
from formctl.heading import DEFAULT_TURN_ACCEL
from formctl.measurement import VELOCITY_FRAMES
from formctl.mpc import FALLBACKS, FORMULATIONS
from formctl.params import QuadrotorParams
from formctl.references import (
    DEFAULT_ACCELERATION,
    DEFAULT_ARRIVAL_RADIUS,
    DEFAULT_CLIMB_RATE,
    DEFAULT_MAX_LEAD,
    DEFAULT_SWITCH_RADIUS,
    AltitudeCommand,
)
from formctl.yaw import DEFAULT_YAW_RATE, YAW_MODES
from solvers.validation import as_positive_int, as_positive_scalar

__all__ = [
    "DEFAULT_CRUISE_SPEED",
    "DEFAULT_HOLD_TIME",
    "DEFAULT_HORIZON",
    "DEFAULT_INTEGRATION_STEP",
    "DEFAULT_SPACING",
    "DEFAULT_TURN_RADIUS",
    "FORMATION_MODES",
    "PATTERNS",
    "REFERENCE_MODES",
    "TOPOLOGY_KINDS",
    "AltitudeEvent",
    "ControllerSettings",
    "FollowerSettings",
    "LeaderSettings",
    "Scenario",
    "ScenarioError",
    "Timing",
    "TopologySettings",
    "Waypoint",
    "available_scenarios",
    "load_scenario",
]

#: MPC horizon [steps].  The paper gives none.  20 steps = 2 s at 0.1 s: about
#: the settling time of the eq. (45) closed loop, so the preview covers a whole
#: corner transient, and the condensed QP stays at 40 variables.  With the DARE
#: terminal weight the unconstrained MPC equals the LQR for any horizon in
#: regulation, so the horizon only sets how far ahead a reference is seen.
DEFAULT_HORIZON = 20
#: RK4 step of the plant [s]: 10 steps per 0.1 s control period; the fastest
#: closed-loop mode (yaw inner loop, ~5 rad/s) is then resolved ~100 times over.
DEFAULT_INTEGRATION_STEP = 0.01
#: Leader cruise speed [m/s] (not in the paper).  The carrot reference at 5 m/s
#: demands ~22-23 deg of tilt at starts and 90 deg corners, close to the 25 deg
#: of Section 8; 4 m/s leaves a margin for the followers, which must catch up.
DEFAULT_CRUISE_SPEED = 4.0
#: Corner radius of the leader's route in the improved formation mode [m] (not in
#: the paper).  The formation turns rigidly with the leader, so a slot rho from the
#: arc's centre needs (v/R)^2 rho of extra acceleration: at 4 m/s and R = 15 m the
#: outer slot of the 5 m triangle (~20 m from the centre) needs 1.4 m/s^2 (~8 deg).
DEFAULT_TURN_RADIUS = 15.0
#: Simulated time kept after the leader reaches the last waypoint [s].
DEFAULT_HOLD_TIME = 5.0
#: Formation spacing [m] (not in the paper), as :meth:`FormationPattern.triangle`.
DEFAULT_SPACING = 5.0

#: ``controller.formation_mode``: the paper's heading of eqs. (30)-(36) taken
#: from the leader's current velocity, or the improved mode of the runner.
FORMATION_MODES = ("paper", "improved")
#: ``leader.reference_mode``, see :class:`formctl.references.WaypointReference`.
REFERENCE_MODES = ("carrot", "setpoint")
#: ``followers.pattern``, see :class:`formctl.formation.FormationPattern`.
PATTERNS = ("triangle", "line", "v", "diamond", "custom")
#: ``topology.kind``: Fig. 1b, or every follower hearing only the leader.
TOPOLOGY_KINDS = ("paper", "star")

#: Largest admissible tilt limit [deg]: at 90 deg the vehicle has no lift.
_MAX_TILT_DEG = 90.0
#: Relative tolerance of "integration_step divides control_period".
_DIVIDE_RTOL = 1e-9

_SCENARIO_DIR = "scenarios"
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


# --- errors ------------------------------------------------------------------------------


class ScenarioError(ValueError):
    """A scenario key is unknown or a value is bad; the message says what and where.

    ``str(error)`` is ``"<source>: <location> <problem>"``, e.g.
    ``"comprehensive.toml: waypoints[3].speed must be > 0, got -1.0"``;
    ``source`` is empty for scenarios built in Python.

    Attributes
    ----------
    problem : str
        What is wrong (``"must be > 0, got -1.0"``).
    location : str
        Where, as a dotted path with 0-based indices (``"waypoints[3].speed"``).
    source : str
        The file (or ``"<name> (overrides)"``) the scenario came from.
    """

    def __init__(self, problem: str, location: str = "", source: str = "") -> None:
        self.problem = problem
        self.location = location
        self.source = source
        text = f"{location} {problem}" if location else problem
        super().__init__(f"{source}: {text}" if source else text)

    def within(self, prefix: str) -> ScenarioError:
        """The same error, located inside ``prefix`` (a key or an index ``[i]``)."""
        if not self.location:
            location = prefix
        elif not prefix or self.location.startswith("["):
            location = prefix + self.location
        else:
            location = f"{prefix}.{self.location}"
        return ScenarioError(self.problem, location, self.source)

    def from_source(self, source: str) -> ScenarioError:
        """The same error, attributed to ``source`` unless it already has one."""
        return ScenarioError(self.problem, self.location, self.source or source)


@contextmanager
def _at(location: str) -> Iterator[None]:
    """Report every error raised inside as located at ``location``."""
    try:
        yield
    except ScenarioError as exc:
        raise exc.within(location) from None
    except (TypeError, ValueError) as exc:
        raise _problem(location, exc) from exc


def _problem(name: str, exc: Exception) -> ScenarioError:
    """A validator's message ``"<name> must ..."`` as a problem located at ``name``."""
    text = str(exc)
    head = name.rsplit(".", 1)[-1] + " "
    if text.startswith(head):
        return ScenarioError(text[len(head) :], name)
    return ScenarioError(f"is invalid: {text}", name)


def _describe(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return f"an array of {len(value)} item{'' if len(value) == 1 else 's'}"
    if isinstance(value, Mapping):
        return "a table"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


# --- leaf checks: each raises ScenarioError located at `name` ----------------------------


def _leaf(name: str, check: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return check(name, *args, **kwargs)
    except (TypeError, ValueError) as exc:
        raise _problem(name, exc) from None


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ScenarioError(f"must be a real number, got {_describe(value)}", name)
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"must be finite, got {x}", name)
    return x


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    return _leaf(name, as_positive_scalar, value, allow_zero=allow_zero)


def _optional_positive(name: str, value: Any) -> float | None:
    return None if value is None else _positive(name, value)


def _integer(name: str, value: Any, minimum: int) -> int:
    return _leaf(name, as_positive_int, value, minimum)


def _choice(name: str, value: Any, options: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in options:
        listed = ", ".join(repr(o) for o in options)
        raise ScenarioError(f"must be one of {listed}, got {_describe(value)}", name)
    return value


def _flag(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"must be true or false, got {_describe(value)}", name)
    return value


def _string(name: str, value: Any, *, nonempty: bool = False) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"must be a string, got {_describe(value)}", name)
    if nonempty and not value.strip():
        raise ScenarioError("must be a non-empty string, got ''", name)
    return value


def _array(name: str, value: Any, length: int | None = None) -> Sequence[Any]:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"must be an array, got {_describe(value)}", name)
    if length is not None and len(value) != length:
        raise ScenarioError(f"must be an array of {length} numbers, got {len(value)}", name)
    return value


def _diagonal(name: str, value: Any, n: int, *, allow_zero: bool) -> tuple[float, ...]:
    """A weight diagonal: ``n`` entries > 0 (or >= 0, positive semidefinite)."""
    entries = _array(name, value, n)
    return tuple(
        _positive(f"{name}[{i}]", v, allow_zero=allow_zero) for i, v in enumerate(entries)
    )


def _rows(name: str, value: Any, width: int) -> tuple[tuple[float, ...], ...]:
    rows = _array(name, value)
    out = []
    for i, row in enumerate(rows):
        where = f"{name}[{i}]"
        if not isinstance(row, (list, tuple)) or len(row) != width:
            raise ScenarioError(
                f"must be an array of {width} numbers, got {_describe(row)}", where
            )
        out.append(tuple(_number(f"{where}[{j}]", v) for j, v in enumerate(row)))
    return tuple(out)


def _unused(name: str, value: Any, reason: str) -> None:
    if value is not None:
        raise ScenarioError(f"is not used {reason}; remove it", name)


def _set(obj: Any, **values: Any) -> None:
    for key, value in values.items():
        object.__setattr__(obj, key, value)


# --- tables -> dataclasses -------------------------------------------------------------


def _schema(cls: type) -> dict[str, dataclasses.Field]:
    """The keys a table of ``cls`` may hold: its init fields, internal ones excluded."""
    return {
        f.name: f
        for f in dataclasses.fields(cls)
        if f.init and not f.metadata.get("internal", False)
    }


def _unknown_key(key: str, known: Sequence[str]) -> ScenarioError:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ScenarioError(
        f"is not a known key{hint}; expected one of: {', '.join(known)}", str(key)
    )


def _build(cls: type, table: Any, **internal: Any) -> Any:
    """``cls(**table)`` after checking the table's keys against the schema."""
    if isinstance(table, cls):
        return table
    if not isinstance(table, Mapping):
        raise ScenarioError(f"must be a table, got {_describe(table)}")
    known = _schema(cls)
    for key in table:
        if key not in known:
            raise _unknown_key(key, list(known))
    for name, f in known.items():
        if name not in table and f.default is MISSING and f.default_factory is MISSING:
            raise ScenarioError("is required", name)
    return cls(**table, **internal)


def _plain(value: Any) -> Any:
    """A dataclass tree as TOML-ready builtins; ``None`` (unset) values are left out."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            name: _plain(v)
            for name in _schema(type(value))
            if (v := getattr(value, name)) is not None
        }
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# --- sections ------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Timing:
    """``[timing]``: the controller's and the plant's clocks.

    Attributes
    ----------
    control_period : float, default 0.1
        Control period and discretisation step of every model [s]
        (Section 6.1).  Controls are held (ZOH) over each period.
    integration_step : float, default :data:`DEFAULT_INTEGRATION_STEP`
        Fixed RK4 step of the 6DOF plant [s]; must divide ``control_period``
        into a whole number of steps.
    """

    control_period: float = paper.SAMPLE_TIME
    integration_step: float = DEFAULT_INTEGRATION_STEP

    def __post_init__(self) -> None:
        period = _positive("control_period", self.control_period)
        step = _positive("integration_step", self.integration_step)
        ratio = period / step
        if step > period or abs(ratio - round(ratio)) > _DIVIDE_RTOL * ratio:
            raise ScenarioError(
                f"must divide control_period ({period:g} s) into a whole number of steps, "
                f"got {step:g} s ({ratio:.4g} steps)",
                "integration_step",
            )
        _set(self, control_period=period, integration_step=step)

    @property
    def substeps(self) -> int:
        """RK4 steps per control period."""
        return round(self.control_period / self.integration_step)


@dataclass(frozen=True, kw_only=True)
class ControllerSettings:
    """``[controller]``: the horizontal MPCs of leader and followers, and their constraints.

    Attributes
    ----------
    horizon : int, default :data:`DEFAULT_HORIZON`
        MPC horizon ``N`` [steps], >= 1, and large enough for the finite
        differences of eq. (40) on the ``N + 1`` points of a desired
        trajectory (``fdm_boundary="cubic"`` needs ``N >= 3``).
    solver : str, default "analytic"
        QP backend name (:func:`solvers.available`); not checked here.
    solver_settings : table, default {}
        Passed to the backend unchanged.
    fallback : {"raise", "previous", "analytic"}, default "raise"
        What the MPC does when the backend fails (:class:`formctl.CondensedMPC`).
    formulation : {"condensed", "sparse"}, default "condensed"
        QP transcription.
    formation_mode : {"paper", "improved"}, default "improved"
        Heading of the desired formation trajectories (eqs. (30)-(36)).
    fdm_boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        Boundary treatment of eq. (40) (:func:`formctl.fdm.derivatives`).
    tilt_limit_deg : float, optional
        Hard (or soft) limit on ``|roll|`` and ``|pitch|`` of the predicted
        states [deg], in (0, 90).  Unset: no tilt constraint.
    tilt_margin_deg : float, optional
        Margin subtracted from ``tilt_limit_deg`` [deg], >= 0 (default 0);
        only with ``tilt_limit_deg``.
    tilt_soft : bool, optional
        Slack-penalised tilt limit (default false); only with ``tilt_limit_deg``.
    max_speed : float, optional
        Horizontal speed limit [m/s], > 0 (an inscribed octagon).
    input_limit : float, optional
        ``|M~_theta|, |M~_phi| <=`` this [m/s^4], the normalised moments of
        eq. (43), > 0.
    input_rate_limit : float, optional
        Change of each normalised moment per control period [m/s^4], > 0.
    tilt_compensation : bool, default true
        Thrust ``(m g + dT) / (cos phi cos theta)`` instead of the paper's
        ``m g + dT`` (Section 6.2); see :class:`formctl.strategy.ControllerSettings`.
    velocity : {"inertial", "body"}, default "inertial"
        Velocities fed to the linear models
        (:func:`formctl.measurement.controller_states`); "body" is the paper's
        literal reading.
    yaw_mode : {"hold", "course"}, default "hold"
        What every vehicle's yaw PI holds (:class:`formctl.yaw.YawReference`):
        its initial yaw ``leader.psi`` (the paper's, at 0), or its course over
        ground, turned at no more than ``yaw_rate_limit_deg``.
    yaw_rate_limit_deg : float, optional
        Largest rate of the course-following yaw reference [deg/s], > 0
        (default 30); only with ``yaw_mode = "course"``.
    """

    horizon: int = DEFAULT_HORIZON
    solver: str = "analytic"
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    fallback: str = "raise"
    formulation: str = "condensed"
    formation_mode: str = "improved"
    fdm_boundary: str = "cubic"
    tilt_limit_deg: float | None = None
    tilt_margin_deg: float | None = None
    tilt_soft: bool | None = None
    max_speed: float | None = None
    input_limit: float | None = None
    input_rate_limit: float | None = None
    tilt_compensation: bool = True
    velocity: str = "inertial"
    yaw_mode: str = "hold"
    yaw_rate_limit_deg: float | None = None

    def __post_init__(self) -> None:
        horizon = _integer("horizon", self.horizon, 1)
        boundary = _choice("fdm_boundary", self.fdm_boundary, BOUNDARIES)
        need = MIN_SAMPLES[boundary] - 1
        if horizon < need:
            raise ScenarioError(
                f"must be >= {need} with fdm_boundary {boundary!r} (eq. (40) needs "
                f"{need + 1} points of the desired trajectory), got {horizon}",
                "horizon",
            )
        if not isinstance(self.solver_settings, Mapping):
            raise ScenarioError(
                f"must be a table, got {_describe(self.solver_settings)}", "solver_settings"
            )
        _set(
            self,
            horizon=horizon,
            solver=_string("solver", self.solver, nonempty=True),
            solver_settings=MappingProxyType(copy.deepcopy(dict(self.solver_settings))),
            fallback=_choice("fallback", self.fallback, FALLBACKS),
            formulation=_choice("formulation", self.formulation, FORMULATIONS),
            formation_mode=_choice("formation_mode", self.formation_mode, FORMATION_MODES),
            fdm_boundary=boundary,
            max_speed=_optional_positive("max_speed", self.max_speed),
            input_limit=_optional_positive("input_limit", self.input_limit),
            input_rate_limit=_optional_positive("input_rate_limit", self.input_rate_limit),
            tilt_compensation=_flag("tilt_compensation", self.tilt_compensation),
            velocity=_choice("velocity", self.velocity, VELOCITY_FRAMES),
            yaw_mode=_choice("yaw_mode", self.yaw_mode, YAW_MODES),
        )
        if self.yaw_mode == "course":
            _set(
                self,
                yaw_rate_limit_deg=_optional_positive(
                    "yaw_rate_limit_deg", self.yaw_rate_limit_deg
                ),
            )
        else:
            _unused("yaw_rate_limit_deg", self.yaw_rate_limit_deg, "without yaw_mode 'course'")
        self._check_tilt()

    def _check_tilt(self) -> None:
        limit = self.tilt_limit_deg
        if limit is None:
            _unused("tilt_margin_deg", self.tilt_margin_deg, "without tilt_limit_deg")
            _unused("tilt_soft", self.tilt_soft, "without tilt_limit_deg")
            return
        limit = _positive("tilt_limit_deg", limit)
        if limit >= _MAX_TILT_DEG:
            raise ScenarioError(f"must be < {_MAX_TILT_DEG:g} deg, got {limit}", "tilt_limit_deg")
        margin = self.tilt_margin_deg
        if margin is not None:
            margin = _positive("tilt_margin_deg", margin, allow_zero=True)
            if margin >= limit:
                raise ScenarioError(
                    f"must be < tilt_limit_deg ({limit:g}), got {margin}", "tilt_margin_deg"
                )
        soft = None if self.tilt_soft is None else _flag("tilt_soft", self.tilt_soft)
        _set(self, tilt_limit_deg=limit, tilt_margin_deg=margin, tilt_soft=soft)

    @property
    def yaw_rate_limit(self) -> float:
        """The course reference's largest rate [rad/s] (default 30 deg/s)."""
        if self.yaw_rate_limit_deg is None:
            return DEFAULT_YAW_RATE
        return math.radians(self.yaw_rate_limit_deg)

    @property
    def has_constraints(self) -> bool:
        """True when any constraint is set (the analytic backend cannot honour them)."""
        limits = (self.tilt_limit_deg, self.max_speed, self.input_limit, self.input_rate_limit)
        return any(v is not None for v in limits)

    def constraints(self, params: QuadrotorParams | None = None) -> tuple[Constraint, ...]:
        """The constraints of the horizontal MPCs, for :class:`formctl.CondensedMPC`.

        Parameters
        ----------
        params : QuadrotorParams, optional
            Vehicle parameters for the tilt bound (``g``); Table 4 by default.

        Returns
        -------
        tuple
            :class:`~formctl.constraints.InputBox`,
            :class:`~formctl.constraints.InputRateBox`,
            :func:`~formctl.constraints.tilt_limit`,
            :func:`~formctl.constraints.speed_limit`, those that are set.
        """
        out: list[Constraint] = []
        if self.input_limit is not None:
            out.append(InputBox.symmetric([self.input_limit] * 2))
        if self.input_rate_limit is not None:
            r = self.input_rate_limit
            out.append(InputRateBox([-r, -r], [r, r]))
        if self.tilt_limit_deg is not None:
            out.append(
                tilt_limit(
                    self.tilt_limit_deg,
                    params,
                    margin_deg=self.tilt_margin_deg or 0.0,
                    soft=bool(self.tilt_soft),
                )
            )
        if self.max_speed is not None:
            out.append(speed_limit(self.max_speed))
        return tuple(out)


class _Weights:
    """Validation and matrices of the weight keys shared by ``[leader]`` and ``[followers]``."""

    def _check_weights(self) -> None:
        w: Any = self
        _set(
            self,
            horizontal_q=_diagonal("horizontal_q", w.horizontal_q, 8, allow_zero=True),
            horizontal_r=_diagonal("horizontal_r", w.horizontal_r, 2, allow_zero=False),
            vertical_q=_diagonal("vertical_q", w.vertical_q, 2, allow_zero=True),
            vertical_r=_positive("vertical_r", w.vertical_r),
            vertical_p=_diagonal("vertical_p", w.vertical_p, 2, allow_zero=True),
        )

    def horizontal_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q, R)`` of the horizontal QP as new arrays (P comes from the DARE)."""
        w: Any = self
        return np.diag(w.horizontal_q), np.diag(w.horizontal_r)

    def vertical_weights(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Q, R, P)`` of the vertical LQT as new arrays, ``R`` of shape (1, 1)."""
        w: Any = self
        return np.diag(w.vertical_q), np.array([[w.vertical_r]]), np.diag(w.vertical_p)


@dataclass(frozen=True, kw_only=True)
class LeaderSettings(_Weights):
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
    default_climb_rate : float, default 1.0
        ``RC_default`` of eq. (39) [m/s], > 0.
    acceleration : float, default :data:`formctl.references.DEFAULT_ACCELERATION`
        Rate [m/s^2] at which the carrot's speed changes along the route
        (starting from rest, between legs, stopping at the last waypoint and
        at reversals), >= 0; 0: the legs' speeds at once.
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
        slot, > 0; sets the formation heading's largest rate and angular
        acceleration (:class:`formctl.heading.FormationHeading`).
    horizontal_q, horizontal_r : array of 8 / 2 floats, default eq. (45)
        Diagonals of ``Q`` (>= 0) and ``R`` (> 0).
    vertical_q, vertical_p : array of 2 floats, default eq. (46)
        Diagonals of ``Q`` and ``P`` (>= 0).
    vertical_r : float, default eq. (46)
        ``R`` (> 0).
    """

    cruise_speed: float = DEFAULT_CRUISE_SPEED
    reference_mode: str = "carrot"
    switch_radius: float = DEFAULT_SWITCH_RADIUS
    arrival_radius: float = DEFAULT_ARRIVAL_RADIUS
    max_lead: float = DEFAULT_MAX_LEAD
    turn_radius: float | None = None
    default_climb_rate: float = DEFAULT_CLIMB_RATE
    acceleration: float = DEFAULT_ACCELERATION
    x: float = 0.0
    y: float = 0.0
    altitude: float = 0.0
    psi: float = 0.0
    formation_turn_accel: float = DEFAULT_TURN_ACCEL
    horizontal_q: tuple[float, ...] = paper.LEADER_H_Q_DIAG
    horizontal_r: tuple[float, ...] = paper.LEADER_H_R_DIAG
    vertical_q: tuple[float, ...] = paper.LEADER_V_Q_DIAG
    vertical_r: float = paper.LEADER_V_R
    vertical_p: tuple[float, ...] = paper.LEADER_V_P_DIAG

    def __post_init__(self) -> None:
        _set(
            self,
            cruise_speed=_positive("cruise_speed", self.cruise_speed),
            reference_mode=_choice("reference_mode", self.reference_mode, REFERENCE_MODES),
            switch_radius=_positive("switch_radius", self.switch_radius),
            arrival_radius=_positive("arrival_radius", self.arrival_radius),
            max_lead=_positive("max_lead", self.max_lead),
            turn_radius=(
                None
                if self.turn_radius is None
                else _positive("turn_radius", self.turn_radius, allow_zero=True)
            ),
            default_climb_rate=_positive("default_climb_rate", self.default_climb_rate),
            acceleration=_positive("acceleration", self.acceleration, allow_zero=True),
            x=_number("x", self.x),
            y=_number("y", self.y),
            altitude=_number("altitude", self.altitude),
            psi=_number("psi", self.psi),
            formation_turn_accel=_positive("formation_turn_accel", self.formation_turn_accel),
        )
        self._check_weights()

    @property
    def position(self) -> np.ndarray:
        """Initial ``[x, y, altitude]`` [m] as a new array."""
        return np.array([self.x, self.y, self.altitude])


@dataclass(frozen=True, kw_only=True)
class FollowerSettings(_Weights):
    """``[followers]``: formation pattern, initial positions, consensus gains and weights.

    Attributes
    ----------
    pattern : {"triangle", "line", "v", "diamond", "custom"}, default "triangle"
        Slots of :class:`formctl.FormationPattern`; ``"line"`` is a trail
        behind the leader (``abreast = true``: a rank through the leader).
    spacing : float, optional
        Spacing of the named patterns [m], > 0 (default
        :data:`DEFAULT_SPACING`); not with ``"custom"``.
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
        ``(beta_1, beta_2, beta_3, beta_4)`` of eq. (15), >= 0.
    gain_scaling : {"paper", "normalised"}, default "paper"
        Link weights of eq. (15) (:func:`formctl.consensus.coupling_matrix`):
        the paper's (every link 1), or normalised by each follower's in-degree
        so that the consensus rollout is stable on every topology.  A topology
        whose rollout is unstable is refused when the controllers are built.
    horizontal_q, horizontal_r, vertical_q, vertical_r, vertical_p
        As for :class:`LeaderSettings`, default eqs. (48)-(49).
    """

    pattern: str = "triangle"
    spacing: float | None = None
    count: int | None = None
    abreast: bool | None = None
    offsets: tuple[tuple[float, ...], ...] | None = None
    initial_positions: tuple[tuple[float, ...], ...] | None = None
    gains: tuple[float, ...] = paper.CONSENSUS_GAINS
    gain_scaling: str = "paper"
    horizontal_q: tuple[float, ...] = paper.FOLLOWER_H_Q_DIAG
    horizontal_r: tuple[float, ...] = paper.FOLLOWER_H_R_DIAG
    vertical_q: tuple[float, ...] = paper.FOLLOWER_V_Q_DIAG
    vertical_r: float = paper.FOLLOWER_V_R
    vertical_p: tuple[float, ...] = paper.FOLLOWER_V_P_DIAG
    _pattern: FormationPattern = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        kind = _choice("pattern", self.pattern, PATTERNS)
        if self.count is not None:
            _set(self, count=_integer("count", self.count, 1))
        pattern = self._custom() if kind == "custom" else self._named(kind)
        if self.count is not None and self.count != pattern.n_followers:
            raise ScenarioError(
                f"must be {pattern.n_followers} for pattern {kind!r}, got {self.count}", "count"
            )
        positions = self.initial_positions
        if positions is not None:
            positions = _rows("initial_positions", positions, 3)
            if len(positions) != pattern.n_followers:
                raise ScenarioError(
                    f"must have {pattern.n_followers} rows (one [x, y, altitude] per "
                    f"follower), got {len(positions)}",
                    "initial_positions",
                )
        _set(
            self,
            initial_positions=positions,
            gains=_diagonal("gains", self.gains, 4, allow_zero=True),
            gain_scaling=_choice("gain_scaling", self.gain_scaling, GAIN_SCALINGS),
            _pattern=pattern,
        )
        self._check_weights()

    def _named(self, kind: str) -> FormationPattern:
        _unused("offsets", self.offsets, f"by pattern {kind!r} (only by 'custom')")
        if kind != "line":
            _unused("abreast", self.abreast, f"by pattern {kind!r} (only by 'line')")
        spacing = DEFAULT_SPACING
        if self.spacing is not None:
            spacing = _positive("spacing", self.spacing)
            _set(self, spacing=spacing)
        n = self.count or paper.N_FOLLOWERS
        if kind == "triangle":
            return FormationPattern.triangle(spacing)
        if kind == "diamond":
            return FormationPattern.diamond(spacing)
        if kind == "v":
            return FormationPattern.v_shape(n, spacing)
        abreast = self.abreast is not None and _flag("abreast", self.abreast)
        return FormationPattern.line(n, spacing, abreast=abreast)

    def _custom(self) -> FormationPattern:
        _unused("spacing", self.spacing, "by pattern 'custom' (give offsets)")
        _unused("abreast", self.abreast, "by pattern 'custom' (only by 'line')")
        if self.offsets is None:
            raise ScenarioError("is required with pattern 'custom'", "offsets")
        offsets = _rows("offsets", self.offsets, 2)
        with _at("offsets"):
            pattern = FormationPattern.custom(np.array(offsets, dtype=float).reshape(-1, 2))
        _set(self, offsets=offsets)
        return pattern

    @property
    def n_followers(self) -> int:
        """Number of followers ``N_F`` (from the pattern)."""
        return self._pattern.n_followers

    @property
    def formation_pattern(self) -> FormationPattern:
        """The followers' slots."""
        return self._pattern

    def consensus_gains(self) -> ConsensusGains:
        """The gains of eq. (15) as a :class:`formctl.ConsensusGains`."""
        return ConsensusGains(self.gains)


@dataclass(frozen=True, kw_only=True)
class TopologySettings:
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
            _choice("kind", self.kind, TOPOLOGY_KINDS)
        if self.adjacency is None:
            return
        rows = _rows("adjacency", self.adjacency, len(_array("adjacency", self.adjacency)))
        with _at("adjacency"):
            graph = Topology(np.array(rows, dtype=float))
        _set(self, adjacency=tuple(tuple(int(v) for v in row) for row in rows), _graph=graph)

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
        altitude = None if self.altitude is None else _number("altitude", self.altitude)
        rate = None if self.climb_rate is None else _number("climb_rate", self.climb_rate)
        if rate == 0.0:
            raise ScenarioError(
                "must be nonzero (give only altitude to climb at leader.default_climb_rate), "
                "got 0.0",
                "climb_rate",
            )
        _set(self, altitude=altitude, climb_rate=rate)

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
            with _at("altitude_event"):
                event = _build(AltitudeEvent, event)
        _set(
            self,
            x=_number("x", self.x),
            y=_number("y", self.y),
            speed=_optional_positive("speed", self.speed),
            altitude_event=event,
            label=_string("label", self.label),
        )


# --- the scenario ----------------------------------------------------------------------


_SECTIONS: dict[str, type] = {
    "timing": Timing,
    "controller": ControllerSettings,
    "leader": LeaderSettings,
    "followers": FollowerSettings,
    "topology": TopologySettings,
}


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """A mission and every setting of a closed-loop run (schema: ``docs/scenarios.md``).

    Attributes
    ----------
    name : str
        Scenario name (a file's stem if the file has none).
    duration : float
        Largest simulated time [s], > 0 and >= one control period.
    waypoints : tuple of Waypoint
        The leader's route, >= 1 waypoint; consecutive waypoints differ.
    description : str, default ""
    seed : int, default 0
        Seed of every random draw of the run, >= 0.
    hold_time : float, default :data:`DEFAULT_HOLD_TIME`
        Time [s] simulated after the leader reaches the last waypoint, >= 0.
    timing, controller, leader, followers, topology
        The sections, each defaulting to its defaults.
    source : str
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
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    leader: LeaderSettings = field(default_factory=LeaderSettings)
    followers: FollowerSettings = field(default_factory=FollowerSettings)
    topology: TopologySettings = field(default_factory=TopologySettings)
    waypoints: tuple[Waypoint, ...]
    source: str = field(default="", compare=False, repr=False, metadata={"internal": True})
    _graph: Topology = field(init=False, repr=False, compare=False)
    _initial: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _set(
            self,
            name=_string("name", self.name, nonempty=True),
            description=_string("description", self.description),
            seed=_integer("seed", self.seed, 0),
            duration=_positive("duration", self.duration),
            hold_time=_positive("hold_time", self.hold_time, allow_zero=True),
        )
        for key, cls in _SECTIONS.items():
            with _at(key):
                _set(self, **{key: _build(cls, getattr(self, key))})
        if self.duration < self.timing.control_period:
            raise ScenarioError(
                f"must be >= timing.control_period ({self.timing.control_period:g} s), "
                f"got {self.duration:g}",
                "duration",
            )
        _set(self, waypoints=self._route())
        with _at("topology"):
            graph = self.topology.build(self.followers.n_followers)
        _set(self, _graph=graph, _initial=self._start())

    def _route(self) -> tuple[Waypoint, ...]:
        if not isinstance(self.waypoints, (list, tuple)):
            raise ScenarioError(
                f"must be an array of tables ([[waypoints]]), got {_describe(self.waypoints)}",
                "waypoints",
            )
        if not self.waypoints:
            raise ScenarioError("must hold at least one waypoint, got none", "waypoints")
        route = []
        for i, wp in enumerate(self.waypoints):
            with _at(f"waypoints[{i}]"):
                route.append(_build(Waypoint, wp))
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

        Raises
        ------
        ScenarioError
            On an unknown key or a bad value.
        """
        try:
            return _build(cls, data, source=source)
        except ScenarioError as exc:
            raise exc.from_source(source) from None

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain TOML-ready data; ``from_dict`` of it equals ``self``.

        Unset optional keys are left out (TOML has no null).
        """
        return _plain(self)

    def to_toml(self) -> str:
        """The scenario as a TOML document that :func:`load_scenario` reads back equal."""
        return "\n".join(_toml_table(self.to_dict(), ())).strip() + "\n"

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with top-level keys or section keys replaced, re-validated.

        A mapping given for a section is merged into it (one level: a table
        value such as ``solver_settings`` replaces the old one); a ``None``
        value removes the key (back to its default).  Anything else replaces
        the top-level key.

        Examples
        --------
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
        return Scenario.from_dict(data, source=f"{self.source or self.name} (overrides)")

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
        """The route ``[x, y]`` [m], shape (W, 2), a new array."""
        return np.array([[wp.x, wp.y] for wp in self.waypoints])

    def leg_speeds(self) -> np.ndarray:
        """Cruise speed [m/s] of each leg, shape (W,); leg ``i`` *ends* at waypoint ``i``.

        Leg 0 starts at the leader's initial position at ``leader.cruise_speed``;
        a waypoint's ``speed`` applies from the leg that starts there on.  This is
        the ``cruise_speed`` of :class:`formctl.WaypointReference`.
        """
        speeds = np.empty(len(self.waypoints))
        current = self.leader.cruise_speed
        for i, wp in enumerate(self.waypoints):
            speeds[i] = current
            if wp.speed is not None:
                current = wp.speed
        return speeds

    def altitude_events(self) -> dict[int, AltitudeCommand]:
        """``{waypoint index: command}`` for the waypoints that carry an altitude event."""
        return {
            i: wp.altitude_event.command
            for i, wp in enumerate(self.waypoints)
            if wp.altitude_event is not None
        }

    def formation_pattern(self) -> FormationPattern:
        """The followers' slots, eq. (31)."""
        return self.followers.formation_pattern

    def network(self) -> Topology:
        """The communication graph of eq. (15), validated against the formation."""
        return self._graph

    def consensus_gains(self) -> ConsensusGains:
        """The followers' consensus gains, eq. (47) by default."""
        return self.followers.consensus_gains()

    def initial_positions(self) -> np.ndarray:
        """Initial ``[x, y, altitude]`` [m] of every vehicle, leader first, shape (V, 3)."""
        return self._initial.copy()

    def initial_states(self) -> np.ndarray:
        """Initial 12-states ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]``, shape (V, 12).

        Every vehicle starts at rest, level, at yaw ``leader.psi``, with ``z = -altitude``.
        """
        x = np.zeros((self._initial.shape[0], 12))
        x[:, 0:2] = self._initial[:, 0:2]
        x[:, 2] = -self._initial[:, 2]
        x[:, 8] = self.leader.psi
        return x


# --- files ---------------------------------------------------------------------------


def _packaged() -> Any:
    return resources.files("sims").joinpath(_SCENARIO_DIR)


def available_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``sims/scenarios/``, sorted.

    Examples
    --------
    >>> {"comprehensive", "hover", "straight", "turn"} <= set(available_scenarios())
    True
    """
    return sorted(
        p.name.removesuffix(".toml") for p in _packaged().iterdir() if p.name.endswith(".toml")
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A bare name (no ``/`` and no ``.toml``) is looked up in the shipped
        scenarios (:func:`available_scenarios`); anything else is a path to a
        TOML file.  A file without ``name`` takes its stem.

    Raises
    ------
    ScenarioError
        If a bare name is not shipped, the file is not valid TOML, or the
        scenario is invalid (the message starts with the file name).
    FileNotFoundError
        If a path does not exist.

    Examples
    --------
    >>> load_scenario("hover").duration
    10.0
    """
    if isinstance(name_or_path, str) and _is_bare_name(name_or_path):
        resource = _packaged().joinpath(f"{name_or_path}.toml")
        if not resource.is_file():
            raise ScenarioError(
                f"unknown scenario {name_or_path!r}; shipped: "
                f"{', '.join(available_scenarios())} (or give a path to a .toml file)"
            )
        text, source, stem = resource.read_text(encoding="utf-8"), resource.name, name_or_path
    else:
        path = Path(name_or_path)
        text, source, stem = path.read_text(encoding="utf-8"), str(path), path.stem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"is not valid TOML: {exc}", source=source) from None
    data.setdefault("name", stem)
    return Scenario.from_dict(data, source=source)


def _is_bare_name(text: str) -> bool:
    return not text.endswith(".toml") and "/" not in text and "\\" not in text


# --- TOML output (tomllib only reads) --------------------------------------------------


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def _toml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    escaped = "".join(
        f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c for c in escaped
    )
    return f'"{escaped}"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, Mapping):
        items = ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
        return f"{{ {items} }}" if items else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _toml_table(table: Mapping[str, Any], path: tuple[str, ...]) -> list[str]:
    """Lines of ``table``: plain keys, then sub-tables, then arrays of tables."""
    lines = [
        f"{_toml_key(k)} = {_toml_value(v)}"
        for k, v in table.items()
        if not isinstance(v, dict) and not _is_table_array(v)
    ]
    for k, v in table.items():
        if isinstance(v, dict):
            header = ".".join(_toml_key(p) for p in (*path, k))
            lines += ["", f"[{header}]", *_toml_table(v, (*path, k))]
    for k, v in table.items():
        if _is_table_array(v):
            header = ".".join(_toml_key(p) for p in (*path, k))
            for item in v:
                lines += ["", f"[[{header}]]", *_toml_table(item, (*path, k))]
    return lines
