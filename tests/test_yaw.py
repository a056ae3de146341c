"""Dual-loop PI yaw control against the exact ZOH yaw axis of Eq. (13)."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tolerances import TOL

from formctl import paper
from formctl.discretization import discretize
from formctl.exceptions import NonFiniteError
from formctl.yaw import YawPI, YawPISettings, YawReference, wrap_angle

SETTLED = TOL["yaw_settled_abs"]
ROUNDOFF = TOL["yaw_roundoff_abs"]
T = paper.SAMPLE_TIME
IZZ = paper.IZZ


def yaw_axis(izz: float = IZZ) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation of psi' = r, r' = M / Izz (python-control c2d)."""
    sys = discretize(ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / izz]], np.eye(2), 0), T)
    return np.asarray(sys.A), np.asarray(sys.B)[:, 0]


def closed_loop_matrix(s: YawPISettings, izz: float = IZZ, loop_gain: float = 1.0) -> np.ndarray:
    """State [psi, r, z_psi, z_r] at psi_ref = 0, written out from the control law.

    ``loop_gain`` scales the moment reaching the plant (to probe gain margins).
    """
    A, B = yaw_axis(izz)
    kp1, ki1, kp2, ki2, dt = s.kp_angle, s.ki_angle, s.kp_rate, s.ki_rate, s.dt
    # Rows express each new quantity as a linear form in the old state.
    psi, r, z1, z2 = np.eye(4)
    z1_new = z1 - dt * psi
    r_c = -kp1 * psi + ki1 * z1_new
    e_r = r_c - r
    z2_new = z2 + dt * e_r
    M = kp2 * e_r + ki2 * z2_new
    plant = A @ np.vstack([psi, r]) + np.outer(B, loop_gain * M)
    return np.vstack([plant, z1_new, z2_new])


def simulate(pi: YawPI, steps: int, psi0=0.0, psi_ref=0.0, disturbance=0.0, izz=IZZ):
    """Closed loop on the exact ZOH yaw axis; the disturbance adds to the held moment."""
    A, B = yaw_axis(izz)
    x = np.array([psi0, 0.0])
    out = []
    for _ in range(steps):
        M = pi.step(x[0], x[1], psi_ref)
        x = A @ x + B * (M + disturbance)
        out.append((x[0], x[1], M))
    return np.array(out)


def test_default_closed_loop_poles_inside_unit_circle():
    z = np.linalg.eigvals(closed_loop_matrix(YawPISettings()))
    assert np.max(np.abs(z)) < 0.95  # the documented design: |z| = 0.668, 0.886


def test_closed_loop_poles_agree_with_transfer_function_algebra():
    s = YawPISettings()
    zvar = ct.tf([1, 0], [1], T)
    integ = T * zvar / (zvar - 1)  # backward-Euler integrator, as in the control law
    C_angle = s.kp_angle + s.ki_angle * integ
    C_rate = s.kp_rate + s.ki_rate * integ
    P_r = ct.c2d(ct.tf([1.0 / IZZ], [1, 0]), T, "zoh")
    P_psi = ct.c2d(ct.tf([1.0 / IZZ], [1, 0, 0]), T, "zoh")
    loop = C_rate * (P_r + C_angle * P_psi)  # broken at M_psi
    tf_poles = np.sort_complex(ct.poles(ct.feedback(loop, 1)))
    ss_poles = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(s)))
    # The transfer-function route has pole/zero pairs at z = 0 and z = 1 that cancel only
    # to round-off; compare the four poles of the minimal loop, nearest first.
    for p in ss_poles:
        assert np.min(np.abs(tf_poles - p)) < ROUNDOFF


def test_margins_of_the_default_design():
    s = YawPISettings()
    zvar = ct.tf([1, 0], [1], T)
    integ = T * zvar / (zvar - 1)
    loop = (s.kp_rate + s.ki_rate * integ) * (
        ct.c2d(ct.tf([1.0 / IZZ], [1, 0]), T, "zoh")
        + (s.kp_angle + s.ki_angle * integ) * ct.c2d(ct.tf([1.0 / IZZ], [1, 0, 0]), T, "zoh")
    )
    _, pm, _, _ = ct.margin(loop)  # loop broken at M_psi
    assert pm > 35.0
    # At least 6 dB of gain margin both ways: stable for loop gains x0.5 and x2.
    for k in (0.5, 2.0):
        assert np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(s, loop_gain=k)))) < 1.0


