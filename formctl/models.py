"""Quadrotor models: the nonlinear 6DOF EOM, the rotor mixer and the linearisations.

State order of the full model (NED inertial position, body velocities,
Euler angles, body rates), see :data:`STATES`::

    [x, y, z, u, v, w, phi, theta, psi, p, q, r]

Controls, see :data:`CONTROLS`: ``[T_total, M_phi, M_theta, M_psi]`` [N, N m, N m, N m].

The equations of motion (eqs. 3-11) are written once, in :func:`_eom`, generic
over the math backend, so that the same expressions serve NumPy (simulation,
:func:`derivatives`) and CasADi (:func:`casadi_dynamics`, Jacobians, nonlinear
MPC).  The hover linearisation :func:`linearized` is the CasADi Jacobian of
those expressions, and the horizontal model of eq. (44) is obtained from it
with the ``T_s`` / ``T_u`` transformation of eq. (43).

References
----------
Hsu, Chen et al., "Quadrotor Formation Strategies Based on Distributed
Consensus and Model Predictive Controls", Sections 3.1, 3.2 and 6.1.
"""

from __future__ import annotations

import functools
import math
from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple

import control as ct
import numpy as np

from solvers.validation import as_array, as_positive_scalar

from .exceptions import DimensionError
from .params import QuadrotorParams

if TYPE_CHECKING:
    import casadi

__all__ = [
    "CONTROLS",
    "HORIZONTAL_STATES",
    "STATES",
    "VERTICAL_STATES",
    "casadi_dynamics",
    "control_transform",
    "controls_from_thrusts",
    "derivatives",
    "equilibrium",
    "horizontal",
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

#: Names of the full 12-state of eqs. (8)-(11), in order.
STATES = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
#: Names of the four controls of eq. (12), in order.
CONTROLS = ("T_total", "M_phi", "M_theta", "M_psi")
#: Names of the normalised horizontal state of eq. (43), in order.
HORIZONTAL_STATES = ("x", "y", "u", "v", "theta~", "phi~", "q~", "p~")
#: Names of the vertical state of eq. (38), in order.
VERTICAL_STATES = ("h", "w")

#: Indices into the 12-state of ``[x, y, u, v, theta, phi, q, p]`` (eq. 43 order).
_HORIZONTAL_IDX = (0, 1, 3, 4, 7, 6, 10, 9)
#: Indices into the controls of ``[M_theta, M_phi]`` (eq. 43 order).
_HORIZONTAL_INPUT_IDX = (2, 1)
_N_STATES = 12
_N_CONTROLS = 4


# --------------------------------------------------------------------------- parameters
class _EomConstants(NamedTuple):
    g: float
    m: float
    Ixx: float
    Iyy: float
    Izz: float
    gyro_p: float  # (Iyy - Izz) / Ixx
    gyro_q: float  # (Izz - Ixx) / Iyy
    gyro_r: float  # (Ixx - Iyy) / Izz


class _Derived(NamedTuple):
    """Everything derived from one parameter set, built once (read-only arrays)."""

    eom: _EomConstants
    mixer: np.ndarray
    mixer_inv: np.ndarray
    horizontal_scale: np.ndarray  # x~_h = horizontal_scale * x_h, i.e. diag(T_s^-1)
    tu_diag: np.ndarray  # diag(T_u)


_DEFAULT_PARAMS = QuadrotorParams()


def _params(params: Any) -> QuadrotorParams:
    if params is None:
        return _DEFAULT_PARAMS
    if not isinstance(params, QuadrotorParams):
        raise TypeError(f"params must be a QuadrotorParams or None, got {type(params).__name__}")
    return params


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@functools.lru_cache(maxsize=64)
def _derived(p: QuadrotorParams) -> _Derived:
    # QuadrotorParams is a frozen dataclass, hence hashable: every constant
    # matrix is built and inverted once per parameter set, not once per step.
    eom = _EomConstants(
        g=p.g,
        m=p.m,
        Ixx=p.Ixx,
        Iyy=p.Iyy,
        Izz=p.Izz,
        gyro_p=(p.Iyy - p.Izz) / p.Ixx,
        gyro_q=(p.Izz - p.Ixx) / p.Iyy,
        gyro_r=(p.Ixx - p.Iyy) / p.Izz,
    )
    a = np.sqrt(2.0) / 2.0 * p.L
    k = p.k_tau
    mix = np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [a, a, -a, -a],
            [a, -a, -a, a],
            [-k, k, -k, k],
        ]
    )
    return _Derived(
        eom=eom,
        mixer=_readonly(mix),
        mixer_inv=_readonly(np.linalg.inv(mix)),
        horizontal_scale=_readonly(1.0 / np.diag(state_transform(p))),
        tu_diag=_readonly(np.diag(control_transform(p)).copy()),
    )


