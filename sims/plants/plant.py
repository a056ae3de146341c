"""The plant: every vehicle's nonlinear 6DOF EOM, integrated over one control period.

The controllers update every ``control_period`` (0.1 s, Section 6.1); between
updates the controls are held (zero-order hold) and the EOM of eqs. (3)-(11)
(:mod:`formctl.models`) are integrated with the classical fixed-step
Runge-Kutta method (RK4).  The paper integrates with Simulink's 6DOF block
(Section 6.2, Fig. 7); its solver settings are not given.

Two backends compute the same arithmetic:

``"casadi"`` (default)
    One CasADi ``SX`` function of a whole control period (the RK4 substeps
    unrolled, controls constant), mapped over the vehicles and evaluated
    through a bound buffer: one call per control step, about 50 us for four
    vehicles at 10 substeps, no Python loop and no array conversions.
``"numpy"``
    The plain RK4 loop on :func:`formctl.dynamics.derivatives_unchecked`
    (about 1-2 ms per control step), kept as the reference.

:meth:`Plant.check` flags non-finite and runaway states after each step with
a :class:`sims.log.ExitStatus` and a message a user can read
(:mod:`sims.plants.checks`).  The integrator itself, RK4 unrolled into CasADi
functions, is :mod:`sims.plants.integrator`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from formctl.actuators import rotor_pair
from formctl.dynamics import CONTROLS, STATES, derivatives_unchecked, mixer
from formctl.params import QuadrotorParams
from sims.log import ExitStatus
from sims.plants.airframe import PlantSettings, TrueVehicle, rhs
from sims.plants.checks import (
    RunawayLimits,
    as_block,
    check_runaway,
    safe_bounds,
    validated_names,
)
from sims.plants.integrator import (
    COMPILE_FROM,
    DEFAULT_INTEGRATION_STEP,
    period_function,
    rk4_pair,
    substeps,
    true_period_function,
    vehicles_function,
)
from solvers.validation import as_positive_int

__all__ = [
    "BACKENDS",
    "COMPILE_FROM",
    "DEFAULT_INTEGRATION_STEP",
    "Plant",
    "PlantSettings",
    "RunawayLimits",
]

#: Names accepted by :class:`Plant`'s ``backend``.
BACKENDS = ("casadi", "numpy")

_N_STATES = len(STATES)
_N_CONTROLS = len(CONTROLS)


_DEFAULT_LIMITS = RunawayLimits()


class Plant:
    """All vehicles' 6DOF dynamics over one control period, controls held (ZOH).

    Parameters
    ----------
    params : QuadrotorParams, optional
        Vehicle parameters, the same for every vehicle; default Table 4.
    n_vehicles : int, default 4
        Number of vehicles ``V`` (leader first).
    integration_step : float, default 0.01
        RK4 step [s]; ``control_period`` must be an integer multiple of it.
    control_period : float, default 0.1
        Time the controls are held [s] (Section 6.1).
    rotor_limits : (t_min, t_max), optional
        Rotor thrust range [N], ``0 <= t_min < t_max``.  When given, the
        controls are mapped to rotor thrusts (inverse of eq. 12), clipped and
        mapped back before integration (as
        :func:`formctl.models.saturate_controls`); a vehicle with no rotor
        out of range keeps its controls bit for bit.  Default: no saturation
        (the paper gives no rotor limit).
    backend : {"casadi", "numpy"}, default "casadi"
        See the module docstring.
    limits : RunawayLimits, optional
        Bounds of :meth:`check`; default :class:`RunawayLimits()`.
    vehicle_names : sequence of str, optional
        Names used in :meth:`check`'s messages, leader first; default
        ``("leader", "follower 1", ...)``.
    native : bool, optional
        Evaluate the period function as native code compiled by the system's
        C compiler (:mod:`sims.plants.compiled`; the same numbers, ~7x faster),
        falling back on CasADi's virtual machine where none works.  Default:
        from :data:`COMPILE_FROM` vehicles on.  ``backend="casadi"`` only.
    truth : PlantSettings, optional
        The flown vehicle where it differs from ``params``
        (:mod:`sims.plants.airframe`: mass, inertia, thrust and arm scales, drag,
        motor lag, rotor limits); ``params`` stay the design parameters.
        Its ``rotor_limits`` replace the argument of that name (give one).

    Raises
    ------
    TypeError
        If ``params`` or ``limits`` has the wrong type, or a number is not a
        number.
    ValueError
        If ``control_period`` is not an integer multiple of
        ``integration_step``, ``rotor_limits`` is not ``0 <= t_min < t_max``
        with ``4 t_max >= m g``, ``backend`` is unknown, or
        ``vehicle_names`` does not name every vehicle.

    Examples
    --------
    >>> import numpy as np
    >>> plant = Plant(n_vehicles=2)
    >>> x = np.zeros((2, 12))
    >>> u = np.tile([plant.params.hover_thrust, 0.0, 0.0, 0.0], (2, 1))
    >>> bool(np.all(plant.step(x, u) == 0.0))  # hover stays put
    True
    >>> plant.check(x, u)
    (None, '')
    """

    def __init__(
        self,
        params: QuadrotorParams | None = None,
        n_vehicles: int = 4,
        *,
        integration_step: float = DEFAULT_INTEGRATION_STEP,
        control_period: float = 0.1,
        rotor_limits: tuple[float, float] | None = None,
        backend: str = "casadi",
        limits: RunawayLimits = _DEFAULT_LIMITS,
        vehicle_names: Sequence[str] | None = None,
        truth: PlantSettings | None = None,
        native: bool | None = None,
    ) -> None:
        if params is None:
            params = QuadrotorParams()
        if not isinstance(params, QuadrotorParams):
            raise TypeError(
                f"params must be a QuadrotorParams or None, got {type(params).__name__}"
            )
        if not isinstance(limits, RunawayLimits):
            raise TypeError(f"limits must be a RunawayLimits, got {type(limits).__name__}")
        self._params = params
        self._limits = limits
        self._n = as_positive_int("n_vehicles", n_vehicles)
        self._period, self._substeps = substeps(control_period, integration_step)
        self._h = self._period / self._substeps
        if truth is not None and not isinstance(truth, PlantSettings):
            raise TypeError(f"truth must be a PlantSettings or None, got {type(truth).__name__}")
        if truth is not None and truth.rotor_limits is not None:
            if rotor_limits is not None:
                raise ValueError("give rotor_limits or truth.rotor_limits, not both")
            rotor_limits = truth.rotor_limits
        self._truth = truth or PlantSettings()
        flown = self._truth.true_params(params)
        self._rotor_limits = _rotor_limits(rotor_limits, flown)
        # The design model flown (the paper's case) keeps the plain, bit-for-bit path.
        self._vehicle = None if self._truth.is_nominal else TrueVehicle.of(self._truth, params)
        self._true_mixer = mixer(flown)
        self._rotors: np.ndarray | None = None  # actual rotor thrusts, with motor lag
        self._calm = np.zeros((self._n, 3))  # the wind when none is given (read only)
        self._calm.setflags(write=False)
        self._names = validated_names(vehicle_names, self._n)
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self._backend = backend
        if native is not None and not isinstance(native, bool):
            raise TypeError(f"native must be a bool or None, got {type(native).__name__}")
        native = self._n >= COMPILE_FROM if native is None else native

        self._mixer = mixer(params)
        self._mixer_inv = np.linalg.inv(self._mixer)
        self._safe = safe_bounds(limits)
        self._applied = np.full((self._n, _N_CONTROLS), np.nan)
        if backend == "casadi" and self._vehicle is not None:
            self._x_in = np.zeros((self._n, _N_STATES))
            self._r_in = np.zeros((self._n, 4))
            self._c_in = np.zeros((self._n, 4))
            self._w_in = np.zeros((self._n, 3))
            self._x_out = np.zeros((self._n, _N_STATES))
            self._r_out = np.zeros((self._n, 4))
            function = vehicles_function(
                true_period_function(self._vehicle, self._h, self._substeps), self._n, native
            )
            self._buffer, self._evaluate = function.buffer()
            for i, arr in enumerate((self._x_in, self._r_in, self._c_in, self._w_in)):
                self._buffer.set_arg(i, memoryview(arr))  # type: ignore[call-arg,arg-type]
            self._buffer.set_res(0, memoryview(self._x_out))  # type: ignore[call-arg,arg-type]
            self._buffer.set_res(1, memoryview(self._r_out))  # type: ignore[call-arg,arg-type]
        elif backend == "casadi":
            # Bound once: CasADi reads and writes these arrays in place. A C-ordered
            # (V, 12) block is the column-major 12 x V matrix the mapped function wants.
            self._x_in = np.zeros((self._n, _N_STATES))
            self._u_in = np.zeros((self._n, _N_CONTROLS))
            self._x_out = np.zeros((self._n, _N_STATES))
            function = vehicles_function(
                period_function(params, self._h, self._substeps), self._n, native
            )
            self._buffer, self._evaluate = function.buffer()
            # CasADi's stubs declare set_arg(i, buffer, size); its Python API takes
            # any object with the buffer protocol and reads the size from it.
            self._buffer.set_arg(0, memoryview(self._x_in))  # type: ignore[call-arg,arg-type]
            self._buffer.set_arg(1, memoryview(self._u_in))  # type: ignore[call-arg,arg-type]
            self._buffer.set_res(0, memoryview(self._x_out))  # type: ignore[call-arg,arg-type]

    # ------------------------------------------------------------------ properties
    @property
    def params(self) -> QuadrotorParams:
        """Vehicle parameters."""
        return self._params

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles ``V``."""
        return self._n

    @property
    def control_period(self) -> float:
        """Time the controls are held [s]."""
        return self._period

    @property
    def integration_step(self) -> float:
        """RK4 step actually used, ``control_period / substeps`` [s]."""
        return self._h

    @property
    def substeps(self) -> int:
        """RK4 steps per control period."""
        return self._substeps

    @property
    def backend(self) -> str:
        """``"casadi"`` or ``"numpy"``."""
        return self._backend

    @property
    def rotor_limits(self) -> tuple[float, float] | None:
        """``(t_min, t_max)`` [N], or ``None`` without saturation."""
        return self._rotor_limits

    @property
    def truth(self) -> PlantSettings:
        """The flown vehicle relative to :attr:`params` (all defaults: the same)."""
        return self._truth

    @property
    def rotor_thrusts(self) -> np.ndarray | None:
        """Actual rotor thrusts (V, 4) [N] after the last step with motor lag, else ``None``."""
        return None if self._rotors is None else self._rotors.copy()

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
        """Controls integrated by the last :meth:`step`, (V, 4), after saturation.

        A new array per step (safe to keep); NaN before the first step.
        """
        return self._applied

    # ------------------------------------------------------------------ stepping
    def step(self, states: Any, controls: Any, wind: Any = None) -> np.ndarray:
        """Advance every vehicle by one control period with the controls held.

        Parameters
        ----------
        states : array_like, shape (V, 12)
            States at ``t_k``, order of :data:`formctl.models.STATES`.
        controls : array_like, shape (V, 4)
            Commanded ``[T_total, M_phi, M_theta, M_psi]`` over ``[t_k, t_k+1)``
            [N, N m]; ``T_total = m g + dT`` (Section 6.2).  Saturated
            through the mixer when ``rotor_limits`` is set; the result is
            :attr:`applied_controls`.
        wind : array_like, shape (3,) or (V, 3), optional
            Wind velocity [m/s, NED] held over the period; it acts through
            ``truth.drag`` only (no drag: no effect).  Default calm.

        Returns
        -------
        numpy.ndarray, shape (V, 12)
            States at ``t_k + control_period``; a new array.

        Raises
        ------
        DimensionError
            If ``states`` or ``controls`` does not have the shape above.
        TypeError
            If they are not real numeric arrays.

        Notes
        -----
        Non-finite entries are not refused: they propagate, and
        :meth:`check` turns them into :attr:`ExitStatus.NON_FINITE` with
        the vehicle and the quantity named, so the run keeps its log.
        """
        x = as_block("states", states, (self._n, _N_STATES))
        if self._vehicle is not None:
            u_cmd = as_block("controls", controls, (self._n, _N_CONTROLS))
            return self._step_true(x, u_cmd, wind)
        u = self._saturate(as_block("controls", controls, (self._n, _N_CONTROLS)))
        self._applied = u
        if self._backend == "casadi":
            self._x_in[...] = x
            self._u_in[...] = u
            self._evaluate()
            return self._x_out.copy()
        return self._rk4_numpy(x, u)

    def _step_true(self, x: np.ndarray, u: np.ndarray, wind: Any) -> np.ndarray:
        """One period of the flown vehicle (:mod:`sims.plants.airframe`)."""
        commands = (u @ self._mixer_inv.T) * self._truth.thrust_scale
        if self._rotor_limits is not None:
            commands = np.clip(commands, *self._rotor_limits)
        if self._rotors is None:  # spun up to the first command
            self._rotors = commands.copy()
        calm = wind is None
        w = self._calm if calm else np.broadcast_to(np.asarray(wind, float), self._calm.shape)
        lag = self._truth.motor_time_constant > 0.0
        if self._backend == "casadi":
            self._x_in[...] = x
            self._r_in[...] = self._rotors
            self._c_in[...] = commands
            self._w_in[...] = w
            self._evaluate()
            x_next, rotors = self._x_out.copy(), self._r_out.copy()
        else:
            x_next, rotors = self._rk4_true(x, self._rotors, commands, w)
        if lag:
            self._rotors = rotors
        self._applied = (rotors if lag else commands) @ self._true_mixer.T
        return x_next

    def _rk4_true(
        self, x: np.ndarray, r: np.ndarray, c: np.ndarray, w: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        v, h = self._vehicle, self._h
        assert v is not None

        def f(x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            xd, rd = rhs(x.T, r.T, c.T, w.T, v, np)
            return np.array(xd).T, np.array(rd).T

        return rk4_pair(f, x, r, h, self._substeps)

    def _saturate(self, u: np.ndarray) -> np.ndarray:
        if self._rotor_limits is None:
            return u.copy()
        t_min, t_max = self._rotor_limits
        thrusts = u @ self._mixer_inv.T
        clipped = (thrusts < t_min) | (thrusts > t_max)
        out = u.copy()
        rows = clipped.any(axis=1)
        if rows.any():
            out[rows] = np.clip(thrusts[rows], t_min, t_max) @ self._mixer.T
        return out

    def _rk4_numpy(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        f, p, h = derivatives_unchecked, self._params, self._h
        # Same operation order as the CasADi graph, so the backends agree to round-off.
        for _ in range(self._substeps):
            k1 = f(x, u, p)
            k2 = f(x + h / 2 * k1, u, p)
            k3 = f(x + h / 2 * k2, u, p)
            k4 = f(x + h * k3, u, p)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    # ------------------------------------------------------------------ runaway detection
    def check(self, states: Any, controls: Any) -> tuple[ExitStatus | None, str]:
        """Classify states and controls after a step: fine, non-finite or runaway.

        Checked in this order, the first hit is reported (lowest vehicle index
        first): non-finite controls, non-finite states, tilt ``|phi|`` or
        ``|theta|`` > ``max_tilt_deg``, speed > ``max_speed``, distance from
        the origin > ``max_distance``, body angular speed > ``max_rate``.

        Parameters
        ----------
        states : array_like, shape (V, 12)
        controls : array_like, shape (V, 4)
            Typically :attr:`applied_controls` of the step that produced ``states``.

        Returns
        -------
        (status, message) : (ExitStatus or None, str)
            ``(None, "")`` when every vehicle is within the limits, else
            :attr:`ExitStatus.NON_FINITE` or :attr:`ExitStatus.RUNAWAY` and
            a message naming the vehicle, the quantity, its value and the limit.

        Raises
        ------
        DimensionError, TypeError
            If ``states`` or ``controls`` has the wrong shape or is not numeric.

        Examples
        --------
        >>> import numpy as np
        >>> plant = Plant(n_vehicles=2, backend="numpy")
        >>> x = np.zeros((2, 12))
        >>> x[1, 6] = np.radians(85.0)
        >>> status, message = plant.check(x, np.zeros((2, 4)))
        >>> status.value, message
        ('runaway', 'follower 1 tilted past 80 deg: phi = 85 deg')
        """
        x = as_block("states", states, (self._n, _N_STATES))
        u = as_block("controls", controls, (self._n, _N_CONTROLS))
        return check_runaway(x, u, self._limits, self._safe, self._names)

    def __repr__(self) -> str:
        return (
            f"Plant(n_vehicles={self._n}, integration_step={self._h:g}, "
            f"control_period={self._period:g}, rotor_limits={self._rotor_limits}, "
            f"backend={self._backend!r}"
            + ("" if self._vehicle is None else f", truth={self._truth!r}")
            + ")"
        )


# --------------------------------------------------------------------------- helpers
def _rotor_limits(value: Any, params: QuadrotorParams) -> tuple[float, float] | None:
    if value is None:
        return None
    t_min, t_max = rotor_pair(value)
    if 4 * t_max < params.hover_thrust:
        raise ValueError(
            f"rotor_limits t_max = {t_max:g} N cannot hold hover: 4 t_max = {4 * t_max:g} N "
            f"< m g = {params.hover_thrust:g} N"
        )
    return t_min, t_max
