"""The quadrotor's nonlinear 6DOF equations of motion and its rotor mixer (eqs. 1-12).

State order (NED inertial position, body velocities, Euler angles, body
rates), see :data:`STATES`::

    [x, y, z, u, v, w, phi, theta, psi, p, q, r]

Controls, see :data:`CONTROLS`: ``[T_total, M_phi, M_theta, M_psi]`` [N, N m, N m, N m].

The equations of motion (eqs. 3-11) are written once, in :func:`_eom`, generic
over the math backend, so that the same expressions serve NumPy (simulation,
:func:`derivatives`), CasADi (:func:`casadi_dynamics`, the Jacobians of
:mod:`formctl.models`) and plain floats; a plant that adds terms of its own
(drag, motor lag) calls them as :func:`equations_of_motion`, a fixed-step
integrator as :func:`derivatives_unchecked`.  The body-to-inertial rotation
of eqs. (5)-(8) is written once too, in :func:`body_to_inertial`, and gives
the EOM's position rates, :func:`inertial_velocity` and :func:`rotation_i2b`;
:func:`inertial_to_body` is its inverse.
The linear design models obtained from these equations are in
:mod:`formctl.models`.

References
----------
Hsu, Chen et al., "Quadrotor Formation Strategies Based on Distributed
Consensus and Model Predictive Controls", Sections 3.1 and 6.2.
"""

from __future__ import annotations

import functools
import math
from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_batch, as_positive_scalar, read_only

from .exceptions import DimensionError
from .params import QuadrotorParams, as_params

if TYPE_CHECKING:
    import casadi

__all__ = [
    "CONTROLS",
    "STATES",
    "body_to_inertial",
    "casadi_dynamics",
    "controls_from_thrusts",
    "derivatives",
    "derivatives_unchecked",
    "equations_of_motion",
    "equilibrium",
    "inertial_to_body",
    "inertial_velocity",
    "mixer",
    "rotation_i2b",
    "saturate_controls",
    "thrusts_from_controls",
]

#: Names of the full 12-state of eqs. (8)-(11), in order.
STATES = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
#: Names of the four controls of eq. (12), in order.
CONTROLS = ("T_total", "M_phi", "M_theta", "M_psi")
_N_STATES = 12
_N_CONTROLS = 4

Array = NDArray[np.float64]
#: What the rotation kernels run on: floats (one vehicle) or arrays of a common shape.
#: CasADi expressions are untyped (Any) to mypy and pass as either.
_F = TypeVar("_F", float, NDArray[np.float64])
#: The dtype derivatives_unchecked keeps: float, or complex for complex-step differentiation.
_Num = TypeVar("_Num", np.float64, np.complex128)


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


class _Plant(NamedTuple):
    """Everything the EOM and the mixer derive from one parameter set (read-only arrays)."""

    eom: _EomConstants
    mixer: Array
    mixer_inv: Array


@functools.lru_cache(maxsize=64)
def _plant(p: QuadrotorParams) -> _Plant:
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
    return _Plant(eom=eom, mixer=read_only(mix), mixer_inv=read_only(np.linalg.inv(mix)))


# --------------------------------------------------------------------------- validation
def _state_and_controls(state: ArrayLike, controls: ArrayLike) -> tuple[Array, Array]:
    x = as_batch("state", state, _N_STATES)
    u = as_batch("controls", controls, _N_CONTROLS)
    if x.shape[:-1] != u.shape[:-1]:
        raise DimensionError(
            "state and controls must have the same leading shape, got state shape "
            f"{x.shape} and controls shape {u.shape}"
        )
    return x, u


