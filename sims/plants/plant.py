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
a :class:`sims.log.ExitStatus` and a message a user can read.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from formctl.actuators import rotor_pair
from formctl.dynamics import CONTROLS, STATES, casadi_dynamics, derivatives_unchecked, mixer
from formctl.exceptions import DimensionError
from formctl.params import QuadrotorParams
from sims.log import ExitStatus
from sims.plants.airframe import PlantSettings, TrueVehicle, rhs
from solvers.validation import as_positive_int, as_positive_scalar

if TYPE_CHECKING:
    import casadi

__all__ = [
    "BACKENDS",
    "COMPILE_FROM",
    "DEFAULT_INTEGRATION_STEP",
    "Plant",
    "PlantSettings",
    "RunawayLimits",
    "check_runaway",
    "safe_bounds",
    "substeps",
]

#: Names accepted by :class:`Plant`'s ``backend``.
BACKENDS = ("casadi", "numpy")

_N_STATES = len(STATES)
_N_CONTROLS = len(CONTROLS)
# Indices into the 12-state, see formctl.models.STATES.
_POSITION = slice(0, 3)
_VELOCITY = slice(3, 6)
_TILT = slice(6, 8)  # phi, theta; psi is free to wind up
_RATES = slice(9, 12)
#: From this many vehicles on, ``native=None`` compiles the period function to
#: native code (:mod:`sims.plants.compiled`; ~7x faster, the same numbers): the one-off
#: compilation (~1 s, then cached on disk) pays for itself within a minute of
#: flight of a large formation, and small ones do not need it.
COMPILE_FROM = 16
#: RK4 step of the plant [s] (not in the paper): 10 steps per 0.1 s control
#: period, so the fastest closed-loop mode (yaw inner loop, ~5 rad/s) is resolved
#: ~100 times over.
DEFAULT_INTEGRATION_STEP = 0.01

# control_period / integration_step may be off an integer by round-off only
# (0.1 / 0.01 = 10.000000000000002).
_RATIO_RTOL = 1e-9


