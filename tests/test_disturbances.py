"""Plant mismatch, drag and wind, motor lag, sensor noise; offset-free tracking; rotor budgets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tolerances import TOL

from formctl import QuadrotorParams
from formctl.actuators import rotor_budget
from formctl.dynamics import thrusts_from_controls
from formctl.offset_free import DisturbanceObserver, ObserverSettings, OffsetFree
from sims.environment.sensors import Sensors, SensorSettings
from sims.evaluation.metrics import compute_metrics
from sims.plants.airframe import PlantSettings
from sims.plants.plant import Plant
from sims.runner import simulate
from sims.scenario import ScenarioError, load_scenario

P = QuadrotorParams()
DT = 0.1


def hover(n: int = 1) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((n, 12)), np.tile([P.hover_thrust, 0.0, 0.0, 0.0], (n, 1))


# --- the flown vehicle ------------------------------------------------------------------


@pytest.mark.parametrize("backend", ["casadi", "numpy"])
@pytest.mark.parametrize(("field", "scale"), [("mass_scale", 1.2), ("thrust_scale", 0.9)])
def test_hover_thrust_on_a_mismatched_vehicle_accelerates_as_newton_says(backend, field, scale):
    plant = Plant(P, 1, backend=backend, truth=PlantSettings(**{field: scale}))
    x, u = hover()
    out = plant.step(x, u)
    # w' = g - k T / m_true, constant: z = a t^2 / 2, w = a t (body z = down).
    a = P.g * (1 - 1 / scale) if field == "mass_scale" else P.g * (1 - scale)
    assert out[0, 2] == pytest.approx(0.5 * a * DT**2, rel=TOL["rk4_smooth_rel"])
    assert out[0, 5] == pytest.approx(a * DT, rel=TOL["rk4_smooth_rel"])
    # The other states stay at rest: exactly 0, or an ulp of the moving ones.
    assert np.abs(out[0, [0, 1, 3, 4, 6, 7, 8, 9, 10, 11]]).max() < 1e-14


@pytest.mark.parametrize("backend", ["casadi", "numpy"])
def test_a_level_vehicle_in_wind_is_dragged_toward_the_wind_speed(backend):
    # Linear drag on the relative air velocity: v' = -(D / m)(v - w_e), so
    # v(t) = w_e (1 - exp(-D t / m)) while the attitude stays level.
    D, wind = 0.3, 5.0
    plant = Plant(P, 1, backend=backend, truth=PlantSettings(drag=(D, D, D)))
    x, u = hover()
    for k in range(1, 21):
        x = plant.step(x, u, wind=[0.0, wind, 0.0])
        t = k * DT
        assert x[0, 4] == pytest.approx(
            wind * (1 - math.exp(-D * t / P.m)), rel=TOL["rk4_smooth_rel"]
        )
    assert np.abs(x[0, 6:]).max() < 1e-14  # no attitude: exactly 0, or an ulp of the rest


def test_motor_lag_is_first_order_and_the_backends_agree():
    tau = 0.03
    truth = PlantSettings(motor_time_constant=tau, drag=(0.1, 0.1, 0.2), mass_scale=1.1)
    plants = [Plant(P, 2, backend=b, truth=truth) for b in ("casadi", "numpy")]
    x, u = hover(2)
    for plant in plants:
        plant.step(x, u)  # spun up at hover
    step = u.copy()
    step[:, 0] += 2.0
    outs = [plant.step(x, step, wind=[1.0, -2.0, 0.5]) for plant in plants]
    np.testing.assert_allclose(outs[0], outs[1], rtol=0, atol=TOL["roundoff_abs"])
    np.testing.assert_allclose(
        plants[0].rotor_thrusts, plants[1].rotor_thrusts, atol=TOL["roundoff_abs"]
    )
    t0, t1 = P.hover_thrust / 4, (P.hover_thrust + 2.0) / 4
    expected = t1 + (t0 - t1) * math.exp(-DT / tau)
    np.testing.assert_allclose(plants[0].rotor_thrusts, expected, rtol=TOL["rk4_motor_lag_rel"])


def test_rotor_limits_clip_each_rotor_of_the_true_vehicle():
    plant = Plant(P, 1, truth=PlantSettings(rotor_limits=(0.0, 4.0), arm_scale=1.5))
    x, u = hover()
    u[0, 0] = 4 * 5.0  # asks 5 N of each rotor
    plant.step(x, u)
    assert plant.applied_controls[0, 0] == pytest.approx(16.0)


def test_the_design_model_flown_is_bit_for_bit_the_paper_plant():
    x, u = hover(3)
    u[1, 1] = 0.01
    a = Plant(P, 3).step(x, u)
    b = Plant(P, 3, truth=PlantSettings()).step(x, u, wind=[3.0, 0.0, 0.0])  # no drag: no effect
    assert np.array_equal(a, b)


def test_plant_settings_name_the_field():
    with pytest.raises(ValueError, match="mass_scale must be > 0"):
        PlantSettings(mass_scale=0.0)
    with pytest.raises(ValueError, match=r"drag must be 3 coefficients"):
        PlantSettings(drag=(0.1, 0.1))
    with pytest.raises(ValueError, match="rotor_limits t_max must be > t_min"):
        PlantSettings(rotor_limits=(3.0, 2.0))
    with pytest.raises(ValueError, match="cannot hold hover"):
        Plant(P, 1, truth=PlantSettings(rotor_limits=(0.0, 4.0), mass_scale=1.2))


# --- rotor budget -----------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    t_min=st.floats(0.0, 3.0),
    t_max=st.floats(4.0, 12.0),
    corner=st.tuples(*(st.sampled_from((-1.0, 1.0)) for _ in range(4))),
)
def test_every_command_inside_the_budget_keeps_every_rotor_inside_its_limits(t_min, t_max, corner):
    b = rotor_budget(P, (t_min, t_max))
    # The extreme points of the command box (thrust range x moment box x yaw).
    thrust = b.thrust[1] if corner[0] > 0 else b.thrust[0]
    m_phi = corner[1] * b.moment * P.Ixx / P.g
    m_theta = corner[2] * b.moment * P.Iyy / P.g
    m_psi = corner[3] * b.yaw_moment
    rotors = thrusts_from_controls([thrust, m_phi, m_theta, m_psi], P)
    assert rotors.min() >= t_min - TOL["limit_slack"]
    assert rotors.max() <= t_max + TOL["limit_slack"]


def test_a_budget_needs_headroom_about_hover():
    with pytest.raises(ValueError, match="bracket the hover thrust"):
        rotor_budget(P, (0.0, 3.0))


# --- offset-free tracking ---------------------------------------------------------------


def test_the_filter_gain_is_dlqe_s_predictor_gain_in_current_form():
    of = OffsetFree(P, DT, 20)
    for obs in (of.horizontal, of.vertical):
        # python-control's L is for x^-_{k+1} = A x^-_k + ... + L (y - C x^-_k): L = A M.
        # Two products of the same small matrices: measured 1.3e-15 apart.
        np.testing.assert_allclose(obs.A @ obs.gain, obs.predictor_gain, atol=1e-10)
        assert np.abs(obs.poles).max() < 1.0


def test_the_reference_shift_is_the_compensated_state_s_prediction():
    # G_k = A^k S - S: the nominal model on x~ = x + S d is the augmented model on x.
    of = OffsetFree(P, DT, 20)
    A = of.horizontal.A[:8, :8]
    S = np.zeros((8, 2))
    S[4, 0] = S[5, 1] = 1.0
    Ak = np.eye(8)
    for k in range(21):
        np.testing.assert_allclose(of._G[k], Ak @ S - S, atol=TOL["roundoff_abs"])
        Ak = A @ Ak


@given(k=st.integers(1, 4), samples=st.integers(1, 21), seed=st.integers(0, 2**32 - 1))
@settings(max_examples=30, deadline=None)
def test_the_corrected_reference_is_shifted_by_the_compensated_prediction(k, samples, seed):
    # corrected(r, d)_j = r_j - A^j S d (G_j d, and d on the tilt pair): each vehicle's
    # sample j written out with the matrix power, one vehicle alone and stacked.
    of = OffsetFree(P, DT, 20)
    A = of.horizontal.A[:8, :8]
    S = np.zeros((8, 2))
    S[4, 0] = S[5, 1] = 1.0
    rng = np.random.default_rng(seed)
    ref, d = rng.normal(size=(k, samples, 8)) * 10.0, rng.normal(size=(k, 2))
    want = np.array(
        [
            [ref[v, j] - np.linalg.matrix_power(A, j) @ S @ d[v] for j in range(samples)]
            for v in range(k)
        ]
    )
    np.testing.assert_allclose(of.corrected(ref, d), want, atol=TOL["roundoff_abs"])
    np.testing.assert_allclose(of.corrected(ref[0], d[0]), want[0], atol=TOL["roundoff_abs"])


@given(d=st.tuples(st.floats(-2, 2), st.floats(-2, 2)), f=st.floats(-5, 5))
@settings(max_examples=30, deadline=None)
def test_a_constant_disturbance_is_estimated_exactly(d, f):
    of = OffsetFree(P, DT, 20)
    hz = of.horizontal
    x = np.zeros(8)
    xv = np.zeros(2)
    v = of.vertical
    for _ in range(150):
        of.estimate(x, xv)
        of.applied(np.zeros(2), 0.3, 0.0)
        x = hz.A[:8, :8] @ x + hz.A[:8, 8:] @ np.asarray(d)
        xv = v.A[:2, :2] @ xv + v.A[:2, 2:] @ [f]
    # The observer's poles are <= 0.61 in modulus: after 150 steps the initial
    # error has decayed by 0.61**150 ~ 1e-32, so what is left is round-off on
    # states that grow to thousands (measured 6e-14); a wrong disturbance model
    # leaves an offset of the size of d.
    np.testing.assert_allclose(of.horizontal_disturbance, d, atol=1e-6)
    assert of.vertical_disturbance == pytest.approx(f, abs=1e-6)


def test_observer_settings_are_checked():
    with pytest.raises(ValueError, match="position_noise must be > 0"):
        ObserverSettings(position_noise=0.0)
    with pytest.raises(ValueError, match="process_std must hold 2"):
        DisturbanceObserver(np.eye(2), np.ones((2, 1)), np.ones((2, 1)), [1.0], [1.0], [1, 1])


def _short(name: str, **overrides) -> dict:
    s = load_scenario(name).with_overrides(**overrides)
    result = simulate(s)
    return compute_metrics(result.log, limits=s.verdict_limits()) | {"log": result.log}


@pytest.mark.slow
@pytest.mark.parametrize("scale", [0.8, 1.2])
def test_offset_free_tracking_holds_the_altitude_of_a_mismatched_vehicle(scale):
    on = _short("straight", plant={"mass_scale": scale})
    off = _short("straight", plant={"mass_scale": scale}, controller={"offset_free": False})
    alt_on = on["vehicles"]["leader"]["tracking_error_m"]["altitude"]["rms"]
    alt_off = off["vehicles"]["leader"]["tracking_error_m"]["altitude"]["rms"]
    assert on["violations"] == []
    assert alt_on < 0.1
    # The paper's controller keeps a steady offset of g (1 - 1/s) m / k_h: metres.
    assert alt_off > 1.0
    assert any(v["kind"] == "altitude_tracking" for v in off["violations"])
    assert on["log"].disturbance is not None
    assert off["log"].disturbance is None


def test_wind_with_drag_is_flown_without_steady_formation_error():
    m = _short("straight", plant={"drag": [0.1, 0.1, 0.2]}, wind={"mean": [-3.0, 4.0, 0.0]})
    assert m["exit_status"] == "completed"
    assert m["violations"] == []
    worst = max(
        v["formation_error_m"]["rms_straight"]
        for v in m["vehicles"].values()
        if v["role"] == "follower"
    )
    assert worst < 0.2  # the nominal straight run: ~0.05 m
    np.testing.assert_allclose(m["log"].wind, [[-3.0, 4.0, 0.0]] * len(m["log"].t))


def test_same_seed_same_flight_with_turbulence_and_noise():
    def fly(seed: int) -> np.ndarray:
        s = load_scenario("hover").with_overrides(
            seed=seed,
            duration=5.0,
            plant={"drag": [0.1, 0.1, 0.2]},
            wind={"turbulence": "moderate"},
            sensors={"position_noise": 0.02, "rate_noise_deg_s": 1.0},
        )
        return simulate(s).log.states

    a, b, c = fly(3), fly(3), fly(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


# --- sensors ----------------------------------------------------------------------------


def test_sensor_noise_has_the_stated_sigma_and_holds_between_samples():
    s = SensorSettings(position_noise=0.02, attitude_noise_deg=0.5, rate_hz=5.0)
    sensors = Sensors(s, DT, np.random.default_rng(1))
    x = np.zeros((4, 12))
    seen = np.array([sensors.measure(k, x) for k in range(4000)])
    # 5 Hz against 10 Hz control: every sample is read twice.
    assert np.array_equal(seen[0::2], seen[1::2])
    std = TOL["noise_std_rel"]  # 24000 draws each
    np.testing.assert_allclose(seen[0::2, :, :3].std(), 0.02, rtol=std)
    np.testing.assert_allclose(seen[0::2, :, 6:9].std(), math.radians(0.5), rtol=std)
    assert np.all(seen[:, :, 3:6] == 0.0)


def test_perfect_sensors_pass_the_state_through_and_draw_nothing():
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    x = np.arange(24.0).reshape(2, 12)
    assert Sensors(SensorSettings(), DT, rng).measure(0, x) is x
    assert rng.bit_generator.state == before


# --- scenario keys ----------------------------------------------------------------------


def test_rotor_input_limit_needs_rotor_limits_and_a_location():
    with pytest.raises(ScenarioError, match=r"controller\.input_limit.*rotor_limits"):
        load_scenario("hover").with_overrides(
            controller={"input_limit": "rotor", "solver": "daqp"}
        )
    s = load_scenario("hover").with_overrides(
        controller={"input_limit": "rotor", "solver": "daqp"}, plant={"rotor_limits": [0.0, 7.0]}
    )
    budget = s.follower_settings().rotor_budget(P)
    assert budget is not None
    assert budget.rotor_limits == (0.0, 7.0)
    with pytest.raises(ScenarioError, match=r"plant\.mass_scale"):
        load_scenario("hover").with_overrides(plant={"mass_scale": -1.0})
    with pytest.raises(ScenarioError, match=r"wind"):
        load_scenario("hover").with_overrides(wind={"turbulence": "strong"})


def test_wind_without_drag_is_refused_and_the_cli_gives_it_drag():
    with pytest.raises(ScenarioError, match=r"wind has no effect without drag"):
        load_scenario("hover").with_overrides(wind={"mean": [1.0, 0.0, 0.0]})
    import argparse

    from sims.cli.simulate import QUICK_DRAG, apply_environment_options

    args = argparse.Namespace(
        wind=5.0, wind_direction=90.0, turbulence=None, wind_source=None, mass_scale=1.1
    )
    s = apply_environment_options(load_scenario("hover"), args)
    east = [0.0, 5.0, 0.0]
    np.testing.assert_allclose(s.wind.mean, east, atol=TOL["roundoff_abs"])  # toward the east
    assert s.plant.drag == QUICK_DRAG
    assert s.plant.mass_scale == 1.1


@pytest.mark.parametrize("k", [None, 3])
def test_both_disturbance_estimates_in_one_array(k):
    """OffsetFree.disturbances is [horizontal_disturbance, vertical_disturbance], before the
    first update and after some, for one vehicle and for k stacked."""
    rng = np.random.default_rng(4)
    of = OffsetFree(QuadrotorParams(), 0.1, 20, count=1 if k is None else k)
    lead = () if k is None else (k,)

    def expected() -> np.ndarray:
        v = np.asarray(of.vertical_disturbance, dtype=float)
        h = of.horizontal_disturbance
        return np.concatenate([h, np.broadcast_to(v, h.shape[:-1])[..., None]], axis=-1)

    np.testing.assert_array_equal(of.disturbances, np.zeros((*lead, 3)))
    for _ in range(5):
        of.estimate(rng.normal(size=(*lead, 8)), rng.normal(size=(*lead, 2)))
        of.applied(rng.normal(size=(*lead, 2)), rng.normal(size=lead), rng.normal(size=lead))
        np.testing.assert_array_equal(of.disturbances, expected())
