"""The plant's integrator: fixed-step RK4 over one control period, as CasADi functions.

The controls (and the wind) are held over a control period (zero-order
hold) and the period is integrated in :func:`substeps` classical RK4 steps
(:data:`DEFAULT_INTEGRATION_STEP`).  :func:`period_function` and
:func:`true_period_function` unroll those steps into one CasADi ``SX``
function of one vehicle (the design model of eqs. 3-11, or the flown
vehicle of :mod:`sims.plants.airframe`), and :func:`vehicles_function` maps
it over the formation, compiled to native code where asked
(:mod:`sims.plants.compiled`; :data:`COMPILE_FROM`).  :func:`rk4_pair` is
the RK4 step of a state and the rotors' thrusts, on NumPy arrays (the
reference backend) and CasADi expressions alike.

The functions are cached: building one costs ~20 ms, and a run builds it once.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

from formctl.dynamics import CONTROLS, STATES, casadi_dynamics
from formctl.params import QuadrotorParams
from sims.plants.airframe import TrueVehicle, rhs
from sims.plants.compiled import compiled
from solvers.validation import as_positive_scalar

if TYPE_CHECKING:
    import casadi

__all__ = [
    "COMPILE_FROM",
    "DEFAULT_INTEGRATION_STEP",
    "period_function",
    "rk4_pair",
    "substeps",
    "true_period_function",
    "vehicles_function",
]

_N_STATES = len(STATES)
_N_CONTROLS = len(CONTROLS)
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


def substeps(control_period: Any, integration_step: Any) -> tuple[float, int]:
    """The validated control period and the RK4 steps it is integrated in.

    Parameters
    ----------
    control_period : float
        Control period [s], > 0.
    integration_step : float
        RK4 step [s], > 0.

    Returns
    -------
    period : float
        ``control_period`` as a float [s].
    substeps : int
        RK4 steps per control period.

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


@functools.lru_cache(maxsize=32)
def vehicles_function(function: casadi.Function, n_vehicles: int, native: bool) -> casadi.Function:
    """``function`` of one vehicle mapped over ``n_vehicles`` vehicles (one column each).

    With ``native`` it is compiled to native code first, where a C compiler
    is at hand (:mod:`sims.plants.compiled`; the same numbers); otherwise,
    and where compiling fails, CasADi's virtual machine evaluates it.

    Parameters
    ----------
    function : casadi.Function
        One vehicle's period function (:func:`period_function`,
        :func:`true_period_function`).
    n_vehicles : int
        Number of vehicles ``V``.
    native : bool
        Compile to native code where possible.

    Returns
    -------
    casadi.Function
        Its inputs and outputs have ``V`` columns, one per vehicle.
    """
    if native:
        function = compiled(function) or function
    return function.map(n_vehicles)


@functools.lru_cache(maxsize=16)
def period_function(params: QuadrotorParams, h: float, substeps: int) -> casadi.Function:
    """``(x[12], u[4]) -> x(t + substeps h)`` of one vehicle: RK4 unrolled, controls constant.

    Cached: building costs ~20 ms (a graph of ~360 operations per substep).

    Parameters
    ----------
    params : QuadrotorParams
        The vehicle's parameters (eqs. 3-12 without drag or motor lag).
    h : float
        RK4 step [s].
    substeps : int
        RK4 steps per call.

    Returns
    -------
    casadi.Function
        Inputs ``x`` (12) and ``u`` (4, ``[T_total, M_phi, M_theta, M_psi]``
        [N, N m]), output ``x_next`` (12).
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


def rk4_pair(f: Any, x: Any, r: Any, h: float, substeps: int) -> tuple[Any, Any]:
    """``substeps`` classical RK4 steps of ``(x, r)' = f(x, r)``, on NumPy arrays or CasADi SX.

    Parameters
    ----------
    f : callable
        ``f(x, r) -> (xdot, rdot)``.
    x : numpy.ndarray or casadi.SX
        The state at the start.
    r : numpy.ndarray or casadi.SX
        The rotor thrusts [N] at the start.
    h : float
        RK4 step [s].
    substeps : int
        Number of steps.

    Returns
    -------
    x, r : numpy.ndarray or casadi.SX
        Both after ``substeps * h`` seconds.
    """
    for _ in range(substeps):
        k1x, k1r = f(x, r)
        k2x, k2r = f(x + h / 2 * k1x, r + h / 2 * k1r)
        k3x, k3r = f(x + h / 2 * k2x, r + h / 2 * k2r)
        k4x, k4r = f(x + h * k3x, r + h * k3r)
        x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        r = r + h / 6 * (k1r + 2 * k2r + 2 * k3r + k4r)
    return x, r


@functools.lru_cache(maxsize=16)
def true_period_function(vehicle: TrueVehicle, h: float, substeps: int) -> casadi.Function:
    """``(x, r, c, w) -> (x, r)`` after ``substeps`` RK4 steps of :func:`sims.plants.airframe.rhs`.

    One vehicle: ``x`` its 12 states, ``r`` its 4 rotor thrusts [N], ``c`` the
    4 commanded rotor thrusts [N] and ``w`` the wind (3, [m/s, NED]), both held
    over the period.

    Parameters
    ----------
    vehicle : TrueVehicle
        The flown vehicle.
    h : float
        RK4 step [s].
    substeps : int
        RK4 steps per call.

    Returns
    -------
    casadi.Function
        Inputs ``x``, ``r``, ``c``, ``w``; outputs ``x_next``, ``r_next``.
    """
    import casadi as ca

    x0, r0 = ca.SX.sym("x", _N_STATES), ca.SX.sym("r", 4)
    c, w = ca.SX.sym("c", 4), ca.SX.sym("w", 3)
    cs, ws = ca.vertsplit(c), ca.vertsplit(w)

    def f(x: Any, r: Any) -> tuple[Any, Any]:
        xd, rd = rhs(ca.vertsplit(x), ca.vertsplit(r), cs, ws, vehicle, ca)
        return ca.vertcat(*xd), ca.vertcat(*rd)

    x, r = rk4_pair(f, x0, r0, h, substeps)
    return ca.Function(
        "true_plant_period",
        [x0, r0, c, w],
        [ca.cse(x), ca.cse(r)],
        ["x", "r", "c", "w"],
        ["x_next", "r_next"],
    )