@dataclass(frozen=True)
class RunawayLimits:
    """Bounds past which a vehicle is declared lost (:attr:`ExitStatus.RUNAWAY`).

    None of them is in the paper; they only have to lie far outside any flight
    the controllers are meant to fly (Section 7: ``|phi|, |theta| <= 25 deg``,
    cruise speeds of a few m/s, a maneuver a few hundred metres wide) and
    inside the range where the model still means something (eq. 9 is singular
    at ``theta = 90 deg``).

    Attributes
    ----------
    max_tilt_deg : float
        Largest ``|phi|`` and ``|theta|`` [deg], in ``(0, 90)``.  Default 80.
    max_speed : float
        Largest speed ``||(u, v, w)||`` [m/s] (the body velocity has the
        inertial speed's norm).  Default 50.
    max_distance : float
        Largest distance ``||(x, y, z)||`` from the origin of frame I [m].
        Default 10 km.
    max_rate : float
        Largest body angular speed ``||(p, q, r)||`` [rad/s].  Default 10
        (573 deg/s, several times what a hover-linearised attitude loop
        commands).

    Raises
    ------
    TypeError
        If a field is not a real number.
    ValueError
        If a field is not positive, or ``max_tilt_deg >= 90``.
    NonFiniteError
        If a field is NaN or inf.

    Examples
    --------
    >>> RunawayLimits(max_tilt_deg=60.0).max_speed
    50.0
    """

    max_tilt_deg: float = 80.0
    max_speed: float = 50.0
    max_distance: float = 10_000.0
    max_rate: float = 10.0

    def __post_init__(self) -> None:
        for name in ("max_tilt_deg", "max_speed", "max_distance", "max_rate"):
            object.__setattr__(self, name, as_positive_scalar(name, getattr(self, name)))
        if self.max_tilt_deg >= 90.0:
            raise ValueError(
                "max_tilt_deg must be < 90 (eq. (9) is singular at theta = 90 deg), "
                f"got {self.max_tilt_deg}"
            )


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
            function = _mapped(
                _true_period_function(self._vehicle, self._h, self._substeps), self._n, native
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
            function = _mapped(_period_function(params, self._h, self._substeps), self._n, native)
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

        return _rk4_pair(f, x, r, h, self._substeps)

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
def as_block(name: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    """A float array of exactly ``shape``; finiteness is :meth:`Plant.check`'s job."""
    if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
        raise TypeError(f"{name} must be a real numeric array, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name} must be a real numeric array, got {type(value).__name__}"
        ) from exc
    if arr.shape != shape:
        raise DimensionError(f"{name} must have shape {shape}, got shape {arr.shape}")
    return arr


def substeps(control_period: Any, integration_step: Any) -> tuple[float, int]:
    """The validated control period [s] and the RK4 steps it is integrated in.

    Raises
    ------
    ValueError, TypeError
        If either is not a positive number, or ``integration_step`` does not
        divide ``control_period`` into a whole number of steps.

    Examples
    --------
    >>> substeps(0.1, 0.01)
    (0.1, 10)
    """
    period = as_positive_scalar("control_period", control_period)
    h = as_positive_scalar("integration_step", integration_step)
    ratio = period / h
    n = round(ratio)
    if n < 1 or abs(ratio - n) > _RATIO_RTOL * ratio:
        raise ValueError(
            f"integration_step must divide control_period ({period:g} s) into a whole number "
            f"of steps, got {h:g} s ({ratio:.4g} steps)"
        )
    return period, n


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


def validated_names(names: Sequence[str] | None, n: int) -> tuple[str, ...]:
    if names is None:
        return ("leader", *(f"follower {i}" for i in range(1, n)))
    if isinstance(names, str) or not all(isinstance(s, str) for s in names):
        raise TypeError(f"vehicle_names must be a sequence of str, got {names!r}")
    out = tuple(names)
    if len(out) != n:
        raise ValueError(f"vehicle_names must name all {n} vehicles, got {len(out)} names")
    return out


def check_runaway(
    x: np.ndarray,
    u: np.ndarray,
    limits: RunawayLimits,
    safe: np.ndarray,
    names: Sequence[str],
) -> tuple[ExitStatus | None, str]:
    """:meth:`Plant.check` on validated (V, 12) states and (V, 4) controls, for every plant.

    ``safe`` is :func:`safe_bounds` of ``limits`` and ``names`` the vehicles' names.
    """
    # Per-component bounds inside the norm limits: one comparison settles the
    # usual case; NaN fails it too and falls through to the exact checks.
    if (np.abs(x) <= safe).all() and np.isfinite(u).all():
        return None, ""
    for name, block, labels in (("controls", u, CONTROLS), ("state", x, STATES)):
        bad = ~np.isfinite(block)
        if bad.any():
            v, c = np.argwhere(bad)[0]
            return ExitStatus.NON_FINITE, (
                f"{names[v]} {name} not finite: {labels[c]} = {block[v, c]}"
            )
    lim = limits
    tilt = np.degrees(np.abs(x[:, _TILT]))
    over = tilt > lim.max_tilt_deg
    if over.any():
        v, c = np.argwhere(over)[0]
        angle = STATES[6 + c]
        return ExitStatus.RUNAWAY, (
            f"{names[v]} tilted past {lim.max_tilt_deg:g} deg: "
            f"{angle} = {np.degrees(x[v, 6 + c]):.3g} deg"
        )
    norms = (
        ("speed", _VELOCITY, lim.max_speed, "m/s", "max_speed"),
        ("distance from the origin", _POSITION, lim.max_distance, "m", "max_distance"),
        ("body angular speed", _RATES, lim.max_rate, "rad/s", "max_rate"),
    )
    for label, part, bound, unit, field in norms:
        # hypot: the norm of components near 1e154 (whose squares overflow) is exact.
        size = np.hypot.reduce(x[:, part], axis=1)
        if (size > bound).any():
            v = int(np.argmax(size > bound))
            size_text = _magnitude(size[v])
            return ExitStatus.RUNAWAY, (
                f"{names[v]} {label} {size_text} {unit} exceeds {field} = {bound:g} {unit}"
            )
    return None, ""


def _magnitude(value: float) -> str:
    """``value`` to 0.01 where that is readable, else to three digits (1.34e+154)."""
    return f"{value:.2f}" if value < 1e9 else f"{value:.3g}"


def safe_bounds(lim: RunawayLimits) -> np.ndarray:
    """Per-component bounds that imply every limit of :meth:`Plant.check`."""
    safe = np.full(_N_STATES, np.finfo(float).max)  # psi: any finite value
    root3 = math.sqrt(3.0)
    safe[_POSITION] = lim.max_distance / root3
    safe[_VELOCITY] = lim.max_speed / root3
    safe[_TILT] = math.radians(lim.max_tilt_deg)
    safe[_RATES] = lim.max_rate / root3
    safe.setflags(write=False)
    return safe


@functools.lru_cache(maxsize=32)
def _mapped(function: casadi.Function, n_vehicles: int, native: bool) -> casadi.Function:
    """``function`` of one vehicle mapped over ``n_vehicles`` (columns), compiled if
    ``native`` and a C compiler is at hand (:mod:`sims.plants.compiled`)."""
    if native:
        from .compiled import compiled

        function = compiled(function) or function
    return function.map(n_vehicles)


@functools.lru_cache(maxsize=16)
def _period_function(params: QuadrotorParams, h: float, substeps: int) -> casadi.Function:
    """``(x[12], u[4]) -> x(t + substeps h)`` of one vehicle: RK4 unrolled, controls constant.

    Cached: building costs ~20 ms (a graph of ~360 operations per substep).
    """
    import casadi as ca  # lazy: `import sims` stays free of CasADi

    f = casadi_dynamics(params)
    x0 = ca.SX.sym("x", _N_STATES)
    u = ca.SX.sym("u", _N_CONTROLS)
    x = x0
    for _ in range(substeps):
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # cse merges the repeated subexpressions (sin/cos of the same angles) of the unrolled graph.
    return ca.Function("plant_period", [x0, u], [ca.cse(x)], ["x", "u"], ["x_next"])


def _rk4_pair(f: Any, x: Any, r: Any, h: float, substeps: int) -> tuple[Any, Any]:
    """``substeps`` classical RK4 steps of ``(x, r)' = f(x, r)``, on NumPy arrays or CasADi SX."""
    for _ in range(substeps):
        k1x, k1r = f(x, r)
        k2x, k2r = f(x + h / 2 * k1x, r + h / 2 * k1r)
        k3x, k3r = f(x + h / 2 * k2x, r + h / 2 * k2r)
        k4x, k4r = f(x + h * k3x, r + h * k3r)
        x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        r = r + h / 6 * (k1r + 2 * k2r + 2 * k3r + k4r)
    return x, r


@functools.lru_cache(maxsize=16)
def _true_period_function(vehicle: TrueVehicle, h: float, substeps: int) -> casadi.Function:
    """``(x, r, c, w) -> (x, r)`` after ``substeps`` RK4 steps of :func:`sims.plants.airframe.rhs`.

    One vehicle: ``x`` its 12 states, ``r`` its 4 rotor thrusts, ``c`` the 4
    commanded rotor thrusts and ``w`` the wind (3), both held over the period.
    """
    import casadi as ca

    x0, r0 = ca.SX.sym("x", _N_STATES), ca.SX.sym("r", 4)
    c, w = ca.SX.sym("c", 4), ca.SX.sym("w", 3)
    cs, ws = ca.vertsplit(c), ca.vertsplit(w)

    def f(x: Any, r: Any) -> tuple[Any, Any]:
        xd, rd = rhs(ca.vertsplit(x), ca.vertsplit(r), cs, ws, vehicle, ca)
        return ca.vertcat(*xd), ca.vertcat(*rd)

    x, r = _rk4_pair(f, x0, r0, h, substeps)
    return ca.Function(
        "true_plant_period",
        [x0, r0, c, w],
        [ca.cse(x), ca.cse(r)],
        ["x", "r", "c", "w"],
        ["x_next", "r_next"],
    )
