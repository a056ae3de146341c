"""The sections of a scenario file: one frozen dataclass per TOML table.

Each section's fields are the keys of its table (``docs/scenarios.md``).
Where a section's keys are the settings of a library object, the section
*builds* that object and the object's own validation is the check:
``[controller]`` builds :class:`formctl.MPCSettings` and
:class:`formctl.constraints.HorizontalLimits` (and checks the keys of
:class:`formctl.strategy.ControllerSettings`, which is built once per
vehicle with its weights, :meth:`ControllerSection.settings`); ``[topology]`` the
:class:`formctl.Topology`; ``[limits]`` the
:class:`sims.evaluation.verdict.Limits`; ``[timing]`` checks with the
plant's own :func:`sims.plants.integrator.substeps`.  Their errors are
re-raised as :class:`~sims.scenario.ScenarioError` located at the key.
Defaults are the library's, read from its classes, so each is written once.

This module holds the run's tables; the vehicles' (``[leader]``,
``[followers]``) are :mod:`sims.scenario.vehicles`, the route
(``[[waypoints]]``) :mod:`sims.scenario.route`, the network's faults
:mod:`sims.scenario.faults`.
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
from formctl.consensus import Topology
from formctl.constraints import Constraint, HorizontalLimits
from formctl.fdm import BOUNDARIES, DEFAULT_BOUNDARY, MIN_SAMPLES
from formctl.leader import DEFAULT_FORMATION_MODE, FORMATION_MODES
from formctl.measurement import VELOCITY_FRAMES
from formctl.mpc import MPCSettings
from formctl.params import QuadrotorParams
from formctl.strategy import DEFAULT_HORIZON, ControllerSettings, Weights
from formctl.yaw import DEFAULT_YAW_RATE, YAW_MODES

from ..evaluation.verdict import Limits
from ..plants.integrator import DEFAULT_INTEGRATION_STEP, substeps
from .schema import (
    ScenarioError,
    check_choice,
    check_flag,
    check_integer,
    check_optional_positive,
    check_rows,
    check_unused,
    describe_value,
    located,
    located_at_keys,
    set_frozen,
)

__all__ = [
    "ROTOR_INPUT_LIMIT",
    "TOPOLOGY_KINDS",
    "ControllerSection",
    "LimitsSection",
    "Timing",
    "TopologySection",
]

#: ``topology.kind``: Fig. 1b, or every follower hearing only the leader.
TOPOLOGY_KINDS = ("paper", "star")

#: The keys of ``[controller]`` that are settings of the library's objects.
_MPC_KEYS = ("solver", "solver_settings", "fallback", "formulation")
_LIMIT_KEYS = tuple(f.name for f in dataclasses.fields(HorizontalLimits))
_CONTROLLER_KEYS = ("horizon", "tilt_compensation", "velocity", "yaw_mode", "offset_free")
#: ``controller.input_limit``'s value that derives the bounds from ``plant.rotor_limits``.
ROTOR_INPUT_LIMIT = "rotor"


def _default(cls: type, name: str) -> Any:
    """The library's default of field ``name`` of dataclass ``cls`` (one place)."""
    f: Any = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