# --------------------------------------------------------------------------- validation
def _as_batch(name: str, value: Any, n: int) -> np.ndarray:
    """A finite float array of shape ``(..., n)``."""
    arr = as_array(name, value)
    if arr.ndim < 1 or arr.shape[-1] != n:
        raise DimensionError(f"{name} must have shape ({n},) or (k, {n}), got shape {arr.shape}")
    return arr


def _state_and_controls(state: Any, controls: Any) -> tuple[np.ndarray, np.ndarray]:
    x = _as_batch("state", state, _N_STATES)
    u = _as_batch("controls", controls, _N_CONTROLS)
    if x.shape[:-1] != u.shape[:-1]:
        raise DimensionError(
            "state and controls must have the same leading shape, got state shape "
            f"{x.shape} and controls shape {u.shape}"
        )
    return x, u


# --------------------------------------------------------------------------- the EOM
def _eom(xs: Any, us: Any, k: _EomConstants, ns: ModuleType) -> list[Any]:
    """Right-hand side of eqs. (8)-(11), written once for every backend.

    ``xs`` and ``us`` are sequences of the 12 state and 4 control components
    (NumPy arrays of any common shape, or CasADi ``SX``/``MX`` scalars) and
    ``ns`` is a namespace with ``sin`` and ``cos`` (``numpy`` or ``casadi``).
    Only ``+ - * /`` and ``sin``/``cos`` are used, so the expressions are also
    analytic in complex arguments (complex-step differentiation in the tests).
    """
    _, _, _, u, v, w, phi, theta, psi, p, q, r = xs
    thrust, m_phi, m_theta, m_psi = us
    s_phi, c_phi = ns.sin(phi), ns.cos(phi)
    s_th, c_th = ns.sin(theta), ns.cos(theta)
    s_psi, c_psi = ns.sin(psi), ns.cos(psi)

    # Eq. (8), R_B2I = Rz(psi) Ry(theta) Rx(phi) applied one factor at a time:
    # 18 flops instead of the 33 of the expanded matrix of eq. (5).
    v1 = c_phi * v - s_phi * w
    w1 = s_phi * v + c_phi * w
    u2 = c_th * u + s_th * w1
    x_dot = c_psi * u2 - s_psi * v1
    y_dot = s_psi * u2 + c_psi * v1
    z_dot = c_th * w1 - s_th * u

    # Eqs. (10)-(11): -omega x V plus gravity g R_I2B k_hat; the thrust acts along -b3 (eq. 1).
    g_c_th = k.g * c_th
    u_dot = r * v - q * w - k.g * s_th
    v_dot = p * w - r * u + s_phi * g_c_th
    w_dot = q * u - p * v + c_phi * g_c_th - thrust / k.m

    # Eq. (9); q S_phi + r C_phi is shared by phi' and psi'.
    sec_th = 1.0 / c_th
    qr_rot = q * s_phi + r * c_phi
    phi_dot = p + qr_rot * s_th * sec_th
    theta_dot = q * c_phi - r * s_phi
    psi_dot = qr_rot * sec_th

    # Euler's equations with I_J = diag(Ixx, Iyy, Izz) (eq. 4 and the text below it).
    p_dot = k.gyro_p * q * r + m_phi / k.Ixx
    q_dot = k.gyro_q * r * p + m_theta / k.Iyy
    r_dot = k.gyro_r * p * q + m_psi / k.Izz
    return [
        x_dot,
        y_dot,
        z_dot,
        u_dot,
        v_dot,
        w_dot,
        phi_dot,
        theta_dot,
        psi_dot,
        p_dot,
        q_dot,
        r_dot,
    ]