def test_controller_matches_the_closed_loop_matrix():
    A = closed_loop_matrix(YawPISettings())
    sim = simulate(YawPI(), 50, psi0=0.3)
    x = np.array([0.3, 0.0, 0.0, 0.0])
    for k in range(50):
        x = A @ x
        np.testing.assert_allclose(sim[k, :2], x[:2], atol=ROUNDOFF)


def test_ten_degree_step_converges_without_steady_state_error():
    ref = math.radians(10.0)
    out = simulate(YawPI(), 300, psi_ref=ref)
    assert abs(out[-1, 0] - ref) < SETTLED
    assert abs(out[-1, 1]) < SETTLED
    assert np.max(out[:, 0]) < 1.3 * ref  # bounded overshoot
    assert np.all(np.abs(out[50:, 0] - ref) < 0.02 * ref)  # within 2 % after 5 s


def test_constant_disturbance_moment_is_rejected():
    d = 0.005  # N m, e.g. a rotor drag-torque imbalance
    pi = YawPI()
    out = simulate(pi, 300, disturbance=d)
    assert np.max(np.abs(out[:, 0])) > math.radians(1.0)  # it did push
    assert abs(out[-1, 0]) < SETTLED
    assert abs(out[-1, 2] + d) < SETTLED  # the integral holds the cancelling moment


def test_gains_scale_with_inertia():
    s = YawPISettings()
    scaled = YawPISettings(
        kp_angle=s.kp_angle, ki_angle=s.ki_angle, kp_rate=s.kp_rate * 3, ki_rate=s.ki_rate * 3
    )
    z0 = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(s)))
    z3 = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(scaled, izz=3 * IZZ)))
    np.testing.assert_allclose(z3, z0, atol=ROUNDOFF)


def test_error_is_wrapped_across_plus_minus_180():
    wrapped = YawPI().step(psi=math.radians(-179.0), r=0.0, psi_ref=math.radians(179.0))
    direct = YawPI().step(psi=0.0, r=0.0, psi_ref=math.radians(-2.0))
    assert wrapped == pytest.approx(direct, abs=ROUNDOFF)
    assert wrapped < 0.0
    out = simulate(YawPI(), 300, psi0=math.radians(-179.0), psi_ref=math.radians(179.0))
    travel = out[:, 0] - math.radians(-179.0)
    assert np.max(np.abs(travel)) < math.radians(3.0)  # the short way round
    assert abs(wrap_angle(out[-1, 0] - math.radians(179.0))) < SETTLED