@dataclass(frozen=True, kw_only=True)
class Timing:
    """``[timing]``: the controller's and the plant's clocks.

    Parameters
    ----------
    control_period : float, default 0.1
        Control period and discretisation step of every model [s]
        (Section 6.1).  Controls are held (ZOH) over each period.
    integration_step : float, default :data:`sims.plants.integrator.DEFAULT_INTEGRATION_STEP`
        Fixed RK4 step of the 6DOF plant [s]; must divide ``control_period``
        into a whole number of steps.

    Raises
    ------
    ScenarioError
        If a period is not > 0 or the step does not divide the control
        period, located at its key.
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

    The keys are the settings of :class:`formctl.MPCSettings`,
    :class:`formctl.constraints.HorizontalLimits` and
    :class:`formctl.strategy.ControllerSettings`, plus the strategies'
    ``formation_mode`` (:class:`formctl.leader.LeaderStrategy`) and
    ``fdm_boundary`` (:class:`formctl.follower.FollowerStrategy`).  The
    defaults and meanings are theirs; ``docs/scenarios.md`` lists them.

    Parameters
    ----------
    horizon : int, default 20
        MPC and LQT horizon ``N`` [steps], >= 1; >= 3 with ``fdm_boundary =
        "cubic"`` and >= 6 with ``"one_sided"`` (eq. 40).
    solver : str, default "analytic"
        QP backend (:func:`solvers.available`); not checked against the
        installed ones here (the runner does).
    solver_settings : mapping, default {}
        Passed to the backend, checked by it when it is installed.
    fallback : {"raise", "previous", "analytic"}, default "raise"
        What an MPC does when the backend's answer is not accepted.
    formulation : {"condensed", "sparse"}, default "condensed"
        QP transcription (:mod:`formctl.transcription`).
    formation_mode : {"paper", "improved"}, default "improved"
        The formation heading of eqs. (30)-(36) (``"paper"``) or the one that
        keeps the formation tight through turns.
    fdm_boundary : {"cubic", "linear", "one_sided"}, default "cubic"
        End treatment of the finite differences of eq. (40).
    tilt_limit_deg : float, optional
        ``|roll|, |pitch| <=`` this on the predicted states [deg], in (0, 90).
    tilt_margin_deg : float, optional
        Taken off ``tilt_limit_deg`` [deg], >= 0; only with it.
    tilt_soft : bool, optional
        Slack-penalised tilt limit instead of a hard one; only with
        ``tilt_limit_deg``.
    max_speed : float, optional
        Horizontal speed limit on the predicted states [m/s], > 0.
    input_limit : float or "rotor", optional
        ``|M~theta|, |M~phi| <=`` this [m/s^4] (eq. 43), > 0; ``"rotor"``
        derives it (and a clip of the thrust and yaw commands) from
        ``[plant] rotor_limits``.
    input_rate_limit : float, optional
        Change of each normalised moment per control period [m/s^4], > 0.
    tilt_compensation : bool, default True
        Thrust ``(m g + dT) / (cos phi cos theta)`` instead of the paper's
        ``m g + dT`` (Section 6.2).
    offset_free : bool, default True
        Offset-free tracking (:mod:`formctl.offset_free`); false is the
        paper's controller.
    velocity : {"inertial", "body"}, default "inertial"
        Velocities fed to the linear models
        (:func:`formctl.measurement.controller_states`).
    yaw_mode : {"hold", "course"}, default "hold"
        What every vehicle's yaw PI holds (:class:`formctl.yaw.YawReference`).
    yaw_rate_limit_deg : float, optional
        Largest rate of the course-following yaw reference [deg/s], > 0
        (default 30); only with ``yaw_mode = "course"``.

    Raises
    ------
    ScenarioError
        On a bad value or a key that does not apply, located at its key.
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
    _mpc: MPCSettings = field(init=False, repr=False, compare=False)
    _limits: HorizontalLimits = field(init=False, repr=False, compare=False)
    _yaw_rate_limit: float = field(init=False, repr=False, compare=False)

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
        # The keys ControllerSettings checks, in its order, so that the vehicles' settings
        # (:meth:`settings`, built once per vehicle) cannot fail on a key of this table.
        set_frozen(
            self,
            horizon=check_integer("horizon", self.horizon, 1),
            tilt_compensation=check_flag("tilt_compensation", self.tilt_compensation),
            velocity=check_choice("velocity", self.velocity, VELOCITY_FRAMES),
            yaw_mode=check_choice("yaw_mode", self.yaw_mode, YAW_MODES),
            offset_free=check_flag("offset_free", self.offset_free),
        )
        boundary = check_choice("fdm_boundary", self.fdm_boundary, BOUNDARIES)
        need = MIN_SAMPLES[boundary] - 1
        if self.horizon < need:
            raise ScenarioError(
                f"must be >= {need} with fdm_boundary {boundary!r} (eq. (40) needs "
                f"{need + 1} points of the desired trajectory), got {self.horizon}",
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
            _mpc=mpc,
            _limits=limits,
            _yaw_rate_limit=rate,
        )

    @property
    def mpc(self) -> MPCSettings:
        """The horizontal MPCs' solver settings."""
        return self._mpc

    @property
    def limits(self) -> HorizontalLimits:
        """The horizontal MPCs' limits."""
        return self._limits

    @property
    def has_constraints(self) -> bool:
        """True when any limit is set (the analytic backend cannot honour them)."""
        return self.limits.has_constraints or self.input_limit == ROTOR_INPUT_LIMIT

    @property
    def yaw_rate_limit(self) -> float:
        """The course reference's largest rate [rad/s] (default 30 deg/s)."""
        return self._yaw_rate_limit

    def constraints(self, params: QuadrotorParams | None = None) -> tuple[Constraint, ...]:
        """The constraints of the horizontal MPCs.

        Parameters
        ----------
        params : QuadrotorParams, optional
            The vehicle's parameters, for the limits that depend on them
            (:meth:`formctl.constraints.HorizontalLimits.constraints`).

        Returns
        -------
        tuple of formctl.constraints.Constraint
            Empty without limits.
        """
        return self.limits.constraints(params)

    def settings(
        self, weights: Weights, dt: float, rotor_limits: tuple[float, float] | None = None
    ) -> ControllerSettings:
        """A vehicle's :class:`formctl.strategy.ControllerSettings` with ``weights``.

        Built, and so validated, once per call; :class:`~sims.scenario.Scenario`
        calls it once for the leader and once for the followers.

        Parameters
        ----------
        weights : formctl.strategy.Weights
            The vehicle's weights (``[leader]`` or ``[followers]``).
        dt : float
            Control period [s] (``timing.control_period``).
        rotor_limits : (float, float), optional
            Per-rotor thrust range ``(t_min, t_max)`` [N] (``[plant]
            rotor_limits``); used only when ``input_limit`` is ``"rotor"``,
            and required then.

        Returns
        -------
        formctl.strategy.ControllerSettings

        Raises
        ------
        ScenarioError
            If ``input_limit`` is ``"rotor"`` and ``rotor_limits`` is not
            given (located at ``input_limit``), or the settings refuse a value.
        """
        rotor = self.input_limit == ROTOR_INPUT_LIMIT
        if rotor and rotor_limits is None:
            raise ScenarioError(
                f'is "{ROTOR_INPUT_LIMIT}" but [plant] sets no rotor_limits to derive it from',
                "input_limit",
            )
        with located_at_keys(_CONTROLLER_KEYS):
            return ControllerSettings(
                weights,
                horizon=self.horizon,
                dt=dt,
                mpc=self._mpc,
                limits=self._limits,
                tilt_compensation=self.tilt_compensation,
                velocity=self.velocity,
                yaw_mode=self.yaw_mode,
                yaw_rate_limit=self._yaw_rate_limit,
                offset_free=self.offset_free,
                rotor_limits=rotor_limits if rotor else None,
            )


