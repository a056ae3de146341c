"""Quadrotor models, Eqs. (1)-(14) and (43)-(44), against closed forms and the printed matrices.

References used here are independent of the code under test: the matrices of
eqs. (5), (8), (9), (13), (14), (44) typed in as printed, the Newton-Euler
equations (3) written with cross products, elementary-rotation compositions,
complex-step and central differences, and the orthogonal-row structure of the
mixer of eq. (12).
"""

from __future__ import annotations

import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tolerances import TOL

from formctl.dynamics import derivatives_unchecked
from formctl.exceptions import DimensionError, NonFiniteError
from formctl.models import (
    CONTROLS,
    HORIZONTAL_STATES,
    STATES,
    casadi_dynamics,
    control_transform,
    controls_from_thrusts,
    derivatives,
    equilibrium,
    horizontal,
    horizontal_state,
    linearized,
    mixer,
    physical_moments,
    rotation_i2b,
    saturate_controls,
    state_transform,
    thrusts_from_controls,
    vertical,
    vertical_state,
)
from formctl.params import QuadrotorParams

P = QuadrotorParams()
IX = {name: i for i, name in enumerate(STATES)}
IU = {name: i for i, name in enumerate(CONTROLS)}
A_ROT = math.sqrt(2.0) / 2.0 * P.L  # sqrt(2)/2 L of eq. (12)


def assert_close(actual, desired, rel: float) -> None:
    """``|actual - desired| <= rel * max(1, max |desired|)`` element-wise."""
    desired = np.asarray(desired)
    scale = max(1.0, float(np.max(np.abs(desired)))) if desired.size else 1.0
    np.testing.assert_allclose(actual, desired, rtol=0.0, atol=rel * scale)


def state(**kw: float) -> np.ndarray:
    x = np.zeros(12)
    for name, value in kw.items():
        x[IX[name]] = value
    return x