def _derivatives_unchecked(
    state: np.ndarray, controls: np.ndarray, params: QuadrotorParams
) -> np.ndarray:
    """:func:`derivatives` without validation, for fixed-step integrators.

    ``state`` ``(..., 12)`` and ``controls`` ``(..., 4)`` must be float (or
    complex) arrays with equal leading shape and ``params`` a
    :class:`QuadrotorParams` (not ``None``).
    """
    k = _derived(params).eom
    if state.ndim <= 2:
        # .T and np.array(list) are several microseconds cheaper than
        # moveaxis/stack, which matters at ~1e5 calls per run.
        return np.array(_eom(state.T, controls.T, k, np)).T
    xs = np.moveaxis(state, -1, 0)
    us = np.moveaxis(controls, -1, 0)
    return np.moveaxis(np.array(_eom(xs, us, k, np)), 0, -1)


def derivatives(state: Any, controls: Any, params: QuadrotorParams | None = None) -> np.ndarray:
    r"""Time derivative of the full state, the nonlinear EOM of eqs. (3)-(11).

    .. math::

        \dot{\mathbf p}_I = R_{B2I} V_B,\quad
        \dot V_B = -\omega_B \times V_B + g R_{I2B} \hat k - \tfrac{T_\mathrm{total}}{m}\hat b_3,

    the Euler-angle kinematics of eq. (9) and Euler's equations with a
    diagonal inertia tensor.

    Parameters
    ----------
    state : array_like, shape (12,) or (n, 12)
        ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` [m, m/s, rad, rad/s];
        position in the NED inertial frame, velocities and rates in the body
        frame.  ``|theta| < pi/2`` (eq. 9 is singular at ``cos(theta) = 0``).
    controls : array_like, shape (4,) or (n, 4)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m, N m, N m]; same leading
        shape as ``state``.
    params : QuadrotorParams, optional
        Defaults to Table 4.

    Returns
    -------
    numpy.ndarray
        Same shape as ``state``: ``d state / dt``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`, or an array is not numeric.
    DimensionError
        If the last axis is not 12 (state) / 4 (controls) or the leading shapes differ.
    NonFiniteError
        If ``state`` or ``controls`` holds NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> x0, u0 = equilibrium()
    >>> bool(np.all(derivatives(x0, u0) == 0.0))
    True
    """
    p = _params(params)
    x, u = _state_and_controls(state, controls)
    return _derivatives_unchecked(x, u, p)


def rotation_i2b(angles: Any) -> np.ndarray:
    """Rotation matrix ``R_I2B`` of eq. (5) (inertial to body coordinates).

    Parameters
    ----------
    angles : array_like, shape (3,) or (n, 3)
        Euler angles ``[phi, theta, psi]`` [rad] (ZYX convention).

    Returns
    -------
    numpy.ndarray, shape (3, 3) or (n, 3, 3)
        ``R_I2B``; its transpose is ``R_B2I`` of eqs. (6)-(8).

    Raises
    ------
    DimensionError, NonFiniteError
        If ``angles`` does not have a last axis of 3 or is not finite.

    Examples
    --------
    >>> import numpy as np
    >>> R = rotation_i2b([0.1, 0.2, 0.3])
    >>> bool(np.allclose(R @ R.T, np.eye(3)))  # eq. (6)
    True
    """
    a = _as_batch("angles", angles, 3)
    s, c = np.sin(a), np.cos(a)
    sf, st, sp = s[..., 0], s[..., 1], s[..., 2]
    cf, ct_, cp = c[..., 0], c[..., 1], c[..., 2]
    rows = [
        [ct_ * cp, ct_ * sp, -st],
        [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct_],
        [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct_],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def casadi_dynamics(params: QuadrotorParams | None = None) -> casadi.Function:
    """The EOM of :func:`derivatives` as a CasADi function.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Defaults to Table 4.

    Returns
    -------
    casadi.Function
        ``"f"``: ``(x[12], u[4]) -> (xdot[12])``, built from ``SX`` with the
        same expressions as :func:`derivatives`; callable on numbers, ``SX``
        or ``MX``.  Cached per parameter set.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.

    Examples
    --------
    >>> f = casadi_dynamics()
    >>> f.name(), f.size1_in(0), f.size1_in(1), f.size1_out(0)
    ('f', 12, 4, 12)
    """
    return _casadi_dynamics(_params(params))


@functools.lru_cache(maxsize=16)
def _casadi_dynamics(p: QuadrotorParams) -> casadi.Function:
    import casadi as ca  # lazy: `import formctl` must stay free of CasADi

    x = ca.SX.sym("x", _N_STATES)
    u = ca.SX.sym("u", _N_CONTROLS)
    xdot = ca.vertcat(*_eom(ca.vertsplit(x), ca.vertsplit(u), _derived(p).eom, ca))
    return ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])


