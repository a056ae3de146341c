r"""The true vehicle: what the plant flies when it is not the controllers' design model.

The paper's plant is its design model (eqs. 3-12, Table 4).  A ``[plant]``
section (:class:`PlantSettings`) makes the flown vehicle differ from the one
the controllers were designed for, which keep the nominal parameters:

* **scales** of the mass, the inertia, the rotor thrust coefficient ``k_T``
  (every rotor gives ``thrust_scale`` times what it was asked) and the arm;
* **linear drag** per body axis on the velocity relative to the air,
  ``F_B = -D (V_B - R_I2B V_wind)`` [N], which is how wind acts;
* a **first-order motor lag**, ``tau T_i' = T_i,cmd - T_i``, on each rotor's
  thrust (four more states per vehicle, integrated with the rest);
* **rotor limits** ``[t_min, t_max]`` on each rotor's thrust.

The commands go through the *nominal* mixer to rotor thrusts (what the
flight controller's allocation does), are scaled by ``thrust_scale`` and
clipped, lag, and act through the *true* mixer (arm ``L * arm_scale``).

The right-hand side :func:`rhs` is written once, generic over NumPy and
CasADi, on top of :func:`formctl.dynamics.equations_of_motion`.

``model = "rotorpy"`` flies RotorPy's multirotor instead of these equations
(:mod:`sims.plants.rotorpy.plant`, chosen by :func:`sims.plants.interface.make_plant`);
of the fields above only the mass and inertia scales apply there.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np

from formctl.actuators import rotor_pair
from formctl.dynamics import equations_of_motion, inertial_to_body, mixer
from formctl.params import QuadrotorParams
from solvers.validation import as_positive_scalar

from .rotorpy.vehicles import VEHICLES

__all__ = ["DEFAULT_VEHICLE", "PLANT_MODELS", "PlantSettings", "TrueVehicle", "rhs"]

#: Names of ``plant.model``: our EOM (eqs. 3-12) or RotorPy's multirotor.
PLANT_MODELS = ("formctl", "rotorpy")
#: RotorPy vehicle flown when ``plant.vehicle`` is not given.
DEFAULT_VEHICLE = "hummingbird"


@dataclass(frozen=True)
class PlantSettings:
    """The true vehicle relative to the design one (``[plant]``); defaults: identical.

    Parameters
    ----------
    mass_scale : float, default 1.0
        True / nominal mass, > 0.
    inertia_scale : float, default 1.0
        True / nominal moments of inertia (all three), > 0.
    thrust_scale : float, default 1.0
        True / nominal rotor thrust coefficient, > 0.
    arm_scale : float, default 1.0
        True / nominal arm length, > 0.
    drag : (float, float, float), default (0, 0, 0)
        Linear drag coefficients along the body x, y, z axes [N s/m], >= 0.
        Default 0 (the paper's plant has none, and no wind can act on it).
    motor_time_constant : float, default 0.0
        Time constant of each rotor's first-order thrust lag [s], >= 0;
        0: the thrust follows the command at once.
    rotor_limits : (t_min, t_max), optional
        Each rotor's thrust range [N].  Default: unlimited.
    model : {"formctl", "rotorpy"}, default "formctl"
        Whose dynamics fly: ours (eqs. 3-12, :class:`sims.plants.plant.Plant`) or
        RotorPy's multirotor (:class:`sims.plants.rotorpy.plant.RotorPyPlant`, the
        optional extra ``formctl[rotorpy]``; ``docs/rotorpy.md``).  With
        ``"rotorpy"`` the controllers are designed from the vehicle's
        parameter file, ``mass_scale`` and ``inertia_scale`` make the flown
        vehicle differ from it, and ``thrust_scale``, ``arm_scale``, ``drag``,
        ``motor_time_constant`` and ``rotor_limits`` must keep their defaults
        (RotorPy allocates with the flown vehicle's own coefficients and
        models its own drag, motor dynamics and rotor speed limits).
    vehicle : {"hummingbird", "crazyflie"}, optional
        RotorPy's parameter file (AscTec Hummingbird, 0.5 kg; Crazyflie 2.0,
        30 g); only with ``model = "rotorpy"``, where it defaults to
        ``"hummingbird"``.
    aero : bool, default True
        RotorPy's aerodynamics (parasitic frame drag, rotor drag, induced
        inflow, translational lift); only with ``model = "rotorpy"``, where
        the wind acts through them.

    Raises
    ------
    TypeError, ValueError
        On a value of the wrong type or range, naming the field.

    Examples
    --------
    >>> round(PlantSettings(mass_scale=1.2).true_params(QuadrotorParams()).m, 12)
    1.8
    >>> PlantSettings().is_nominal
    True
    """

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    thrust_scale: float = 1.0
    arm_scale: float = 1.0
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    motor_time_constant: float = 0.0
    rotor_limits: tuple[float, float] | None = None
    model: str = "formctl"
    vehicle: str | None = None
    aero: bool = True

    def __post_init__(self) -> None:
        for name in ("mass_scale", "inertia_scale", "thrust_scale", "arm_scale"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))
        drag = self.drag
        if isinstance(drag, (str, bytes)) or np.ndim(drag) != 1 or len(drag) != 3:
            raise ValueError(f"drag must be 3 coefficients [N s/m] (body x, y, z), got {drag!r}")
        object.__setattr__(
            self,
            "drag",
            tuple(
                as_positive_scalar(f"drag[{i}]", v, allow_zero=True) for i, v in enumerate(drag)
            ),
        )
        tau = as_positive_scalar("motor_time_constant", self.motor_time_constant, allow_zero=True)
        object.__setattr__(self, "motor_time_constant", tau)
        if self.rotor_limits is not None:
            object.__setattr__(self, "rotor_limits", rotor_pair(self.rotor_limits))
        self._check_model()

    def _check_model(self) -> None:
        if not isinstance(self.model, str) or self.model not in PLANT_MODELS:
            raise ValueError(f"model must be one of {', '.join(PLANT_MODELS)}, got {self.model!r}")
        if not isinstance(self.aero, bool):
            raise TypeError(f"aero must be true or false, got {type(self.aero).__name__}")
        if self.model == "formctl":
            if self.vehicle is not None:
                raise ValueError(
                    f"vehicle names a RotorPy vehicle, only used with model = 'rotorpy', "
                    f"got {self.vehicle!r} with model = 'formctl'"
                )
            if not self.aero:
                raise ValueError("aero is RotorPy's switch, only used with model = 'rotorpy'")
            return
        if self.vehicle is not None and (
            not isinstance(self.vehicle, str) or self.vehicle not in VEHICLES
        ):
            raise ValueError(f"vehicle must be one of {', '.join(VEHICLES)}, got {self.vehicle!r}")
        why = {
            "thrust_scale": "RotorPy allocates with the flown vehicle's own k_eta",
            "arm_scale": "RotorPy allocates with the flown vehicle's own rotor positions",
            "drag": "RotorPy models its own drag (aero)",
            "motor_time_constant": "RotorPy models its own motor dynamics (tau_m)",
            "rotor_limits": "RotorPy's limits are the vehicle's rotor speed range",
        }
        defaults = PlantSettings()
        for name, reason in why.items():
            if getattr(self, name) != getattr(defaults, name):
                raise ValueError(
                    f"{name} must keep its default with model = 'rotorpy' ({reason}), "
                    f"got {getattr(self, name)!r}"
                )

    @property
    def vehicle_name(self) -> str | None:
        """The RotorPy vehicle flown (``vehicle`` or its default), ``None`` for our plant."""
        if self.model != "rotorpy":
            return None
        return self.vehicle or DEFAULT_VEHICLE

    @property
    def is_nominal(self) -> bool:
        """True when the flown vehicle is the design model (rotor limits aside)."""
        return (
            self.mass_scale == self.inertia_scale == self.thrust_scale == self.arm_scale == 1.0
            and not any(self.drag)
            and self.motor_time_constant == 0.0
        )

    def true_params(self, nominal: QuadrotorParams) -> QuadrotorParams:
        """The flown vehicle's parameters.

        Parameters
        ----------
        nominal : QuadrotorParams
            The design vehicle's.

        Returns
        -------
        QuadrotorParams
            ``nominal`` with the mass, inertia and arm scaled (the thrust
            coefficient is not one of its fields: ``thrust_scale`` acts in the
            plant).
        """
        i = self.inertia_scale
        return dataclasses.replace(
            nominal,
            m=nominal.m * self.mass_scale,
            Ixx=nominal.Ixx * i,
            Iyy=nominal.Iyy * i,
            Izz=nominal.Izz * i,
            L=nominal.L * self.arm_scale,
        )


class TrueVehicle(NamedTuple):
    """Constants of :func:`rhs` for one vehicle (hashable: the CasADi graph is cached on it).

    Parameters
    ----------
    params : QuadrotorParams
        The flown vehicle's parameters (:meth:`PlantSettings.true_params`).
    drag : (float, float, float)
        Linear drag coefficients along the body x, y, z axes [N s/m].
    motor_time_constant : float
        Rotor thrust lag [s]; 0: none.
    """

    params: QuadrotorParams  # the flown vehicle's
    drag: tuple[float, float, float]
    motor_time_constant: float

    @classmethod
    def of(cls, settings: PlantSettings, nominal: QuadrotorParams) -> TrueVehicle:
        """The vehicle ``settings`` make of the design ``nominal``.

        Parameters
        ----------
        settings : PlantSettings
            ``[plant]``.
        nominal : QuadrotorParams
            The design vehicle's parameters.

        Returns
        -------
        TrueVehicle
        """
        return cls(settings.true_params(nominal), settings.drag, settings.motor_time_constant)


def rhs(
    xs: Any, rotors: Any, commands: Any, wind: Any, v: TrueVehicle, ns: ModuleType
) -> tuple[list[Any], list[Any]]:
    """Derivatives of the 12-state and the 4 rotor thrusts, written once for every backend.

    Every input is a sequence of components: NumPy arrays of a common shape
    (any number of vehicles at once) or CasADi scalars.  Without motor lag the
    rotors follow the commands at once: the commands act and ``rotors`` is
    returned unchanged (zero derivative).

    Parameters
    ----------
    xs : sequence of 12 components
        The 12-state (:data:`formctl.dynamics.STATES`) [m, m/s, rad, rad/s].
    rotors : sequence of 4 components
        The actual rotor thrusts [N].
    commands : sequence of 4 components
        The commanded rotor thrusts [N], already scaled and clipped.
    wind : sequence of 3 components
        The wind velocity [m/s, NED].
    v : TrueVehicle
        The flown vehicle.
    ns : module
        ``numpy`` or ``casadi``, whose ``sin`` and ``cos`` are used.

    Returns
    -------
    xdot : list of 12 components
        The state derivative (eqs. 3-12, plus drag).
    rdot : list of 4 components
        The rotor thrusts' derivative [N/s].
    """
    lag = v.motor_time_constant
    thrusts = rotors if lag > 0.0 else commands
    mix = mixer(v.params)
    controls = [sum(mix[i, j] * thrusts[j] for j in range(4)) for i in range(4)]
    xdot = equations_of_motion(xs, controls, v.params, ns)
    if any(v.drag):
        phi, theta, psi = xs[6], xs[7], xs[8]
        air = inertial_to_body(
            wind[0],
            wind[1],
            wind[2],
            ns.sin(phi),
            ns.cos(phi),
            ns.sin(theta),
            ns.cos(theta),
            ns.sin(psi),
            ns.cos(psi),
        )
        for axis in range(3):
            if v.drag[axis]:
                xdot[3 + axis] = xdot[3 + axis] - v.drag[axis] / v.params.m * (
                    xs[3 + axis] - air[axis]
                )
    if lag > 0.0:
        rdot = [(commands[j] - rotors[j]) / lag for j in range(4)]
    else:
        rdot = [0.0 * rotors[j] for j in range(4)]
    return xdot, rdot