@given(st.floats(-1e3, 1e3))
def test_wrap_angle_range_and_branch(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    turns = (a - w) / (2 * math.pi)
    assert abs(turns - round(turns)) < ROUNDOFF


def test_output_limits_and_clamping_anti_windup():
    s = YawPISettings(rate_limit=0.5, moment_limit=0.002)
    pi = YawPI(s)
    out = simulate(pi, 300, psi_ref=math.radians(90.0))
    assert np.max(np.abs(out[:, 2])) <= 0.002  # the moment_limit: clipped to it exactly
    assert abs(out[-1, 0] - math.radians(90.0)) < SETTLED
    # A saturated loop whose error pushes further out does not integrate.
    pi = YawPI(s)
    pi.step(psi=0.0, r=0.0, psi_ref=math.radians(90.0))
    z_before = pi.integrators
    assert pi.rate_command == 0.5
    pi.step(psi=0.0, r=0.0, psi_ref=math.radians(90.0))
    assert pi.integrators == z_before
    # Windup costs overshoot: the clamped loop overshoots less than one whose
    # integrators run free behind the same saturation.
    free = simulate_free_windup(s, 300, math.radians(90.0))
    assert np.max(out[:, 0]) < np.max(free[:, 0])


def simulate_free_windup(s: YawPISettings, steps: int, ref: float) -> np.ndarray:
    """The same loops with saturation but no anti-windup (for comparison only)."""
    A, B = yaw_axis()
    x, z1, z2, out = np.zeros(2), 0.0, 0.0, []
    for _ in range(steps):
        e1 = ref - x[0]
        z1 += s.dt * e1
        r_c = np.clip(s.kp_angle * e1 + s.ki_angle * z1, -s.rate_limit, s.rate_limit)
        e2 = r_c - x[1]
        z2 += s.dt * e2
        M = np.clip(s.kp_rate * e2 + s.ki_rate * z2, -s.moment_limit, s.moment_limit)
        x = A @ x + B * M
        out.append((x[0], x[1], M))
    return np.array(out)


def test_reset_zeroes_the_integrators():
    pi = YawPI()
    simulate(pi, 20, psi_ref=0.5)
    assert pi.integrators != (0.0, 0.0)
    pi.reset()
    assert pi.integrators == (0.0, 0.0)
    assert pi.rate_command == 0.0


# --- validation ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"kp_angle": 0.0}, ValueError, r"kp_angle must be > 0, got 0\.0"),
        ({"ki_rate": -1.0}, ValueError, r"ki_rate must be > 0, got -1\.0"),
        ({"dt": math.nan}, NonFiniteError, "dt must be finite"),
        ({"rate_limit": 0.0}, ValueError, "rate_limit must be > 0"),
        ({"moment_limit": "big"}, TypeError, "moment_limit must be a real number, got str"),
        ({"kp_rate": True}, TypeError, "kp_rate must be a real number, got bool"),
    ],
)
def test_settings_validation(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        YawPISettings(**kwargs)


def test_wrap_angle_validation():
    with pytest.raises(NonFiniteError, match="angle must be finite"):
        wrap_angle(math.inf)
    with pytest.raises(TypeError, match="angle must be a real numeric array, got str"):
        wrap_angle("pi")


def test_step_validation():
    with pytest.raises(TypeError, match="settings must be a YawPISettings, got dict"):
        YawPI({"kp_angle": 1.0})
    pi = YawPI()
    with pytest.raises(NonFiniteError, match="psi must be finite"):
        pi.step(math.nan, 0.0)
    with pytest.raises(TypeError, match="r must be a real numeric array, got str"):
        pi.step(0.0, "0")
    with pytest.raises(NonFiniteError, match="psi_ref must be finite"):
        pi.step(0.0, 0.0, math.inf)


# --- the yaw reference: hold the initial yaw, or follow the course ------------------


def test_hold_latches_the_first_measured_yaw_or_the_given_one():
    from formctl.yaw import YawReference

    ref = YawReference("hold")
    assert ref.reference is None
    assert ref.step(-1.2, [0.0, 5.0]) == -1.2
    assert ref.step(0.4, [5.0, 0.0]) == -1.2  # held, whatever the course
    assert YawReference("hold", initial=math.pi / 2).step(0.0, [0.0, 0.0]) == math.pi / 2


def test_course_turns_toward_the_course_at_the_rate_limit_and_holds_when_slow():
    from formctl.yaw import YawReference

    ref = YawReference("course", initial=0.0, dt=0.1, max_rate=math.radians(30.0))
    out = [ref.step(0.0, [0.0, -3.0]) for _ in range(40)]  # flying west
    steps = np.diff([0.0, *out])
    # 30 deg/s: 3 deg a step.
    np.testing.assert_allclose(steps[:29], -math.radians(3.0), atol=TOL["roundoff_abs"])
    assert out[-1] == pytest.approx(-math.pi / 2)
    assert ref.step(0.0, [0.5, 0.0]) == pytest.approx(-math.pi / 2)  # 0.5 m/s: held
    # Through +-180 deg the short way round.
    ref = YawReference("course", initial=math.radians(170.0), dt=0.1, max_rate=1.0)
    assert math.degrees(ref.step(0.0, [-3.0, -0.5])) == pytest.approx(
        170.0 + math.degrees(0.1), abs=TOL["limit_slack"]
    )  # a step of max_rate dt = 0.1 rad: the rate limit, through the wrap


def test_yaw_reference_validation():
    from formctl.yaw import YawReference

    with pytest.raises(ValueError, match=r"mode must be one of \('hold', 'course'\), got 'north'"):
        YawReference("north")
    with pytest.raises(ValueError, match=r"max_rate must be > 0"):
        YawReference("course", max_rate=0.0)


@pytest.mark.parametrize("izz", [2.89e-5, 7.03e-3])  # RotorPy's Crazyflie and Hummingbird
def test_gains_moved_to_another_inertia_keep_the_poles(izz):
    s = YawPISettings()
    moved = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(s.for_inertia(izz), izz)))
    design = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(s)))
    assert np.allclose(moved, design, atol=ROUNDOFF)
    # ... while the unmoved gains leave the documented stable range on both vehicles.
    assert np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(s, izz)))) > 1.0