# --------------------------------------------------------------------------- the EOM
def body_to_inertial(
    u: _F, v: _F, w: _F, s_phi: _F, c_phi: _F, s_th: _F, c_th: _F, s_psi: _F, c_psi: _F
) -> tuple[_F, _F, _F]:
    """Eqs. (6)-(8), ``V_I = R_B2I V_B``: the one place the rotation is written.

    ``R_B2I = Rz(psi) Ry(theta) Rx(phi)`` applied one factor at a time (18
    flops instead of the 33 of the expanded matrix of eq. (5)), on anything
    that multiplies: floats, NumPy arrays, CasADi expressions.

    Parameters
    ----------
    u, v, w : float, numpy.ndarray or CasADi expression
        Body components of the vector (e.g. the velocity [m/s]).
    s_phi, c_phi, s_th, c_th, s_psi, c_psi : float, numpy.ndarray or CasADi expression
        Sines and cosines of roll, pitch and yaw.

    Returns
    -------
    tuple
        Its inertial components ``(north, east, down)``, of the arguments' kind.

    Examples
    --------
    >>> import math
    >>> n, e, d = body_to_inertial(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0)
    >>> round(n, 12), round(e, 12), round(d, 12)  # ahead, facing east: east
    (0.0, 1.0, 0.0)
    """
    v1 = c_phi * v - s_phi * w
    w1 = s_phi * v + c_phi * w
    u2 = c_th * u + s_th * w1
    return c_psi * u2 - s_psi * v1, s_psi * u2 + c_psi * v1, c_th * w1 - s_th * u


def inertial_to_body(
    n: _F, e: _F, d: _F, s_phi: _F, c_phi: _F, s_th: _F, c_th: _F, s_psi: _F, c_psi: _F
) -> tuple[_F, _F, _F]:
    """A vector's body components from its inertial ones, ``V_B = R_B2I^T V_I`` (eq. 5).

    The inverse of eqs. (6)-(8) (the same factors as the body-to-inertial
    rotation, reversed), on anything that multiplies: floats, NumPy arrays
    of a common shape, CasADi expressions.  Nothing is checked.

    Parameters
    ----------
    n, e, d : float, numpy.ndarray or CasADi expression
        The vector's NED inertial components (any unit, e.g. a wind [m/s]).
    s_phi, c_phi, s_th, c_th, s_psi, c_psi : float, numpy.ndarray or CasADi expression
        Sine and cosine of the Euler angles ``phi``, ``theta``, ``psi`` [rad]
        (ZYX), computed once by the caller with its own math backend.

    Returns
    -------
    (x, y, z)
        The components along the body axes, in the unit of ``n, e, d``.

    Examples
    --------
    >>> import math
    >>> c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)  # yawed east
    >>> [round(v, 12) for v in inertial_to_body(0.0, 2.0, 0.0, 0.0, 1.0, 0.0, 1.0, s, c)]
    [2.0, 0.0, 0.0]
    """
    u2 = c_psi * n + s_psi * e
    v1 = c_psi * e - s_psi * n
    w1 = s_th * u2 + c_th * d
    return c_th * u2 - s_th * d, c_phi * v1 + s_phi * w1, c_phi * w1 - s_phi * v1


# Any: the components are float or complex arrays, floats or CasADi symbols (untyped),
# held in a list or as an array's rows; no one type covers them.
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

    x_dot, y_dot, z_dot = body_to_inertial(u, v, w, s_phi, c_phi, s_th, c_th, s_psi, c_psi)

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


# Any: backend-generic components, as in _eom.
def equations_of_motion(xs: Any, us: Any, params: QuadrotorParams, ns: ModuleType) -> list[Any]:
    """Right-hand side of eqs. (8)-(11) on components, for any math backend.

    The expressions of :func:`derivatives` and :func:`casadi_dynamics`, for
    a caller that adds terms of its own (drag, motor lag) before
    integrating.  Only ``+ - * /`` and ``ns.sin``/``ns.cos`` are used, so
    the result is also analytic in complex arguments.  Nothing is checked.

    Parameters
    ----------
    xs : sequence of 12
        The state's components ``x, y, z`` [m] (NED), ``u, v, w`` [m/s]
        (body), ``phi, theta, psi`` [rad], ``p, q, r`` [rad/s]: NumPy arrays
        of a common shape, floats, or CasADi ``SX``/``MX`` scalars.
        ``|theta| < pi/2``.
    us : sequence of 4
        ``T_total`` [N], ``M_phi, M_theta, M_psi`` [N m], of the same kind.
    params : QuadrotorParams
        The vehicle (not ``None``).
    ns : module
        A namespace with ``sin`` and ``cos``: ``numpy``, ``math`` or ``casadi``.

    Returns
    -------
    list of 12
        ``d xs / dt``, each in the unit of its component per second.

    Examples
    --------
    >>> import numpy as np
    >>> x0, u0 = equilibrium()
    >>> [float(v) for v in equations_of_motion(x0, u0, QuadrotorParams(), np)] == [0.0] * 12
    True
    """
    return _eom(xs, us, _plant(params).eom, ns)