# --------------------------------------------------------------------------- mixer
def mixer(params: QuadrotorParams | None = None) -> np.ndarray:
    r"""The 4x4 matrix of eq. (12): ``[T_total, M_phi, M_theta, M_psi] = M @ [T1..T4]``.

    .. math::

        M = \begin{bmatrix} 1 & 1 & 1 & 1\\ a & a & -a & -a\\ a & -a & -a & a\\
            -k_\tau & k_\tau & -k_\tau & k_\tau \end{bmatrix},\qquad
        a = \tfrac{\sqrt 2}{2} L,

    with the rotor reaction torque ``tau_i = k_tau T_i`` and the sign
    ``(-1)^i`` of eq. (2) already inside eq. (12)'s ``M_psi``.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Defaults to Table 4 (``k_tau`` is not in the paper, see
        :class:`QuadrotorParams`).

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        A new array.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.

    Examples
    --------
    >>> mixer()[0].tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    return _derived(_params(params)).mixer.copy()


def controls_from_thrusts(thrusts: Any, params: QuadrotorParams | None = None) -> np.ndarray:
    """Rotor thrusts ``[T1, T2, T3, T4]`` [N] to controls ``[T_total, M_phi, M_theta, M_psi]``.

    Eq. (12); ``thrusts`` has shape ``(4,)`` or ``(n, 4)``, the result the same.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or a ``thrusts`` that is not finite with last axis 4.

    Examples
    --------
    >>> controls_from_thrusts([1.0, 1.0, 1.0, 1.0]).tolist()
    [4.0, 0.0, 0.0, 0.0]
    """
    d = _derived(_params(params))
    return _as_batch("thrusts", thrusts, 4) @ d.mixer.T


def thrusts_from_controls(controls: Any, params: QuadrotorParams | None = None) -> np.ndarray:
    """Controls ``[T_total, M_phi, M_theta, M_psi]`` to rotor thrusts ``[T1..T4]`` [N].

    The inverse of eq. (12), through the mixer inverse computed once per
    parameter set.  ``controls`` has shape ``(4,)`` or ``(n, 4)``.  No
    saturation is applied (see :func:`saturate_controls`).

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or a ``controls`` that is not finite with last axis 4.

    Examples
    --------
    >>> thrusts_from_controls([4.0, 0.0, 0.0, 0.0]).round(12).tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    d = _derived(_params(params))
    return _as_batch("controls", controls, 4) @ d.mixer_inv.T


def saturate_controls(
    controls: Any,
    params: QuadrotorParams | None = None,
    *,
    t_min: float = 0.0,
    t_max: float,
) -> np.ndarray:
    """Clip the rotor thrusts behind ``controls`` to ``[t_min, t_max]``, map back.

    The controls are mapped to rotor thrusts (inverse of eq. 12), each rotor
    is clipped independently and the result is mapped back with eq. (12).
    This is plain per-rotor clipping: it does not prioritise attitude over
    thrust, so a saturated rotor changes every component.

    Parameters
    ----------
    controls : array_like, shape (4,) or (n, 4)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m, N m, N m].
    params : QuadrotorParams, optional
        Defaults to Table 4.
    t_min : float, default 0.0
        Smallest rotor thrust [N], >= 0 (rotors only push).
    t_max : float
        Largest rotor thrust [N], > ``t_min``.  Required: the paper gives no
        rotor limit.  Hover needs ``4 t_max >= m g``.

    Returns
    -------
    numpy.ndarray
        Saturated controls, same shape as ``controls``.

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or malformed ``controls``.
    ValueError
        If ``t_min < 0`` or ``t_max <= t_min``.

    Examples
    --------
    >>> saturate_controls([40.0, 0.0, 0.0, 0.0], t_max=5.0).round(12).tolist()
    [20.0, 0.0, 0.0, 0.0]
    """
    d = _derived(_params(params))
    t_min = as_positive_scalar("t_min", t_min, allow_zero=True)
    t_max = as_positive_scalar("t_max", t_max)
    if t_max <= t_min:
        raise ValueError(f"t_max must be > t_min = {t_min}, got {t_max}")
    thrusts = _as_batch("controls", controls, 4) @ d.mixer_inv.T
    return np.clip(thrusts, t_min, t_max) @ d.mixer.T