@pytest.mark.parametrize("spread", [4.0, 1e-3])
def test_a_stack_of_pis_is_the_pis_one_by_one(spread):
    """step_many (the fleet's) gives each vehicle what its own YawPI.step gives, limits and
    anti-windup included (large errors), or every PI inside its limits (small ones); the
    same for the course reference."""
    rng = np.random.default_rng(5)
    settings = YawPISettings(rate_limit=0.3, moment_limit=0.004)
    k = 6
    stack, alone = YawPI(settings, count=k), [YawPI(settings) for _ in range(k)]
    refs = (
        YawReference("course", 0.0, max_rate=0.4, count=k),
        [YawReference("course", 0.0, max_rate=0.4) for _ in range(k)],
    )
    for _ in range(60):
        psi, r = rng.uniform(-spread, spread, k), rng.normal(0.0, spread / 8, k)
        velocity = np.array([1.0, 0.0]) + rng.normal(0.0, spread / 2, (k, 2))  # course near 0
        psi_ref = refs[0].step_many(psi, velocity)
        expected_ref = [
            ref.step(float(a), v) for ref, a, v in zip(refs[1], psi, velocity, strict=True)
        ]
        assert np.array_equal(psi_ref, expected_ref)
        moments = stack.step_many(psi, r, psi_ref)
        expected = [
            pi.step(float(a), float(b), float(c))
            for pi, a, b, c in zip(alone, psi, r, psi_ref, strict=True)
        ]
        assert np.array_equal(moments, expected)


@pytest.mark.parametrize("limits", [{}, {"moment_limit": 0.001}], ids=["free", "moment limit"])
@pytest.mark.parametrize("mode", ["hold", "course"])
def test_the_one_vehicle_step_stays_a_float_after_a_stacked_step(limits, mode):
    """One vehicle's PI and reference keep their shape whichever step ran before: step
    returns a float (it returned an ndarray, or raised 'truth value of an array is
    ambiguous' with a moment limit or in course mode, after step_many)."""
    pi = YawPI(YawPISettings(**limits))
    ref = YawReference(mode, initial=0.0)
    one = np.array([0.2])
    psi_ref = ref.step_many(one, np.array([[0.0, 3.0]]))
    pi.step_many(one, np.zeros(1), psi_ref)
    r = ref.step(0.2, [0.0, 3.0])
    out = pi.step(0.2, 0.0, r)
    assert type(r) is float
    assert type(out) is float
    assert type(pi.rate_command) is float
    assert all(type(z) is float for z in pi.integrators)


def test_a_stack_is_stepped_whole_and_says_so():
    pi, ref = YawPI(count=3), YawReference(count=3)
    with pytest.raises(ValueError, match="step is for one vehicle and this YawPI holds 3"):
        pi.step(0.0, 0.0)
    with pytest.raises(ValueError, match="step is for one vehicle and this YawReference holds 3"):
        ref.step(0.0, [0.0, 0.0])
    with pytest.raises(ValueError, match=r"psi, r and psi_ref must have shape \(3,\)"):
        pi.step_many(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="count must be >= 1"):
        YawPI(count=0)