@dataclass(frozen=True, kw_only=True)
class TopologySection:
    """``[topology]``: the directed network of eq. (15), by name or as a matrix.

    Parameters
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

    Raises
    ------
    ScenarioError
        On a bad value, located at its key, or when both keys are set.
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

        Parameters
        ----------
        n_followers : int
            Number of followers ``N_F`` of the formation.

        Returns
        -------
        formctl.Topology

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

    The keys are :class:`sims.evaluation.verdict.Limits`' fields, with its
    defaults and checks.

    Parameters
    ----------
    max_tilt_deg : float, optional
        Largest ``|roll|``, ``|pitch|`` of any vehicle [deg], in (0, 90);
        unset: the controller's ``tilt_limit_deg``
        (:meth:`sims.scenario.Scenario.verdict_limits`), no check without one.
    min_separation_m : float, default 1.0
        Smallest 3D distance between two vehicles [m], >= 0.
    max_fallback_share : float, default 0.05
        Largest share of QP solves whose controls came from a fallback, in [0, 1].
    max_altitude_rms_m : float, default 1.0
        Largest RMS of the leader's altitude minus its commanded altitude [m], > 0.
    max_track_rms_m : float, default 2.0
        Largest RMS horizontal distance of the leader from its commanded
        position (the carrot) [m], > 0.
    altitude_tolerance_m : float, default 1.0
        The mission is finished only within this of the last altitude target [m], > 0.

    Raises
    ------
    ScenarioError
        On a bad value, located at its key.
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

        Parameters
        ----------
        tilt_limit_deg : float or None
            The controller's tilt limit [deg] (``None``: none), used where
            ``max_tilt_deg`` is unset.

        Returns
        -------
        sims.evaluation.verdict.Limits
        """
        if self.max_tilt_deg is not None or tilt_limit_deg is None:
            return self._limits
        return dataclasses.replace(self._limits, max_tilt_deg=tilt_limit_deg)