def derivatives_unchecked(
    state: NDArray[_Num], controls: NDArray[_Num], params: QuadrotorParams
) -> NDArray[_Num]:
    """:func:`derivatives` without validation, for fixed-step integrators.

    The same arithmetic as :func:`derivatives`, minus the checks that cost
    more than the equations at ~1e5 calls per run.

    Parameters
    ----------
    state : numpy.ndarray, shape (..., 12)
        ``[x, y, z, u, v, w, phi, theta, psi, p, q, r]`` [m, m/s, rad,
        rad/s], float (or complex, for complex-step differentiation).
    controls : numpy.ndarray, shape (..., 4)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m], the same leading shape.
    params : QuadrotorParams
        The vehicle (not ``None``).

    Returns
    -------
    numpy.ndarray
        Same shape as ``state``: ``d state / dt``.

    Examples
    --------
    >>> import numpy as np
    >>> x0, u0 = equilibrium()
    >>> bool(np.all(derivatives_unchecked(x0, u0, QuadrotorParams()) == 0.0))
    True
    """
    k = _plant(params).eom
    if state.ndim <= 2:
        # .T and np.array(list) are several microseconds cheaper than
        # moveaxis/stack, which matters at ~1e5 calls per run.
        return np.array(_eom(state.T, controls.T, k, np)).T
    xs = np.moveaxis(state, -1, 0)
    us = np.moveaxis(controls, -1, 0)
    return np.moveaxis(np.array(_eom(xs, us, k, np)), 0, -1)


def derivatives(
    state: ArrayLike, controls: ArrayLike, params: QuadrotorParams | None = None
) -> Array:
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
    p = as_params(params)
    x, u = _state_and_controls(state, controls)
    return derivatives_unchecked(x, u, p)


def rotation_i2b(angles: ArrayLike) -> Array:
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
    a = as_batch("angles", angles, 3)
    s, c = np.sin(a), np.cos(a)
    trig = (s[..., 0], c[..., 0], s[..., 1], c[..., 1], s[..., 2], c[..., 2])
    one, zero = np.ones(a.shape[:-1]), np.zeros(a.shape[:-1])
    # Column j of R_B2I is the image of the body axis j; R_I2B is its transpose,
    # so those images are the rows.
    rows = [
        np.stack(body_to_inertial(*axis, *trig), axis=-1)
        for axis in ((one, zero, zero), (zero, one, zero), (zero, zero, one))
    ]
    return np.stack(rows, axis=-2)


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
    return _casadi_dynamics(as_params(params))


@functools.lru_cache(maxsize=16)
def _casadi_dynamics(p: QuadrotorParams) -> casadi.Function:
    import casadi as ca  # lazy: `import formctl` must stay free of CasADi

    x = ca.SX.sym("x", _N_STATES)
    u = ca.SX.sym("u", _N_CONTROLS)
    xdot = ca.vertcat(*_eom(ca.vertsplit(x), ca.vertsplit(u), _plant(p).eom, ca))
    return ca.Function("f", [x, u], [xdot], ["x", "u"], ["xdot"])


# --------------------------------------------------------------------------- mixer
def mixer(params: QuadrotorParams | None = None) -> Array:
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
    return _plant(as_params(params)).mixer.copy()


def controls_from_thrusts(thrusts: ArrayLike, params: QuadrotorParams | None = None) -> Array:
    """Rotor thrusts ``[T1, T2, T3, T4]`` [N] to controls ``[T_total, M_phi, M_theta, M_psi]``.

    Eq. (12).

    Parameters
    ----------
    thrusts : array_like, shape (4,) or (n, 4)
        Rotor thrusts [N].
    params : QuadrotorParams, optional
        The vehicle (its mixer); Table 4 by default.

    Returns
    -------
    numpy.ndarray, the shape of ``thrusts``
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m].

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or a ``thrusts`` that is not finite with last axis 4.

    Examples
    --------
    >>> controls_from_thrusts([1.0, 1.0, 1.0, 1.0]).tolist()
    [4.0, 0.0, 0.0, 0.0]
    """
    d = _plant(as_params(params))
    return as_batch("thrusts", thrusts, 4) @ d.mixer.T


