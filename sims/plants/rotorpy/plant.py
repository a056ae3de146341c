"""The plant flown on RotorPy's multirotor dynamics instead of our eqs. (3)-(12).

One ``rotorpy.vehicles.multirotor.Multirotor`` per vehicle, each advanced
over a control period by RotorPy's own integrator (``scipy.integrate.solve_ivp``,
RK45) with the controls held, as :class:`sims.plants.plant.Plant` holds them.
RotorPy's model is not ours: quaternion attitude, first-order rotor *speed*
dynamics (``tau_m``), thrust ``k_eta omega^2`` clipped at the rotor speed
limits, and (``aero``) quadratic frame drag, rotor drag, induced inflow and
translational lift acting on the air-relative velocity, through which the
wind acts.

Commands go through ``cmd_ctbm`` (collective thrust and body moments): our
``[T_total, M_phi, M_theta, M_psi]`` is converted once
(:func:`sims.plants.rotorpy.frames.ctbm_from_controls`) and RotorPy allocates it to
rotor speeds with the vehicle's own geometry, ``k_m / k_eta`` and spin
directions, then clips the speeds to the vehicle's range.  Commanding motor
speeds through our eq. (12) mixer instead would put a second copy of the
allocation (and of RotorPy's rotor numbering) on our side for no gain: with
``k_tau = k_m / k_eta`` the two allocations are the same matrix.

:attr:`RotorPyPlant.applied_controls` are the controls of the clipped rotor
speed commands (what the allocation asks of the rotors after saturation),
mapped back through RotorPy's allocation and the frames; the rotor lag and
the aerodynamic wrench are plant internals, as in the paper's block diagram.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np

from formctl.params import QuadrotorParams
from sims.log import ExitStatus
from sims.plants.airframe import PlantSettings
from sims.plants.checks import (
    RunawayLimits,
    as_block,
    check_runaway,
    safe_bounds,
    validated_names,
)
from sims.plants.rotorpy.frames import (
    controls_from_ctbm,
    ctbm_from_controls,
    rotorpy_state,
    state_from_rotorpy,
)
from sims.plants.rotorpy.vehicles import (
    quadrotor_params,
    require_rotorpy,
    rotor_thrust_limits,
    vehicle_params,
)
from solvers.exceptions import DimensionError
from solvers.validation import as_positive_int, as_positive_scalar

__all__ = ["DEFAULT_INTEGRATOR", "TIGHT_INTEGRATOR", "RotorPyPlant", "flown_quad_params"]

#: ``solve_ivp`` settings of every period: RotorPy's own default (RK45 at SciPy's
#: ``rtol = 1e-3``, ``atol = 1e-6``).  Measured on the straight scenario (10 s,
#: four Hummingbirds): positions within 4e-5 m of ``rtol = 1e-7, atol = 1e-9``
#: at less than half the cost; the comparison tests against our plant use the
#: tight tolerances (:data:`TIGHT_INTEGRATOR`) so that they measure the models.
DEFAULT_INTEGRATOR: dict[str, Any] = {"method": "RK45"}
#: Tolerances under which RotorPy's integration error is far below any model difference.
TIGHT_INTEGRATOR: dict[str, Any] = {"method": "RK45", "rtol": 1e-7, "atol": 1e-9}

_N_STATES, _N_CONTROLS = 12, 4


def flown_quad_params(settings: PlantSettings) -> dict[str, Any]:
    """RotorPy's ``quad_params`` of the flown vehicle: the file's, mass and inertia scaled.

    Parameters
    ----------
    settings : PlantSettings
        ``[plant]`` with ``model = "rotorpy"``.

    Returns
    -------
    dict
        A new dict, RotorPy's keys and units.

    Raises
    ------
    ValueError
        If ``settings.model`` is not ``"rotorpy"``.
    PlantNotAvailableError
        If RotorPy is not installed.
    """
    name = settings.vehicle_name
    if name is None:
        raise ValueError(f"settings.model must be 'rotorpy', got {settings.model!r}")
    quad = vehicle_params(name)
    quad["mass"] *= settings.mass_scale
    for axis in ("Ixx", "Iyy", "Izz"):
        quad[axis] *= settings.inertia_scale
    return quad


def _as_wind(wind: Any, n: int) -> np.ndarray:
    """``wind`` [m/s, NED] of shape (3,) or (n, 3) as an (n, 3) float array."""
    if isinstance(wind, (str, bytes)):
        raise TypeError(f"wind must be a real numeric array, got {type(wind).__name__}")
    w = np.asarray(wind, dtype=float)
    if w.shape not in ((3,), (n, 3)):
        raise DimensionError(f"wind must have shape (3,) or ({n}, 3), got shape {w.shape}")
    return np.broadcast_to(w, (n, 3))


class RotorPyPlant:
    """All vehicles on RotorPy's multirotor dynamics over one control period (ZOH).

    The same interface as :class:`sims.plants.plant.Plant`
    (:class:`sims.plants.interface.PlantInterface`).

    Parameters
    ----------
    params : QuadrotorParams
        The controllers' design parameters (kept for :attr:`params`;
        typically :func:`sims.plants.rotorpy.vehicles.quadrotor_params` of the
        vehicle).  The flown vehicle is ``settings``'.
    n_vehicles : int
        Number of vehicles ``V`` (leader first).
    settings : PlantSettings
        ``model = "rotorpy"``: the vehicle, its scales and ``aero``.
    control_period : float, default 0.1
        Time the controls are held [s].
    limits : RunawayLimits, optional
        Bounds of :meth:`check`.
    vehicle_names : sequence of str, optional
        Names used in :meth:`check`'s messages.
    integrator : dict, optional
        ``solve_ivp`` keyword arguments; default :data:`DEFAULT_INTEGRATOR`.

    Raises
    ------
    TypeError, ValueError
        On a malformed argument, naming it.
    PlantNotAvailableError
        If RotorPy is not installed (the message says how to install it).
    """

    def __init__(
        self,
        params: QuadrotorParams,
        n_vehicles: int,
        *,
        settings: PlantSettings,
        control_period: float = 0.1,
        limits: RunawayLimits | None = None,
        vehicle_names: Sequence[str] | None = None,
        integrator: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        if not isinstance(settings, PlantSettings) or settings.model != "rotorpy":
            raise TypeError("settings must be a PlantSettings with model = 'rotorpy'")
        limits = RunawayLimits() if limits is None else limits
        if not isinstance(limits, RunawayLimits):
            raise TypeError(f"limits must be a RunawayLimits, got {type(limits).__name__}")
        require_rotorpy()
        from rotorpy.vehicles.multirotor import Multirotor

        self._params = params
        self._settings = settings
        self._n = as_positive_int("n_vehicles", n_vehicles)
        self._period = as_positive_scalar("control_period", control_period)
        self._limits = limits
        self._safe = safe_bounds(limits)
        self._names = validated_names(vehicle_names, self._n)
        self._quad = flown_quad_params(settings)
        self._flown = quadrotor_params(self._quad)
        self._rotor_limits = rotor_thrust_limits(self._quad)
        kwargs = dict(DEFAULT_INTEGRATOR if integrator is None else integrator)
        self._vehicles = [
            Multirotor(
                self._quad,
                control_abstraction="cmd_ctbm",
                aero=settings.aero,
                integrator_kwargs=kwargs,
            )
            for _ in range(self._n)
        ]
        self._speeds: np.ndarray | None = None  # rotor speeds [rad/s] (V, 4)
        self._applied = np.full((self._n, _N_CONTROLS), np.nan)

    # ------------------------------------------------------------------ properties
    @property
    def params(self) -> QuadrotorParams:
        """The controllers' design parameters."""
        return self._params

    @property
    def flown_params(self) -> QuadrotorParams:
        """The flown vehicle's parameters in our terms (``g = 9.81``, RotorPy's)."""
        return self._flown

    @property
    def quad_params(self) -> dict[str, Any]:
        """The flown vehicle's RotorPy parameter dict (a copy)."""
        return copy.deepcopy(self._quad)

    @property
    def settings(self) -> PlantSettings:
        """The ``[plant]`` settings flown."""
        return self._settings

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles ``V``."""
        return self._n

    @property
    def control_period(self) -> float:
        """Time the controls are held [s]."""
        return self._period

    @property
    def rotor_limits(self) -> tuple[float, float]:
        """Each rotor's thrust range [N] at the vehicle's rotor speed limits."""
        return self._rotor_limits

    @property
    def rotor_speeds(self) -> np.ndarray | None:
        """Rotor speeds (V, 4) [rad/s] after the last step, ``None`` before the first."""
        return None if self._speeds is None else self._speeds.copy()

    @property
    def limits(self) -> RunawayLimits:
        """Bounds of :meth:`check`."""
        return self._limits

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        """Names used in messages, leader first."""
        return self._names

    @property
    def applied_controls(self) -> np.ndarray:
        """Controls of the clipped rotor commands of the last :meth:`step`, (V, 4); NaN before."""
        return self._applied

    # ------------------------------------------------------------------ stepping
    def step(self, states: Any, controls: Any, wind: Any = None) -> np.ndarray:
        """Advance every vehicle by one control period with the controls held.

        Parameters
        ----------
        states : array_like, shape (V, 12)
            Our states (:data:`formctl.dynamics.STATES`), NED / FRD.
        controls : array_like, shape (V, 4)
            ``[T_total, M_phi, M_theta, M_psi]`` [N, N m], sent as ``cmd_ctbm``.
        wind : array_like, shape (3,) or (V, 3), optional
            Wind velocity [m/s, NED] held over the period; acts through
            RotorPy's aerodynamics (none with ``aero = False``).  Default calm.

        Returns
        -------
        numpy.ndarray, shape (V, 12)
            Our states at ``t_k + control_period``; a vehicle whose state or
            controls are not finite gets NaN (:meth:`check` names it).

        Raises
        ------
        DimensionError, TypeError
            If ``states``, ``controls`` or ``wind`` has the wrong shape or type.
        """
        x = as_block("states", states, (self._n, _N_STATES))
        u = as_block("controls", controls, (self._n, _N_CONTROLS))
        w = np.zeros((self._n, 3)) if wind is None else _as_wind(wind, self._n)
        if self._speeds is None:  # spun up to the first command, as our plant's rotors
            self._speeds = np.array(
                [self._commanded_speeds(v, x[i], u[i]) for i, v in enumerate(self._vehicles)]
            )
        out = np.full((self._n, _N_STATES), np.nan)
        applied = np.full((self._n, _N_CONTROLS), np.nan)
        for i, vehicle in enumerate(self._vehicles):
            if not np.isfinite(np.concatenate((x[i], u[i], w[i]))).all():
                continue  # NaN rows: check() names the vehicle
            state = rotorpy_state(x[i], self._speeds[i], w[i])
            control = ctbm_from_controls(u[i])
            speeds = np.clip(
                vehicle.get_cmd_motor_speeds(state, control),
                vehicle.rotor_speed_min,
                vehicle.rotor_speed_max,
            )
            applied[i] = self._controls_of(vehicle, speeds)
            new = vehicle.step(state, control, self._period)
            self._speeds[i] = new["rotor_speeds"]
            out[i] = state_from_rotorpy(new, psi_near=x[i, 8])
        self._applied = applied
        return out

    def _commanded_speeds(self, vehicle: Any, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        if not (np.isfinite(x).all() and np.isfinite(u).all()):
            return np.zeros(4)
        state = rotorpy_state(x, np.zeros(4))
        speeds = vehicle.get_cmd_motor_speeds(state, ctbm_from_controls(u))
        return np.clip(speeds, vehicle.rotor_speed_min, vehicle.rotor_speed_max)

    @staticmethod
    def _controls_of(vehicle: Any, speeds: np.ndarray) -> np.ndarray:
        """Our controls of rotor speeds, through RotorPy's allocation ``f_to_TM``."""
        tm = vehicle.f_to_TM @ (vehicle.k_eta * speeds**2)
        return controls_from_ctbm(tm[0], tm[1:4])

    def check(self, states: Any, controls: Any) -> tuple[ExitStatus | None, str]:
        """Non-finite and runaway states, as :meth:`sims.plants.plant.Plant.check`.

        Parameters
        ----------
        states : array_like, shape (V, 12)
            The vehicles' 12-states.
        controls : array_like, shape (V, 4)
            Their controls [N, N m].

        Returns
        -------
        status : ExitStatus or None
            ``None``, or a non-finite / runaway status.
        message : str
            Naming the vehicle (``""`` with no status).
        """
        x = as_block("states", states, (self._n, _N_STATES))
        u = as_block("controls", controls, (self._n, _N_CONTROLS))
        return check_runaway(x, u, self._limits, self._safe, self._names)

    def __repr__(self) -> str:
        return (
            f"RotorPyPlant(vehicle={self._settings.vehicle_name!r}, n_vehicles={self._n}, "
            f"control_period={self._period:g}, aero={self._settings.aero})"
        )
