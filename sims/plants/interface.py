"""What the closed loop asks of a plant, and the factory that builds one from ``[plant]``.

Two implementations: :class:`sims.plants.plant.Plant` (``plant.model = "formctl"``,
our eqs. 3-12 integrated with RK4) and :class:`sims.plants.rotorpy.plant.RotorPyPlant`
(``plant.model = "rotorpy"``, RotorPy's multirotor, the optional extra
``formctl[rotorpy]``).  :func:`nominal_params` gives the parameters the
controllers are designed from: the paper's Table 4 for ours, the vehicle's
parameter file for RotorPy's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from formctl.params import QuadrotorParams
from sims.log import ExitStatus
from sims.plants.airframe import PlantSettings
from sims.plants.checks import RunawayLimits
from sims.plants.integrator import DEFAULT_INTEGRATION_STEP
from sims.plants.plant import Plant

__all__ = ["PlantInterface", "make_plant", "nominal_params"]


# A Protocol's signature is typing's placeholder (*args, **kwargs): nothing to document.
@runtime_checkable
class PlantInterface(Protocol):  # numpydoc ignore=PR01
    """A plant the runner (:func:`sims.runner.run`) can fly: one step method, one check.

    States are our 12-states (:data:`formctl.dynamics.STATES`, NED / FRD),
    controls ``[T_total, M_phi, M_theta, M_psi]`` [N, N m], wind [m/s, NED].
    """

    @property
    def params(self) -> QuadrotorParams:
        """The controllers' design parameters."""
        ...

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles ``V``."""
        ...

    @property
    def control_period(self) -> float:
        """Time the controls are held [s]."""
        ...

    @property
    def rotor_limits(self) -> tuple[float, float] | None:
        """Each rotor's thrust range [N], or ``None`` when unlimited."""
        ...

    @property
    def limits(self) -> RunawayLimits:
        """Bounds of :meth:`check`."""
        ...

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        """Names used in messages, leader first."""
        ...

    @property
    def applied_controls(self) -> np.ndarray:
        """Controls (V, 4) that acted during the last :meth:`step`, after saturation."""
        ...

    def step(self, states: Any, controls: Any, wind: Any = None) -> np.ndarray:
        """The states one control period later, controls and wind held.

        Parameters
        ----------
        states : array_like, shape (V, 12)
            The vehicles' 12-states now.
        controls : array_like, shape (V, 4)
            ``[T_total, M_phi, M_theta, M_psi]`` [N, N m] of each vehicle.
        wind : array_like, shape (3,) or (V, 3), optional
            Wind velocity [m/s, NED]; default calm air.

        Returns
        -------
        numpy.ndarray, shape (V, 12)
        """
        ...

    def check(self, states: Any, controls: Any) -> tuple[ExitStatus | None, str]:
        """Whether the vehicles are still flying: non-finite values and runaway limits.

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
        ...


def nominal_params(settings: PlantSettings) -> QuadrotorParams:
    """The parameters the controllers are designed from for ``settings``' plant.

    ``"formctl"``: the paper's Table 4 (:class:`QuadrotorParams` defaults);
    ``"rotorpy"``: the vehicle's RotorPy parameter file
    (:func:`sims.plants.rotorpy.vehicles.quadrotor_params`), before the scales.

    Parameters
    ----------
    settings : PlantSettings
        ``[plant]``.

    Returns
    -------
    QuadrotorParams

    Raises
    ------
    PlantNotAvailableError
        For ``"rotorpy"`` without RotorPy installed.
    """
    if not isinstance(settings, PlantSettings):
        raise TypeError(f"settings must be a PlantSettings, got {type(settings).__name__}")
    name = settings.vehicle_name
    if name is None:
        return QuadrotorParams()
    from sims.plants.rotorpy.vehicles import quadrotor_params, vehicle_params

    return quadrotor_params(vehicle_params(name))


def make_plant(
    settings: PlantSettings,
    params: QuadrotorParams,
    n_vehicles: int,
    *,
    integration_step: float = DEFAULT_INTEGRATION_STEP,
    control_period: float = 0.1,
    vehicle_names: Sequence[str] | None = None,
    limits: RunawayLimits | None = None,
    native: bool | None = None,
) -> PlantInterface:
    """The plant of ``settings.model``, flying ``n_vehicles`` designed with ``params``.

    Parameters
    ----------
    settings : PlantSettings
        ``[plant]``: which model flies and how the flown vehicle differs.
    params : QuadrotorParams
        The controllers' design parameters (:func:`nominal_params`).
    n_vehicles : int
        Number of vehicles ``V``.
    integration_step : float, default :data:`~sims.plants.integrator.DEFAULT_INTEGRATION_STEP`
        Our RK4 step [s]; RotorPy's integrator chooses its own.
    control_period : float, default 0.1
        Time the controls are held [s].
    vehicle_names : sequence of str, optional
        Names for messages, leader first.
    limits : RunawayLimits, optional
        Bounds past which a vehicle is lost (default ``RunawayLimits()``).
    native : bool, optional
        :class:`sims.plants.plant.Plant`'s compiled period function (default:
        where a C compiler is at hand); RotorPy's plant ignores it.

    Returns
    -------
    PlantInterface
        A :class:`sims.plants.plant.Plant` or a
        :class:`sims.plants.rotorpy.plant.RotorPyPlant`.

    Raises
    ------
    TypeError, ValueError
        On a malformed argument.
    PlantNotAvailableError
        For ``"rotorpy"`` without RotorPy installed (with the install hint).
    """
    if not isinstance(settings, PlantSettings):
        raise TypeError(f"settings must be a PlantSettings, got {type(settings).__name__}")
    limits = RunawayLimits() if limits is None else limits
    if settings.model == "rotorpy":
        from sims.plants.rotorpy.plant import RotorPyPlant

        return RotorPyPlant(
            params,
            n_vehicles,
            settings=settings,
            control_period=control_period,
            limits=limits,
            vehicle_names=vehicle_names,
        )
    return Plant(
        params,
        n_vehicles,
        integration_step=integration_step,
        control_period=control_period,
        vehicle_names=vehicle_names,
        truth=settings,
        limits=limits,
        native=native,
    )