# --------------------------------------------------------------------------- linearisation
def equilibrium(params: QuadrotorParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Hover equilibrium of Tables 1-2: ``x0 = 0`` (12,), ``u0 = [m g, 0, 0, 0]`` (4,).

    Any position is an equilibrium too (``x0 = x_Init`` etc. in the tables);
    the origin is returned because the EOM do not depend on position.
    ``psi0 = 0`` as in Table 2.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.

    Examples
    --------
    >>> x0, u0 = equilibrium()
    >>> u0.tolist()
    [14.7105, 0.0, 0.0, 0.0]
    """
    p = _params(params)
    return np.zeros(_N_STATES), np.array([p.m * p.g, 0.0, 0.0, 0.0])


@functools.lru_cache(maxsize=16)
def _hover_jacobians(p: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
    import casadi as ca  # lazy, see _casadi_dynamics

    f = _casadi_dynamics(p)
    x = ca.SX.sym("x", _N_STATES)
    u = ca.SX.sym("u", _N_CONTROLS)
    xdot = f(x, u)
    jac = ca.Function("hover_jacobians", [x, u], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)])
    A, B = jac(*equilibrium(p))
    # "+ 0.0" turns the -0.0 entries CasADi produces into +0.0 (cleaner printouts).
    return _readonly(np.array(A, dtype=float) + 0.0), _readonly(np.array(B, dtype=float) + 0.0)


def linearized(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """Hover linearisation of the full EOM, eqs. (13)-(14) in one 12-state model.

    Obtained from the EOM themselves: the CasADi Jacobian of
    :func:`casadi_dynamics` at :func:`equilibrium` (``x = 0``,
    ``u = [m g, 0, 0, 0]``).  State and input are the small disturbances
    ``Delta x`` and ``Delta u`` of Tables 1-2, in the orders of
    :data:`STATES` and :data:`CONTROLS`.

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
    A, B = _hover_jacobians(_params(params))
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
def state_transform(params: QuadrotorParams | None = None) -> np.ndarray:
    """``T_s`` of eq. (43): physical ``x_h = T_s @ x~_h``.

    ``x_h = [x, y, u, v, theta, phi, q, p]`` and
    ``x~_h = [x, y, u, v, -g theta, g phi, -g q, g p]``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.
    """
    p = _params(params)
    return np.diag([1.0, 1.0, 1.0, 1.0, -1.0 / p.g, 1.0 / p.g, -1.0 / p.g, 1.0 / p.g])


def control_transform(params: QuadrotorParams | None = None) -> np.ndarray:
    """``T_u`` of eq. (43): physical ``[M_theta, M_phi] = T_u @ [M~_theta, M~_phi]``.

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.
    """
    p = _params(params)
    return np.diag([-p.Iyy / p.g, p.Ixx / p.g])


def horizontal(params: QuadrotorParams | None = None) -> ct.StateSpace:
    """The normalised horizontal model of eqs. (43)-(44).

    The physical pitch and roll axes of eq. (13) are the rows/columns
    ``[x, y, u, v, theta, phi, q, p]`` and inputs ``[M_theta, M_phi]`` of
    :func:`linearized`; they are transformed with ``T_s`` and ``T_u``:
    ``A~ = T_s^-1 A T_s``, ``B~ = T_s^-1 B T_u``, which gives the pure chain of
    integrators of eq. (44), independent of the parameters (up to round-off
    in the products ``g * (1/g)``).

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
    p = _params(params)
    A12, B12 = _hover_jacobians(p)
    A = A12[np.ix_(_HORIZONTAL_IDX, _HORIZONTAL_IDX)]
    B = B12[np.ix_(_HORIZONTAL_IDX, _HORIZONTAL_INPUT_IDX)]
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

    Raises
    ------
    TypeError
        If ``params`` is not a :class:`QuadrotorParams`.
    """
    p = _params(params)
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


def horizontal_state(state12: Any, params: QuadrotorParams | None = None) -> np.ndarray:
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
    x = _as_batch("state12", state12, _N_STATES)
    return _horizontal_unchecked(x, _params(params))


def _horizontal_unchecked(x: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Eq. (43)'s ``T_s^-1`` on validated 12-states (the one place it is written)."""
    return x[..., _HORIZONTAL_IDX] * _derived(p).horizontal_scale


def vertical_state(state12: Any) -> np.ndarray:
    """Vertical state ``[h, w]`` of eq. (38) from full 12-states, ``h = -z`` [m].

    Parameters
    ----------
    state12 : array_like, shape (12,) or (n, 12)
        Full states in the order of :data:`STATES`.

    Returns
    -------
    numpy.ndarray, shape (2,) or (n, 2)

    Raises
    ------
    DimensionError, NonFiniteError
        On a malformed ``state12``.

    Examples
    --------
    >>> vertical_state([0, 0, -3.0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0]).tolist()
    [3.0, 0.5]
    """
    x = _as_batch("state12", state12, _N_STATES)
    return np.stack([-x[..., 2], x[..., 5]], axis=-1)


def physical_moments(
    mtilde: Any, params: QuadrotorParams | None = None
) -> tuple[np.ndarray, np.ndarray]:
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
    d = _derived(_params(params))
    m = _as_batch("mtilde", mtilde, 2) * d.tu_diag
    return m[..., 0], m[..., 1]


def _inertial_velocity_one(x: np.ndarray) -> np.ndarray:
    u, v, w, phi, theta, psi = x[3:9].tolist()
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct_ = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    sfst, cfst = sf * st, cf * st
    return np.array(
        [
            ct_ * cp * u + (sfst * cp - cf * sp) * v + (cfst * cp + sf * sp) * w,
            ct_ * sp * u + (sfst * sp + cf * cp) * v + (cfst * sp - sf * cp) * w,
            -st * u + sf * ct_ * v + cf * ct_ * w,
        ]
    )


def inertial_velocity(state12: Any) -> np.ndarray:
    """Inertial velocity ``[x', y', z']`` of eqs. (7)-(8), ``V_I = R_B2I V_B``.

    Parameters
    ----------
    state12 : array_like, shape (12,) or (n, 12)
        Full states in the order of :data:`STATES`.

    Returns
    -------
    numpy.ndarray, shape (3,) or (n, 3)
        North, east, down velocity [m/s].

    Examples
    --------
    >>> s = [0.0] * 3 + [2.0, 0.0, 0.0] + [0.0, 0.0, np.pi / 2] + [0.0] * 3
    >>> np.round(inertial_velocity(s), 12).tolist()  # body-forward 2 m/s, facing east
    [0.0, 2.0, 0.0]
    """
    x = _as_batch("state12", state12, _N_STATES)
    if x.ndim == 1:  # one vehicle, every control step: scalar math is ~10x faster
        return _inertial_velocity_one(x)
    # Eq. (8) written out: one sin/cos per angle, no 3x3 matrices.
    s, c = np.sin(x[..., 6:9]), np.cos(x[..., 6:9])
    sf, st, sp = s[..., 0], s[..., 1], s[..., 2]
    cf, ct_, cp = c[..., 0], c[..., 1], c[..., 2]
    u, v, w = x[..., 3], x[..., 4], x[..., 5]
    sfst, cfst = sf * st, cf * st
    return np.stack(
        [
            ct_ * cp * u + (sfst * cp - cf * sp) * v + (cfst * cp + sf * sp) * w,
            ct_ * sp * u + (sfst * sp + cf * cp) * v + (cfst * sp - sf * cp) * w,
            -st * u + sf * ct_ * v + cf * ct_ * w,
        ],
        axis=-1,
    )