# --------------------------------------------------------------------------- strategies
def _f(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


params_st = st.builds(
    QuadrotorParams,
    m=_f(0.2, 5.0),
    g=_f(1.0, 20.0),
    L=_f(0.05, 1.0),
    Ixx=_f(1e-4, 0.1),
    Iyy=_f(1e-4, 0.1),
    Izz=_f(1e-4, 0.1),
    k_tau=_f(0.005, 0.05),
)
# theta stays away from the singularity of eq. (9) at cos(theta) = 0.
_STATE_RANGES = [(-100, 100)] * 3 + [(-10, 10)] * 3 + [(-3.2, 3.2), (-1.3, 1.3), (-3.2, 3.2)]
_STATE_RANGES += [(-5, 5)] * 3
state_st = st.tuples(*(_f(lo, hi) for lo, hi in _STATE_RANGES)).map(np.array)
controls_st = st.tuples(_f(0.0, 40.0), _f(-2, 2), _f(-2, 2), _f(-0.5, 0.5)).map(np.array)


# --------------------------------------------------------------------------- references
def rot_x(a: float) -> np.ndarray:  # passive (coordinate) rotations
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def eq8_matrix(phi: float, th: float, psi: float) -> np.ndarray:
    """R_B2I as printed in eq. (8)."""
    S, C = math.sin, math.cos
    return np.array(
        [
            [C(th) * C(psi), S(phi) * S(th) * C(psi) - C(phi) * S(psi),
             C(phi) * S(th) * C(psi) + S(phi) * S(psi)],
            [C(th) * S(psi), S(phi) * S(th) * S(psi) + C(phi) * C(psi),
             C(phi) * S(th) * S(psi) - S(phi) * C(psi)],
            [-S(th), S(phi) * C(th), C(phi) * C(th)],
        ]
    )  # fmt: skip


def eq9_matrix(phi: float, th: float) -> np.ndarray:
    S, C, T = math.sin, math.cos, math.tan
    return np.array(
        [
            [1, S(phi) * T(th), C(phi) * T(th)],
            [0, C(phi), -S(phi)],
            [0, S(phi) / C(th), C(phi) / C(th)],
        ]
    )


def newton_euler(x: np.ndarray, u: np.ndarray, p: QuadrotorParams) -> np.ndarray:
    """Eqs. (3), (7), (9) written with cross products and matrices."""
    V, ang, w = x[3:6], x[6:9], x[9:12]
    R_b2i = eq8_matrix(*ang)
    J = np.diag([p.Ixx, p.Iyy, p.Izz])
    F = R_b2i.T @ np.array([0.0, 0.0, p.m * p.g]) + np.array([0.0, 0.0, -u[0]])  # eq. (1)
    V_dot = (F - np.cross(w, p.m * V)) / p.m
    w_dot = np.linalg.solve(J, u[1:] - np.cross(w, J @ w))
    return np.concatenate([R_b2i @ V, V_dot, eq9_matrix(*ang[:2]) @ w, w_dot])


def eq13_14(p: QuadrotorParams) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (13)-(14) as printed, placed into the 12-state / 4-input ordering."""
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    blocks = [  # (states, inputs, A block, B block)
        (
            ["x", "u", "theta", "q"],
            ["M_theta"],
            [[0, 1, 0, 0], [0, 0, -p.g, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
            [[0], [0], [0], [1 / p.Iyy]],
        ),
        (
            ["y", "v", "phi", "p"],
            ["M_phi"],
            [[0, 1, 0, 0], [0, 0, p.g, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
            [[0], [0], [0], [1 / p.Ixx]],
        ),
        (
            ["z", "w", "psi", "r"],
            ["T_total", "M_psi"],
            [[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
            [[0, 0], [-1 / p.m, 0], [0, 0], [0, 1 / p.Izz]],
        ),
    ]
    for states, inputs, Ab, Bb in blocks:
        rows = [IX[s] for s in states]
        A[np.ix_(rows, rows)] = Ab
        B[np.ix_(rows, [IU[i] for i in inputs])] = Bb
    return A, B


EQ44_A = np.diag(np.ones(6), 2)  # ones on the second superdiagonal
EQ44_B = np.vstack([np.zeros((6, 2)), np.eye(2)])


# --------------------------------------------------------------------------- EOM closed forms
@given(p=params_st)
def test_hover_equilibrium_has_zero_derivative(p: QuadrotorParams) -> None:
    x0, u0 = equilibrium(p)
    np.testing.assert_array_equal(u0, [p.m * p.g, 0, 0, 0])
    # m g / m need not be g to the last bit for arbitrary parameters.
    assert_close(derivatives(x0, u0, p), np.zeros(12), TOL["closed_form_rel"] * p.g)


def test_hover_equilibrium_default_is_exact() -> None:
    np.testing.assert_array_equal(derivatives(*equilibrium()), np.zeros(12))


@pytest.mark.parametrize("psi", [0.0, 0.7, -2.5])
def test_free_fall_accelerates_down_at_g(psi: float) -> None:
    xdot = derivatives(state(z=-5.0, psi=psi), np.zeros(4))
    expected = np.zeros(12)
    expected[IX["w"]] = P.g
    assert_close(xdot, expected, TOL["closed_form_rel"])


def test_pure_yaw_rate() -> None:
    r0, m_psi, u0, psi = 0.8, 0.01, 2.0, 0.3
    x = state(r=r0, u=u0, psi=psi)
    xdot = derivatives(x, [P.m * P.g, 0.0, 0.0, m_psi])
    expected = np.zeros(12)
    expected[IX["x"]] = u0 * math.cos(psi)
    expected[IX["y"]] = u0 * math.sin(psi)
    expected[IX["v"]] = -r0 * u0  # body-frame Coriolis term of eq. (10)
    expected[IX["psi"]] = r0
    expected[IX["r"]] = m_psi / P.Izz
    assert_close(xdot, expected, TOL["closed_form_rel"])


@pytest.mark.parametrize(
    ("axis", "angle", "expected_accel"),
    [
        ("phi", 0.3, lambda a: [0.0, P.g * math.tan(a), 0.0]),
        ("phi", -0.2, lambda a: [0.0, P.g * math.tan(a), 0.0]),
        ("theta", 0.25, lambda a: [-P.g * math.tan(a), 0.0, 0.0]),
        ("theta", -0.4, lambda a: [-P.g * math.tan(a), 0.0, 0.0]),
    ],
)
def test_tilted_hover_accelerates_horizontally_with_g_tan(axis, angle, expected_accel) -> None:
    # Thrust m g / cos(angle) keeps the vertical balance; at rest the inertial
    # acceleration is R_B2I (eq. 8) times the body acceleration.
    x = state(**{axis: angle})
    xdot = derivatives(x, [P.m * P.g / math.cos(angle), 0.0, 0.0, 0.0])
    accel = eq8_matrix(x[6], x[7], x[8]) @ xdot[3:6]
    assert_close(accel, expected_accel(angle), TOL["closed_form_rel"])
    assert_close(xdot[6:], np.zeros(6), TOL["closed_form_rel"])


@given(x=state_st, u=controls_st, p=params_st)
@settings(max_examples=40)
def test_derivatives_equal_newton_euler_with_cross_products(x, u, p) -> None:
    assert_close(derivatives(x, u, p), newton_euler(x, u, p), TOL["closed_form_rel"])


@given(ang=st.tuples(_f(-4, 4), _f(-4, 4), _f(-4, 4)))
def test_rotation_matrix_eq5_is_orthogonal_and_zyx(ang) -> None:
    R = rotation_i2b(ang)
    assert_close(R @ R.T, np.eye(3), TOL["closed_form_rel"])
    assert abs(np.linalg.det(R) - 1.0) <= TOL["closed_form_rel"]
    assert_close(R, rot_x(ang[0]) @ rot_y(ang[1]) @ rot_z(ang[2]), TOL["closed_form_rel"])
    assert_close(R.T, eq8_matrix(*ang), TOL["closed_form_rel"])  # eq. (6)


def test_rotation_matrix_batched(rng: np.random.Generator) -> None:
    ang = rng.uniform(-3, 3, size=(5, 3))
    R = rotation_i2b(ang)
    assert R.shape == (5, 3, 3)
    for a, Ri in zip(ang, R, strict=True):
        np.testing.assert_array_equal(Ri, rotation_i2b(a))


def test_batch_equals_loop_of_singles(rng: np.random.Generator) -> None:
    xs = rng.uniform(-1, 1, size=(7, 12))
    us = rng.uniform(0, 20, size=(7, 4))
    batch = derivatives(xs, us)
    assert batch.shape == (7, 12)
    loop = np.array([derivatives(x, u) for x, u in zip(xs, us, strict=True)])
    assert_close(batch, loop, TOL["backend_rel"])
    nested = derivatives(xs.reshape(7, 1, 12), us.reshape(7, 1, 4))
    assert nested.shape == (7, 1, 12)
    assert_close(nested[:, 0], loop, TOL["backend_rel"])


# --------------------------------------------------------------------------- CasADi
@given(x=state_st, u=controls_st)
def test_numpy_and_casadi_agree(x, u) -> None:
    f = casadi_dynamics()
    xdot_ca = np.asarray(f(x, u)).ravel()
    assert_close(derivatives(x, u), xdot_ca, TOL["backend_rel"])


def test_casadi_function_signature_and_mx() -> None:
    f = casadi_dynamics()
    assert f.name() == "f"
    assert (f.name_in(), f.name_out()) == (["x", "u"], ["xdot"])
    x, u = ca.MX.sym("x", 12), ca.MX.sym("u", 4)
    g = ca.Function("g", [x, u], [f(x, u)])
    x0, u0 = equilibrium()
    np.testing.assert_array_equal(np.asarray(g(x0, u0)).ravel(), np.zeros(12))


def _casadi_jacobians(x0: np.ndarray, u0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = casadi_dynamics()
    x, u = ca.SX.sym("x", 12), ca.SX.sym("u", 4)
    y = f(x, u)
    J = ca.Function("J", [x, u], [ca.jacobian(y, x), ca.jacobian(y, u)])
    A, B = J(x0, u0)
    return np.asarray(A), np.asarray(B)


X_OFF = np.array([1.0, -2.0, -3.0, 1.5, -0.7, 0.4, 0.3, -0.25, 1.1, 0.6, -0.9, 0.45])
U_OFF = np.array([16.0, 0.05, -0.03, 0.01])


def test_casadi_jacobian_matches_complex_step_off_hover() -> None:
    A, B = _casadi_jacobians(X_OFF, U_OFF)
    h = 1e-30
    A_cs = np.column_stack(
        [derivatives_unchecked(X_OFF + 1j * h * e, U_OFF + 0j, P).imag / h for e in np.eye(12)]
    )
    B_cs = np.column_stack(
        [derivatives_unchecked(X_OFF + 0j, U_OFF + 1j * h * e, P).imag / h for e in np.eye(4)]
    )
    assert_close(A, A_cs, TOL["complex_step_rel"])
    assert_close(B, B_cs, TOL["complex_step_rel"])


def test_casadi_jacobian_matches_central_differences_off_hover() -> None:
    A, B = _casadi_jacobians(X_OFF, U_OFF)
    h = 1e-6
    A_fd = np.column_stack(
        [(derivatives(X_OFF + h * e, U_OFF) - derivatives(X_OFF - h * e, U_OFF)) / (2 * h)
         for e in np.eye(12)]
    )  # fmt: skip
    B_fd = np.column_stack(
        [(derivatives(X_OFF, U_OFF + h * e) - derivatives(X_OFF, U_OFF - h * e)) / (2 * h)
         for e in np.eye(4)]
    )  # fmt: skip
    assert_close(A, A_fd, TOL["central_diff_rel"])
    assert_close(B, B_fd, TOL["central_diff_rel"])


def test_import_formctl_does_not_import_casadi() -> None:
    code = (
        "import sys, formctl, formctl.models; "
        "formctl.models.derivatives(*formctl.models.equilibrium()); "
        "formctl.models.mixer(); "
        "sys.exit('casadi' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_import_formctl_does_not_import_python_control_or_matplotlib() -> None:
    # python-control imports matplotlib.pyplot and scipy.signal: ~1.4 s of a 1.5 s import;
    # scipy.linalg and scipy.sparse another ~0.25 s.  They are imported where a model or a
    # QP is built (lazily), not by `import formctl`.
    code = (
        "import sys, formctl, formctl.strategy, formctl.leader, formctl.follower; "
        "bad = [m for m in ('control', 'matplotlib', 'scipy.signal', 'scipy.linalg', "
        "'scipy.sparse') if m in sys.modules]; "
        "sys.exit(', '.join(bad) or None)"
    )
    run = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


# --------------------------------------------------------------------------- linearisation
def _check_eq13_14(p: QuadrotorParams) -> None:
    sys_ = linearized(p)
    A, B = eq13_14(p)
    # Exact: at hover every Jacobian entry is a product of sin(0)=0, cos(0)=1
    # and the printed constants, so nothing is left to round-off; the
    # zero entries elsewhere mean "all other couplings vanish".
    np.testing.assert_array_equal(sys_.A, A)
    np.testing.assert_array_equal(sys_.B, B)


def test_linearized_equals_eq13_14_default() -> None:
    _check_eq13_14(P)
    sys_ = linearized()
    np.testing.assert_array_equal(sys_.C, np.eye(12))
    np.testing.assert_array_equal(sys_.D, np.zeros((12, 4)))
    assert sys_.isctime(strict=True)
    assert sys_.state_labels == list(STATES)
    assert sys_.input_labels == list(CONTROLS)
    # The printed entries with the paper's numbers (Table 4).
    assert sys_.A[IX["u"], IX["theta"]] == -9.807
    assert sys_.B[IX["w"], IU["T_total"]] == -1 / 1.5
    assert sys_.B[IX["r"], IU["M_psi"]] == 1 / 0.0018


@given(p=params_st)
@settings(max_examples=15)
def test_linearized_equals_eq13_14_random_params(p: QuadrotorParams) -> None:
    _check_eq13_14(p)


@pytest.mark.parametrize(
    "p", [P, QuadrotorParams(m=0.8, g=3.71, L=0.4, Ixx=0.013, Iyy=0.031, Izz=0.047, k_tau=0.02)]
)
def test_horizontal_equals_eq44(p: QuadrotorParams) -> None:
    sys_ = horizontal(p)
    # T_s^-1 A T_s multiplies g by its rounded reciprocal: round-off only.
    assert_close(sys_.A, EQ44_A, TOL["closed_form_rel"])
    assert_close(sys_.B, EQ44_B, TOL["closed_form_rel"])
    np.testing.assert_array_equal(sys_.C, np.eye(8))
    assert sys_.state_labels == list(HORIZONTAL_STATES)


@given(p=params_st)
@settings(max_examples=15)
def test_horizontal_equals_eq44_random_params(p: QuadrotorParams) -> None:
    sys_ = horizontal(p)
    assert_close(sys_.A, EQ44_A, TOL["closed_form_rel"])
    assert_close(sys_.B, EQ44_B, TOL["closed_form_rel"])


# --------------------------------------------------------------------------- eq. (43) maps
@given(x=state_st, p=params_st)
def test_horizontal_state_round_trips_through_T_s(x, p) -> None:
    xt = horizontal_state(x, p)
    physical = x[[IX[s] for s in ("x", "y", "u", "v", "theta", "phi", "q", "p")]]
    assert_close(state_transform(p) @ xt, physical, TOL["closed_form_rel"])
    assert_close(
        xt[4:], [-p.g * x[7], p.g * x[6], -p.g * x[10], p.g * x[9]], TOL["closed_form_rel"]
    )


@given(m=st.tuples(_f(-50, 50), _f(-50, 50)).map(np.array), p=params_st)
def test_physical_moments_round_trip_through_T_u(m, p) -> None:
    m_theta, m_phi = physical_moments(m, p)
    Tu = control_transform(p)
    assert_close([m_theta, m_phi], Tu @ m, TOL["closed_form_rel"])
    assert_close(np.linalg.solve(Tu, [m_theta, m_phi]), m, TOL["closed_form_rel"])


def test_normalised_models_commute_with_the_12_state_model(rng: np.random.Generator) -> None:
    # d/dt of the extracted states under eq. (13)-(14) equals eq. (44) / (38)
    # applied to the extracted states: the maps and the models are consistent.
    lin, hor, ver = linearized(), horizontal(), vertical()
    for _ in range(5):
        x = rng.normal(size=12)
        mt = rng.normal(size=2)
        dT = rng.normal()
        m_theta, m_phi = physical_moments(mt)
        du = np.array([dT, m_phi, m_theta, 0.0])
        xdot = lin.A @ x + lin.B @ du
        assert_close(
            horizontal_state(xdot), hor.A @ horizontal_state(x) + hor.B @ mt,
            TOL["closed_form_rel"],
        )  # fmt: skip
        assert_close(
            vertical_state(xdot), ver.A @ vertical_state(x) + ver.B[:, 0] * dT,
            TOL["closed_form_rel"],
        )  # fmt: skip


def test_extractors_batched(rng: np.random.Generator) -> None:
    xs = rng.normal(size=(3, 12))
    np.testing.assert_array_equal(horizontal_state(xs)[1], horizontal_state(xs[1]))
    np.testing.assert_array_equal(vertical_state(xs), np.column_stack([-xs[:, 2], xs[:, 5]]))
    m_theta, m_phi = physical_moments(rng.normal(size=(3, 2)))
    assert m_theta.shape == m_phi.shape == (3,)


# --------------------------------------------------------------------------- mixer
def test_mixer_hand_cases() -> None:
    np.testing.assert_array_equal(controls_from_thrusts([2.5] * 4), [10.0, 0.0, 0.0, 0.0])
    t1 = 3.0
    assert_close(
        controls_from_thrusts([t1, 0.0, 0.0, 0.0]),
        [t1, A_ROT * t1, A_ROT * t1, -P.k_tau * t1],
        TOL["closed_form_rel"],
    )
    # Each rotor's signs as printed in eq. (12), tau_i = k_tau T_i.
    signs = np.array([[1, 1, 1, 1], [1, 1, -1, -1], [1, -1, -1, 1], [-1, 1, -1, 1]])
    scale = np.array([1.0, A_ROT, A_ROT, P.k_tau])[:, None]
    assert_close(mixer(), signs * scale, TOL["closed_form_rel"])


@given(p=params_st)
def test_mixer_inverse_matches_orthogonal_row_closed_form(p: QuadrotorParams) -> None:
    M = mixer(p)
    # The rows of eq. (12) are orthogonal, so M^-1 = M^T (M M^T)^-1 with M M^T diagonal.
    MMt = M @ M.T
    assert_close(MMt - np.diag(np.diag(MMt)), np.zeros((4, 4)), TOL["closed_form_rel"])
    inv = M.T / np.diag(MMt)
    c = np.array([p.m * p.g, 0.05, -0.02, 0.003])
    assert_close(thrusts_from_controls(c, p), inv @ c, TOL["closed_form_rel"])


@given(t=st.tuples(*[_f(0.0, 20.0)] * 4).map(np.array), p=params_st)
def test_mixer_round_trip(t, p) -> None:
    assert_close(thrusts_from_controls(controls_from_thrusts(t, p), p), t, TOL["closed_form_rel"])


def test_mixer_batched_and_copy(rng: np.random.Generator) -> None:
    t = rng.uniform(0, 10, size=(6, 4))
    c = controls_from_thrusts(t)
    assert c.shape == (6, 4)
    assert_close(c[2], controls_from_thrusts(t[2]), TOL["backend_rel"])
    M = mixer()
    M[0, 0] = 99.0  # the returned matrix is the caller's: the cached one is unaffected
    assert mixer()[0, 0] == 1.0


def test_saturate_controls() -> None:
    hover = np.array([P.m * P.g, 0.01, -0.02, 0.001])
    assert_close(saturate_controls(hover, t_max=10.0), hover, TOL["closed_form_rel"])
    assert_close(
        saturate_controls([40.0, 0, 0, 0], t_max=5.0), [20.0, 0, 0, 0], TOL["closed_form_rel"]
    )
    # One rotor over the limit: only that rotor is clipped.
    t = np.array([8.0, 3.0, 3.0, 3.0])
    expected = controls_from_thrusts([6.0, 3.0, 3.0, 3.0])
    assert_close(
        saturate_controls(controls_from_thrusts(t), t_max=6.0), expected, TOL["closed_form_rel"]
    )
    assert_close(
        saturate_controls(controls_from_thrusts([-1.0, 2, 2, 2]), t_min=0.5, t_max=6.0),
        controls_from_thrusts([0.5, 2, 2, 2]),
        TOL["closed_form_rel"],
    )


@given(c=controls_st.map(lambda c: c * [1, 20, 20, 20]), p=params_st)
def test_saturated_thrusts_are_within_limits(c, p) -> None:
    t = thrusts_from_controls(saturate_controls(c, p, t_min=0.2, t_max=8.0), p)
    tol = TOL["closed_form_rel"] * 8.0
    assert np.all(t >= 0.2 - tol)
    assert np.all(t <= 8.0 + tol)


# --------------------------------------------------------------------------- validation
X0, U0 = equilibrium()


# Short aliases keep the error tables one case per line.
DE, NFE, sat = DimensionError, NonFiniteError, saturate_controls

DERIVATIVES_ERRORS = [
    (np.zeros(11), U0, DE, r"state must have shape \(12,\) or \(k, 12\), got shape \(11,"),
    (X0, np.zeros(3), DE, r"controls must have shape \(4,\) or \(k, 4\), got shape \(3,"),
    (1.0, U0, DE, r"state must have shape \(12,\).*got shape \(\)"),
    (np.zeros((2, 12)), np.zeros((3, 4)), DE, r"same leading.*\(2, 12\).*\(3, 4\)"),
    (np.zeros((2, 12)), U0, DE, r"same leading shape"),
    (np.full(12, np.nan), U0, NFE, "state must be finite"),
    (X0, [np.inf, 0, 0, 0], NFE, "controls must be finite"),
    ("abc", U0, TypeError, "state must be a real numeric array, got str"),
]  # fmt: skip


@pytest.mark.parametrize(("x", "u", "exc", "match"), DERIVATIVES_ERRORS)
def test_derivatives_validation(x, u, exc, match) -> None:
    with pytest.raises(exc, match=match):
        derivatives(x, u)


@pytest.mark.parametrize(
    "call",
    [
        lambda bad: derivatives(X0, U0, bad),
        lambda bad: casadi_dynamics(bad),
        lambda bad: linearized(bad),
        lambda bad: horizontal(bad),
        lambda bad: vertical(bad),
        lambda bad: equilibrium(bad),
        lambda bad: mixer(bad),
        lambda bad: controls_from_thrusts(np.ones(4), bad),
        lambda bad: thrusts_from_controls(U0, bad),
        lambda bad: sat(U0, bad, t_max=5.0),
        lambda bad: horizontal_state(X0, bad),
        lambda bad: physical_moments([0.0, 0.0], bad),
        lambda bad: state_transform(bad),
        lambda bad: control_transform(bad),
    ],
)
def test_params_type_is_checked(call) -> None:
    with pytest.raises(TypeError, match="params must be a QuadrotorParams or None, got dict"):
        call({"m": 1.5})


OTHER_ERRORS = [
    (lambda: rotation_i2b([0.0, 0.0]), DE, r"angles must have shape \(3,\)"),
    (lambda: rotation_i2b([0.0, np.nan, 0.0]), NFE, "angles must be finite"),
    (lambda: controls_from_thrusts(np.ones(5)), DE, r"thrusts must have shape \(4,\)"),
    (lambda: thrusts_from_controls(np.ones((2, 3))), DE, r"controls must have shape"),
    (lambda: sat(np.ones(3), t_max=5.0), DE, r"controls must have shape"),
    (lambda: sat(U0, t_max=1.0, t_min=2.0), ValueError, r"t_max must be > t_min = 2"),
    (lambda: sat(U0, t_max=5.0, t_min=-1.0), ValueError, r"t_min must be >= 0, got -1"),
    (lambda: sat(U0, t_max=np.inf), NFE, r"t_max must be finite"),
    (lambda: sat(U0, t_max="5"), TypeError, r"t_max must be a real number, got str"),
    (lambda: horizontal_state(np.zeros(8)), DE, r"state12 must have shape \(12,\)"),
    (lambda: vertical_state(np.full(12, np.inf)), NFE, "state12 must be finite"),
    (lambda: physical_moments([1.0, 2.0, 3.0]), DE, r"mtilde must have shape \(2,\)"),
]  # fmt: skip


@pytest.mark.parametrize(("call", "exc", "match"), OTHER_ERRORS)
def test_other_validation(call, exc, match) -> None:
    with pytest.raises(exc, match=match):
        call()


def test_stacked_physical_moments_are_each_vehicles_and_refuse_non_finite(rng) -> None:
    """The stacked (k, 2) float path gives every row what one vehicle's call gives, and a
    NaN still raises (it takes the checked path)."""
    mt = rng.normal(size=(4, 2))
    m_theta, m_phi = physical_moments(mt)
    for i in range(4):
        one = physical_moments(mt[i])
        assert m_theta[i] == one[0]
        assert m_phi[i] == one[1]
    mt[2, 1] = np.nan
    with pytest.raises(NonFiniteError):
        physical_moments(mt)
