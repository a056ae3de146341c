"""The linear design models of the quadrotor: eqs. (13)-(14), (38), (43)-(44).

The hover linearisation :func:`linearized` is the CasADi Jacobian of the
equations of motion of :mod:`formctl.dynamics` (written once there), and the
horizontal model of eq. (44) is obtained from it with the ``T_s`` / ``T_u``
transformation of eq. (43).  The names of :mod:`formctl.dynamics` (the EOM,
the mixer, :data:`STATES`, ...) are importable from here as well.

References
----------
Hsu, Chen et al., "Quadrotor Formation Strategies Based on Distributed
Consensus and Model Predictive Controls", Sections 3.2 and 6.1.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_batch, read_only

from .dynamics import (
    CONTROLS,
    STATES,
    casadi_dynamics,
    controls_from_thrusts,
    derivatives,
    equilibrium,
    inertial_velocity,
    mixer,
    rotation_i2b,
    saturate_controls,
    thrusts_from_controls,
)
from .params import QuadrotorParams, as_params

if TYPE_CHECKING:
    import control as ct

__all__ = [
    "CONTROLS",
    "HORIZONTAL_INDEX",
    "HORIZONTAL_STATES",
    "STATES",
    "VERTICAL_STATES",
    "casadi_dynamics",
    "control_transform",
    "controls_from_thrusts",
    "derivatives",
    "equilibrium",
    "horizontal",
    "horizontal_scale",
    "horizontal_state",
    "inertial_velocity",
    "linearized",
    "mixer",
    "physical_moments",
    "rotation_i2b",
    "saturate_controls",
    "state_transform",
    "thrusts_from_controls",
    "vertical",
    "vertical_state",
]

#: Names of the normalised horizontal state of eq. (43), in order.
HORIZONTAL_STATES = ("x", "y", "u", "v", "theta~", "phi~", "q~", "p~")
#: Names of the vertical state of eq. (38), in order.
VERTICAL_STATES = ("h", "w")

#: Indices into the 12-state of ``[x, y, u, v, theta, phi, q, p]`` (eq. 43 order).
HORIZONTAL_INDEX = (0, 1, 3, 4, 7, 6, 10, 9)
_N_STATES, _N_CONTROLS = len(STATES), len(CONTROLS)
#: Indices into the controls of ``[M_theta, M_phi]`` (eq. 43 order).
_HORIZONTAL_INPUT_IDX = (2, 1)


# --------------------------------------------------------------------------- parameters
class _Derived(NamedTuple):
    """The eq. (43) scalings of one parameter set, built once (read-only arrays)."""

    horizontal_scale: NDArray[np.float64]  # x~_h = horizontal_scale * x_h, i.e. diag(T_s^-1)
    tu_diag: NDArray[np.float64]  # diag(T_u)
    # The same as Python floats, for the one-vehicle path of physical_moments.
    tu_floats: tuple[float, float]


@functools.lru_cache(maxsize=64)
def _derived(p: QuadrotorParams) -> _Derived:
    scale = read_only(1.0 / np.diag(state_transform(p)))
    tu = read_only(np.diag(control_transform(p)).copy())
    t_theta, t_phi = tu.tolist()
    return _Derived(scale, tu, (t_theta, t_phi))


# --------------------------------------------------------------------------- linearisation
@functools.lru_cache(maxsize=16)
def _hover_jacobians(p: QuadrotorParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    import casadi as ca  # lazy, see _casadi_dynamics

    f = casadi_dynamics(p)
    x = ca.SX.sym("x", _N_STATES)
    u = ca.SX.sym("u", _N_CONTROLS)
    xdot = f(x, u)
    jac = ca.Function("hover_jacobians", [x, u], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)])
    A, B = jac(*equilibrium(p))
    # "+ 0.0" turns the -0.0 entries CasADi produces into +0.0 (cleaner printouts).
    return read_only(np.array(A, dtype=float) + 0.0), read_only(np.array(B, dtype=float) + 0.0)


def linearized(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """Hover linearisation of the full EOM, eqs. (13)-(14) in one 12-state model.

    Obtained from the EOM themselves: the CasADi Jacobian of
    :func:`casadi_dynamics` at :func:`equilibrium` (``x = 0``,
    ``u = [m g, 0, 0, 0]``).  State and input are the small disturbances
    ``Delta x`` and ``Delta u`` of Tables 1-2, in the orders of
    :data:`STATES` and :data:`CONTROLS`.

    Parameters
    ----------
    params : QuadrotorParams, optional
        The vehicle; Table 4 by default.

    Returns
    -------
    control.StateSpace
        Continuous time, ``A`` (12x12), ``B`` (12x4), ``C = I_12``, ``D = 0``,
        with state, input and output names.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.

    Examples
    --------
    >>> sys = linearized()
    >>> float(sys.A[3, 7])  # u' = -g theta, eq. (13)
    -9.807
    """
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    A, B = _hover_jacobians(as_params(params))
    return ct.ss(
        A.copy(),
        B.copy(),
        np.eye(_N_STATES),
        np.zeros((_N_STATES, _N_CONTROLS)),
        states=list(STATES),
        inputs=list(CONTROLS),
        outputs=list(STATES),
        name="hover",
    )


# --------------------------------------------------------------------------- eq. (43)-(44)
def state_transform(params: QuadrotorParams | None = None) -> NDArray[np.float64]:
    """``T_s`` of eq. (43): physical ``x_h = T_s @ x~_h``.

    ``x_h = [x, y, u, v, theta, phi, q, p]`` and
    ``x~_h = [x, y, u, v, -g theta, g phi, -g q, g p]``.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Supplies ``g``; Table 4 by default.

    Returns
    -------
    numpy.ndarray, shape (8, 8)
        ``diag(1, 1, 1, 1, -1/g, 1/g, -1/g, 1/g)``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.
    """
    p = as_params(params)
    return np.diag([1.0, 1.0, 1.0, 1.0, -1.0 / p.g, 1.0 / p.g, -1.0 / p.g, 1.0 / p.g])


def control_transform(params: QuadrotorParams | None = None) -> NDArray[np.float64]:
    """``T_u`` of eq. (43): physical ``[M_theta, M_phi] = T_u @ [M~_theta, M~_phi]``.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Supplies ``g``, ``Ixx``, ``Iyy``; Table 4 by default.

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        ``diag(-Iyy/g, Ixx/g)`` [kg m^2 / (m/s^2)].

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.
    """
    p = as_params(params)
    return np.diag([-p.Iyy / p.g, p.Ixx / p.g])


def horizontal(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """The normalised horizontal model of eqs. (43)-(44).

    The physical pitch and roll axes of eq. (13) are the rows/columns
    ``[x, y, u, v, theta, phi, q, p]`` and inputs ``[M_theta, M_phi]`` of
    :func:`linearized`; they are transformed with ``T_s`` and ``T_u``:
    ``A~ = T_s^-1 A T_s``, ``B~ = T_s^-1 B T_u``, which gives the pure chain of
    integrators of eq. (44), independent of the parameters (up to round-off
    in the products ``g * (1/g)``).

    Parameters
    ----------
    params : QuadrotorParams, optional
        The vehicle; Table 4 by default.

    Returns
    -------
    control.StateSpace
        Continuous-time, state ``[x, y, u, v, th~, ph~, q~, p~]``, inputs
        ``[M~_theta, M~_phi]`` [m/s^4], output ``C = I_8``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.

    Examples
    --------
    >>> float(horizontal().A[2, 4])  # u' = theta~, eq. (44)
    1.0
    """
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    p = as_params(params)
    A12, B12 = _hover_jacobians(p)
    A = A12[np.ix_(HORIZONTAL_INDEX, HORIZONTAL_INDEX)]
    B = B12[np.ix_(HORIZONTAL_INDEX, _HORIZONTAL_INPUT_IDX)]
    Ts, Tu = state_transform(p), control_transform(p)
    Ts_inv = np.diag(1.0 / np.diag(Ts))
    return ct.ss(
        Ts_inv @ A @ Ts,
        Ts_inv @ B @ Tu,
        np.eye(8),
        np.zeros((8, 2)),
        states=list(HORIZONTAL_STATES),
        inputs=["M~theta", "M~phi"],
        name="horizontal",
    )


def vertical(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """The vertical model of eq. (38): state ``[h, w]``, input ``dT`` [N].

    ``h = -z`` is the altitude [m] (up positive) and ``w`` the body z-velocity
    [m/s] (down positive), so ``h' = -w`` and ``w' = -dT / m`` (eq. 14).

    Parameters
    ----------
    params : QuadrotorParams, optional
        Supplies ``m``; Table 4 by default.

    Returns
    -------
    control.StateSpace
        Continuous-time, state ``[h, w]``, input ``dT`` [N], output ``C = I_2``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.
    """
    import control as ct  # lazy: `import formctl` stays free of python-control (~1.4 s)

    p = as_params(params)
    A = np.array([[0.0, -1.0], [0.0, 0.0]])
    B = np.array([[0.0], [-1.0 / p.m]])
    return ct.ss(
        A,
        B,
        np.eye(2),
        np.zeros((2, 1)),
        states=list(VERTICAL_STATES),
        inputs=["dT"],
        name="vertical",
    )


def horizontal_state(
    state12: ArrayLike, params: QuadrotorParams | None = None
) -> NDArray[np.float64]:
    """Normalised horizontal state ``x~_h`` of eq. (43) from full 12-states.

    ``x~_h = T_s^-1 x_h = [x, y, u, v, -g theta, g phi, -g q, g p]``.

    Parameters
    ----------
    state12 : array_like, shape (12,) or (n, 12)
        Full states in the order of :data:`STATES`.
    params : QuadrotorParams, optional
        Supplies ``g``; defaults to Table 4.

    Returns
    -------
    numpy.ndarray, shape (8,) or (n, 8)
        In the order of :data:`HORIZONTAL_STATES`.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or malformed ``state12``.

    Examples
    --------
    >>> s = [0.0] * 7 + [0.5] + [0.0] * 4  # theta = 0.5 rad
    >>> float(horizontal_state(s)[4])  # theta~ = -g theta
    -4.9035
    """
    x = as_batch("state12", state12, _N_STATES)
    return x[..., HORIZONTAL_INDEX] * horizontal_scale(params)


def horizontal_scale(params: QuadrotorParams | None = None) -> NDArray[np.float64]:
    """``diag(T_s^-1)`` of eq. (43): ``x~_h = horizontal_scale * x_h`` (read-only, cached).

    Parameters
    ----------
    params : QuadrotorParams, optional
        Supplies ``g``; defaults to Table 4.

    Returns
    -------
    numpy.ndarray, shape (8,)
        ``[1, 1, 1, 1, -g, g, -g, g]``, applied to the 12-state's entries
        :data:`HORIZONTAL_INDEX` (eq. 43 is written once: here).

    Examples
    --------
    >>> horizontal_scale().tolist()
    [1.0, 1.0, 1.0, 1.0, -9.807, 9.807, -9.807, 9.807]
    """
    return _derived(as_params(params)).horizontal_scale


def vertical_state(state12: ArrayLike) -> NDArray[np.float64]:
    """Vertical state ``[h, w]`` of eq. (38) from full 12-states, ``h = -z`` [m].

    Parameters
    ----------
    state12 : array_like, shape (12,) or (n, 12)
        Full states in the order of :data:`STATES`.

    Returns
    -------
    numpy.ndarray, shape (2,) or (n, 2)
        ``[h, w]`` [m, m/s] in the order of :data:`VERTICAL_STATES`.

    Raises
    ------
    DimensionError, NonFiniteError
        On a malformed ``state12``.

    Examples
    --------
    >>> vertical_state([0, 0, -3.0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0]).tolist()
    [3.0, 0.5]
    """
    x = as_batch("state12", state12, _N_STATES)
    return np.stack([-x[..., 2], x[..., 5]], axis=-1)


def physical_moments(
    mtilde: ArrayLike, params: QuadrotorParams | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Physical moments from the normalised controls: ``U_h = T_u u~_h`` (eq. 43).

    Parameters
    ----------
    mtilde : array_like, shape (2,) or (n, 2)
        ``[M~_theta, M~_phi]`` [m/s^4].
    params : QuadrotorParams, optional
        Supplies ``g``, ``Ixx``, ``Iyy``; defaults to Table 4.

    Returns
    -------
    (M_theta, M_phi) : tuple of numpy.ndarray
        [N m], each of shape ``()`` or ``(n,)``.  Note the order follows eq.
        (43), which is the reverse of :data:`CONTROLS`.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or malformed ``mtilde``.

    Examples
    --------
    >>> m_theta, m_phi = physical_moments([-9.807, 0.0])
    >>> round(float(m_theta), 12)  # -Iyy/g * (-g)
    0.022
    """
    p = as_params(params)
    d = _derived(p)
    if type(mtilde) is np.ndarray and mtilde.shape == (2,) and mtilde.dtype == np.float64:
        # One vehicle's plan.first, every control step: float products, the same values.
        m_theta, m_phi = mtilde.tolist()
        if math.isfinite(m_theta + m_phi):
            t_theta, t_phi = d.tu_floats
            return np.array(m_theta * t_theta), np.array(m_phi * t_phi)
    if (
        type(mtilde) is np.ndarray
        and mtilde.ndim == 2
        and mtilde.shape[1] == 2
        and mtilde.dtype == np.float64
        and math.isfinite(float(mtilde.sum()))
    ):
        m = mtilde * d.tu_diag  # a fleet's first controls, every step: already valid
    else:
        m = as_batch("mtilde", mtilde, 2) * d.tu_diag
    return m[..., 0], m[..., 1]
