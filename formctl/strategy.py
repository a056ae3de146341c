"""Settings shared by the leader and follower strategies.

A strategy owns a horizontal MPC (the condensed QP of eqs. 21-29, solved by
any :mod:`solvers` backend), a vertical LQT (eq. 19) and a yaw PI; these
settings say how they are built.  Defaults are the paper's where it gives
them (weights of eqs. 45-49, 0.1 s); the horizon, which the paper does not
give, defaults to 20 steps (2 s).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, as_positive_scalar

from . import paper
from .actuators import RotorBudget, rotor_budget, rotor_pair
from .constraints import HorizontalLimits, validate_constraints
from .discretization import discretize
from .lqt import LQT
from .measurement import VELOCITY_FRAMES, controller_states
from .models import horizontal, vertical
from .mpc import CondensedMPC, MPCSettings
from .offset_free import ObserverSettings, OffsetFree
from .params import QuadrotorParams
from .yaw import DEFAULT_YAW_RATE, YAW_MODES, YawPI, YawPISettings, YawReference

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "DEFAULT_HORIZON",
    "ControllerSettings",
    "Weights",
]

#: A per-vehicle number: a float for one vehicle, an array (k,) for k of one design.
_Per = float | NDArray[np.float64]

#: The paper gives no horizon; 20 steps = 2 s at 0.1 s.
DEFAULT_HORIZON = 20


def _diag(name: str, value: ArrayLike, n: int, *, positive: bool = False) -> tuple[float, ...]:
    """A weight diagonal of ``n`` entries, each >= 0 (> 0 with ``positive``)."""
    arr = as_array(name, value, shape=(n,))
    bad = np.flatnonzero(arr <= 0 if positive else arr < 0)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}[{i}] must be {'>' if positive else '>='} 0, got {arr[i]}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Weights:
    """The weights of one vehicle's horizontal QP and vertical LQT (eqs. 45-49).

    Parameters
    ----------
    horizontal_q : tuple of 8 floats
        Diagonal of Q on the normalised horizontal state (eq. 43), >= 0.
    horizontal_r : tuple of 2 floats
        Diagonal of R on ``[M~theta, M~phi]`` [s^8/m^2], > 0; P comes from the
        DARE (Section 7.1, Ref. [18]).
    vertical_q, vertical_p : tuple of 2 floats
        Diagonals of Q and the terminal weight P on ``[h, w]`` (eqs. 46, 49), >= 0.
    vertical_r : float
        R on ``dT`` [1/N^2], > 0.

    Examples
    --------
    >>> Weights.follower().horizontal_r
    (0.3, 0.3)
    """

    horizontal_q: tuple[float, ...]
    horizontal_r: tuple[float, ...]
    vertical_q: tuple[float, ...]
    vertical_r: float
    vertical_p: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizontal_q", _diag("horizontal_q", self.horizontal_q, 8))
        r = _diag("horizontal_r", self.horizontal_r, 2, positive=True)
        object.__setattr__(self, "horizontal_r", r)
        object.__setattr__(self, "vertical_q", _diag("vertical_q", self.vertical_q, 2))
        object.__setattr__(self, "vertical_p", _diag("vertical_p", self.vertical_p, 2))
        object.__setattr__(self, "vertical_r", as_positive_scalar("vertical_r", self.vertical_r))

    @classmethod
    def leader(cls) -> Weights:
        """Eq. (45) horizontal, eq. (46) vertical."""
        return cls(
            paper.LEADER_H_Q_DIAG,
            paper.LEADER_H_R_DIAG,
            paper.LEADER_V_Q_DIAG,
            paper.LEADER_V_R,
            paper.LEADER_V_P_DIAG,
        )

    @classmethod
    def follower(cls) -> Weights:
        """Eq. (48) horizontal, eq. (49) vertical."""
        return cls(
            paper.FOLLOWER_H_Q_DIAG,
            paper.FOLLOWER_H_R_DIAG,
            paper.FOLLOWER_V_Q_DIAG,
            paper.FOLLOWER_V_R,
            paper.FOLLOWER_V_P_DIAG,
        )

    def horizontal(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Q, R)`` of the horizontal QP as new arrays (P comes from the DARE).

        Returns
        -------
        Q, R : numpy.ndarray, shapes (8, 8) and (2, 2)
        """
        return np.diag(self.horizontal_q), np.diag(self.horizontal_r)

    def vertical(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(Q, R, P)`` of the vertical LQT as new arrays, ``R`` of shape (1, 1).

        Returns
        -------
        Q, R, P : numpy.ndarray, shapes (2, 2), (1, 1) and (2, 2)
        """
        return np.diag(self.vertical_q), np.array([[self.vertical_r]]), np.diag(self.vertical_p)


@dataclass(frozen=True)
class ControllerSettings:
    """How one vehicle's horizontal MPC, vertical LQT and yaw PI are built.

    Parameters
    ----------
    weights : Weights
        Q, R, P of the horizontal QP and the vertical LQT.
    horizon : int, default 20
        MPC / LQT horizon [steps] (default 20 = 2 s; not in the paper).
    dt : float, default 0.1
        Control period [s] (0.1, Section 6.1).
    mpc : MPCSettings, optional
        How the horizontal MPC's QP is solved; default the closed form of eq. (29).
    limits : HorizontalLimits, optional
        Tilt, speed and input limits of the horizontal MPC (none by default).
    constraints : tuple, default ()
        Further :mod:`formctl.constraints` objects, beside ``limits``.
    tilt_compensation : bool, default True
        ``T = (m g + dT) / (cos phi cos theta)`` instead of the paper's
        ``m g + dT`` (Section 6.2), removing the altitude loss in tilted
        flight that the paper reports as an oscillation (Section 8).
    velocity : {"inertial", "body"}, default "inertial"
        Which measured velocities fill the linear models' velocity states
        (:func:`formctl.measurement.controller_states`).
    yaw : YawPISettings, optional
        Gains of the dual-loop yaw PI.  Default ``None``: the documented design
        moved to the ``I_zz`` of the vehicle the PI is built for
        (:meth:`yaw_settings`).  Given gains are used as they are.
    yaw_mode : {"hold", "course"}, default "hold"
        What the yaw PI holds (:class:`formctl.yaw.YawReference`): the
        initial yaw (the paper's) or the course over ground.
    yaw_rate_limit : float, default 30 deg/s
        Largest rate of the course-following yaw reference [rad/s].
    offset_free : bool, default True
        Estimate a constant disturbance per axis and correct the targets
        (:mod:`formctl.offset_free`); false is the paper's controller, which
        keeps a steady error under any force its design model does not know.
    observer : ObserverSettings, optional
        Noise covariances of the offset-free Kalman filters.
    rotor_limits : (t_min, t_max), optional
        Per-rotor thrust range [N] the commands must respect: the
        horizontal QP's input bound and a clip of the thrust and yaw commands
        come from its :func:`formctl.actuators.rotor_budget` for the vehicle's
        parameters.  Default none.

    Examples
    --------
    >>> s = ControllerSettings.follower(mpc=MPCSettings(solver="daqp"))
    >>> s.weights.horizontal_r, s.mpc.solver, s.tilt_compensation
    ((0.3, 0.3), 'daqp', True)
    """

    weights: Weights
    horizon: int = DEFAULT_HORIZON
    dt: float = paper.SAMPLE_TIME
    mpc: MPCSettings = field(default_factory=MPCSettings)
    limits: HorizontalLimits = field(default_factory=HorizontalLimits)
    constraints: tuple = ()
    tilt_compensation: bool = True
    velocity: str = "inertial"
    yaw: YawPISettings | None = None
    yaw_mode: str = "hold"
    yaw_rate_limit: float = DEFAULT_YAW_RATE
    offset_free: bool = True
    observer: ObserverSettings = field(default_factory=ObserverSettings)
    rotor_limits: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizon", as_positive_int("horizon", self.horizon))
        object.__setattr__(self, "dt", as_positive_scalar("dt", self.dt))
        for name, cls in (
            ("weights", Weights),
            ("mpc", MPCSettings),
            ("limits", HorizontalLimits),
            ("yaw", YawPISettings),
            ("observer", ObserverSettings),
        ):
            if name == "yaw" and self.yaw is None:
                continue
            if not isinstance(getattr(self, name), cls):
                raise TypeError(
                    f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )
        object.__setattr__(self, "constraints", validate_constraints(self.constraints, 8, 2))
        if not isinstance(self.tilt_compensation, bool):
            raise TypeError(
                "tilt_compensation must be true or false, got "
                f"{type(self.tilt_compensation).__name__}"
            )
        if self.velocity not in VELOCITY_FRAMES:
            raise ValueError(f"velocity must be one of {VELOCITY_FRAMES}, got {self.velocity!r}")
        if self.yaw_mode not in YAW_MODES:
            raise ValueError(f"yaw_mode must be one of {YAW_MODES}, got {self.yaw_mode!r}")
        object.__setattr__(
            self, "yaw_rate_limit", as_positive_scalar("yaw_rate_limit", self.yaw_rate_limit)
        )
        if not isinstance(self.offset_free, bool):
            raise TypeError(
                f"offset_free must be true or false, got {type(self.offset_free).__name__}"
            )
        if self.rotor_limits is not None:
            object.__setattr__(self, "rotor_limits", rotor_pair(self.rotor_limits))

    @classmethod
    def leader(cls, **kwargs: Any) -> ControllerSettings:
        """The leader's weights, eq. (45) horizontal and eq. (46) vertical.

        Parameters
        ----------
        **kwargs
            Any other field of :class:`ControllerSettings`.

        Returns
        -------
        ControllerSettings

        Raises
        ------
        TypeError
            If ``weights`` is given: build ``ControllerSettings(weights=...)`` for others.
        """
        return cls(_paper_weights("leader", kwargs, Weights.leader()), **kwargs)

    @classmethod
    def follower(cls, **kwargs: Any) -> ControllerSettings:
        """The followers' weights, eq. (48) horizontal and eq. (49) vertical.

        Parameters
        ----------
        **kwargs
            Any other field of :class:`ControllerSettings`.

        Returns
        -------
        ControllerSettings

        Raises
        ------
        TypeError
            If ``weights`` is given: build ``ControllerSettings(weights=...)`` for others.
        """
        return cls(_paper_weights("follower", kwargs, Weights.follower()), **kwargs)

    # --- builders --------------------------------------------------------------
    def horizontal_model(self, params: QuadrotorParams) -> ct.StateSpace:
        """The ZOH-discretised normalised model of eq. (44) (a ``control.StateSpace``).

        Parameters
        ----------
        params : QuadrotorParams
            The vehicle's parameters.

        Returns
        -------
        control.StateSpace
        """
        return discretize(horizontal(params), self.dt)

    def build_mpc(self, params: QuadrotorParams) -> CondensedMPC:
        """The horizontal MPC (P from the DARE), with ``limits`` for ``params``.

        Parameters
        ----------
        params : QuadrotorParams
            The vehicle's parameters.

        Returns
        -------
        CondensedMPC
        """
        Q, R = self.weights.horizontal()
        limits = self.limits
        budget = self.rotor_budget(params)
        if budget is not None:
            bound = budget.moment
            if limits.input_limit is not None:
                bound = min(bound, limits.input_limit)
            limits = dataclasses.replace(limits, input_limit=bound)
        return self.mpc.build(
            self.horizontal_model(params),
            Q,
            R,
            self.horizon,
            constraints=(*limits.constraints(params), *self.constraints),
        )

    def build_lqt(self, params: QuadrotorParams) -> LQT:
        """The vertical LQT of eq. (19) on the model of eq. (38).

        Parameters
        ----------
        params : QuadrotorParams
            The vehicle's parameters.

        Returns
        -------
        LQT
        """
        Q, R, P = self.weights.vertical()
        return LQT(discretize(vertical(params), self.dt), Q, R, self.horizon, P=P)

    def build_offset_free(self, params: QuadrotorParams, count: int = 1) -> OffsetFree | None:
        """The offset-free observers and target corrections (``None`` without them).

        Parameters
        ----------
        params : QuadrotorParams
            The vehicles' design parameters.
        count : int, default 1
            How many vehicles of this design the layer estimates.

        Returns
        -------
        OffsetFree or None
        """
        if not self.offset_free:
            return None
        return OffsetFree(params, self.dt, self.horizon, self.observer, count=count)

    def yaw_settings(self, params: QuadrotorParams) -> YawPISettings:
        """The yaw PI's gains for a vehicle with ``params``.

        ``yaw`` as given, or (``yaw=None``) the documented design moved to the
        vehicle's ``I_zz`` (:meth:`formctl.yaw.YawPISettings.for_inertia`):
        the yaw PI's gains are the only absolute ones (the MPC and LQT work on
        the normalised models of eqs. 38 and 44, built from ``params``).

        Parameters
        ----------
        params : QuadrotorParams
            The vehicle's parameters.

        Returns
        -------
        YawPISettings
        """
        return YawPISettings().for_inertia(params.Izz) if self.yaw is None else self.yaw

    def build_yaw(self, params: QuadrotorParams, count: int = 1) -> YawPI:
        """The yaw PIs of ``count`` vehicles with ``params`` (:meth:`yaw_settings`).

        Parameters
        ----------
        params : QuadrotorParams
            The vehicles' parameters.
        count : int, default 1
            How many vehicles.

        Returns
        -------
        YawPI
        """
        return YawPI(self.yaw_settings(params), count=count)

    def build_yaw_reference(self, initial: float | None = None, count: int = 1) -> YawReference:
        """The yaw references of ``yaw_mode`` of ``count`` vehicles.

        Parameters
        ----------
        initial : float, optional
            The reference at the start [rad] (default: each vehicle's first measured yaw).
        count : int, default 1
            How many vehicles.

        Returns
        -------
        YawReference
        """
        return YawReference(
            self.yaw_mode, initial, dt=self.dt, max_rate=self.yaw_rate_limit, count=count
        )

    def measure(
        self, state: NDArray[np.float64], params: QuadrotorParams
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The horizontal and vertical controller states of measured 12-states.

        Parameters
        ----------
        state : numpy.ndarray, shape (12,) or (k, 12)
            Measured 6DOF states.
        params : QuadrotorParams
            The vehicles' parameters.

        Returns
        -------
        xh : numpy.ndarray, shape (8,) or (k, 8)
        xv : numpy.ndarray, shape (2,) or (k, 2)
            :func:`formctl.measurement.controller_states`.
        """
        return controller_states(state, params, self.velocity)

    def tilt_factor(self, state: NDArray[np.float64]) -> float | NDArray[np.float64] | None:
        """``cos phi cos theta`` (capped below at 0.5) with tilt compensation, else ``None``.

        Parameters
        ----------
        state : numpy.ndarray, shape (12,) or (k, 12)
            Measured 6DOF states (roll and pitch [rad] in columns 6, 7).

        Returns
        -------
        float, numpy.ndarray of shape (k,), or None
            For :meth:`thrust` and :meth:`applied_dT` of the same step.
        """
        return _tilt_factor(state) if self.tilt_compensation else None

    def thrust(
        self,
        state: NDArray[np.float64],
        params: QuadrotorParams,
        dT: _Per,
        tilt: _Per | None = None,
    ) -> _Per:
        """``T_total = m g + dT`` (Section 6.2), over ``cos phi cos theta`` with tilt compensation.

        Parameters
        ----------
        state : numpy.ndarray, shape (12,) or (k, 12)
            Measured 6DOF states, of ``k`` vehicles for :class:`~formctl.follower.FollowerFleet`.
        params : QuadrotorParams
            The vehicles' parameters (``m g`` [N], the rotor budget).
        dT : float or numpy.ndarray, shape (k,)
            The LQT's thrust deviation from hover [N] (eq. 19).
        tilt : float or numpy.ndarray, shape (k,), optional
            :meth:`tilt_factor` of ``state`` when the caller has it.

        Returns
        -------
        float or numpy.ndarray, shape (k,)
            ``T_total`` [N], clipped to the rotor budget if there is one.
        """
        thrust = params.hover_thrust + dT
        if self.tilt_compensation:
            thrust = thrust / (_tilt_factor(state) if tilt is None else tilt)
        budget = self.rotor_budget(params)
        if budget is not None:
            thrust = budget.clip_thrust(thrust)
        return thrust

    def applied_dT(
        self,
        state: NDArray[np.float64],
        params: QuadrotorParams,
        thrust: _Per,
        tilt: _Per | None = None,
    ) -> _Per:
        """The inverse of :meth:`thrust`: the ``dT`` [N] a (possibly clipped) thrust amounts to.

        Parameters
        ----------
        state, params, tilt : numpy.ndarray, QuadrotorParams, float or numpy.ndarray
            As in :meth:`thrust`.
        thrust : float or numpy.ndarray, shape (k,)
            The total thrust ``T_total`` [N] sent.

        Returns
        -------
        float or numpy.ndarray, shape (k,)
            ``T_total cos phi cos theta - m g`` [N] (no factor without tilt compensation).
        """
        if self.tilt_compensation:
            thrust = thrust * (_tilt_factor(state) if tilt is None else tilt)
        return thrust - params.hover_thrust

    def yaw_moment(self, params: QuadrotorParams, m_psi: _Per) -> _Per:
        """The yaw PI's moment [N m], clipped to the rotor budget if there is one.

        Parameters
        ----------
        params : QuadrotorParams
            The vehicles' parameters (the rotor budget).
        m_psi : float or numpy.ndarray, shape (k,)
            The yaw PI's moments ``M_psi`` [N m].

        Returns
        -------
        float or numpy.ndarray, shape (k,)
        """
        budget = self.rotor_budget(params)
        return m_psi if budget is None else budget.clip_yaw(m_psi)

    def rotor_budget(self, params: QuadrotorParams) -> RotorBudget | None:
        """The command bounds of ``rotor_limits`` for ``params`` (``None`` without limits).

        Parameters
        ----------
        params : QuadrotorParams
            The vehicle's parameters.

        Returns
        -------
        RotorBudget or None
        """
        if self.rotor_limits is None:
            return None
        return _budget(params, self.rotor_limits)


def _tilt_factor(state: NDArray[np.float64]) -> float | NDArray[np.float64]:
    """``cos phi cos theta``, capped below at 0.5 (60 deg of combined tilt: factor 2)."""
    if state.ndim == 1:  # one vehicle, every control step: float math
        return max(math.cos(state[6]) * math.cos(state[7]), 0.5)
    return np.maximum(np.cos(state[..., 6]) * np.cos(state[..., 7]), 0.5)


@functools.lru_cache(maxsize=32)
def _budget(params: QuadrotorParams, limits: tuple[float, float]) -> RotorBudget:
    return rotor_budget(params, limits)


def _paper_weights(role: str, kwargs: dict[str, Any], weights: Weights) -> Weights:
    # kwargs: the other fields of ControllerSettings, forwarded as they came (Any).
    if "weights" in kwargs:
        raise TypeError(
            f"ControllerSettings.{role}() sets the paper's {role} weights; for other weights "
            "build ControllerSettings(weights=Weights(...), ...) instead"
        )
    return weights