def thrusts_from_controls(controls: ArrayLike, params: QuadrotorParams | None = None) -> Array:
    """Controls ``[T_total, M_phi, M_theta, M_psi]`` to rotor thrusts ``[T1..T4]`` [N].

    The inverse of eq. (12), through the mixer inverse computed once per
    parameter set.  No saturation is applied (see :func:`saturate_controls`).

    Parameters
    ----------
    controls : array_like, shape (4,) or (n, 4)
        ``[T_total, M_phi, M_theta, M_psi]`` [N, N m].
    params : QuadrotorParams, optional
        The vehicle (its mixer); Table 4 by default.

    Returns
    -------
    numpy.ndarray, the shape of ``controls``
        Rotor thrusts ``[T1, T2, T3, T4]`` [N].

    Raises
    ------
    TypeError, DimensionError, NonFiniteError
        On a wrong ``params`` type or a ``controls`` that is not finite with last axis 4.

    Examples
    --------
    >>> thrusts_from_controls([4.0, 0.0, 0.0, 0.0]).round(12).tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    d = _plant(as_params(params))
    return as_batch("controls", controls, 4) @ d.mixer_inv.T


def saturate_controls(
    controls: ArrayLike,
    params: QuadrotorParams | None = None,
    *,
    t_min: float = 0.0,
    t_max: float,
) -> Array:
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
    d = _plant(as_params(params))
    t_min = as_positive_scalar("t_min", t_min, allow_zero=True)
    t_max = as_positive_scalar("t_max", t_max)
    if t_max <= t_min:
        raise ValueError(f"t_max must be > t_min = {t_min}, got {t_max}")
    thrusts = as_batch("controls", controls, 4) @ d.mixer_inv.T
    return np.clip(thrusts, t_min, t_max) @ d.mixer.T


def equilibrium(params: QuadrotorParams | None = None) -> tuple[Array, Array]:
    """Hover equilibrium of Tables 1-2: ``x0 = 0`` (12,), ``u0 = [m g, 0, 0, 0]`` (4,).

    Any position is an equilibrium too (``x0 = x_Init`` etc. in the tables);
    the origin is returned because the EOM do not depend on position.
    ``psi0 = 0`` as in Table 2.

    Parameters
    ----------
    params : QuadrotorParams, optional
        The vehicle; Table 4 by default.

    Returns
    -------
    x0 : numpy.ndarray, shape (12,)
        The hover state (zeros).
    u0 : numpy.ndarray, shape (4,)
        The hover controls ``[m g, 0, 0, 0]`` [N, N m]
        (:attr:`QuadrotorParams.hover_thrust`).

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
    p = as_params(params)
    return np.zeros(_N_STATES), np.array([p.hover_thrust, 0.0, 0.0, 0.0])


def _inertial_velocity_one(x: Array) -> Array:
    u, v, w, phi, theta, psi = x[3:9].tolist()
    trig = (
        math.sin(phi),
        math.cos(phi),
        math.sin(theta),
        math.cos(theta),
        math.sin(psi),
        math.cos(psi),
    )
    return np.array(body_to_inertial(u, v, w, *trig))


def inertial_velocity(state12: ArrayLike) -> Array:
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
    x = as_batch("state12", state12, _N_STATES)
    if x.ndim == 1:  # one vehicle, every control step: scalar math is ~10x faster
        return _inertial_velocity_one(x)
    # Eq. (8): one sin/cos per angle, no 3x3 matrices.
    s, c = np.sin(x[..., 6:9]), np.cos(x[..., 6:9])
    trig = (s[..., 0], c[..., 0], s[..., 1], c[..., 1], s[..., 2], c[..., 2])
    return np.stack(body_to_inertial(x[..., 3], x[..., 4], x[..., 5], *trig), axis=-1)
